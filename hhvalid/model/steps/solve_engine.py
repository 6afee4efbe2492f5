"""Solve step, engine: the torque the DDPM leaves to the engine, the stop-start restart, the engine's
operating point (full load: trace miss; below motoring: friction brakes), and its fuel.

Fuel follows the truck (and the forward rig, :mod:`hhvalid.rig.plant`): exactly zero on or below the
motoring curve (:func:`hhvalid.model.engine.fuel_rate_scalar`); through a shift window (ramp-down,
neutral, ramp-up) the engine is in fuel cut while clutched in overrun and while it falls freely to a
lower gear's speed, carries its loads while holding a speed or idling, and the rev-up of a downshift is
the rev-match pool (Willans slope). Traction not delivered while the torque path is open (a shift, a
restart's cranking) is caught up afterwards with the engine's spare torque. With the PTO on the gearbox
input the DDPM cannot reach the wheels during a shift: the friction brakes take the braking.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from hhvalid.model import gas
from hhvalid.model.controller import RESTART_TIME_S, stop_start_restart
from hhvalid.model.engine import fuel_rate_scalar, interp1
from hhvalid.model.gearbox import input_torque_nm

# phases of a shift window, as fractions of its duration (the rig's AMT, hhvalid.rig.plant): torque
# ramp-down with the clutch closed, neutral with the clutch open (rev-match), ramp-up with it closed
RAMP_DOWN_END, NEUTRAL_END = 0.25, 0.80


class EngineOut(NamedTuple):
    """The engine's interval: torque [N·m] at speed [rad/s], fuel rate [kg/s], friction brake force and
    trace miss [N], and its state after it (on, restarted now, cranking time left [s], traction owed
    [J], downshift fuel still to inject [kg])."""

    t_e: float
    w_e: float
    fuel: float
    fb: float
    miss: float
    on: bool
    restarted: bool
    restart_timer_s: float
    deficit_j: float
    extra_left_kg: float


@njit(cache=True)
def _launch_slip_speed(t_e, w_e, sg, full_load):
    """Lowest engine speed ≥ w_e whose full-load torque covers t_e (launch clutch slip)."""
    for i in range(sg.shape[0]):
        if sg[i] > w_e and full_load[i] >= t_e:
            return sg[i]
    return w_e


@njit(cache=True)
def _overlap(a, b, lo, hi):
    """Length of [a, b] ∩ [lo, hi]."""
    return max(min(b, hi) - max(a, lo), 0.0)


@njit(cache=True)
def _coupled_fuel(w, load_w, overrun, idle_w, sg, tg, fg, motoring):
    """Fuel rate of the engine clutched to the driveline at input speed w with no torque of its own to
    deliver: in overrun above idle the injectors are shut; otherwise it carries its loads (idle
    governor at or below idle speed)."""
    if overrun and w > idle_w:
        return 0.0
    w = max(w, idle_w)
    return fuel_rate_scalar(w, load_w / w, sg, tg, fg, motoring)


@njit(cache=True)
def shift_fuel(a, h, length, w_from, w_to, fall_s, load_w, overrun, idle_w, sg, tg, fg, motoring):
    """Mean fuel rate over the step [a, a + h] of a shift window of ``length`` s (a = time into it).

    Ramp-down: clutched at the old gear's speed w_from; neutral: the engine falls freely to the new
    gear's speed w_to in fuel cut (``fall_s`` under its own drag, upshifts), then holds it on its loads
    (at a downshift the rev-up itself is the rev-match pool, Willans slope); ramp-up and the rest of
    the step: clutched at w_to. ``overrun``: no traction demanded, so the clutched phases are in fuel cut
    above idle."""
    b = min(a + h, length)
    d1, d2 = RAMP_DOWN_END * length, NEUTRAL_END * length
    t_down = _overlap(a, b, 0.0, d1)
    t_neutral = _overlap(a, b, d1, d2)
    t_cut = _overlap(a, b, d1, min(d1 + fall_s, d2))
    t_up = h - t_down - t_neutral
    w_hold = max(w_to, idle_w)
    f_hold = fuel_rate_scalar(w_hold, load_w / w_hold, sg, tg, fg, motoring)
    fuel = (t_down * _coupled_fuel(w_from, load_w, overrun, idle_w, sg, tg, fg, motoring)
            + (t_neutral - t_cut) * f_hold
            + t_up * _coupled_fuel(w_to, load_w, overrun, idle_w, sg, tg, fg, motoring))
    return fuel / h


@njit(cache=True, forceinline=True)
def _operating_point(prm, m, h, drv, dem, sh, t_e_in, t_demand, restart_timer, deficit_j):
    """The running engine's torque, speed, friction brake force, trace miss, traction still owed and
    fuel rate for the torque ``t_e_in`` it is asked for at the gearbox input."""
    r, eta_g, eta_fd, i_tot = prm.wheel_radius, prm.eta_gearbox, prm.eta_final, drv.i_tot
    sg, full_load, motoring = m.sg, m.full_load, m.motoring
    fb, miss = 0.0, 0.0
    w_e = drv.w_e
    t_e = t_e_in + dem.load_w / w_e
    if drv.launch and drv.moving and t_e > interp1(w_e, sg, full_load):
        w_e = _launch_slip_speed(t_e, w_e, sg, full_load)  # the clutch slips at a higher speed
    t_mot = interp1(w_e, sg, motoring)
    t_max = interp1(w_e, sg, full_load)
    if dem.coupled and dem.overrun and t_mot < t_e < t_mot + 1e-6:
        t_e = t_mot  # regeneration sized to leave exactly the drag: round-off, not fuel
    if t_e < t_mot:
        if t_e_in < 0.0:
            fb = (t_mot - t_e) * max(i_tot, 1e-9) / (eta_g * eta_fd) / r if dem.coupled else 0.0
        t_e = t_mot
    if t_e > t_max:
        miss = (t_e - t_max) * i_tot * eta_g * eta_fd / r
        t_e = t_max
    if drv.w_in > prm.engine_max_speed and drv.clutch:
        miss = max(miss, dem.f_w)  # beyond the governor in top gear: the truck cannot go this fast
    if drv.clutch and deficit_j > 0.0 and not drv.shifting and restart_timer <= 1e-9 and t_e < t_max:
        # catch up the traction missed during a shift with the engine's spare torque
        eta = eta_g * eta_fd
        extra = min(t_max - t_e, deficit_j / (w_e * h * eta))
        t_e += extra
        deficit_j -= extra * w_e * h * eta
    if drv.shifting and drv.moving:
        # the engine through the shift (rig's AMT phases): fuel cut while it is pulled down or
        # coasts above idle, fuelled on its loads when holding a speed or idling
        f = shift_fuel(sh.length_s - sh.timer_s, h, sh.length_s, sh.w_from, w_e, sh.fall_s, dem.load_w,
                       t_demand <= 0.0, prm.idle_speed, sg, m.tg, m.fg, motoring)
    else:
        f = fuel_rate_scalar(w_e, t_e, sg, m.tg, m.fg, motoring)
    return t_e, w_e, fb, miss, deficit_j, f


@njit(cache=True, forceinline=True)
def engine_step(prm, m, h, drv, lim, dem, hyd, sh, engine_on, restart_timer, deficit_j, p, t_gas, v_gas):
    """The engine's interval after the DDPM (``hyd``) took its share of the demand (``dem``)."""
    eta_g, eta_fd, moving, w_in = prm.eta_gearbox, prm.eta_final, drv.moving, drv.w_in
    t_rem_ref = dem.t_ref - hyd.t_pm_ref if moving else 0.0
    if prm.pto_output > 0.5:
        t_e_in = input_torque_nm(t_rem_ref, drv.i_tot / prm.final_ratio, eta_g) if moving else 0.0
    else:
        t_e_in = t_rem_ref
    t_demand = t_e_in
    if drv.shifting or not moving or dem.declutched:
        if t_e_in > 0.0 and moving and drv.shifting:
            # traction not delivered during the interruption, at wheel level; caught up afterwards
            deficit_j += t_e_in * w_in * h * eta_g * eta_fd
        t_e_in = 0.0
    if drv.launch and t_e_in < 0.0:
        t_e_in = 0.0  # clutch open when braking to a stop
    fuel = 0.0
    e_left = 0.0
    if not engine_on and moving:
        # energy the DDPM can still draw at the port before p_min (trapezoid in p over the oil volume)
        v_at_min = min(prm.gas_mass * gas.specific_volume_scalar(prm.p_min, t_gas), prm.v_empty)
        e_left = max(v_at_min - v_gas, 0.0) * max(0.5 * (p + prm.p_min) - prm.p_lp, 0.0)
    restarted = stop_start_restart(prm, engine_on, moving, t_e_in, dem.t_ref * lim.w_ref / prm.pto_eff, e_left)
    if restarted:
        engine_on = True
        fuel += prm.restart_fuel_kg / h
        restart_timer = RESTART_TIME_S
    if restart_timer > 1e-9 and t_e_in > 0.0:
        # cranking: no engine torque yet; what the DDPM leaves is caught up afterwards (at wheel level)
        deficit_j += t_e_in * w_in * h * eta_g * eta_fd
        t_e_in = 0.0
    t_e, w_e, fb, miss = 0.0, drv.w_e, 0.0, 0.0
    if engine_on:
        t_e, w_e, fb, miss, deficit_j, f = _operating_point(prm, m, h, drv, dem, sh, t_e_in, t_demand,
                                                            restart_timer, deficit_j)
        fuel += f
    if (not drv.clutch or dem.declutched or not engine_on) and t_rem_ref < 0.0 and moving:
        fb = -t_rem_ref * lim.ref_ratio / lim.ref_eta / prm.wheel_radius
    extra_left = sh.extra_left_kg
    if extra_left > 0.0:
        add = min(sh.extra_rate_kg_per_s * h, extra_left)
        extra_left -= add
        fuel += add / h
    return EngineOut(t_e, w_e, fuel, fb, miss, engine_on, restarted, restart_timer, deficit_j, extra_left)
