"""Round trips of fit_parameters: data made by the model with a known value of each default parameter.

The data are the model's own (tests/calibrate/model_data.py) on the measured speed of the clean rig
campaign, with 3 g fuel and 0.3 bar pressure noise, so the only error is noise and the 95 % interval
must cover the value that made the data.
"""

import pytest

from hhvalid.calibrate import DEFAULT_PARAMETERS, fit_parameters
from hhvalid.calibrate.campaign import calibrate_campaign
from hhvalid.validate.simulation import cycle_vehicle

from .model_data import model_campaign

# known values, each well away from the variant's own value and inside the default bounds
KNOWN = {
    "road_load.f0_scale": 1.12,
    "road_load.f2_scale": 0.7,
    "engine.downshift_fuel_g": 1.2,
    "accumulator.tau_s": 200.0,
    "ddpm.loss_scale": 1.8,
    "engine.idle_extra_power_w": 800.0,
}


@pytest.mark.parametrize("name", list(DEFAULT_PARAMETERS))
def test_each_default_parameter_round_trips(clean_prep, name):
    prep, _ = clean_prep
    assert set(KNOWN) == set(DEFAULT_PARAMETERS)
    data = model_campaign(prep, {name: KNOWN[name]}, seed=list(KNOWN).index(name))
    cycles = data.usable_cycles()
    base = {cfg: cycle_vehicle(data, cfg, "hybrid-improved") for cfg in ("baseline", "hybrid")}
    fit = fit_parameters(data, cycles, {name: DEFAULT_PARAMETERS[name]}, base)
    lo, hi = fit.ci[name]
    assert lo < KNOWN[name] < hi, (name, fit.values[name], fit.ci[name])
    stated = base["hybrid"].get(name)
    if name == "accumulator.tau_s":
        # the cycle traces carry little about τ (the standstill-sag fit of validate is the precise
        # route); the interval must still be informative, i.e. well inside the bounds
        b_lo, b_hi = DEFAULT_PARAMETERS[name]
        assert b_lo < lo and hi < b_hi / 2
    else:
        assert not (lo < stated < hi), f"{name}: the stated value {stated} should be excluded"
    assert fit.level == (3 if name == "accumulator.tau_s" else 2)


def test_two_parameters_jointly(clean_prep):
    prep, _ = clean_prep
    truth = {"road_load.f0_scale": 1.12, "engine.downshift_fuel_g": 1.2}
    data = model_campaign(prep, truth, seed=7)
    base = {cfg: cycle_vehicle(data, cfg, "hybrid-improved") for cfg in ("baseline", "hybrid")}
    fit = fit_parameters(data, data.usable_cycles(), {k: DEFAULT_PARAMETERS[k] for k in truth}, base)
    for k, v in truth.items():
        assert fit.ci[k][0] < v < fit.ci[k][1], (k, fit.values[k], fit.ci[k])


def test_held_out_cycles_validate_better_after_calibration(clean_prep):
    prep, _ = clean_prep
    data = model_campaign(prep, {"engine.idle_extra_power_w": 800.0, "road_load.f0_scale": 1.12}, seed=3)
    res = calibrate_campaign(data, {"engine.idle_extra_power_w": None, "road_load.f0_scale": None})
    h = res.holdout
    assert set(res.validation_cycles) == set(h.cycles) and not set(res.validation_cycles) & set(res.calibration_cycles)
    assert h.improved and h.after.fuel_rms_error_pct < h.before.fuel_rms_error_pct
    # the calibrated vehicle carries the values, marked as calibrated
    assert res.vehicle.road_load.f0_scale == pytest.approx(res.fit.values["road_load.f0_scale"])
    assert res.vehicle.vehicle.sources["road_load.f0_scale"].startswith("calibrated")


def test_bootstrap_over_cycles_covers_the_truth(clean_prep):
    prep, _ = clean_prep
    data = model_campaign(prep, {"engine.downshift_fuel_g": 1.2}, seed=11)
    base = {cfg: cycle_vehicle(data, cfg, "hybrid-improved") for cfg in ("baseline", "hybrid")}
    fit = fit_parameters(data, data.usable_cycles(), {"engine.downshift_fuel_g": (0.0, 3.0)}, base, bootstrap=8)
    lo, hi = fit.ci["engine.downshift_fuel_g"]
    assert lo < 1.2 < hi and fit.ci_method.startswith("bootstrap")
    assert len(fit.bootstrap_values["engine.downshift_fuel_g"]) == 8
