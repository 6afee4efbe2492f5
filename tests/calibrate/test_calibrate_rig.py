"""Calibration through the rig and the real ingest path.

The quasi-static model and the forward rig differ by a few per cent of fuel on a clean truck (the rig's
transients are its own), and a fitted parameter absorbs part of that. The rig round trip is therefore
differential: the same parameter fitted on the clean campaign and on one with a hidden effect of known
size must differ by that size, within the two fits' combined interval.
"""

import json
import math

import pytest

from hhvalid.calibrate import calibrate_campaign
from hhvalid.calibrate.commands import calibrate_command, parse_params
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import prepare_campaign
from hhvalid.validate import coastdown, validate_campaign
from hhvalid.validate.commands import validate_command

CASES = [
    # (effect, its parameters, fitted parameter, injected change of that parameter)
    ("downshift_fuelling", {"fuel_g": 1.0}, "engine.downshift_fuel_g", 1.0),
    ("road_load_error", {"f0_scale": 1.15, "f2_scale": 1.0}, "road_load.f0_scale", 0.15),
]


@pytest.mark.parametrize("effect,kw,name,delta", CASES)
def test_rig_effect_size_is_recovered(clean_prep, rig_campaign, ingest_cache, effect, kw, name, delta):
    prep0, _ = clean_prep
    folder, truth = rig_campaign({effect: kw})
    prep1 = prepare_campaign(folder, cache_dir=ingest_cache / folder.name)
    fits = [calibrate_campaign(p, {name: None}, split={"validation": []}).fit for p in (prep0, prep1)]
    diff = fits[1].values[name] - fits[0].values[name]
    se = math.hypot(fits[0].se[name], fits[1].se[name])
    expected = delta
    if name == "engine.downshift_fuel_g":
        # the rig adds fuel_g per *AMT* downshift, the model per *model* downshift: the fitted
        # amount per shift is the injected one times the ratio of the counts on the same cycles
        val = validate_campaign(prep1, sensitivity=False).to_json()["configurations"]
        rows = [r for c in val.values() for r in c["cycles"] if r["key"] in fits[1].cycles]
        expected = delta * sum(r["test_downshifts"] for r in rows) / sum(r["model_downshifts"] for r in rows)
    assert abs(diff - expected) < 2.0 * se, (name, diff, expected, se)
    assert abs(diff) > 2.0 * se  # and the effect is detected at all


def test_calibrate_command_writes_a_vehicle_that_validate_accepts(rig_clean, clean_prep, shared_cache, tmp_path):
    folder, _ = rig_clean
    out = calibrate_command(folder, ["engine.idle_extra_power_w=-500:2000"], reports_root=tmp_path)
    written = json.loads((tmp_path / folder.name / "calibration.json").read_text())
    assert written == out and written["schema_version"] == 1
    assert set(written["split"]) == {"calibration", "validation"} and written["split"]["validation"]
    assert written["calibration_level"] == 2
    p = written["parameters"]["engine.idle_extra_power_w"]
    assert p["bounds"] == [-500.0, 2000.0] and p["ci"][0] < p["value"] < p["ci"][1]
    vfile = tmp_path / folder.name / "calibrated-vehicle.toml"
    assert vfile.is_file()
    after = validate_command(folder, vehicle=str(vfile), reports_root=tmp_path / "after")
    # the calibrated idle load is applied: the held-out baseline cycle's fuel error is the one calibration found
    key = next(k for k in written["split"]["validation"] if k.startswith("baseline"))
    row = next(r for r in after["configurations"]["baseline"]["cycles"] if r["key"] == key)
    expected = written["holdout"]["after"]["fuel_error_pct"][key]
    assert 100 * (row["model_fuel_kg"] / row["test_fuel_kg"] - 1) == pytest.approx(expected, abs=1e-6)


def test_parameter_specs_are_checked():
    assert parse_params(["a.b", "c.d=0:2"]) == {"a.b": None, "c.d": (0.0, 2.0)}
    with pytest.raises(HhvalidError, match="--param"):
        parse_params(["c.d=0-2"])
    with pytest.raises(HhvalidError, match="no default bounds"):
        from hhvalid.calibrate.campaign import resolve_parameters

        resolve_parameters({"engine.willans_slope": None})


#: the sample's hidden road load (scripts/make_sample_campaign.py): 8 % above F0 and F2 as stated; the rig's
#: test plan ends each session with the dyno coast-down (hhvalid.rig.coastdown)
COAST_DOWN = {"cycles": 1, "rate_hz": 20, "coast_down": True}
ROAD_LOAD = {"road_load_error": {"f0_scale": 1.08, "f2_scale": 1.08}}
ROAD_LOAD_AND_IDLE = ("road_load.f0_scale", "road_load.f2_scale", "engine.idle_extra_power_w")


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_the_dyno_coast_down_sets_the_road_load_and_the_cycles_fit_the_rest(rig_campaign, ingest_cache, plant):
    # the shared plant is the rig's default: leaving it unnamed reuses the discovery tests' campaign
    folder, truth = rig_campaign(ROAD_LOAD, seed=0, **COAST_DOWN, **({} if plant == "shared" else {"plant": plant}))
    prep = prepare_campaign(folder, cache_dir=ingest_cache / folder.name)
    res = calibrate_campaign(prep, {n: None for n in ROAD_LOAD_AND_IDLE}, split={"validation": []})
    assert set(res.measured) == set(coastdown.PARAMETERS)
    assert res.fit is not None and res.fit.names == ("engine.idle_extra_power_w",)  # only the rest is fitted
    j = res.to_json()["parameters"]
    for n in coastdown.PARAMETERS:
        lo, hi = res.measured[n].ci
        assert lo <= truth["vehicle_truth"][n] <= hi, (n, lo, hi)  # the rig's true scale, 1.08
        assert j[n]["source"] == "measured" and j[n]["stated"] == 1.0 and "coast-down" in j[n]["method"]
        assert res.vehicle.get(n) == res.measured[n].value  # the calibrated vehicle carries it


@pytest.mark.slow
def test_without_a_coast_down_the_road_load_is_fitted_to_the_cycles(rig_campaign, ingest_cache):
    folder, _ = rig_campaign(ROAD_LOAD, seed=0, cycles=1, rate_hz=20)   # the same test plan, no coast-down
    prep = prepare_campaign(folder, cache_dir=ingest_cache / folder.name)
    res = calibrate_campaign(prep, {n: None for n in ROAD_LOAD_AND_IDLE}, split={"validation": []})
    assert not res.measured and res.fit is not None and set(res.fit.names) == set(ROAD_LOAD_AND_IDLE)
