"""Stop-start as the paper states it (hhvalid.model.core: stop_start_off, stop_start_restart and the loop).

The paper (doi 10.1177/09544070211026196, §"The JE05 midtown cycle"): "the engine is turned off when the
vehicle is stopped, stopping the fuel consumption, and turned back on when the DDPM could no longer
satisfy the acceleration demand".
"""

import numpy as np
import pytest

from hhvalid.model import accumulator, apply_variant, simulate
from hhvalid.model.core import IX, RESTART_TIME_S, stop_start_off, stop_start_restart
from hhvalid.model.simulate import pack_parameters


@pytest.fixture(scope="module")
def ss_truck(truck):
    return apply_variant(truck, "hybrid-optimised", stop_start=True)


@pytest.fixture(scope="module")
def prm(ss_truck):
    return pack_parameters(ss_truck)


def test_off_at_standstill_only_when_the_accumulator_can_launch(prm, truck):
    p_min, band = prm[IX["p_min"]], prm[IX["pressure_band"]]
    assert stop_start_off(prm, True, False, p_min + band + 1e5)
    assert not stop_start_off(prm, True, False, p_min + band - 1e5)      # cannot launch: stays on
    assert not stop_start_off(prm, True, True, p_min + band + 50e5)      # the engine stops only at rest
    off = pack_parameters(apply_variant(truck, "hybrid-optimised"))      # stop-start not fitted
    assert not stop_start_off(off, True, False, p_min + band + 50e5)


def test_stays_off_while_the_ddpm_meets_the_demand(prm):
    band = prm[IX["torque_band"]]
    # the DDPM carries 20 kW with 50 kJ left above p_min: the engine's share is within the band
    assert not stop_start_restart(prm, False, True, 0.5 * band, 20e3, 50e3)
    # braking or standing with the engine off needs no engine
    assert not stop_start_restart(prm, False, True, -200.0, -30e3, 0.0)
    assert not stop_start_restart(prm, False, False, 0.0, 0.0, 0.0)
    # a running engine is not "restarted"
    assert not stop_start_restart(prm, True, True, 300.0, 20e3, 0.0)


def test_restarts_when_the_ddpm_cannot_meet_the_demand(prm):
    band = prm[IX["torque_band"]]
    assert stop_start_restart(prm, False, True, band + 1.0, 20e3, 1e6)            # torque short
    # energy short: what is left above p_min does not carry the demand through a crank
    demand_w = 20e3
    assert stop_start_restart(prm, False, True, 0.0, demand_w, 0.9 * demand_w * RESTART_TIME_S)
    assert not stop_start_restart(prm, False, True, 0.0, demand_w, 1.1 * demand_w * RESTART_TIME_S)


def launch_trace(v_max: float = 8.0, accel: float = 0.6, stand_s: float = 20.0, cruise_s: float = 120.0):
    """Stand, launch, cruise long enough to empty the accumulator, brake to a stop, stand."""
    step = 0.1
    ramp = v_max / accel
    t = np.arange(0.0, 2 * stand_s + 2 * ramp + cruise_s + step / 2, step)
    v = np.clip((t - stand_s) * accel, 0.0, v_max)
    t_brake = stand_s + ramp + cruise_s
    v = np.where(t > t_brake, np.clip(v_max - (t - t_brake) * accel, 0.0, None), v)
    return t, np.round(v, 9)


@pytest.fixture(scope="module")
def launch_runs(ss_truck):
    t, v = launch_trace()
    p_min, p_max = accumulator.pressure_limits_pa(ss_truck)
    p0 = p_min + 0.5 * (p_max - p_min)
    no_restart_fuel = ss_truck.with_overrides({"engine.restart_fuel_g": 0.0})
    return (simulate(ss_truck, t, v, initial_pressure_pa=p0), simulate(no_restart_fuel, t, v, initial_pressure_pa=p0),
            ss_truck)


def test_engine_off_at_rest_and_on_the_hydraulic_launch_then_restarts(launch_runs):
    res, _, veh = launch_runs
    s = res.series
    t = s.index.to_numpy()
    on = s["engine_on"].to_numpy()
    v = s["vehicle_speed_m_per_s"].to_numpy()
    assert not on[(t > 1.0) & (t < 19.5)].any()                      # stopped at the first standstill
    first_on = np.flatnonzero(on & (t > 1.0))[0]
    assert v[first_on] > 1.0                                          # it launched on the DDPM, engine off
    # motoring throughout, except in shift windows (the PTO on the gearbox input cannot reach the wheels)
    hyd = (t > 20.5) & (t < t[first_on]) & ~s["shifting"].to_numpy()
    assert hyd.sum() > 50 and (s["mode"].to_numpy()[hyd] == 2).all()
    # it restarted because the accumulator ran down: at the restart the pressure is near p_min
    p_min, _ = accumulator.pressure_limits_pa(veh)
    assert s["hp_pressure_pa"].to_numpy()[first_on] < p_min + veh.controller.pressure_band_pa
    assert res.summary.n_restarts >= 1
    # the crank: for RESTART_TIME_S the engine carries only its auxiliary load (300 W: a few N·m), then pulls
    te = s["engine_torque_nm"].to_numpy()
    crank = (t >= t[first_on]) & (t < t[first_on] + RESTART_TIME_S - 1e-9)
    assert crank.sum() == round(RESTART_TIME_S / 0.1) and (te[crank] < 10.0).all()
    assert te[(t > t[first_on] + RESTART_TIME_S) & (t < t[first_on] + 3.0)].max() > 30.0
    # the truck followed the trace through the restart (the crank's missing traction is caught up later)
    assert res.summary.trace_miss.duration_s == 0.0


def test_restart_fuel_is_counted(launch_runs):
    res, free, veh = launch_runs
    n = res.summary.n_restarts
    assert n == free.summary.n_restarts >= 1
    # restart fuel changes no state: the runs differ by exactly n restarts' fuel
    assert res.summary.fuel_kg - free.summary.fuel_kg == pytest.approx(n * veh.engine.restart_fuel_g * 1e-3,
                                                                           rel=1e-9)


def test_no_engine_stop_without_stop_start(truck):
    veh = apply_variant(truck, "hybrid-optimised")
    t, v = launch_trace()
    p_min, p_max = accumulator.pressure_limits_pa(veh)
    res = simulate(veh, t, v, initial_pressure_pa=p_min + 0.5 * (p_max - p_min))
    assert res.series["engine_on"].all() and res.summary.n_restarts == 0
