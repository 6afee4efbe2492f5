"""Driveline: final drive and AMT gearbox (ratios, losses, shift map with hysteresis, strategies).

Shift map (engine speed thresholds at the gearbox input, rad/s):

- upshift when ω_in(g) > upshift speed and the next gear keeps ω_in ≥ downshift speed (hysteresis);
- downshift when ω_in(g) < downshift speed while driving; while braking the threshold depends on the
  strategy: ``realistic`` holds the gear down to the (lower) braking-downshift speed, as the test AMT
  did, for driveability; ``initial`` (the paper's first model) shifts down as soon as braking is
  requested, straight to the lowest gear that keeps ω_in ≤ upshift speed (best gearing for recovery);
- below the launch speed the box is in 1st with the clutch slipping (or open at standstill).

The continuous schedule (:func:`select_gear_schedule`, what the model runs) states the same as values:
up-shift, driving down-shift, coasting down-shift (no brake needed: the demand is within the engine's
drag) and braking down-shift speeds, an optional braking down-shift target (straight to the lowest gear
whose input speed stays at or below it, holding the gear otherwise) and the lowest braking gear. The two
``gear_strategy`` presets are values of it (:func:`shift_schedule`): ``realistic`` = the stated speeds,
one gear at a time; ``initial`` = braking/coasting down-shift at any speed below the governor, straight
to the lowest gear at or below the up-shift speed, lowest braking gear 1. Shift lines (VECTO ``.vgbs``
or the same as CSV: engine torque against down- and up-shift speeds, :func:`read_shift_lines`) replace
the fixed driving speeds by speeds that depend on the torque the gear would need.

Each gear change takes ``shift_time_s`` with the torque path interrupted (clutch open); the DDPM on the
gearbox input side can speed the engine up or down (``ddpm.shift_assist``), halving the interruption,
but cannot fill wheel torque in neutral. The window is a torque ramp-down (25 %), neutral with the clutch
open (55 %) and a ramp-up (20 %), as the rig's AMT (fuel through it: :mod:`hhvalid.model.core`). At a
downshift the engine is spun up to the new gear's speed (rev-match, ½·J·(ω₂² − ω₁²)).

Power balance: driving, T_in = T_wheel/(i·η); braking (power flowing back), T_in = T_wheel·η/i.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from hhvalid.enginemaps import read_table
from hhvalid.errors import VehicleError
from hhvalid.model.engine import interp1

STRATEGY_CODES = {"initial": 0, "realistic": 1}
INITIAL = 0
REALISTIC = 1


def total_ratios(vehicle) -> np.ndarray:
    """Gearbox × final drive per gear (index 0 = 1st)."""
    d = vehicle.driveline
    return np.asarray(d.gear_ratios, float) * d.final_drive_ratio


def driveline_efficiency(vehicle) -> float:
    d = vehicle.driveline
    return d.gearbox_efficiency * d.final_drive_efficiency


@njit(cache=True)
def input_torque_nm(wheel_torque_nm: float, ratio_total: float, efficiency: float) -> float:
    """Torque at the gearbox input for a wheel torque (losses on the side the power flows from)."""
    if wheel_torque_nm >= 0.0:
        return wheel_torque_nm / (ratio_total * efficiency)
    return wheel_torque_nm * efficiency / ratio_total


@njit(cache=True)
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


@njit(cache=True)
def select_gear_schedule(gear: int, speed_m_per_s: float, braking: bool, coasting: bool, omega_in: np.ndarray,
                         upshift: np.ndarray, downshift: np.ndarray, braking_downshift: float,
                         coasting_downshift: float, braking_to: float, lowest_braking_gear: int,
                         max_speed: float, launch_speed: float) -> int:
    """Next gear (1-based) on the continuous schedule; ``upshift[g-1]``/``downshift[g-1]``: driving shift
    speeds in gear g (shift lines evaluated at that gear's torque, or the fixed speeds); ``braking_to``
    ≤ 0: one gear at a time while braking. Equals :func:`select_gear` for the presets (module docstring)."""
    n = omega_in.shape[0]
    if speed_m_per_s < launch_speed:
        return 1
    g = gear if gear >= 1 else 1
    if braking:
        threshold = coasting_downshift if coasting else braking_downshift
        lowest = min(max(lowest_braking_gear, 1), g)
        if braking_to > 0.0:
            if omega_in[g - 1] < threshold:
                for k in range(lowest, g + 1):
                    if omega_in[k - 1] <= braking_to:
                        return k
            return g
        while g > lowest and omega_in[g - 1] < threshold and omega_in[g - 2] <= max_speed:
            g -= 1
    else:
        if g > 1 and omega_in[g - 1] < downshift[g - 1] and omega_in[g - 2] <= max_speed:
            g -= 1  # one gear at a time while driving
    if g == gear:
        while g < n and (omega_in[g - 1] > upshift[g - 1] or omega_in[g - 1] > max_speed) and omega_in[g] >= downshift[g]:
            g += 1
        if g < n and omega_in[g - 1] > max_speed:
            g += 1
    return g


@njit(cache=True)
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


@njit(cache=True)
def rev_match_energy_j(inertia_kg_m2: float, omega_from: float, omega_to: float) -> float:
    """Kinetic energy to spin the engine from ω₁ up to ω₂ (0 when slowing down) [J]."""
    if omega_to <= omega_from:
        return 0.0
    return 0.5 * inertia_kg_m2 * (omega_to * omega_to - omega_from * omega_from)


@dataclass(frozen=True)
class ShiftSchedule:
    """The schedule the model runs, in rad/s; ``braking_to_rad_per_s`` 0 = one gear at a time."""

    upshift_rad_per_s: float
    downshift_rad_per_s: float
    coasting_downshift_rad_per_s: float
    braking_downshift_rad_per_s: float
    braking_to_rad_per_s: float
    lowest_braking_gear: int


def shift_schedule(vehicle) -> ShiftSchedule:
    """The vehicle's continuous schedule with its ``gear_strategy`` preset applied (module docstring)."""
    d, e = vehicle.driveline, vehicle.engine
    if d.gear_strategy == "initial":
        return ShiftSchedule(d.upshift_engine_speed_rad_per_s, d.downshift_engine_speed_rad_per_s,
                             e.max_speed_rad_per_s, e.max_speed_rad_per_s, d.upshift_engine_speed_rad_per_s, 1)
    brake = d.braking_downshift_engine_speed_rad_per_s
    coast = d.coasting_downshift_engine_speed_rad_per_s
    return ShiftSchedule(d.upshift_engine_speed_rad_per_s, d.downshift_engine_speed_rad_per_s,
                         brake if coast is None else coast, brake, d.braking_downshift_to_engine_speed_rad_per_s or 0.0,
                         d.lowest_braking_gear)


@dataclass(frozen=True, eq=False)
class ShiftLines:
    """Down- and up-shift engine speeds [rad/s] against engine torque [N·m] (ascending)."""

    torque_nm: np.ndarray
    downshift_rad_per_s: np.ndarray
    upshift_rad_per_s: np.ndarray
    source: str = ""


def read_shift_lines(path: str | Path) -> ShiftLines:
    """VECTO ``.vgbs`` (``engine torque [Nm], downshift rpm [1/min], upshift rpm [1/min]``) or the same as
    CSV (``engine_torque_nm, downshift_engine_speed_rpm, upshift_engine_speed_rpm``), checked row by row:
    torque must rise from row to row (else the line folds back and crosses itself) and the down-shift
    line must stay below the up-shift line (else the box would hunt between gears)."""
    table = read_table(path, ("torque", "down", "up"))
    t, down, up = table.columns["torque"], table.columns["down"], table.columns["up"]
    if t.size < 2:
        raise VehicleError("shift lines need at least two rows", file=table.file)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise VehicleError(f"{table.line_of(bad[0] + 1)}: torque not above the previous row's: the shift line "
                           "folds back and crosses itself", file=table.file, field="torque",
                           hint="list the lines in ascending engine torque, each torque once")
    bad = np.flatnonzero(down >= up)
    if bad.size:
        raise VehicleError(f"{table.line_of(bad[0])}: the down-shift speed is not below the up-shift speed "
                           "(the lines cross)", file=table.file, field="down")
    if (down <= 0).any():
        raise VehicleError(f"{table.line_of(int(np.flatnonzero(down <= 0)[0]))}: shift speed not positive",
                           file=table.file, field="down")
    return ShiftLines(t, down, up, str(table.file))


def shift_lines_for(vehicle) -> ShiftLines | None:
    p = vehicle.data_path("driveline.shift_lines_file")
    return None if p is None else read_shift_lines(p)


def shift_map(vehicle, speed_m_per_s: np.ndarray, braking: np.ndarray) -> np.ndarray:
    """Gear sequence for a speed trace on the fixed speeds (the schedule of :func:`shift_schedule`,
    every braking sample treated as braking), for plots and tests."""
    d = vehicle.driveline
    ratios = total_ratios(vehicle)
    sch = shift_schedule(vehicle)
    up = np.full(ratios.size, sch.upshift_rad_per_s)
    down = np.full(ratios.size, sch.downshift_rad_per_s)
    out = np.empty(len(speed_m_per_s), dtype=np.int64)
    g = 1
    for i, (v, b) in enumerate(zip(np.asarray(speed_m_per_s, float), np.asarray(braking, bool))):
        w = v / d.wheel_radius_m * ratios
        g = select_gear_schedule(g, v, bool(b), False, w, up, down, sch.braking_downshift_rad_per_s,
                                 sch.coasting_downshift_rad_per_s, sch.braking_to_rad_per_s,
                                 sch.lowest_braking_gear, vehicle.engine.max_speed_rad_per_s,
                                 d.launch_speed_m_per_s)
        out[i] = g
    return out
