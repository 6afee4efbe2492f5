"""Driveline: final drive and AMT gearbox (ratios, losses, shift map with hysteresis, strategies).

Shift map (engine speed thresholds at the gearbox input, rad/s):

- upshift when ω_in(g) > upshift speed and the next gear keeps ω_in ≥ downshift speed (hysteresis);
- downshift when ω_in(g) < downshift speed while driving; while braking the threshold depends on the
  strategy: ``realistic`` holds the gear down to the (lower) braking-downshift speed, as the test AMT
  did, for driveability; ``initial`` (the paper's first model) shifts down as soon as braking is
  requested, straight to the lowest gear that keeps ω_in ≤ upshift speed (best gearing for recovery);
- below the launch speed the box is in 1st with the clutch slipping (or open at standstill).

Each gear change takes ``shift_time_s`` with the torque path interrupted (clutch open); the DDPM on the
gearbox input side can speed the engine up or down (``ddpm.shift_assist``), halving the interruption,
but cannot fill wheel torque in neutral. The window is a torque ramp-down (25 %), neutral with the clutch
open (55 %) and a ramp-up (20 %), as the rig's AMT (fuel through it: :mod:`hhvalid.model.core`). At a
downshift the engine is spun up to the new gear's speed (rev-match, ½·J·(ω₂² − ω₁²)).

Power balance: driving, T_in = T_wheel/(i·η); braking (power flowing back), T_in = T_wheel·η/i.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hhvalid.model.engine import interp1

STRATEGY_CODES = {"initial": 0, "realistic": 1}
INITIAL = 0
REALISTIC = 1


def total_ratios(vehicle) -> np.ndarray:  # noqa: ANN001
    """Gearbox × final drive per gear (index 0 = 1st)."""
    d = vehicle.driveline
    return np.asarray(d.gear_ratios, float) * d.final_drive_ratio


def driveline_efficiency(vehicle) -> float:  # noqa: ANN001
    d = vehicle.driveline
    return d.gearbox_efficiency * d.final_drive_efficiency


@njit(cache=True, inline="always")
def input_torque_nm(wheel_torque_nm: float, ratio_total: float, efficiency: float) -> float:
    """Torque at the gearbox input for a wheel torque (losses on the side the power flows from)."""
    if wheel_torque_nm >= 0.0:
        return wheel_torque_nm / (ratio_total * efficiency)
    return wheel_torque_nm * efficiency / ratio_total


@njit(cache=True, inline="always")
def select_gear(gear: int, speed_m_per_s: float, braking: bool, omega_in: np.ndarray, upshift: float,
                downshift: float, braking_downshift: float, max_speed: float, launch_speed: float,
                strategy: int) -> int:
    """Next gear (1-based) from the current one; ``omega_in[g-1]`` = input speed in gear g [rad/s]."""
    n = omega_in.shape[0]
    if speed_m_per_s < launch_speed:
        return 1
    g = gear if gear >= 1 else 1
    if braking and strategy == INITIAL:
        target = g
        for k in range(1, g + 1):
            if omega_in[k - 1] <= upshift:
                target = k
                break
        return target
    threshold = braking_downshift if braking else downshift
    while g > 1 and omega_in[g - 1] < threshold and omega_in[g - 2] <= max_speed:
        g -= 1
        if not braking:
            break  # one gear at a time while driving
    if g == gear:
        while g < n and (omega_in[g - 1] > upshift or omega_in[g - 1] > max_speed) and omega_in[g] >= downshift:
            g += 1
        if g < n and omega_in[g - 1] > max_speed:
            g += 1
    return g


@njit(cache=True, inline="always")
def load_limited_gear(gear_prev: int, gear_new: int, power_in_w: float, omega_in: np.ndarray, sg: np.ndarray,
                      full_load: np.ndarray, max_speed: float, idle_speed: float, reserve: float) -> int:
    """Correct a shift-map gear for load: hold an upshift into a gear that could not pull the demand
    with ``reserve`` (e.g. 0.1 = 10 %) torque to spare, and downshift while the gear lacks the torque
    (a power downshift), as long as the lower gear stays below the maximum engine speed."""
    g = gear_new
    if power_in_w <= 0.0:
        return g
    while g > gear_prev and g > 1 and omega_in[g - 2] <= max_speed:
        w = max(omega_in[g - 1], idle_speed)
        if power_in_w / w <= (1.0 - reserve) * interp1(w, sg, full_load):
            break
        g -= 1
    while g > 1 and omega_in[g - 2] <= max_speed:
        w = max(omega_in[g - 1], idle_speed)
        if power_in_w / w <= interp1(w, sg, full_load):
            break
        g -= 1
    return g


@njit(cache=True, inline="always")
def rev_match_energy_j(inertia_kg_m2: float, omega_from: float, omega_to: float) -> float:
    """Kinetic energy to spin the engine from ω₁ up to ω₂ (0 when slowing down) [J]."""
    if omega_to <= omega_from:
        return 0.0
    return 0.5 * inertia_kg_m2 * (omega_to * omega_to - omega_from * omega_from)


def shift_map(vehicle, speed_m_per_s: np.ndarray, braking: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """Gear sequence for a speed trace (vectorised wrapper of :func:`select_gear`, for plots and tests)."""
    d = vehicle.driveline
    ratios = total_ratios(vehicle)
    out = np.empty(len(speed_m_per_s), dtype=np.int64)
    g = 1
    strat = STRATEGY_CODES[d.gear_strategy]
    for i, (v, b) in enumerate(zip(np.asarray(speed_m_per_s, float), np.asarray(braking, bool))):
        w = v / d.wheel_radius_m * ratios
        g = select_gear(g, v, bool(b), w, d.upshift_engine_speed_rad_per_s, d.downshift_engine_speed_rad_per_s,
                        d.braking_downshift_engine_speed_rad_per_s, vehicle.engine.max_speed_rad_per_s,
                        d.launch_speed_m_per_s, strat)
        out[i] = g
    return out
