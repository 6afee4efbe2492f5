"""``hhvalid check`` reads the PTO position from the logs and names a vehicle file that states another."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from hhvalid.check import check_campaign

SAMPLE = Path(__file__).resolve().parents[1] / "raw_logs" / "sample-je05-midtown"


@pytest.fixture(scope="module")
def sample_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not SAMPLE.is_dir():
        pytest.skip("the sample campaign raw_logs/sample-je05-midtown is not in this checkout")
    out = tmp_path_factory.mktemp("pto") / SAMPLE.name
    shutil.copytree(SAMPLE, out)
    return out


def test_pto_position_agrees_on_the_sample_and_a_wrong_vehicle_file_is_named(sample_copy: Path,
                                                                            tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    # control: the sample's truck has its PTO on the gearbox input, as its vehicle file states
    ok = check_campaign(sample_copy, cache_dir=cache)
    pto = ok["pto_position"]
    assert set(pto) == {"hybrid-1"}                  # baseline sessions have the PTO disengaged
    assert pto["hybrid-1"]["logged"] == pto["hybrid-1"]["stated"] == "gearbox_input"
    ev = pto["hybrid-1"]["evidence"]
    # the sample's pto_ratio is 1.0 (its vehicle file): the PM turns with the engine
    assert ev["gearbox_input"]["ratio"] == pytest.approx(1.0, rel=0.01)
    assert ev["gearbox_output"]["residual"] > 10 * ev["gearbox_input"]["residual"]
    assert not [r for r in ok["reasons"] if "pto_position" in r]

    veh = sample_copy / "vehicle.toml"
    veh.write_text(veh.read_text().replace('pto_position = "gearbox_input"', 'pto_position = "gearbox_output"'))
    bad = check_campaign(sample_copy, cache_dir=cache)
    assert not bad["ok"]
    hits = [r for r in bad["reasons"] if "pto_position" in r]
    assert len(hits) == 1
    assert hits[0].startswith("hybrid-1: the logs show the PTO on the gearbox input")
    assert "'gearbox_output'" in hits[0] and "PM shaft speed / engine speed 1.000" in hits[0]
