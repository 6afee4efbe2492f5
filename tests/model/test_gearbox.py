"""AMT gearbox: power balance, shift map with hysteresis, strategies, rev-match."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.model import gearbox


def test_power_balance() -> None:
    ratio, eta, omega_wheel = 10.0, 0.94, 20.0
    t_in = gearbox.input_torque_nm(1000.0, ratio, eta)
    # driving: input power × η = output power
    assert t_in * omega_wheel * ratio * eta == pytest.approx(1000.0 * omega_wheel)
    t_in_brake = gearbox.input_torque_nm(-1000.0, ratio, eta)
    # braking: the power flows back, output power × η = input power
    assert t_in_brake * omega_wheel * ratio == pytest.approx(-1000.0 * omega_wheel * eta)


def _trace(truck):  # noqa: ANN001, ANN202
    up = np.linspace(0.0, 20.0, 201)
    down = np.linspace(20.0, 0.0, 201)
    return np.r_[up, down], np.r_[np.zeros(201, bool), np.ones(201, bool)]


def test_upshifts_in_order_and_within_speed_band(truck) -> None:  # noqa: ANN001
    v, braking = _trace(truck)
    gears = gearbox.shift_map(truck, v, braking)
    d = truck.driveline
    ratios = gearbox.total_ratios(truck)
    acc = slice(0, 201)
    assert np.all(np.diff(gears[acc]) >= 0) and gears[acc].max() >= 5
    w = v[acc] / d.wheel_radius_m * ratios[gears[acc] - 1]
    moving = v[acc] > d.launch_speed_m_per_s + 0.5
    assert np.all(w[moving] <= d.upshift_engine_speed_rad_per_s * 1.06)
    assert np.all(w[moving] >= d.downshift_engine_speed_rad_per_s)


def test_hysteresis_no_chatter(truck) -> None:  # noqa: ANN001
    # hold the speed just around the 2→3 upshift point: one shift, not a shift per sample
    d = truck.driveline
    ratios = gearbox.total_ratios(truck)
    v_up = d.upshift_engine_speed_rad_per_s * d.wheel_radius_m / ratios[1]
    v = v_up * (1 + 0.01 * np.sin(np.linspace(0, 20 * np.pi, 400)))
    gears = gearbox.shift_map(truck, np.r_[np.linspace(0, v_up * 0.99, 100), v], np.zeros(500, bool))
    assert np.count_nonzero(np.diff(gears[100:])) <= 1


def test_initial_strategy_downshifts_at_once_when_braking(truck) -> None:  # noqa: ANN001
    v, braking = _trace(truck)
    initial = truck.with_overrides({"driveline.gear_strategy": "initial"})
    g_real = gearbox.shift_map(truck, v, braking)
    g_init = gearbox.shift_map(initial, v, braking)
    assert np.array_equal(g_real[:201], g_init[:201])
    # while braking the initial strategy is always in a lower (or equal) gear, and strictly lower somewhere
    assert np.all(g_init[201:] <= g_real[201:]) and np.any(g_init[201:] < g_real[201:])
    # ... and runs the engine (and the DDPM on the gearbox input) faster
    ratios = gearbox.total_ratios(truck)
    w_real = v[201:] / truck.driveline.wheel_radius_m * ratios[g_real[201:] - 1]
    w_init = v[201:] / truck.driveline.wheel_radius_m * ratios[g_init[201:] - 1]
    assert w_init.mean() > 1.2 * w_real.mean()


def test_rev_match_energy() -> None:
    assert gearbox.rev_match_energy_j(0.35, 100.0, 200.0) == pytest.approx(0.5 * 0.35 * (200**2 - 100**2))
    assert gearbox.rev_match_energy_j(0.35, 200.0, 100.0) == 0.0
