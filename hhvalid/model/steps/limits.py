"""Limits step: the gear (shift map with hysteresis, shift window), clutch and engine speed, and the
DDPM's speed and pressure limits, from the vehicle speed and the static wheel force of the interval.

The shift window (ramp-down, neutral, ramp-up) starts here: its length (halved by the DDPM's shift assist
with the PTO on the gearbox input), the engine speed it leaves, the time the engine takes to fall to the
new gear's speed under its own drag, and the ECU's downshift fuelling with the rev-match fuel, which the
engine step spreads over ramp-down and neutral.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from hhvalid.model.engine import interp1
from hhvalid.model.gearbox import input_torque_nm, load_limited_gear, rev_match_energy_j, select_gear_schedule

STANDSTILL_M_PER_S = 0.05


class Shift(NamedTuple):
    """The shift window in progress and the downshift fuel still to inject."""

    timer_s: float
    length_s: float
    w_from: float
    fall_s: float
    extra_left_kg: float
    extra_rate_kg_per_s: float


class Driveline(NamedTuple):
    """The driveline state of the interval after the gear choice."""

    gear: int
    moving: bool
    braking: bool
    shifting: bool
    launch: bool
    clutch: bool
    i_tot: float
    w_in: float
    w_e: float
    downshift: bool
    downshift_fuel_kg: float
    rev_match_fuel_kg: float


class PmLimits(NamedTuple):
    """The DDPM's reference shaft (gearbox input or output), its speed, the pressure across it and
    whether it can work this interval."""

    ref_ratio: float
    ref_eta: float
    w_ref: float
    w_pm: float
    dp: float
    avail: bool


@njit(cache=True, forceinline=True)
def _driving_shift_speeds(prm, m, f_k):
    """Shift lines evaluated at the torque each gear would need (into ``m.up_g``/``m.down_g``)."""
    omega_in, up_g, down_g = m.omega_in, m.up_g, m.down_g
    r = prm.wheel_radius
    for g in range(omega_in.shape[0]):
        w_g = max(omega_in[g], prm.idle_speed)
        t_g = input_torque_nm(f_k * r, m.ratios[g], prm.eta_gearbox * prm.eta_final) + prm.aux_power_w / w_g
        up_g[g] = interp1(t_g, m.shift_t, m.shift_up)
        down_g[g] = interp1(t_g, m.shift_t, m.shift_down)


@njit(cache=True, forceinline=True)
def _next_gear(prm, m, vk, f_k, braking, gear):
    """The shift map's gear, corrected for load."""
    omega_in = m.omega_in
    r, eta_g, eta_fd, idle_w = prm.wheel_radius, prm.eta_gearbox, prm.eta_final, prm.idle_speed
    coasting = False
    if braking and prm.coasting_downshift != prm.braking_downshift:
        # coasting: the engine's drag in the current gear covers the deceleration (no brake needed)
        w_c = max(omega_in[gear - 1], idle_w)
        drag_wheel = (interp1(w_c, m.sg, m.motoring) - prm.aux_power_w / w_c) * m.ratios[gear - 1] / (eta_g * eta_fd)
        coasting = f_k * r >= drag_wheel
    if m.shift_t.shape[0] > 0 and not braking:
        _driving_shift_speeds(prm, m, f_k)
    new_gear = select_gear_schedule(gear, vk, braking, coasting, omega_in, m.up_g, m.down_g, prm.braking_downshift,
                                    prm.coasting_downshift, prm.braking_to, int(prm.lowest_braking_gear),
                                    prm.engine_max_speed, prm.launch_speed)
    if vk >= prm.launch_speed and not braking:
        p_in = f_k * vk / (eta_g * eta_fd) + prm.aux_power_w
        new_gear = load_limited_gear(gear, new_gear, p_in, omega_in, m.sg, m.full_load, prm.engine_max_speed,
                                     idle_w, 0.1)
    return new_gear


@njit(cache=True, forceinline=True)
def gear_step(prm, m, vk, h, f_k, gear, sh, engine_on):
    """Gear, shift window, clutch and engine speed of the interval (``m``: the run's record,
    :mod:`hhvalid.model.steps.record`). Returns (:class:`Driveline`, :class:`Shift`)."""
    omega_in = m.omega_in
    idle_w, j_e = prm.idle_speed, prm.engine_inertia
    moving = vk > STANDSTILL_M_PER_S
    for g in range(omega_in.shape[0]):
        omega_in[g] = vk / prm.wheel_radius * m.ratios[g]
    braking = f_k < 0.0
    new_gear = _next_gear(prm, m, vk, f_k, braking, gear)
    shift_timer, shift_len, shift_w_from, shift_fall_s = sh.timer_s, sh.length_s, sh.w_from, sh.fall_s
    extra_left, extra_rate = sh.extra_left_kg, sh.extra_rate_kg_per_s
    down, ds_fuel, rm_fuel = False, 0.0, 0.0
    if new_gear != gear:
        assist = prm.hybrid > 0.5 and prm.shift_assist > 0.5 and not prm.pto_output > 0.5
        st = prm.shift_time * (0.5 if assist else 1.0)
        in_gear = vk >= prm.launch_speed  # below the launch speed the box pre-selects 1st with the clutch open
        if in_gear:
            shift_timer = st
            shift_len = st
            # the engine leaves the old gear's speed; at an upshift it falls to the new one in neutral
            # under its own drag (motoring torque plus its loads), injectors shut
            shift_w_from = max(omega_in[gear - 1], idle_w)
            w_to = max(omega_in[new_gear - 1], idle_w)
            drag = -interp1(0.5 * (shift_w_from + w_to), m.sg, m.motoring) + prm.aux_power_w / w_to
            shift_fall_s = j_e * (shift_w_from - w_to) / max(drag, 1.0) if w_to < shift_w_from else 0.0
        if new_gear < gear:
            down = True
            if engine_on:
                # the ECU's downshift fuelling (on every downshift, as the test truck's ECU did) and the
                # fuel to spin the engine up to the new gear's speed, over ramp-down + neutral (0.8 of st)
                extra = prm.downshift_fuel_kg
                ds_fuel = prm.downshift_fuel_kg
                if prm.rev_match > 0.5 and in_gear:
                    rm_fuel = rev_match_energy_j(j_e, omega_in[gear - 1], omega_in[new_gear - 1]) / (prm.willans * prm.lhv)
                    extra += rm_fuel
                extra_left += extra
                extra_rate = extra_left / max(0.8 * st, h)
    gear = new_gear
    shifting = shift_timer > 1e-9
    launch = vk < prm.launch_speed
    clutch = moving and not launch and not shifting
    w_in = omega_in[gear - 1]
    # coupled (or rev-matched to the new gear while shifting): input speed, never below idle
    w_e = max(w_in, idle_w) if moving else idle_w
    drv = Driveline(gear, moving, braking, shifting, launch, clutch, m.ratios[gear - 1], w_in, w_e, down,
                    ds_fuel, rm_fuel)
    return drv, Shift(shift_timer, shift_len, shift_w_from, shift_fall_s, extra_left, extra_rate)


@njit(cache=True, forceinline=True)
def pm_limits(prm, m, vk, drv, p):
    """The DDPM's reference shaft and speed, the pressure across it, and whether it can work."""
    if prm.pto_output > 0.5:
        ref_ratio, ref_eta = prm.final_ratio, prm.eta_final
    else:
        ref_ratio, ref_eta = drv.i_tot, prm.eta_gearbox * prm.eta_final
    w_ref = vk / prm.wheel_radius * ref_ratio
    w_pm = w_ref * prm.pto_ratio
    dp = max(p - prm.p_lp, 0.0)
    avail = prm.hybrid > 0.5 and drv.moving and w_pm > 1.0 and w_pm <= prm.pm_max_speed
    return PmLimits(ref_ratio, ref_eta, w_ref, w_pm, dp, avail)
