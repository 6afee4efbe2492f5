"""The shipped sample campaign (raw_logs/sample-je05-midtown) is complete, consistent with its truth and
resembles the paper's test (doi 10.1177/09544070211026196: 6.05 km/l diesel, 7.47 km/l hybrid, +23.5 %,
1.292 MJ from the accumulator per cycle)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hhvalid.manifest import load_manifest
from tests.rig import readers as rd

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "raw_logs" / "sample-je05-midtown"
TRUTH = ROOT / "tests" / "data" / "sample-je05-midtown.truth.json"


@pytest.fixture(scope="module")
def truth() -> dict:
    return json.loads(TRUTH.read_text(encoding="utf-8"))


def _mean(truth: dict, conf: str, key: str) -> float:
    vals = [c[key] for s in truth["sessions"].values() if s["configuration"] == conf for c in s["cycles"]
            if c["index"] > 0]
    return float(np.mean(vals))


def test_sample_is_complete_and_small(truth):
    m = load_manifest(SAMPLE)
    assert [(s.configuration, s.cycles, s.warmup) for s in m.sessions] == [("baseline", 3, True), ("hybrid", 3, True)]
    assert sum(p.stat().st_size for p in SAMPLE.iterdir()) < 20e6
    assert truth["effects"] == {}  # a clean truck: the paper's three causes are in its vehicle file


def test_sample_files_agree_with_truth(truth):
    sheet = rd.fuel_sheet(SAMPLE)
    for sid, s in truth["sessions"].items():
        t, v_kmh, _ = rd.mdf_channel(SAMPLE / f"{sid}.mf4", "Roller_Speed")
        for c in s["cycles"]:
            assert abs(sheet[(sid, c["index"])]["dispensed_g"] - c["fuel_kg"] * 1e3) < 11.0  # 4σ of 3 ml + 1 g
            assert rd.integrate(t, v_kmh / 3.6, c["t_start_s"], c["t_end_s"]) == pytest.approx(c["distance_m"],
                                                                                                rel=2e-3)


def test_sample_resembles_the_paper(truth):
    kb, kh = _mean(truth, "baseline", "km_per_l"), _mean(truth, "hybrid", "km_per_l")
    assert kb == pytest.approx(6.05, rel=0.04)
    assert kh == pytest.approx(7.47, rel=0.04)
    assert 0.18 < kh / kb - 1 < 0.28          # the paper: +23.5 %
    assert 1.0e6 < _mean(truth, "hybrid", "acc_delivered_j") < 1.7e6   # the paper: 1.292 MJ
