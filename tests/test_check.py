"""hhvalid check: the data-quality summary is complete, JSON-clean, and says no with reasons."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "ingest"))
import minicampaign as mc  # noqa: E402

from hhvalid.check import check_campaign  # noqa: E402


@pytest.fixture(scope="module")
def mini(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("chk") / "raw_logs" / "mini"
    mc.build(root, n_cycles=1, can_offset_s=-0.2, seed=2)
    return root


def test_check_ok_summary(mini: Path, tmp_path: Path) -> None:
    r = check_campaign(mini, cache_dir=tmp_path / "c")
    json.dumps(r, allow_nan=False)                          # strict JSON: no NaN/inf leaks
    assert r["ok"] is True and r["reasons"] == [] and r["schema_version"] == 1
    s = r["sessions"]["base1"]
    assert s["clock_offset"]["offset_s"] == pytest.approx(-0.203, abs=0.01) and s["clock_offset"]["applied"]
    assert s["can"]["frames"]["n"] > 0 and s["logger_power_w"] == pytest.approx(320, rel=0.01)
    assert any("HP_Pressure" in w for w in r["warnings"])   # a baseline session without the hybrid channel
    assert len(r["cycles"]) == 4 and all("RMSSE_kmh" in c["j2951"] for c in r["cycles"])
    assert r["fuel_fit"]["n"] == 2 and "b not estimable" in r["fuel_fit"]["b_test"]
    assert r["distance_repeatability"]["all"]["n"] == 2


def test_check_not_ok_names_the_reasons(mini: Path, tmp_path: Path) -> None:
    bad = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, bad)
    (bad / "hyb1.mf4").write_bytes(b"not an mdf file at all")
    r = check_campaign(bad, cache_dir=tmp_path / "c")
    json.dumps(r, allow_nan=False)
    assert r["ok"] is False
    assert "no usable hybrid cycle with measured fuel" in r["reasons"]
    assert r["sessions"]["hyb1"]["read"] is False and "hyb1.mf4" in r["sessions"]["hyb1"]["error"]
    assert r["sessions"]["base1"]["read"] is True


def test_check_broken_manifest(tmp_path: Path) -> None:
    d = tmp_path / "raw_logs" / "x"
    d.mkdir(parents=True)
    (d / "campaign.toml").write_text("schema_version = 1\ncampaign = 'x'\n")
    r = check_campaign(d, cache_dir=tmp_path / "c")
    assert r["ok"] is False and "campaign.toml" in r["reasons"][0]


def test_check_warns_of_a_session_copied_under_a_second_name(mini: Path, tmp_path: Path) -> None:
    sys.path.insert(0, str(Path(__file__).parent / "report"))
    from campaign_edit import drop_in_session

    dup = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, dup)
    drop_in_session(dup, like="hyb1", new_id="hyb2")
    r = check_campaign(dup, cache_dir=tmp_path / "c")
    hits = [w for w in r["warnings"] if "identical files" in w]
    assert len(hits) == 2 and all("hyb1 and hyb2" in w for w in hits)   # the logger file and the CAN log
    assert not [w for w in check_campaign(mini, cache_dir=tmp_path / "c0")["warnings"] if "identical" in w]
