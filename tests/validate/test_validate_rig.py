"""validate through the rig and the real ingest path: test numbers vs the rig's truth, τ, pre-charge."""

import json

import numpy as np
import pytest

from hhvalid.pipeline import prepare_campaign
from hhvalid.validate import validate_campaign
from hhvalid.validate.commands import validate_command


@pytest.fixture(scope="module")
def clean_validation(clean_prep):
    prep, truth = clean_prep
    return validate_campaign(prep), truth


def _truth_cycles(truth):
    return {f"{sid}#{c['index']}": c for sid, s in truth["sessions"].items() for c in s["cycles"]}


def test_fuel_economy_agrees_with_truth_within_stated_uncertainty(clean_validation):
    res, truth = clean_validation
    tc = _truth_cycles(truth)
    rows = [r for c in res.to_json()["configurations"].values() for r in c["cycles"]]
    assert len(rows) == 4
    for r in rows:
        # truth km_per_l is the truck's own fuel without the logger's share (the D validate compares to)
        t = tc[r["key"]]["km_per_l"]
        u = r["u_D_pct"] / 100 * r["test_km_per_l"]
        assert abs(r["test_km_per_l"] - t) < 2.0 * u, (r["key"], r["test_km_per_l"], t, u)


def test_accumulator_energy_agrees_with_truth_within_stated_uncertainty(clean_validation):
    res, truth = clean_validation
    tc = _truth_cycles(truth)
    for r in res.to_json()["configurations"]["hybrid"]["cycles"]:
        a = r["accumulator"]
        assert a["method"].startswith("hydraulic")
        t = tc[r["key"]]
        assert abs(a["test_delivered_j"] - t["acc_delivered_j"]) < 2.0 * a["u_D_j"]
        assert a["test_absorbed_j"] == pytest.approx(t["acc_absorbed_j"], rel=2 * 0.03)


def test_cooling_tau_and_precharge_cover_the_rig(clean_validation):
    res, truth = clean_validation
    c = res.to_json()["cooling"]
    tau = truth["vehicle_truth"]["accumulator.tau_s"]
    assert c["tau_ci_s"][0] < tau < c["tau_ci_s"][1]
    assert c["sessions"][0]["n_windows"] >= 3
    pc = c["precharge"][0]
    p0 = truth["vehicle_truth"]["accumulator.precharge_pa"] / 1e5
    assert pc["ci_bar"][0] < p0 < pc["ci_bar"][1] and not pc["differs"]


def test_fast_cooling_is_measured(rig_campaign, ingest_cache):
    # a foam-less accumulator: τ = 120 s (physics.md §2.2: 20–120 s without foam), on six independent
    # one-cycle campaigns: a 95 % interval misses the truth one time in twenty, so one seed cannot test
    # it; at least 5 of 6 must cover 120 s (a calibrated interval fails this with probability 3.3 %)
    from hhvalid.validate.cooling import fit_session_tau

    covered = 0
    for seed in range(6):
        folder, _ = rig_campaign({"accumulator_heat_loss": {"tau_s": 120.0}}, seed=seed, sessions=("hybrid",),
                                 cycles=1)
        prep = prepare_campaign(folder, cache_dir=ingest_cache / folder.name)
        fit = fit_session_tau(prep.sessions[0].session_id, prep.sessions[0].frame, prep.vehicle)
        covered += fit.tau_ci_s[0] < 120.0 < fit.tau_ci_s[1]
        assert abs(fit.tau_s / 120.0 - 1.0) < 0.02, fit.tau_s   # within 2 % on every seed
        assert fit.tau_ci_s[1] < prep.vehicle.accumulator.tau_s  # the stated 600 s is excluded
    assert covered >= 5, covered


def test_traces_and_stored_energy_correction(clean_validation):
    res, _ = clean_validation
    j = res.to_json()
    for key, tr in res.traces.items():
        for col in ("time_s", "test_fuel_kg", "model_fuel_kg", "test_gear", "model_gear"):
            assert col in tr.columns, (key, col)
        # cumulative test fuel ends at the measured fuel (a shape from CAN, a total from the sheet)
        row = next(r for c in j["configurations"].values() for r in c["cycles"] if r["key"] == key)
        assert tr["test_fuel_kg"].iloc[-1] == pytest.approx(row["test_fuel_kg"], rel=0.01)
        assert tr["model_fuel_kg"].iloc[-1] == pytest.approx(row["model_fuel_kg"], rel=0.01)
    hyb = j["configurations"]["hybrid"]
    for r in hyb["cycles"]:
        c = r["corrected"]
        # a cycle that ends with more stored energy than it started with gets its fuel reduced
        assert np.sign(r["test_fuel_kg"] - c["test_fuel_kg"]) == np.sign(c["test_stored_change_j"])
    imp = j["improvement"]
    assert imp["test_ci_pct"][0] < imp["test_pct"] < imp["test_ci_pct"][1]
    assert imp["error_points"] == pytest.approx(imp["model_pct"] - imp["test_pct"])


def test_validate_command_writes_documented_json(rig_clean, clean_prep, shared_cache, tmp_path):
    folder, _ = rig_clean
    out = validate_command(folder, reports_root=tmp_path)
    written = json.loads((tmp_path / folder.name / "validation.json").read_text())
    assert written == out
    assert written["schema_version"] == 1 and written["variant"] == "hybrid-improved"
    for cfg in ("baseline", "hybrid"):
        c = written["configurations"][cfg]
        for k in ("test_km_per_l", "model_km_per_l", "error_pct", "u_val_pct", "cycles"):
            assert k in c
    for k in ("test_pct", "model_pct", "error_rel_pct", "error_points", "u_val_pct"):
        assert k in written["improvement"]
    for k in ("test_mj", "model_mj", "error_pct", "u_val_pct"):
        assert k in written["accumulator_energy"]
    for k in ("tau_s", "tau_ci_s", "sessions"):
        assert k in written["cooling"]


def _without_displacement(folder, tmp_path):
    import shutil
    import tomllib

    import tomli_w

    torque_only = tmp_path / folder.name
    shutil.copytree(folder, torque_only)
    man = tomllib.loads((torque_only / "campaign.toml").read_text(encoding="utf-8"))
    del man["channels"]["pm_displacement_fraction"]
    (torque_only / "campaign.toml").write_text(tomli_w.dumps(man), encoding="utf-8")
    return torque_only


@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_a_truck_logging_only_the_ddpm_torque_is_read_on_the_torques_own_basis(plant, rig_campaign, ingest_cache,
                                                                                tmp_path):
    # without the displacement fraction the test's energy is ∫T·ω. The shared plant logs the shaft torque
    # (the manifest's default basis): the model is read at its shaft too, or its hydraulic energy, larger by
    # the DDPM's losses (about 7 % of the delivered energy over JE05 midtown), reads as a model error. The
    # independent plant logs its controller's lossless estimate x·D·Δp/2π (basis "ideal"): ∫T·ω is then the
    # hydraulic energy, and the model is read hydraulically (read at the shaft it would be 7 points low)
    kw = {"plant": "independent", "cycles": 1} if plant == "independent" else {}
    folder, _ = rig_campaign(**kw)
    hydraulic = validate_campaign(prepare_campaign(folder, cache_dir=ingest_cache / folder.name)).to_json()
    torque_only = _without_displacement(folder, tmp_path)
    torque = validate_campaign(prepare_campaign(torque_only, cache_dir=tmp_path / "cache")).to_json()
    a_t, a_h = torque["accumulator_energy"], hydraulic["accumulator_energy"]
    assert a_h["method"].startswith("hydraulic ∫Δp·Q")
    if plant == "shared":
        assert a_t["method"].startswith("shaft")
        # the two bases differ by the DDPM's motoring efficiency on each side ...
        assert a_t["model_mj"] < 0.95 * a_h["model_mj"] and a_t["test_mj"] < 0.95 * a_h["test_mj"]
    else:
        assert a_t["method"].startswith("hydraulic ∫T·ω")
        assert a_t["model_mj"] == pytest.approx(a_h["model_mj"], rel=1e-9)
    # ... and a clean truck's error is the same on either basis: the same logs, so within one validation
    # uncertainty (0.1–0.4 points here; a model read on the other basis would be 7 points off)
    assert abs(a_t["error_pct"] - a_h["error_pct"]) < min(a_t["u_val_pct"], a_h["u_val_pct"]), (a_t, a_h)
