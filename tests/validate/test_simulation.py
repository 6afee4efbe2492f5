"""The validation set-up: vehicle per cycle, calibrated parameters kept over presets, measured inputs."""

import dataclasses

import numpy as np
import pytest

from hhvalid.errors import HhvalidError
from hhvalid.validate.simulation import (
    calibrated_overrides,
    cycle_vehicle,
    measured_speed,
    simulate_cycle,
    start_pressure_pa,
)


def test_presets_per_configuration(clean_prep):
    prep, _ = clean_prep
    assert not cycle_vehicle(prep, "baseline", "hybrid-initial").ddpm.enabled
    ini = cycle_vehicle(prep, "hybrid", "hybrid-initial")
    assert ini.ddpm.enabled and ini.driveline.gear_strategy == "initial" and ini.engine.downshift_fuel_g == 0.0
    with pytest.raises(HhvalidError, match="variant"):
        cycle_vehicle(prep, "hybrid", "baseline")


def test_calibrated_values_survive_the_variant_preset(clean_prep):
    prep, _ = clean_prep
    v = prep.vehicle.with_overrides({"engine.downshift_fuel_g": 1.7, "accumulator.tau_s": 250.0})
    src = {**v.vehicle.sources, "engine.downshift_fuel_g": "calibrated on x", "accumulator.tau_s": "calibrated on x"}
    v = v.model_copy(update={"vehicle": v.vehicle.model_copy(update={"sources": src})})
    assert calibrated_overrides(v) == {"engine.downshift_fuel_g": 1.7, "accumulator.tau_s": 250.0}
    # hybrid-initial sets downshift fuel to 0; the calibrated 1.7 g is re-applied on top
    assert cycle_vehicle(prep, "hybrid", "hybrid-initial", v).engine.downshift_fuel_g == 1.7
    assert cycle_vehicle(prep, "hybrid", "hybrid-initial", v).accumulator.tau_s == 250.0
    # a user vehicle keeps the campaign's dyno coefficients
    other = v.with_overrides({"road_load.f0_n": 999.0})
    assert cycle_vehicle(prep, "baseline", "hybrid-improved", other).road_load.f0_n == prep.manifest.dyno.f0_n


def test_measured_inputs(clean_prep):
    prep, _ = clean_prep
    c = next(c for c in prep.usable_cycles("hybrid"))
    t, v = measured_speed(c)
    raw = c.frame["vehicle_speed_m_per_s"].to_numpy()
    # the centred smoothing keeps the distance (trapezoid) within 0.1 %
    assert np.trapezoid(v, t) == pytest.approx(np.trapezoid(np.clip(raw, 0, None), t), rel=1e-3)
    p0 = start_pressure_pa(c)
    sim = simulate_cycle(cycle_vehicle(prep, "hybrid"), c)
    assert sim.summary.initial_pressure_pa == pytest.approx(p0, rel=1e-6)
    broken = dataclasses.replace(c, frame=c.frame.drop(columns=["hp_pressure_pa"]))
    with pytest.raises(HhvalidError, match="hp_pressure_pa"):
        simulate_cycle(cycle_vehicle(prep, "hybrid"), broken)
    gappy = c.frame.copy()
    gappy.iloc[: len(gappy) // 4, gappy.columns.get_loc("vehicle_speed_m_per_s")] = np.nan
    with pytest.raises(HhvalidError, match="roller speed"):
        measured_speed(dataclasses.replace(c, frame=gappy))
