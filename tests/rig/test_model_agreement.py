"""A clean rig cycle and the quasi-static model agree: the model's errors against the rig are small and
honest (the rig has its own driver, shift transients, clutch slip and engine inertia)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.cycles import load_cycle
from hhvalid.model.simulate import simulate
from hhvalid.model.variants import apply_variant
from hhvalid.rig import plant, session
from hhvalid.rig.truck import build_truck
from hhvalid.vehicle import load_vehicle


@pytest.mark.parametrize("configuration, variant", [("baseline", "baseline"), ("hybrid", "hybrid-improved")])
def test_clean_rig_cycle_and_model_agree_on_fuel(configuration, variant):
    veh = apply_variant(load_vehicle("paper-truck"), variant)
    truck = build_truck(veh, configuration, logger_power_w=0.0)  # the model carries no logger either
    run = session.run_session(truck, load_cycle("je05-midtown"), 1, 0.005, np.random.default_rng(1))
    c = session.cycle_truth(run, veh.engine.fuel_density_kg_per_m3)[1]
    sel = (run.time_s >= c["t_start_s"]) & (run.time_s <= c["t_end_s"])
    t = run.time_s[sel][::20] - c["t_start_s"]            # the rig's roller speed at 10 Hz
    v = run.states[sel, plant.O_V][::20]
    res = simulate(veh, t, v, initial_pressure_pa=c["pressure_start_pa"] if configuration == "hybrid" else None)
    s = res.summary
    # the paper's improved model was within 1.6 % (diesel) and 2.1 % (hybrid) of its truck; a few
    # percent is what a quasi-static model owes a forward-facing truck
    assert s.fuel_kg == pytest.approx(c["fuel_kg"], rel=0.04)
    assert abs(s.n_downshifts - c["n_downshifts"]) <= 2   # same shift map on the same speed
    if configuration == "hybrid":
        # the rig loses regeneration while a braking downshift is in neutral; the paper's model was 10 % high
        assert s.acc_delivered_j == pytest.approx(c["acc_delivered_j"], rel=0.2)
        assert c["acc_delivered_j"] > 0.8e6


def _one_cycle(vehicle, configuration):
    """The rig's true cycle (index 1) and its roller speed at 10 Hz, same driver seed for every call."""
    truck = build_truck(vehicle, configuration, logger_power_w=0.0)
    run = session.run_session(truck, load_cycle("je05-midtown"), 1, 0.005, np.random.default_rng(1))
    c = session.cycle_truth(run, vehicle.engine.fuel_density_kg_per_m3)[1]
    sel = (run.time_s >= c["t_start_s"]) & (run.time_s <= c["t_end_s"])
    brake_j = float(np.sum(run.states[sel, plant.O_F_BRAKE] * run.states[sel, plant.O_V]) * 0.005)
    return c, run.time_s[sel][::20] - c["t_start_s"], run.states[sel, plant.O_V][::20], brake_j


@pytest.mark.parametrize("configuration, variant", [("baseline", "baseline"), ("hybrid", "hybrid-improved")])
def test_rig_and_model_agree_on_the_fuel_cost_of_a_road_load_error(configuration, variant):
    """The truck on a dyno with F0, F2 × 1.1 (rig effect road_load_error) against its clean twin, and the
    model with road_load.f0_scale/f2_scale set to that truth: both pay ΔE_wheel = ΔF0·s + ΔF2·∫v³dt
    through the driveline at the Willans slope, less what a larger road load saves in friction braking."""
    from hhvalid.rig import effects as fx

    veh = apply_variant(load_vehicle("paper-truck"), variant)
    true = fx.true_vehicle(veh, fx.make_effects({"road_load_error": {"f0_scale": 1.1, "f2_scale": 1.1}}))
    c0, _, _, brake0 = _one_cycle(veh, configuration)
    c1, t, v, brake1 = _one_cycle(true, configuration)
    p0 = c1["pressure_start_pa"] if configuration == "hybrid" else None
    nominal, scaled = (simulate(x, t, v, initial_pressure_pa=p0).summary for x in (veh, true))
    moving = v > 0.1
    rl = veh.road_load
    de_wheel = 0.1 * np.trapezoid(np.where(moving, rl.f0_n * v + rl.f2_n_per_m2_per_s2 * v**3, 0.0), t)
    rig_saved = brake0 - brake1
    model_saved = nominal.friction_brake_energy_j - scaled.friction_brake_energy_j
    # the braking phases absorb part of the extra road-load work (≈ 13-20 % on JE05 midtown), so what
    # the brakes and the accumulator take falls by a like amount on both sides; in the hybrid the split
    # between the two follows how much room the accumulator has at each stop, which the rig's and the
    # model's controllers leave a few bar apart, so only their sum is compared
    rig_sink = rig_saved - (c1["acc_absorbed_j"] - c0["acc_absorbed_j"])
    model_sink = model_saved - (scaled.acc_absorbed_j - nominal.acc_absorbed_j)
    assert 0.0 < rig_sink < 0.3 * de_wheel
    assert model_sink == pytest.approx(rig_sink, abs=0.05 * de_wheel)
    if configuration == "baseline":
        assert model_saved == pytest.approx(rig_saved, abs=0.05 * de_wheel)
    eta = veh.driveline.gearbox_efficiency * veh.driveline.final_drive_efficiency
    expect_kg = (de_wheel - rig_saved) / (eta * veh.engine.willans_slope * veh.engine.lhv_j_per_kg)
    d_rig = c1["fuel_kg"] - c0["fuel_kg"]
    d_model = scaled.fuel_kg - nominal.fuel_kg
    # the Willans slope is the map's mean marginal efficiency, not its local one (physics.md §4.1): 10 %
    assert d_rig == pytest.approx(expect_kg, rel=0.10)
    # same speed trace, same shift map; the model's gear choice may flip on a few accelerations when
    # the load changes (≈ 0.3 g of the ≈ 8.5 g on this cycle): 10 %
    assert d_model == pytest.approx(d_rig, rel=0.10)
