"""Every mechanism parameter (hhvalid.vehicle.MECHANISM_PARAMETERS) acts as its docstring says."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model import apply_variant, simulate
from hhvalid.vehicle import MECHANISM_PARAMETERS, SHIFT_SCHEDULE_PARAMETERS

LHV = 43.0e6


def _run(veh, t, v, p0=300e5, **over):  # noqa: ANN001, ANN202
    return simulate(veh.with_overrides(over) if over else veh, t, v, initial_pressure_pa=p0)


@pytest.fixture(scope="module")
def hybrid(truck):  # noqa: ANN001, ANN201
    return apply_variant(truck, "hybrid-improved")


def test_every_mechanism_parameter_is_covered() -> None:
    covered = {"engine.downshift_fuel_g", "driveline.gear_strategy", "controller.clutched_motoring",
               "accumulator.tau_s", "road_load.f0_scale", "road_load.f2_scale", "ddpm.pto_torque_limit_nm",
               "accumulator.precharge_pa", "ddpm.leakage_scale", "engine.idle_extra_power_w",
               *SHIFT_SCHEDULE_PARAMETERS}  # the schedule's values: tests/model/test_shift_schedule.py
    assert {p for params in MECHANISM_PARAMETERS.values() for p in params} <= covered


def test_downshift_fuel_per_shift(hybrid, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    off = _run(hybrid, t, v, **{"engine.downshift_fuel_g": 0.0}).summary
    on = _run(hybrid, t, v, **{"engine.downshift_fuel_g": 1.0}).summary
    assert on.n_downshifts > 10
    # 1 g per downshift, all of it injected (a downshift inside another's window adds to what is left)
    assert (on.fuel_kg - off.fuel_kg) * 1e3 == pytest.approx(on.n_downshifts, rel=1e-6)
    assert on.downshift_fuel_kg * 1e3 == pytest.approx(on.n_downshifts)


def test_idle_extra_power_only_at_standstill(hybrid, midtown, map_slope) -> None:  # noqa: ANN001
    t, v = midtown
    a = _run(hybrid, t, v).series
    b = _run(hybrid, t, v, **{"engine.idle_extra_power_w": 2000.0}).series
    diff = (b["fuel_rate_kg_per_s"] - a["fuel_rate_kg_per_s"]).to_numpy()[:-1]
    still = (0.5 * (v[:-1] + v[1:])) <= 0.05
    assert np.allclose(diff[~still], 0.0, atol=1e-12)
    # marginal (Willans) cost of 2 kW: P/(e·H), e = 0.41 of the default map at idle
    assert diff[still].mean() == pytest.approx(2000.0 / (float(map_slope(700.0)) * LHV), rel=0.03)


def test_logger_power_is_an_alternator_load(truck, hybrid, midtown, map_slope) -> None:  # noqa: ANN001
    t, v = midtown
    for veh in (apply_variant(truck, "baseline"), hybrid):
        res = _run(veh, t, v)
        a = res.summary
        b = _run(veh, t, v, **{"auxiliary.logger_power_w": 500.0}).summary
        # physics.md §4.5: P_el/(η_alt·η_belt·e·H) while the engine is fuelled (0.054 g/s for 500 W at
        # e = 0.45), e(n) the map's slope at the engine speed; in overrun (injectors shut) the wheels
        # carry the load instead
        s = res.series.iloc[:-1]
        fuelled = (s["fuel_rate_kg_per_s"] > 0).to_numpy() & s["engine_on"].to_numpy()
        fuelled_s = float(np.sum(np.diff(t)[fuelled]))
        assert fuelled_s < 0.95 * a.engine_on_time_s  # overrun is a real share of the cycle
        rpm = s["engine_speed_rad_per_s"].to_numpy()[fuelled] * 60.0 / (2.0 * np.pi)
        per_s = np.diff(t)[fuelled] / map_slope(rpm)
        expected = 500.0 / (0.55 * 0.98 * LHV) * float(np.sum(per_s))
        if veh.ddpm.enabled:
            # in overrun the load then comes out of the regenerated energy, paid back later in fuel
            assert expected < b.fuel_kg - a.fuel_kg < 1.15 * expected
        else:
            # in the baseline it only takes the place of friction braking
            assert b.fuel_kg - a.fuel_kg == pytest.approx(expected, rel=0.03)


def test_rev_match_fuel(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    base = apply_variant(truck, "baseline")
    on = _run(base, t, v).summary
    off = _run(base, t, v, **{"engine.rev_match_fuel": False}).summary
    assert on.rev_match_fuel_kg > 0 and off.rev_match_fuel_kg == 0
    assert on.fuel_kg - off.fuel_kg == pytest.approx(on.rev_match_fuel_kg, rel=0.1)


@pytest.mark.parametrize("param", ["road_load.f0_scale", "road_load.f2_scale", "ddpm.loss_scale"])
def test_loads_and_losses_cost_fuel(hybrid, midtown, param: str) -> None:  # noqa: ANN001
    t, v = midtown
    lo = _run(hybrid, t, v, **{param: 1.0}).summary.fuel_kg
    hi = _run(hybrid, t, v, **{param: 1.3}).summary.fuel_kg
    assert hi > lo * 1.002


def test_pto_torque_limit_clips_and_costs_recovery(hybrid, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    wide = _run(hybrid, t, v)
    narrow = _run(hybrid, t, v, **{"ddpm.pto_torque_limit_nm": 120.0})
    assert narrow.series["pm_torque_nm"].abs().max() <= 120.0 + 1e-6
    assert wide.series["pm_torque_nm"].abs().max() > 150.0
    assert narrow.summary.acc_absorbed_j < 0.9 * wide.summary.acc_absorbed_j


def _standstill_drop(veh, make_ramp, **over) -> float:  # noqa: ANN001
    t, v = make_ramp(v_max=11.0, accel=0.6, cruise_s=5.0, stop_s=120.0)
    s = _run(veh, t, v, p0=260e5, **over).series
    stop = s.index[(s["vehicle_speed_m_per_s"] == 0) & (s.index > 10)]
    p = s["hp_pressure_pa"]
    return float(p.loc[stop[0] + 1.0] - p.loc[stop[-1]])


def test_heat_loss_time_constant(hybrid, make_ramp) -> None:  # noqa: ANN001
    slow = _standstill_drop(hybrid, make_ramp, **{"accumulator.tau_s": 2000.0, "ddpm.leakage_scale": 0.0})
    fast = _standstill_drop(hybrid, make_ramp, **{"accumulator.tau_s": 60.0, "ddpm.leakage_scale": 0.0})
    assert fast > 3 * slow > 0  # after a charge the gas cools: a shorter τ sags more at standstill


def test_leakage_decays_pressure_at_standstill_beyond_cooling(hybrid, make_ramp) -> None:  # noqa: ANN001
    # with τ → ∞ nothing cools: any decay at standstill (x = 0, shaft still) is leakage
    none = _standstill_drop(hybrid, make_ramp, **{"accumulator.tau_s": 1e9, "ddpm.leakage_scale": 0.0})
    leaky = _standstill_drop(hybrid, make_ramp, **{"accumulator.tau_s": 1e9, "ddpm.leakage_scale": 20.0})
    assert abs(none) < 1e3
    assert leaky > 1e5


def test_precharge_sets_p_min_and_pressures(hybrid, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    # a redesign: the controller is set up for the lower pre-charge, so it may empty the store further
    low = _run(hybrid, t, v, p0=260e5, **{"accumulator.precharge_pa": 170e5,
                                          "accumulator.controller_precharge_pa": None}).series
    nom = _run(hybrid, t, v, p0=260e5).series
    assert low["hp_pressure_pa"].min() < 0.99 * nom["hp_pressure_pa"].min()
    # a nitrogen loss alone: the controller keeps its thresholds, the store is emptied to the same p_min
    # (both stop motoring at p_min, each within one 0.1 s step's discharge of it: 0.2 bar is ample)
    leaked = _run(hybrid, t, v, p0=260e5, **{"accumulator.precharge_pa": 170e5}).series
    assert leaked["hp_pressure_pa"].min() == pytest.approx(nom["hp_pressure_pa"].min(), abs=0.2e5)


def test_gear_strategy_initial_regenerates_at_higher_speed(hybrid, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    real = _run(hybrid, t, v).series
    init = _run(hybrid, t, v, **{"driveline.gear_strategy": "initial"}).series
    w_real = real.loc[real["mode"] == 1, "pm_shaft_speed_rad_per_s"].mean()
    w_init = init.loc[init["mode"] == 1, "pm_shaft_speed_rad_per_s"].mean()
    assert w_init > 1.15 * w_real


def test_clutched_motoring(hybrid, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    clutched = _run(hybrid, t, v)
    free = _run(hybrid, t, v, **{"controller.clutched_motoring": False})
    cs = clutched.series
    assert not ((cs["mode"] == 2) & ~cs["clutch_engaged"]).any()
    fs = free.series
    assert ((fs["mode"] == 2) & ~fs["clutch_engaged"]).sum() > 20  # hydraulic launches
    assert free.summary.fuel_kg < clutched.summary.fuel_kg


def test_stop_start_turns_the_engine_off(truck, midtown) -> None:  # noqa: ANN001
    t, v = midtown
    opt = apply_variant(truck, "hybrid-optimised")
    ss = apply_variant(truck, "hybrid-optimised", stop_start=True)
    a, b = _run(opt, t, v).summary, _run(ss, t, v).summary
    assert b.engine_on_time_s < a.engine_on_time_s - 100
    assert b.n_restarts > 5 and b.fuel_kg < a.fuel_kg
