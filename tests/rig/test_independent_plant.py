"""The independent plant's parts and its behaviour on one short drive (no campaign files)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from CoolProp.CoolProp import PropsSI

from hhvalid.cycles import load_cycle
from hhvalid.rig import effects as fx
from hhvalid.rig.independent import drive, engine, hydraulics, nitrogen, params
from hhvalid.rig.independent import loop as L
from hhvalid.vehicle import load_vehicle


# ---------------------------------------------------------------- nitrogen
def _gas(name, t, rho):
    g = nitrogen.gas_table()
    return nitrogen.lookup(getattr(g, name), g.t0_k, g.dt_k, g.rho0, g.drho, t, rho)


@pytest.mark.parametrize("t_k,p_pa", [(293.15, 200e5), (330.0, 350e5), (260.0, 180e5), (303.15, 400e5)])
def test_gas_table_reproduces_the_reference_equation_of_state(t_k, p_pa):
    rho = PropsSI("D", "P", p_pa, "T", t_k, "Nitrogen")
    # bilinear on a 2 K × 2 kg/m³ grid: the curvature of p(T, ρ) leaves < 0.05 % (checked off-grid here)
    assert _gas("p_pa", t_k, rho) == pytest.approx(p_pa, rel=5e-4)
    assert _gas("u_j_per_kg", t_k, rho) == pytest.approx(PropsSI("U", "T", t_k, "D", rho, "Nitrogen"), rel=5e-4)


def test_nitrogen_is_ideal_at_1_bar_and_not_at_accumulator_pressure():
    r_n2 = 8.314462618 / 28.0134e-3   # specific gas constant of N2 [J/(kg·K)] (CODATA R, IUPAC molar mass)

    def z(p_pa: float, t_k: float) -> float:
        return p_pa / (nitrogen.density_kg_per_m3(p_pa, t_k) * r_n2 * t_k)

    assert z(1e5, 300.0) == pytest.approx(1.0, abs=1e-3)   # the dilute-gas limit of any real-gas EOS
    # at room temperature and a few hundred bar nitrogen is in its repulsive regime: Z well above 1
    assert z(300e5, 300.0) > 1.1
    assert z(300e5, 300.0) > z(150e5, 300.0) > 1.0


def test_adiabatic_compression_and_back_returns_the_temperature():
    g = nitrogen.gas_table()
    m, v, t = 1.0, 1.0 / 200.0, 303.15
    u0 = _gas("u_j_per_kg", t, m / v)
    u_ = u0
    path = np.concatenate([np.linspace(0, -0.4, 400), np.linspace(-0.4, 0, 400)])
    vols = v * (1 + path)
    temps = []
    for v0, v1 in zip(vols[:-1], vols[1:]):
        p = _gas("p_pa", t, m / v0)
        u_ += -p * (v1 - v0) / m
        t = nitrogen.temperature_from_u(g.u_j_per_kg, g.cv_j_per_kg_k, g.t0_k, g.dt_k, g.rho0, g.drho, u_, m / v1, t)
        temps.append(t)
    assert max(temps) > 360.0                      # compressing to 60 % heats the gas by > 55 K
    assert t == pytest.approx(303.15, abs=0.5)     # explicit first-order steps: < 0.5 K round-trip drift


def test_wall_conductance_grows_with_temperature_difference_and_flow():
    base = nitrogen.wall_conductance_w_per_k(10.0, 313.15, 303.15, 0.0)
    assert base == pytest.approx(10.0)
    assert nitrogen.wall_conductance_w_per_k(10.0, 383.15, 303.15, 0.0) == pytest.approx(20.0, rel=1e-9)  # 8^(1/3)
    assert nitrogen.wall_conductance_w_per_k(10.0, 313.15, 303.15, 1.5e-3) == pytest.approx(20.0)


# ---------------------------------------------------------------- pump/motor
def test_leakage_is_a_power_law_in_pressure_with_a_speed_term():
    q1 = hydraulics.leakage_m3_per_s(150e5, 157.0, 1.0)
    q2 = hydraulics.leakage_m3_per_s(300e5, 157.0, 1.0)
    assert q2 / q1 == pytest.approx(2 ** hydraulics.LEAK_EXPONENT)
    assert q2 == pytest.approx(hydraulics.LEAK_REF_M3_PER_S)
    assert hydraulics.leakage_m3_per_s(300e5, 0.0, 1.0) == pytest.approx(0.5 * q2)
    assert hydraulics.leakage_m3_per_s(300e5, 157.0, 20.0) == pytest.approx(20 * q2)


@pytest.mark.parametrize("motoring", [True, False])
@pytest.mark.parametrize("want", [20.0, 150.0, 300.0])
def test_displacement_gives_the_wanted_torque(motoring, want):
    w, dp, disp = 200.0, 280e5, 96e-6
    x = hydraulics.displacement_for(want if motoring else -want, motoring, w, dp, disp, 1.0)
    assert 0.0 < x < 1.0
    assert abs(hydraulics.shaft_torque_nm(x, motoring, w, dp, disp, 1.0)) == pytest.approx(want, rel=1e-9)


def test_losses_make_the_motor_give_less_and_the_pump_take_more():
    w, dp, disp, x = 200.0, 280e5, 96e-6, 0.5
    ideal = x * disp * dp / (2 * np.pi)
    assert hydraulics.shaft_torque_nm(x, True, w, dp, disp, 1.0) < ideal
    assert -hydraulics.shaft_torque_nm(x, False, w, dp, disp, 1.0) > ideal


# ---------------------------------------------------------------- engine map
def test_engine_map_goes_through_its_nodes_and_cuts_fuel_in_overrun():
    import pandas as pd

    veh = load_vehicle("medium-lorry")
    fm, _ = engine.map_paths(veh)
    m = pd.read_csv(fm, comment="#")
    tab = engine.engine_tables(veh)
    node = m[(m.engine_speed_rpm == 1600) & (m.torque_nm == 200)].fuel_rate_g_per_s.iloc[0]
    f = engine.fuel_rate(tab.fuel_kg_per_s, tab.w0, tab.dw, tab.t0, tab.dtq, 1600 * np.pi / 30, 200.0)
    assert f * 1e3 == pytest.approx(node, rel=1e-6)   # an interpolating spline (s = 0) hits its nodes
    assert engine.fuel_rate(tab.fuel_kg_per_s, tab.w0, tab.dw, tab.t0, tab.dtq, 200.0, -100.0) == 0.0


# ---------------------------------------------------------------- one drive
@lru_cache(maxsize=4)
def _run(pto: str, declutched: bool) -> drive.Run:
    veh = load_vehicle("medium-lorry").with_overrides({"ddpm.pto_position": pto})
    p_min = veh.accumulator.p_min_factor * veh.accumulator.precharge_pa
    eff = fx.make_effects({"clutched_motoring": {}} if declutched else {})
    true = fx.true_vehicle(veh, eff)
    p = params.pack(true, "hybrid", logger_power_w=300.0, controller_p_min_pa=p_min)
    return drive.run(true, p, load_cycle("je05-midtown"), 1, 0.005, np.random.default_rng(1), warmup=False)


def _segments(x: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], x.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


@pytest.mark.parametrize("pto", ["gearbox_input", "gearbox_output"])
def test_current_gear_is_neutral_through_every_shift_and_selected_gear_holds_the_target(pto):
    s = _run(pto, False).states
    gear, sel, v = s[:, L.O_GEAR], s[:, L.O_SEL_GEAR], s[:, L.O_V]
    neutral = _segments((gear == 0) & (v > 0.5))
    assert len(neutral) > 20                       # a JE05 midtown cycle has dozens of shifts
    n_down = 0
    for a, b in neutral:
        before, after = gear[a - 1], gear[b] if b < gear.size else gear[-1]
        assert before > 0 and after > 0 and after != before
        assert np.all(sel[a:b] == after)            # ETC2 selected gear: the target, through neutral
        n_down += after < before
    assert n_down > 5
    # every counted downshift in the truth is such a neutral phase (or a pre-selection while declutched)
    assert int(s[:, L.O_DOWNSHIFT].sum()) >= n_down


def test_regeneration_only_with_the_brake_pedal():
    s = _run("gearbox_input", False).states
    regen = s[:, L.O_T_PM] < -20.0
    assert regen.any()
    assert np.all(s[regen, L.O_BRAKE] > 0.5) or np.mean(s[regen, L.O_BRAKE]) > 0.95  # ramp-out after release


def test_output_pto_fills_torque_during_shifts_and_the_input_one_cannot():
    for pto, expect in (("gearbox_output", True), ("gearbox_input", False)):
        s = _run(pto, False).states
        shifting = (s[:, L.O_GEAR] == 0) & (s[:, L.O_V] > 0.5)
        motoring_in_neutral = np.mean(s[shifting, L.O_T_PM] > 20.0)
        assert (motoring_in_neutral > 0.2) == expect, (pto, motoring_in_neutral)


def test_hydraulic_launch_with_the_clutch_open_only_when_allowed():
    """Output PTO, motoring declutched allowed: the motor launches the truck, alone while it can give
    what the driver asks (clutch open), with the slipping clutch beyond that; not allowed: never."""
    def launch(declutched: bool) -> tuple[float, float]:
        s = _run("gearbox_output", declutched).states
        # launching: moving forward and speeding up in gear, not shifting
        moving = (s[:, L.O_V] > 0.05) & (s[:, L.O_A] > 0.1) & (s[:, L.O_GEAR] > 0) & (s[:, L.O_SHIFTING] == 0)
        unlocked = moving & (s[:, L.O_CLUTCH] != L.CLUTCH_LOCKED)
        alone = moving & (s[:, L.O_CLUTCH] == L.CLUTCH_OPEN)
        return float(np.mean(s[unlocked, L.O_T_PM] > 20.0)), float(np.sum(s[alone, L.O_T_PM] > 20.0) * 0.005)

    share, alone_s = launch(True)
    assert share > 0.5
    assert alone_s > 5.0          # seconds of launching on the motor alone over the cycle
    share, alone_s = launch(False)
    assert share < 0.02 and alone_s == 0.0


def test_isolation_valve_closes_when_the_unit_idles():
    s = _run("gearbox_input", False).states
    idle = s[:, L.O_X_CMD] == 0.0
    assert s[:, L.O_VALVE].max() == 1.0
    run_len = 0
    for i in np.flatnonzero(idle):
        run_len = run_len + 1 if i > 0 and idle[i - 1] else 1
        if run_len * 0.005 > hydraulics.ISOLATION_DELAY_S + 0.01:
            assert s[i, L.O_VALVE] == 0.0
