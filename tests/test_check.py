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


def _vehicle_with_map(campaign: Path, map_file: str) -> None:
    """The campaign's vehicle: the built-in paper truck as a file, its engine map at ``map_file``."""
    from importlib import resources

    src = Path(str(resources.files("hhvalid") / "data" / "vehicles" / "paper-truck.toml")).read_text()
    lines = [f'map_file = "{map_file}"' if ln.startswith("map_file =") else ln for ln in src.splitlines()]
    (campaign / "vehicle.toml").write_text("\n".join(lines) + "\n")
    text = (campaign / "campaign.toml").read_text().replace('vehicle = "paper-truck"', 'vehicle = "vehicle.toml"')
    (campaign / "campaign.toml").write_text(text)


@pytest.mark.parametrize("damage", ["missing", "garbage"])
def test_check_engine_map_missing_or_garbage_exits_1_naming_the_file(
        damage: str, mini: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner

    from hhvalid import cli

    bad = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, bad)
    _vehicle_with_map(bad, "truck-engine.fuelmap.csv")
    if damage == "garbage":
        (bad / "truck-engine.fuelmap.csv").write_bytes(b"\x00\x9f garbage;;\nnot,a,map\n")
    r = check_campaign(bad, cache_dir=tmp_path / "c")
    assert r["ok"] is False and r["inputs"]["vehicle"]["ok"] is True and r["inputs"]["engine_map"]["ok"] is False
    assert any("truck-engine.fuelmap.csv" in x for x in r["reasons"])
    monkeypatch.setenv("HHVALID_CACHE", str(tmp_path / "c"))
    res = CliRunner().invoke(cli.app, ["check", str(bad)])
    assert res.exit_code == cli.EXIT_NOT_OK and "truck-engine.fuelmap.csv" in res.stderr


def test_check_engine_map_control_a_vehicle_file_with_a_good_map(mini: Path, tmp_path: Path) -> None:
    good = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, good)
    _vehicle_with_map(good, "builtin:generic-3l-130kw")
    r = check_campaign(good, cache_dir=tmp_path / "c")
    assert r["ok"] is True and r["reasons"] == []
    assert r["inputs"]["engine_map"]["ok"] and r["inputs"]["cycle"] == {"ok": True, "source": "je05-midtown"}


def test_check_unknown_cycle_is_a_reason(mini: Path, tmp_path: Path) -> None:
    bad = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, bad)
    text = (bad / "campaign.toml").read_text().replace('cycle = "je05-midtown"', 'cycle = "je05-midtwn"')
    (bad / "campaign.toml").write_text(text)
    r = check_campaign(bad, cache_dir=tmp_path / "c")
    assert r["ok"] is False and r["inputs"]["cycle"]["ok"] is False and "je05-midtwn" in r["reasons"][0]


def test_check_lists_frames_per_bus(mini: Path, tmp_path: Path) -> None:
    r = check_campaign(mini, cache_dir=tmp_path / "c")
    b = r["can_buses"]["base1"]
    assert b["decoded_bus"] == 1 and list(b["buses"]) == ["1"]
    bus = b["buses"]["1"]
    assert bus["frames"] == r["sessions"]["base1"]["can"]["frames"]["n"] > 0
    assert bus["matched"] == bus["frames"] - bus["unknown"] and bus["error"] == 0
    assert set(bus["messages"]) == {"EEC1", "LFE1", "CCVS1"}


def test_fuel_sheet_bad_cell_quarantines_that_cycle_only(tmp_path: Path) -> None:
    bad = tmp_path / "raw_logs" / "mini"
    mc.build(bad, n_cycles=2, seed=4)                   # two cycles per session: one may go
    lines = (bad / "fuel_sheet.csv").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("base1,1,"))
    cells = lines[k].split(",")
    cells[-1] = "4x7.2"                                 # a mistyped weighing
    lines[k] = ",".join(cells)
    (bad / "fuel_sheet.csv").write_text("\n".join(lines) + "\n")
    r = check_campaign(bad, cache_dir=tmp_path / "c")
    assert r["ok"] is True                              # the campaign stays reportable
    q = {x["what"]: x["reason"] for x in r["quarantined"]}
    assert f"line {k + 1}" in q["base1#1"] and "'4x7.2' is not a number" in q["base1#1"]
    cyc = {c["key"]: c for c in r["cycles"]}
    assert cyc["base1#1"]["usable"] is False and cyc["base1#1"]["measured_fuel_kg"] is None
    assert all(c["usable"] and c["measured_fuel_kg"] for key, c in cyc.items() if key not in ("base1#1",)
               and c["index"] > 0)


def _split_into_mf4_parts(campaign: Path, sid: str, *, n_parts: int = 3, gap_s: float = 0.0,
                          second_bus: bool = False) -> list[Path]:
    """Rewrite a session's BLF as CANedge-style MF4 parts under ``<sid>-can/`` (``gap_s`` of frames lost at
    the start of the second part; ``second_bus``: bus 2 carries the same identifiers with other payloads)."""
    from datetime import UTC, datetime

    import buscorpus as bc
    import numpy as np

    from hhvalid.ingest.can import read_can_log

    f = read_can_log(campaign / f"{sid}.blf")
    edges = np.linspace(f.t_abs_s[0], f.t_abs_s[-1] + 1e-6, n_parts + 1)
    out = []
    for k in range(n_parts):
        sel = (f.t_abs_s >= edges[k] + (gap_s if k == 1 else 0.0)) & (f.t_abs_s < edges[k + 1])
        t, ids, data = f.t_abs_s[sel], f.ids[sel], f.data[sel, :8]
        bus = np.ones(t.size, np.uint8)
        if second_bus:
            t, ids, bus = np.r_[t, t + 1e-4], np.r_[ids, ids], np.r_[bus, bus + 1]
            data = np.concatenate([data, data ^ np.uint8(0x5A)])
            order = np.argsort(t, kind="stable")
            t, ids, bus, data = t[order], ids[order], bus[order], data[order]
        rec = bc.data_group(bus, ids, [bytes(r) for r in data])
        (campaign / f"{sid}-can").mkdir(exist_ok=True)
        out.append(bc.write_mf4(campaign / f"{sid}-can" / f"{k + 1:08d}.MF4", [("CAN_DataFrame", rec, t - t[0])],
                                start=datetime.fromtimestamp(float(t[0]), tz=UTC)))
    (campaign / f"{sid}.blf").unlink()
    text = (campaign / "campaign.toml").read_text().replace(f'can_file = "{sid}.blf"', f'can_file = "{sid}-can/*.MF4"')
    (campaign / "campaign.toml").write_text(text)
    return out


def test_check_reads_a_split_can_log_from_a_glob(mini: Path, tmp_path: Path) -> None:
    d = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, d)
    parts = _split_into_mf4_parts(d, "base1")
    r = check_campaign(d, cache_dir=tmp_path / "c")
    ref = check_campaign(mini, cache_dir=tmp_path / "c0")
    assert r["ok"] is True
    s = r["sessions"]["base1"]
    assert s["can"]["frames"]["n"] == ref["sessions"]["base1"]["can"]["frames"]["n"]   # every frame, once
    assert {Path(f["path"]).name for f in s["files"]} >= {p.name for p in parts}        # provenance of every part
    assert not [w for w in r["warnings"] if "CAN log parts" in w]                        # control: no gap
    assert s["clock_offset"]["offset_s"] == pytest.approx(ref["sessions"]["base1"]["clock_offset"]["offset_s"],
                                                          abs=1e-3)


def test_check_flags_a_gap_between_parts(mini: Path, tmp_path: Path) -> None:
    d = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, d)
    parts = _split_into_mf4_parts(d, "base1", gap_s=4.0)
    r = check_campaign(d, cache_dir=tmp_path / "c")
    gaps = [w for w in r["warnings"] if "CAN log parts" in w]
    assert len(gaps) == 1 and f"between {parts[0].name} and {parts[1].name}" in gaps[0] and "gap of 4.0 s" in gaps[0]


def test_check_two_buses_need_can_bus(mini: Path, tmp_path: Path) -> None:
    d = tmp_path / "raw_logs" / "mini"
    shutil.copytree(mini, d)
    _split_into_mf4_parts(d, "base1", n_parts=1, second_bus=True)
    r = check_campaign(d, cache_dir=tmp_path / "c")
    assert r["ok"] is False and r["sessions"]["base1"]["read"] is False
    err = r["sessions"]["base1"]["error"]
    assert "several buses: bus 1" in err and "bus 2" in err and "sessions.0.can_bus" in err
    text = (d / "campaign.toml").read_text().replace('can_file = "base1-can/*.MF4"',
                                                     'can_file = "base1-can/*.MF4"\ncan_bus = 1')
    (d / "campaign.toml").write_text(text)
    r = check_campaign(d, cache_dir=tmp_path / "c")
    assert r["ok"] is True and r["can_buses"]["base1"]["decoded_bus"] == 1
    assert set(r["can_buses"]["base1"]["buses"]) == {"1", "2"}
