"""Energy flows of a measured cycle against closed-form cases."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.report.energy_flow import NODES, cycle_energy_flow, sankey_links, tractive_power_w


def _frame(t: np.ndarray, v: np.ndarray, **cols: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame({"vehicle_speed_m_per_s": v, **cols}, index=pd.Index(t, name="time_s"))


def test_cruise_wheel_energy_is_road_load_times_distance() -> None:
    # constant 10 m/s for 100 s on F = 900 + 2.2 v² N: W = F·v·T = (900 + 220)·10·100 = 1.12 MJ (closed form)
    t = np.linspace(0.0, 100.0, 1001)
    v = np.full_like(t, 10.0)
    flow = cycle_energy_flow(_frame(t, v), mass_eff_kg=6000.0, f0_n=900.0, f1_n_per_m_per_s=0.0,
                             f2_n_per_m2_per_s2=2.2, fuel_kg=0.1, lhv_j_per_kg=43e6)
    assert flow.wheel_positive_j == pytest.approx(1.12e6, rel=1e-9)
    assert flow.braking_j == pytest.approx(0.0, abs=1e-6)
    assert flow.fuel_j == pytest.approx(4.3e6)


def test_braking_energy_is_the_kinetic_energy() -> None:
    # linear stop from 15 m/s in 30 s with no road load: braking = ½·m·v² = 0.5·6000·225 = 675 kJ
    t = np.linspace(0.0, 30.0, 3001)
    v = 15.0 * (1.0 - t / 30.0)
    p = tractive_power_w(t, v, 6000.0, 0.0, 0.0, 0.0)
    assert -np.trapezoid(p, t) == pytest.approx(675e3, rel=2e-3)  # the gradient's end points cost ~0.1%


def test_accumulator_shaft_and_hydraulic_bases() -> None:
    t = np.linspace(0.0, 10.0, 101)
    v = np.full_like(t, 5.0)
    torque = np.where(t < 5.0, -100.0, 50.0)
    omega = np.full_like(t, 200.0)
    shaft = cycle_energy_flow(_frame(t, v, pm_torque_nm=torque, pm_shaft_speed_rad_per_s=omega),
                              mass_eff_kg=6000.0, f0_n=900.0, f1_n_per_m_per_s=0.0, f2_n_per_m2_per_s2=0.0,
                              fuel_kg=0.0, lhv_j_per_kg=43e6)
    assert shaft.accumulator_basis == "shaft ∫T·ω"
    # 5 s at 100·200 W absorbed (trapezoid halves the step sample), 5 s at 50·200 W delivered
    assert shaft.accumulator_absorbed_j == pytest.approx(100 * 200 * 5.0, rel=0.03)
    assert shaft.accumulator_delivered_j == pytest.approx(50 * 200 * 5.0, rel=0.03)
    # Δp·Q with Q = x·D·ω/2π: 200 bar, 80 cc/rev, x = 0.5, 200 rad/s for 10 s
    x = np.full_like(t, 0.5)
    hyd = cycle_energy_flow(_frame(t, v, hp_pressure_pa=np.full_like(t, 2e7), pm_shaft_speed_rad_per_s=omega,
                                   pm_displacement_fraction=x), mass_eff_kg=6000.0, f0_n=900.0,
                            f1_n_per_m_per_s=0.0, f2_n_per_m2_per_s2=0.0, fuel_kg=0.0, lhv_j_per_kg=43e6,
                            ddpm_displacement_m3_per_rev=80e-6)
    assert hyd.accumulator_basis == "hydraulic ∫Δp·Q"
    assert hyd.accumulator_delivered_j == pytest.approx(2e7 * 0.5 * 80e-6 * 200 / (2 * np.pi) * 10.0, rel=1e-9)


def test_sankey_links_conserve_energy_at_the_wheels_and_brakes() -> None:
    t = np.linspace(0.0, 60.0, 601)
    v = 12.0 * np.sin(np.pi * t / 60.0)
    torque = np.where(np.gradient(v, t) < 0, -150.0, 100.0)
    f = _frame(t, v, pm_torque_nm=torque, pm_shaft_speed_rad_per_s=np.full_like(t, 150.0),
               engine_torque_nm=np.full_like(t, 200.0), engine_speed_rad_per_s=np.full_like(t, 150.0))
    flow = cycle_energy_flow(f, mass_eff_kg=6000.0, f0_n=900.0, f1_n_per_m_per_s=0.0, f2_n_per_m2_per_s2=2.2,
                             fuel_kg=0.2, lhv_j_per_kg=43e6)
    links = sankey_links(flow)
    assert all(v > 0 for _, _, v in links)
    into = {i: sum(v for _, d, v in links if d == i) for i in range(len(NODES))}
    out = {i: sum(v for s, _, v in links if s == i) for i in range(len(NODES))}
    wheels, braking = NODES.index("wheels"), NODES.index("braking")
    assert out[wheels] == pytest.approx(flow.wheel_positive_j)
    assert out[braking] == pytest.approx(into[braking])
    assert out[NODES.index("fuel")] == pytest.approx(flow.fuel_j)
