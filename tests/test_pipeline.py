"""prepare_campaign end to end: the mini campaign (known truth) and a rig campaign (hhvalid.rig)."""

from __future__ import annotations

import hashlib
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "ingest"))
import minicampaign as mc  # noqa: E402

from hhvalid.errors import IngestError, ManifestError  # noqa: E402
from hhvalid.pipeline import prepare_campaign  # noqa: E402


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def mini(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, mc.Truth]:
    root = tmp_path_factory.mktemp("pipe") / "raw_logs" / "mini"
    return root, mc.build(root, can_offset_s=0.37, can_fuel_gain=1.06, seed=5)


@pytest.fixture
def broken(mini: tuple[Path, mc.Truth], tmp_path: Path) -> Path:
    dst = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini[0], dst)
    return dst


def test_mini_campaign_end_to_end(mini: tuple[Path, mc.Truth], tmp_path: Path) -> None:
    root, truth = mini
    before = _digest(root)
    prep = prepare_campaign(root, cache_dir=tmp_path / "cache")
    assert _digest(root) == before                                   # raw files byte-identical, nothing added
    assert [s.session_id for s in prep.sessions] == ["base1", "hyb1"] and not prep.quarantine
    assert prep.vehicle.road_load.f0_n == 505.0 and prep.vehicle.auxiliary.logger_power_w == 0.0
    assert prep.cycle_trace.id == "je05-midtown"
    for s in prep.sessions:
        # the CAN clock runs 0.37 s late; its CCVS1 frames carry values 3 ms old (minicampaign), so 0.367 s
        assert s.clock_offset is not None and s.clock_offset.applied
        assert s.clock_offset.offset_s == pytest.approx(0.367, abs=0.005)
    assert len(prep.cycles) == 6 and len(prep.usable_cycles()) == 4
    fit = prep.fuel_fit
    assert fit is not None and fit.n == 4 and fit.a_ci[0] < 1.06 < fit.a_ci[1]
    for c in prep.cycles:
        t = next(r for r in truth.cycles[c.session_id] if r["index"] == c.index)
        assert c.t_start_logger_s == pytest.approx(t["t_start_s"], abs=0.05)
        assert c.logger_power_w == pytest.approx(320.0, rel=0.01)        # logged U·I, not the nominal 300 W
        assert c.logger_fuel_kg == pytest.approx(t["logger_fuel_kg"], rel=0.01)
        # measured = dispensed − logger share; the sheet noise is 2 g (1 σ)
        assert c.measured_fuel_kg == pytest.approx(t["fuel_kg"] - t["logger_fuel_kg"], abs=0.008)
        assert "fuel_rate_kg_per_s" in c.frame
        total = np.trapezoid(c.frame["fuel_rate_kg_per_s"].to_numpy(), c.frame.index.to_numpy())
        assert total == pytest.approx(t["fuel_kg"], rel=0.02)           # calibrated CAN integrates to truth
        assert c.j2951["RMSSE_kmh"] < 2.0 and abs(c.lag_s - 0.7) < 0.1


def test_bad_session_is_quarantined_and_the_rest_comes_through(broken: Path, tmp_path: Path) -> None:
    f = broken / "hyb1.mf4"
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    before = _digest(broken)
    prep = prepare_campaign(broken, cache_dir=tmp_path / "cache")
    assert _digest(broken) == before
    assert [s.session_id for s in prep.sessions] == ["base1"]
    q = [x for x in prep.quarantine if x.what == "hyb1"]
    assert q and q[0].file is not None and q[0].file.endswith("hyb1.mf4") and "logger_file" in q[0].reason
    assert len(prep.usable_cycles("baseline")) == 2


def test_fuel_sheet_missing_a_cycle_quarantines_only_that_cycle(broken: Path, tmp_path: Path) -> None:
    sheet = broken / "fuel_sheet.csv"
    sheet.write_text("\n".join(ln for ln in sheet.read_text().splitlines() if not ln.startswith("base1,2,")) + "\n")
    prep = prepare_campaign(broken, cache_dir=tmp_path / "cache")
    c = next(c for c in prep.cycles if c.key == "base1#2")
    assert c.quarantined is not None and "no fuel-sheet row" in c.quarantined and c.measured_fuel_kg is None
    assert len(prep.usable_cycles()) == 3


def test_all_sessions_unreadable_raises(broken: Path, tmp_path: Path) -> None:
    for name in ("base1.mf4", "hyb1.mf4"):
        (broken / name).write_bytes(b"")
    with pytest.raises(IngestError, match="no session could be read"):
        prepare_campaign(broken, cache_dir=tmp_path / "cache")


def test_manifest_path_outside_and_duplicate_ids(broken: Path, tmp_path: Path) -> None:
    m = broken / "campaign.toml"
    text = m.read_text()
    m.write_text(text.replace('logger_file = "base1.mf4"', 'logger_file = "../../elsewhere/base1.mf4"'))
    with pytest.raises(ManifestError, match="leaves the campaign folder") as e:
        prepare_campaign(broken, cache_dir=tmp_path / "cache")
    assert e.value.field == "sessions.0.logger_file"
    m.write_text(text.replace('id = "hyb1"', 'id = "base1"'))
    with pytest.raises(ManifestError, match="duplicate session id"):
        prepare_campaign(broken, cache_dir=tmp_path / "cache")


def test_default_cache_is_outside_the_campaign_and_reused(broken: Path) -> None:
    before = _digest(broken)
    prepare_campaign(broken)
    assert _digest(broken) == before
    cache = broken.parent.parent / "reports" / ".cache" / "mini"            # hhvalid.paths.cache_dir
    assert (cache / "files").is_dir() and len(list((cache / "files").iterdir())) == 4
    with pytest.raises(PermissionError):
        prepare_campaign(broken, cache_dir=broken / "cache")


def test_rig_campaign_clock_offset_and_measured_fuel(tmp_path: Path) -> None:
    from hhvalid.rig.testing import cached_campaign

    cdir, truth = cached_campaign(effects={"can_time_offset": {"offset_s": 0.35}}, seed=0, cycles=1)
    prep = prepare_campaign(cdir, cache_dir=tmp_path / "cache")
    assert not prep.quarantine
    off = truth["measurement"]["can_time_offset_s"]
    for s in prep.sessions:
        co = s.clock_offset
        assert co is not None and co.applied
        assert abs(co.offset_s - off) < 3 * co.u_s + 0.005
    u_sheet_kg = prep.manifest.uncertainty.dispensed_g / 1e3
    for c in prep.cycles:
        t = next(r for r in truth["sessions"][c.session_id]["cycles"] if r["index"] == c.index)
        assert c.measured_fuel_kg is not None
        # within the fuel sheet's noise (3 σ) plus 5 % of the logger share for its estimate
        assert abs(c.measured_fuel_kg - (t["fuel_kg"] - t["logger_fuel_kg"])) < 3 * u_sheet_kg + 0.05 * t["logger_fuel_kg"]


def test_rig_campaign_with_can_inside_the_mf4(tmp_path: Path) -> None:
    from hhvalid.rig.testing import cached_campaign

    cdir, truth = cached_campaign(effects={}, seed=1, cycles=1, can_format="mf4")
    prep = prepare_campaign(cdir, cache_dir=tmp_path / "cache")
    assert not prep.quarantine and len(prep.sessions) == 2
    for s in prep.sessions:
        assert len(s.files) == 1                          # logger and CAN from the same MF4 (bus logging)
        assert "can_fuel_rate_m3_per_s" in s.frame and "engine_speed_rad_per_s" in s.frame
        co = s.clock_offset
        assert co is not None and abs(co.offset_s - truth["measurement"]["can_time_offset_s"]) < 3 * co.u_s + 0.005
    u_sheet_kg = prep.manifest.uncertainty.dispensed_g / 1e3
    for c in prep.cycles:
        t = next(r for r in truth["sessions"][c.session_id]["cycles"] if r["index"] == c.index)
        assert c.measured_fuel_kg is not None
        assert abs(c.measured_fuel_kg - (t["fuel_kg"] - t["logger_fuel_kg"])) < 3 * u_sheet_kg + 0.05 * t["logger_fuel_kg"]
