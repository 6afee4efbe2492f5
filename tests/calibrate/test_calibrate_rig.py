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
from hhvalid.validate import validate_campaign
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
