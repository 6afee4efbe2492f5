"""The stateful core of the backward model: gear hysteresis + controller + accumulator, one numba loop.

Everything that does not carry state between steps is prepared vectorised by
:mod:`hhvalid.model.simulate`; this loop receives plain arrays (never objects, so numba compiles it
once per process and caches it on disk) and, for each interval of the trace, runs the fixed order

    limits  → gear (hysteresis, shift timer), clutch, engine speed, DDPM capacity, pressure limits
    demand  → torque at the gearbox input / DDPM reference shaft (catch-up after a torque interruption)
    split   → the controller (:mod:`hhvalid.model.controller`, the vehicle's ``controller.law``)
    solve   → DDPM displacement, engine torque (full load: trace miss; below motoring: friction brakes), fuel
    integrate → accumulator gas (T, V), timers, energy counters

Sign conventions: pm torque/displacement > 0 motoring (accumulator → shaft); mode 0 idle, 1 regen, 2 motor.

Engine fuel follows the truck (and the forward rig, :mod:`hhvalid.rig.plant`): fuel is exactly zero on
or below the motoring curve (:func:`hhvalid.model.engine.fuel_rate_scalar`); braking or coasting in gear
is overrun (injectors shut, the engine drags at its motoring torque and the DDPM regenerates only what
that drag leaves); through a shift window (ramp-down, neutral, ramp-up) the engine is in fuel cut while
clutched in overrun and while it falls freely to a lower gear's speed, carries its loads while holding a
speed or idling, and the rev-up of a downshift is the rev-match pool (Willans slope). With the PTO on the
gearbox input the DDPM cannot reach the wheels during the window: the friction brakes take the braking.

Stop-start (``engine.stop_start``, the paper's rule, :func:`hhvalid.model.controller.stop_start_off` and
:func:`~hhvalid.model.controller.stop_start_restart`):
the engine goes off at standstill when the accumulator can launch, p > p_min + Δp_band (the controller's
motoring threshold); it stays off while the DDPM alone meets the demand (the hydraulic launch and driving,
braking with the DDPM and the friction brakes, no engine drag); it restarts when the DDPM cannot meet the
demand (the engine's share exceeds the torque band) or when traction is demanded and the energy left
above p_min no longer covers the demanded power through a restart. A restart costs
``engine.restart_fuel_g`` and ``RESTART_TIME_S`` of cranking with no engine torque: the traction the DDPM
leaves in that time is caught up afterwards, as after a shift.

numba's on-disk cache is keyed on a digest of all package sources (``hhvalid/__init__.py``), so editing
a jitted helper in another module recompiles this loop.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from hhvalid.model import gas
from hhvalid.model.accumulator import step_gas

# stop_start_off is re-exported: the stop-start rules are the controller's, callers may name them here
from hhvalid.model.controller import RESTART_TIME_S, split, stop_start_off, stop_start_restart  # noqa: F401
from hhvalid.model.ddpm import C_LEAK_WHEN_IDLE, leakage_flow_m3_per_s, loss_power_w
from hhvalid.model.engine import fuel_rate_scalar, interp1
from hhvalid.model.gearbox import input_torque_nm, load_limited_gear, rev_match_energy_j, select_gear_schedule

PARAM_NAMES = (
    "wheel_radius", "eta_gearbox", "eta_final", "mass_base", "engine_inertia", "upshift", "downshift",
    "braking_downshift", "engine_max_speed", "launch_speed", "strategy", "shift_time", "idle_speed",
    "willans", "lhv", "downshift_fuel_kg", "rev_match", "idle_extra_w", "stop_start", "restart_fuel_kg",
    "hybrid", "kind", "displacement", "pto_ratio", "pto_output", "pto_limit", "pto_eff", "pm_max_speed",
    "loss_scale", "leakage_scale", "p_lp", "shift_assist", "gas_mass", "v_empty", "t_wall", "tau",
    "tau_exp", "rho_pre", "p_min", "p_max", "torque_band", "pressure_band", "min_mode_time",
    "regen_min_speed", "clutched_motoring", "aux_power_w", "logger_power_w", "alt_eff", "belt_eff",
    "final_ratio", "coasting_downshift", "braking_to", "lowest_braking_gear",
)
# the typed parameter record the compiled loop reads by field name (a NamedTuple of floats: numba
# passes it by value and folds each field access to a struct load, as fast as the old indexed vector)
CoreParams = namedtuple("CoreParams", PARAM_NAMES)  # type: ignore[misc]
IX = {n: i for i, n in enumerate(PARAM_NAMES)}  # field positions (the record is a tuple too)
OUT_NAMES = ("gear", "engine_speed", "engine_torque", "engine_on", "clutch", "fuel_rate", "pm_torque",
             "pm_speed", "pm_x", "mode", "friction_brake_force", "trace_miss_n", "downshift", "q_pm",
             "dp", "shifting")
STANDSTILL_M_PER_S = 0.05
# phases of a shift window, as fractions of its duration (the rig's AMT, hhvalid.rig.plant): torque
# ramp-down with the clutch closed, neutral with the clutch open (rev-match), ramp-up with it closed
RAMP_DOWN_END, NEUTRAL_END = 0.25, 0.80
# the engine is declutched when the input shaft falls below this fraction of idle while braking (rig)
DECLUTCH_IDLE_FRACTION = 0.97


@njit(cache=True)
def _pm_affine(kind, w, dp, disp, coeffs, loss_scale):
    """Loss power as P0 + x·P1 at (ω, Δp) (both loss models are affine in x)."""
    p0 = loss_power_w(kind, 0.0, w, dp, disp, coeffs, loss_scale)
    p1 = loss_power_w(kind, 1.0, w, dp, disp, coeffs, loss_scale) - p0
    return p0, p1


@njit(cache=True)
def _pm_solve(req_shaft_nm, w, dp, disp, p0, p1, x_cap):
    """Displacement fraction x ≥ 0 and the shaft torque it gives for a requested shaft torque
    (> 0 motoring, < 0 pumping), capped at x_cap."""
    k = disp * dp / (2.0 * math.pi)
    if req_shaft_nm > 0.0:
        slope = k - p1 / w
        if slope <= 0.0:
            return 0.0, 0.0
        x = (req_shaft_nm + p0 / w) / slope
        x = min(max(x, 0.0), x_cap)
        return x, x * slope - p0 / w
    slope = k + p1 / w
    x = (-req_shaft_nm - p0 / w) / slope
    x = min(max(x, 0.0), x_cap)
    return x, -(x * slope + p0 / w)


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
def _shift_fuel(a, h, length, w_from, w_to, fall_s, load_w, overrun, idle_w, sg, tg, fg,
                motoring):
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


@njit(cache=True)
def run_core(dt, v, f_wheel_static, accel, ratios, sg, tg, fg, full_load, motoring, coeffs, prm,
             p0_pa, t0_k, shift_t, shift_down, shift_up, law):
    """Run the loop over n intervals. Returns (out[16, n], state[3, n+1] = p, T, V_gas, totals[8]).

    ``shift_t/shift_down/shift_up``: shift lines (engine torque [N·m] → driving down/up-shift speeds
    [rad/s]); empty arrays = the fixed speeds of ``prm``."""
    n = dt.shape[0]
    ng = ratios.shape[0]
    out = np.zeros((16, n))
    state = np.zeros((3, n + 1))
    r = prm.wheel_radius
    eta_g, eta_fd = prm.eta_gearbox, prm.eta_final
    j_e = prm.engine_inertia
    hybrid = prm.hybrid > 0.5
    kind = int(prm.kind)
    disp, pto_ratio, pto_out = prm.displacement, prm.pto_ratio, prm.pto_output > 0.5
    pto_eff, pm_wmax = prm.pto_eff, prm.pm_max_speed
    mass, v_empty = prm.gas_mass, prm.v_empty
    p_min, p_max = prm.p_min, prm.p_max
    leak_idle = coeffs[C_LEAK_WHEN_IDLE] > 0.5
    idle_w = prm.idle_speed
    el_factor = 1.0 / (prm.alt_eff * prm.belt_eff)
    t_gas = t0_k
    v_gas = min(mass * gas.specific_volume_scalar(p0_pa, t0_k), v_empty)
    p = gas.pressure_pa_scalar(v_gas / mass, t_gas)
    gear, mode, ctrl, engine_on = 1, 0, 0, True
    mode_timer, shift_timer = 1e9, 0.0
    shift_len, shift_w_from, shift_fall_s = 0.0, idle_w, 0.0
    deficit_j, extra_left, extra_rate = 0.0, 0.0, 0.0
    restart_timer = 0.0
    tot = np.zeros(8)  # fuel, delivered, absorbed, n_down, restarts, shift_fuel, rev_match_fuel, deficit_lost
    omega_in = np.empty(ng)
    up_g = np.full(ng, prm.upshift)
    down_g = np.full(ng, prm.downshift)
    lines = shift_t.shape[0] > 0
    coast_differs = prm.coasting_downshift != prm.braking_downshift
    for k in range(n):
        state[0, k], state[1, k], state[2, k] = p, t_gas, v_gas
        vk, h = v[k], dt[k]
        moving = vk > STANDSTILL_M_PER_S
        for g in range(ng):
            omega_in[g] = vk / r * ratios[g]
        braking = f_wheel_static[k] < 0.0
        # ---- limits: gear, shift timer, clutch, engine speed
        coasting = False
        if braking and coast_differs:
            # coasting: the engine's drag in the current gear covers the deceleration (no brake needed)
            w_c = max(omega_in[gear - 1], idle_w)
            drag_wheel = (interp1(w_c, sg, motoring) - prm.aux_power_w / w_c) * ratios[gear - 1] / (eta_g * eta_fd)
            coasting = f_wheel_static[k] * r >= drag_wheel
        if lines and not braking:
            for g in range(ng):
                w_g = max(omega_in[g], idle_w)
                t_g = input_torque_nm(f_wheel_static[k] * r, ratios[g], eta_g * eta_fd) + prm.aux_power_w / w_g
                up_g[g] = interp1(t_g, shift_t, shift_up)
                down_g[g] = interp1(t_g, shift_t, shift_down)
        new_gear = select_gear_schedule(gear, vk, braking, coasting, omega_in, up_g, down_g, prm.braking_downshift,
                                        prm.coasting_downshift, prm.braking_to, int(prm.lowest_braking_gear),
                                        prm.engine_max_speed, prm.launch_speed)
        if vk >= prm.launch_speed and not braking:
            p_in = f_wheel_static[k] * vk / (eta_g * eta_fd) + prm.aux_power_w
            new_gear = load_limited_gear(gear, new_gear, p_in, omega_in, sg, full_load, prm.engine_max_speed, idle_w, 0.1)
        if new_gear != gear:
            st = prm.shift_time * (0.5 if (hybrid and prm.shift_assist > 0.5 and not pto_out) else 1.0)
            in_gear = vk >= prm.launch_speed  # below the launch speed the box pre-selects 1st with the clutch open
            if in_gear:
                shift_timer = st
                shift_len = st
                # the engine leaves the old gear's speed; at an upshift it falls to the new one in neutral
                # under its own drag (motoring torque plus its loads), injectors shut
                shift_w_from = max(omega_in[gear - 1], idle_w)
                w_to = max(omega_in[new_gear - 1], idle_w)
                drag = -interp1(0.5 * (shift_w_from + w_to), sg, motoring) + prm.aux_power_w / w_to
                shift_fall_s = j_e * (shift_w_from - w_to) / max(drag, 1.0) if w_to < shift_w_from else 0.0
            if new_gear < gear:
                tot[3] += 1.0
                out[12, k] = 1.0
                if engine_on:
                    # the ECU's downshift fuelling (on every downshift, as the test truck's ECU did) and the
                    # fuel to spin the engine up to the new gear's speed, over ramp-down + neutral (0.8 of st)
                    extra = prm.downshift_fuel_kg
                    tot[5] += prm.downshift_fuel_kg
                    if prm.rev_match > 0.5 and in_gear:
                        rm = rev_match_energy_j(j_e, omega_in[gear - 1], omega_in[new_gear - 1]) / (prm.willans * prm.lhv)
                        extra += rm
                        tot[6] += rm
                    extra_left += extra
                    extra_rate = extra_left / max(0.8 * st, h)
        gear = new_gear
        shifting = shift_timer > 1e-9
        launch = vk < prm.launch_speed
        clutch = moving and not launch and not shifting
        i_tot = ratios[gear - 1]
        w_in = omega_in[gear - 1]
        # coupled (or rev-matched to the new gear while shifting): input speed, never below idle
        w_e = max(w_in, idle_w) if moving else idle_w
        # ---- demand: wheel force with the engine inertia when it is coupled, catch-up after interruption
        # (a stopped engine is declutched: no inertia of its own to accelerate)
        f_w = f_wheel_static[k] + (j_e * i_tot * i_tot / (r * r) * accel[k] if clutch and engine_on else 0.0)
        t_wheel = f_w * r
        if pto_out:
            ref_ratio, ref_eta = prm.final_ratio, eta_fd
        else:
            ref_ratio, ref_eta = i_tot, eta_g * eta_fd
        t_ref = input_torque_nm(t_wheel, ref_ratio, ref_eta) if moving else 0.0
        w_ref = vk / r * ref_ratio
        load_w = prm.aux_power_w + prm.logger_power_w * el_factor + (prm.idle_extra_w if not moving else 0.0)
        # braking or coasting in gear is overrun: injectors shut, the engine drags at its motoring torque
        # (its loads carried by the wheels) and the DDPM regenerates only what that drag leaves, as on
        # the truck (the rig); near idle the clutch opens instead and the engine idles
        overrun = moving and t_ref < 0.0
        declutched = clutch and overrun and w_in < DECLUTCH_IDLE_FRACTION * idle_w
        coupled = clutch and not declutched
        drag_ref = 0.0
        if coupled and overrun and engine_on:
            drag_in = interp1(w_e, sg, motoring) - load_w / w_e
            drag_ref = drag_in * (i_tot / prm.final_ratio) / eta_g if pto_out else drag_in
        # ---- split: controller
        w_pm = w_ref * pto_ratio
        dp = max(p - prm.p_lp, 0.0)
        pm_avail = hybrid and moving and w_pm > 1.0 and w_pm <= pm_wmax
        mode, ctrl, mode_timer, req, engine_on = split(law, prm, t_ref, drag_ref, vk, p, ctrl, mode_timer,
                                                       engine_on, moving, clutch, shifting, pm_avail)
        # ---- solve: DDPM
        x, t_pm, q_pm = 0.0, 0.0, 0.0
        q_leak = 0.0
        if hybrid and (leak_idle or mode != 0):
            q_leak = leakage_flow_m3_per_s(dp, coeffs, prm.leakage_scale)
        stepped = False
        t_next, v_next = t_gas, v_gas
        if hybrid and w_pm > 1.0:
            if mode == 0:
                t_pm = -loss_power_w(kind, 0.0, w_pm, 0.0, disp, coeffs, prm.loss_scale) / w_pm
            else:
                p0l, p1l = _pm_affine(kind, w_pm, dp, disp, coeffs, prm.loss_scale)
                q_full = disp * w_pm / (2.0 * math.pi)
                x, t_pm = _pm_solve(req, w_pm, dp, disp, p0l, p1l, 1.0)
                # trim x so that the step ends inside [p_min, p_max]; the trial step is the real one when it fits
                target = p_max if mode == 1 else p_min
                for _ in range(6):
                    q_try = (x * q_full if mode == 1 else -x * q_full) - q_leak
                    t_next, v_next = step_gas(t_gas, v_gas, q_try, h, mass, v_empty, prm.t_wall, prm.tau, prm.tau_exp,
                                              prm.rho_pre)
                    p_try = gas.pressure_pa_scalar(v_next / mass, t_next)
                    over = p_try - target if mode == 1 else target - p_try
                    stepped = True
                    if over <= 0.0 or x <= 0.0:
                        break
                    x_cap = x * max(abs(target - p) / max(abs(p_try - p), 1.0), 0.0) * 0.999
                    if x_cap < 1e-6:
                        x_cap = 0.0
                    x, t_pm = _pm_solve(req, w_pm, dp, disp, p0l, p1l, x_cap)
                    stepped = False
                q_pm = x * q_full
                if mode == 2:
                    tot[1] += dp * q_pm * h
                else:
                    tot[2] += dp * q_pm * h
        t_pm_ref = t_pm * pto_ratio * (pto_eff if t_pm > 0.0 else 1.0 / pto_eff)
        t_rem_ref = t_ref - t_pm_ref if moving else 0.0
        # ---- solve: engine
        if pto_out:
            t_e_in = input_torque_nm(t_rem_ref, ratios[gear - 1] / prm.final_ratio, eta_g) if moving else 0.0
        else:
            t_e_in = t_rem_ref
        t_demand = t_e_in
        if shifting or not moving or declutched:
            if t_e_in > 0.0 and moving and shifting:
                # traction not delivered during the interruption, at wheel level; caught up afterwards
                deficit_j += t_e_in * w_in * h * eta_g * eta_fd
            t_e_in = 0.0
        if launch and t_e_in < 0.0:
            t_e_in = 0.0  # clutch open when braking to a stop
        fuel = 0.0
        e_left = 0.0
        if not engine_on and moving:
            # energy the DDPM can still draw at the port before p_min (trapezoid in p over the oil volume)
            v_at_min = min(mass * gas.specific_volume_scalar(p_min, t_gas), v_empty)
            e_left = max(v_at_min - v_gas, 0.0) * max(0.5 * (p + p_min) - prm.p_lp, 0.0)
        if stop_start_restart(prm, engine_on, moving, t_e_in, t_ref * w_ref / pto_eff, e_left):
            engine_on = True
            tot[4] += 1.0
            fuel += prm.restart_fuel_kg / h
            restart_timer = RESTART_TIME_S
        if restart_timer > 1e-9 and t_e_in > 0.0:
            # cranking: no engine torque yet; what the DDPM leaves is caught up afterwards (at wheel level)
            deficit_j += t_e_in * w_in * h * eta_g * eta_fd
            t_e_in = 0.0
        t_e = 0.0
        fb = 0.0
        miss = 0.0
        if engine_on:
            t_e = t_e_in + load_w / w_e
            if launch and moving and t_e > interp1(w_e, sg, full_load):
                w_e = _launch_slip_speed(t_e, w_e, sg, full_load)  # the clutch slips at a higher speed
            t_mot = interp1(w_e, sg, motoring)
            t_max = interp1(w_e, sg, full_load)
            if coupled and overrun and t_mot < t_e < t_mot + 1e-6:
                t_e = t_mot  # regeneration sized to leave exactly the drag: round-off, not fuel
            if t_e < t_mot:
                if t_e_in < 0.0:
                    fb = (t_mot - t_e) * max(i_tot, 1e-9) / (eta_g * eta_fd) / r if coupled else 0.0
                t_e = t_mot
            if t_e > t_max:
                miss = (t_e - t_max) * i_tot * eta_g * eta_fd / r
                t_e = t_max
            if w_in > prm.engine_max_speed and clutch:
                miss = max(miss, f_w)  # beyond the governor in top gear: the truck cannot go this fast
            if clutch and deficit_j > 0.0 and not shifting and restart_timer <= 1e-9 and t_e < t_max:
                # catch up the traction missed during a shift with the engine's spare torque
                eta = eta_g * eta_fd
                extra = min(t_max - t_e, deficit_j / (w_e * h * eta))
                t_e += extra
                deficit_j -= extra * w_e * h * eta
            if shifting and moving:
                # the engine through the shift (rig's AMT phases): fuel cut while it is pulled down or
                # coasts above idle, fuelled on its loads when holding a speed or idling
                fuel += _shift_fuel(shift_len - shift_timer, h, shift_len, shift_w_from, w_e, shift_fall_s,
                                    load_w, t_demand <= 0.0, idle_w, sg, tg, fg, motoring)
            else:
                fuel += fuel_rate_scalar(w_e, t_e, sg, tg, fg, motoring)
        if (not clutch or declutched or not engine_on) and t_rem_ref < 0.0 and moving:
            fb = -t_rem_ref * ref_ratio / ref_eta / r
        if extra_left > 0.0:
            add = min(extra_rate * h, extra_left)
            extra_left -= add
            fuel += add / h
        tot[0] += fuel * h
        # ---- integrate
        if stepped:
            t_gas, v_gas = t_next, v_next
        else:
            q_in = (q_pm if mode == 1 else -q_pm) - q_leak
            t_gas, v_gas = step_gas(t_gas, v_gas, q_in, h, mass, v_empty, prm.t_wall, prm.tau, prm.tau_exp, prm.rho_pre)
        p = gas.pressure_pa_scalar(v_gas / mass, t_gas)
        shift_timer = max(shift_timer - h, 0.0)
        restart_timer = max(restart_timer - h, 0.0)
        if not moving and deficit_j > 0.0:
            tot[7] += deficit_j
            deficit_j = 0.0
        mode_timer += h
        out[0, k] = gear
        out[1, k] = w_e if engine_on else 0.0
        out[2, k] = t_e
        out[3, k] = 1.0 if engine_on else 0.0
        out[4, k] = 1.0 if clutch else 0.0
        out[5, k] = fuel
        out[6, k] = t_pm
        out[7, k] = w_pm if hybrid else 0.0
        out[8, k] = x if mode == 2 else -x
        out[9, k] = mode
        out[10, k] = fb
        out[11, k] = miss
        out[13, k] = q_pm
        out[14, k] = dp
        out[15, k] = 1.0 if shifting else 0.0
    state[0, n], state[1, n], state[2, n] = p, t_gas, v_gas
    return out, state, tot
