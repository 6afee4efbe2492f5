"""Campaigns of the independent plant through the real pipeline: files, J1939 signals, check, validate.

The clean campaigns are the ones the model-form allowance was measured on (bench/bench_model_form.py:
seed 0, warm-up + 2 cycles, both PTO positions), built once under the harness cache."""

from __future__ import annotations

import json
import tomllib

import can
import cantools
import numpy as np
import pytest
from typer.testing import CliRunner

from hhvalid import harness
from hhvalid.cli import app
from hhvalid.discover.result import DiscoveryResult
from hhvalid.rig.campaign import synth_campaign
from hhvalid.rig.effects import EffectError
from hhvalid.rig.independent import j1939

runner = CliRunner()
POSITIONS = ("gearbox_input", "gearbox_output")


@pytest.fixture(autouse=True)
def _outputs_in_tmp(tmp_path, monkeypatch):
    # the pipeline's caches and reports go to the test's folder, never ./reports
    monkeypatch.setenv("HHVALID_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("HHVALID_REPORTS", str(tmp_path / "reports"))


def clean(pos: str):
    return harness.campaign(harness.Case("independent", 0, {}, {"pto_position": pos, "cycles": 2}))


def _decode(path, dbc_path):
    db = cantools.database.load_file(str(dbc_path))
    out: dict[str, list] = {}
    with can.BLFReader(str(path)) as r:
        for msg in r:
            m = db.get_message_by_frame_id(msg.arbitration_id)
            raw = m.decode(msg.data, decode_choices=False, scaling=False)
            for k, v in raw.items():
                out.setdefault(f"{m.name}.{k}", []).append(v)
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.mark.parametrize("pos", POSITIONS)
def test_clean_campaign_passes_check_and_validate(pos, tmp_path):
    folder, truth = clean(pos)
    assert truth["plant"] == "independent" and truth["rig"]["pto_position"] == pos
    veh = tomllib.loads((folder / "vehicle.toml").read_text(encoding="utf-8"))
    assert veh["ddpm"]["pto_position"] == pos
    # its own engine map travels with the campaign
    assert veh["engine"]["map_file"] == "medium-lorry.fuelmap.csv" and (folder / "medium-lorry.fullload.csv").is_file()
    res = runner.invoke(app, ["check", str(folder), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["ok"] is True
    res = runner.invoke(app, ["validate", str(folder), "--json", "--reports-dir", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    v = json.loads(res.stdout)
    assert v["vehicle"] == "medium-lorry"
    for conf in ("baseline", "hybrid"):
        c = v["configurations"][conf]
        assert c["n_cycles"] == 2 and np.isfinite(c["error_pct"])
    assert v["accumulator_energy"]["test_mj"] > 0.5   # the truck really used its accumulator


def test_bus_sends_neutral_through_shifts_selected_gear_and_switches():
    folder, truth = clean("gearbox_input")
    sig = _decode(folder / "hybrid-1.blf", folder / "j1939.dbc")
    cur, sel = sig["ETC2.TransCurrentGear"] - 125, sig["ETC2.TransSelectedGear"] - 125
    moving = sig["ETC2.TransCurrentGear"].size
    assert moving > 1000
    neutral = cur == 0
    assert neutral.any() and np.all(sel[neutral] >= 1)    # shifting: current 0, selected = the target
    # a downshift on the bus reads g → 0 → g' < g: the selected gear tells where it goes
    edges = np.flatnonzero(np.diff(neutral.astype(int)) == 1)
    downs = sum(cur[e] > sel[e + 1] for e in edges)
    assert downs >= 10
    assert set(np.unique(sig["CCVS1.ClutchSwitch"])) == {0, 1}
    assert set(np.unique(sig["CCVS1.BrakeSwitch"])) == {0, 1}
    ratio = sig["ETC2.TransActualGearRatio"]
    assert np.all(ratio[neutral] == 0xFFFF)               # ratio "not available" in neutral
    assert 60 <= (sig["ET1.EngCoolantTemp"] - 40).max() <= 100


def test_clutch_switch_not_available_is_sent_as_the_j1939_na_code(tmp_path):
    out = synth_campaign(tmp_path / "na", seed=4, plant="independent", sessions=("hybrid",), cycles=1,
                         warmup=False, rate_hz=10, step_s=0.01, clutch_switch=False, truth_path=tmp_path / "t.json")
    sig = _decode(out / "hybrid-1.blf", out / "j1939.dbc")
    assert np.all(sig["CCVS1.ClutchSwitch"] == 0b11)      # 2-bit state: 11 = not available, on every frame
    assert set(np.unique(sig["CCVS1.BrakeSwitch"])) == {0, 1}
    from hhvalid.pipeline import prepare_campaign

    prep = prepare_campaign(out)
    frame = prep.sessions[0].frame
    # "not available" is absent, never a number: no sample of the column may read 0 or 1
    if "clutch_switch" in frame.columns:
        assert not np.isfinite(frame["clutch_switch"].to_numpy(float)).any()
    assert (frame["gear"].to_numpy(float) == 0).any()      # ingest keeps the neutral phases


def test_every_effect_can_be_switched_on_and_the_truth_records_it(tmp_path):
    effects = {"downshift_fuelling": {"fuel_g": 0.9}, "gear_strategy": {"strategy": "initial"},
               "clutched_motoring": {}, "accumulator_heat_loss": {"tau_s": 60.0},
               "road_load_error": {"f0_scale": 1.1, "f2_scale": 1.12}, "pto_torque_limit": {"limit_nm": 330.0},
               "precharge_loss": {"precharge_bar": 160.0}, "pump_leakage": {"k": 30.0},
               "idle_fuel_offset": {"power_w": 1200.0}, "can_time_offset": {"offset_s": 0.4},
               "can_fuel_gain": {"gain": 1.1}, "logger_power": {"delta_w": 250.0},
               "coolant_fan": {"power_w": 3000.0, "on_c": 88.0, "off_c": 84.0}}
    out = synth_campaign(tmp_path / "all", seed=2, plant="independent", effects=effects, cycles=1, warmup=False,
                         rate_hz=10, step_s=0.01, truth_path=tmp_path / "all.truth.json", pto_position="gearbox_output")
    t = json.loads((tmp_path / "all.truth.json").read_text(encoding="utf-8"))
    assert set(t["effects"]) == set(effects) and t["out_of_catalogue"] == ["coolant_fan"]
    vt = t["vehicle_truth"]
    assert vt["engine.downshift_fuel_g"] == pytest.approx(0.3 + 0.9)   # medium-lorry states 0.3 g
    assert vt["driveline.gear_strategy"] == "initial" and vt["controller.clutched_motoring"] is False
    assert vt["accumulator.tau_s"] == 60.0 and vt["ddpm.pto_torque_limit_nm"] == 330.0
    assert vt["accumulator.precharge_pa"] == pytest.approx(160e5) and vt["ddpm.leakage_scale"] == 30.0
    assert vt["engine.idle_extra_power_w"] == 1200.0 and vt["road_load.f0_scale"] == 1.1
    m = t["measurement"]
    assert m["can_time_offset_s"] == 0.4 and m["can_fuel_gain"] == 1.1
    assert m["logger_power_w"] == pytest.approx(m["logger_power_stated_w"] + 250.0)
    hyb = t["sessions"]["hybrid-1"]["cycles"][0]
    assert hyb["fan_on_fraction"] > 0.0 and hyb["n_downshifts"] > 0
    # the written vehicle file keeps the stated values
    veh = tomllib.loads((out / "vehicle.toml").read_text(encoding="utf-8"))
    assert veh["accumulator"]["tau_s"] == 500.0 and veh["ddpm"]["leakage_scale"] == 1.0


def test_out_of_catalogue_effect_is_refused_by_the_shared_plant(tmp_path):
    with pytest.raises(EffectError, match="independent plant only"):
        synth_campaign(tmp_path / "x", effects={"coolant_fan": {}}, cycles=1, truth_path=tmp_path / "x.json")


def test_shared_plant_keeps_refusing_an_output_pto(tmp_path):
    from hhvalid.errors import HhvalidError

    with pytest.raises(HhvalidError, match="independent"):
        synth_campaign(tmp_path / "y", pto_position="gearbox_output", cycles=1, truth_path=tmp_path / "y.json")
    from hhvalid.vehicle import load_vehicle, save_vehicle

    save_vehicle(load_vehicle("paper-truck").with_overrides({"ddpm.pto_position": "gearbox_output"}),
                 tmp_path / "out.toml")
    with pytest.raises(HhvalidError, match="gearbox input only"):
        synth_campaign(tmp_path / "z", vehicle=str(tmp_path / "out.toml"), cycles=1, truth_path=tmp_path / "z.json")


def test_dbc_declares_the_spns_the_bus_sends():
    db = cantools.database.load_string(j1939.DBC_TEXT, database_format="dbc")
    spn = {s.name: s.spn for m in db.messages for s in m.signals}
    assert (spn["TransCurrentGear"], spn["TransSelectedGear"], spn["BrakeSwitch"], spn["ClutchSwitch"],
            spn["EngCoolantTemp"]) == (523, 524, 597, 598, 110)


def test_synth_command_line_selects_the_plant(tmp_path, monkeypatch):
    import hhvalid.cli as cli

    got = {}
    monkeypatch.setattr(cli, "stage_function", lambda name: lambda *a: got.setdefault(name, a) and {"ok": True})
    res = runner.invoke(app, ["synth", str(tmp_path / "c"), "--plant", "independent", "--pto-position",
                              "gearbox_output", "--no-clutch-switch", "--vehicle", "medium-lorry"])
    assert res.exit_code == 0, res.output
    # (plant, vehicle, pto_position, clutch_switch, coast_down)
    assert got["synth_command"][9:] == ("independent", "medium-lorry", "gearbox_output", False, False)
    got.clear()
    res = runner.invoke(app, ["synth", str(tmp_path / "d")])
    assert res.exit_code == 0 and got["synth_command"][9:] == ("shared", None, None, True, False)  # the default plant
    got.clear()
    res = runner.invoke(app, ["synth", str(tmp_path / "f"), "--coast-down"])
    assert res.exit_code == 0 and got["synth_command"][13] is True  # the test plan's dyno coast-down
    res = runner.invoke(app, ["synth", str(tmp_path / "e"), "--plant", "other"])
    assert res.exit_code == cli.EXIT_ERROR and "--plant" in res.stderr


def test_same_arguments_give_the_same_bytes(tmp_path):
    kw = dict(seed=5, plant="independent", sessions=("hybrid",), cycles=1, warmup=False, rate_hz=10, step_s=0.01,
              effects={"pump_leakage": {"k": 15.0}})
    a = synth_campaign(tmp_path / "a" / "camp", truth_path=tmp_path / "a.json", **kw)
    b = synth_campaign(tmp_path / "b" / "camp", truth_path=tmp_path / "b.json", **kw)
    for f in sorted(a.iterdir()):
        assert f.read_bytes() == (b / f.name).read_bytes(), f.name
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    c = synth_campaign(tmp_path / "c" / "camp", truth_path=tmp_path / "c.json", **{**kw, "seed": 6})
    assert (c / "hybrid-1.mf4").read_bytes() != (a / "hybrid-1.mf4").read_bytes()


def test_output_pto_campaign_flows_through_discover(tmp_path):
    """check → validate (above) → discover on the gearbox-output campaign: discovery runs and writes its
    findings (what it names is discovery's own test, through hhvalid.harness)."""
    from hhvalid.discover.commands import discover_command

    folder, _ = clean("gearbox_output")
    data = discover_command(folder, reports_root=tmp_path / "r")
    assert data["schema_version"] >= 2 and data["campaign"] == folder.name
    assert (tmp_path / "r" / folder.name / "findings.json").is_file()
    assert isinstance(harness.named_in_findings(DiscoveryResult.from_json(data)), frozenset)
