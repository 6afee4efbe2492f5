"""Solve step, DDPM: the displacement that meets the controller's shaft-torque request within the
accumulator's pressure limits, the shaft torque and flow it gives, and the leakage.

Both loss models are affine in the displacement fraction x, so x follows from the request in closed
form; when the trial step of the gas would end beyond p_max (regen) or below p_min (motoring), x is
trimmed and the step retried (the trial step is the real one when it fits, and the integrate step keeps
it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit

from hhvalid.model import gas
from hhvalid.model.accumulator import step_gas
from hhvalid.model.ddpm import C_LEAK_WHEN_IDLE, leakage_flow_m3_per_s, loss_power_w

TRIM_ITERATIONS = 6


class Hydraulics(NamedTuple):
    """The DDPM's interval: displacement fraction (≥ 0), shaft torque [N·m] (> 0 motoring), pumped flow
    and leakage [m³/s], the torque it puts on the reference shaft [N·m], the energy it delivered from
    and absorbed into the accumulator [J], and the gas state after a kept trial step."""

    x: float
    t_pm: float
    q_pm: float
    q_leak: float
    t_pm_ref: float
    delivered_j: float
    absorbed_j: float
    stepped: bool
    t_next: float
    v_next: float


@njit(cache=True)
def pm_affine(kind, w, dp, disp, coeffs, loss_scale):
    """Loss power as P0 + x·P1 at (ω, Δp) (both loss models are affine in x)."""
    p0 = loss_power_w(kind, 0.0, w, dp, disp, coeffs, loss_scale)
    p1 = loss_power_w(kind, 1.0, w, dp, disp, coeffs, loss_scale) - p0
    return p0, p1


@njit(cache=True)
def pm_solve(req_shaft_nm, w, dp, disp, p0, p1, x_cap):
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


@njit(cache=True, forceinline=True)
def ddpm_step(prm, m, h, mode, req, lim, p, t_gas, v_gas, idle_s):
    """The DDPM in ``mode`` (0 idle, 1 regen, 2 motor) asked for ``req`` [N·m] at its shaft, with the
    accumulator at (p, T, V_gas) at the start of the interval of ``h`` s, ``idle_s`` after its last stroke.

    Leakage flows while the unit strokes and, at x = 0, where its kind leaks when idle; with an isolation
    valve (``prm.iso_delay`` ≥ 0) while it strokes and until it has not stroked for the close delay."""
    coeffs = m.coeffs
    hybrid, kind, disp = prm.hybrid > 0.5, int(prm.kind), prm.displacement
    mass, v_empty = prm.gas_mass, prm.v_empty
    w_pm, dp = lim.w_pm, lim.dp
    x, t_pm, q_pm = 0.0, 0.0, 0.0
    q_leak = 0.0
    if prm.iso_delay < 0.0:
        leaks = coeffs[C_LEAK_WHEN_IDLE] > 0.5 or mode != 0
    else:  # the valve opens on a stroke and closes after the close delay without one
        leaks = mode != 0 or idle_s < prm.iso_delay
    if hybrid and leaks:
        q_leak = leakage_flow_m3_per_s(dp, coeffs, prm.leakage_scale)
    stepped = False
    t_next, v_next = t_gas, v_gas
    delivered, absorbed = 0.0, 0.0
    if hybrid and w_pm > 1.0:
        if mode == 0:
            t_pm = -loss_power_w(kind, 0.0, w_pm, 0.0, disp, coeffs, prm.loss_scale) / w_pm
        else:
            p0l, p1l = pm_affine(kind, w_pm, dp, disp, coeffs, prm.loss_scale)
            q_full = disp * w_pm / (2.0 * math.pi)
            x, t_pm = pm_solve(req, w_pm, dp, disp, p0l, p1l, 1.0)
            # trim x so that the step ends inside [p_min, p_max]; the trial step is the real one when it fits
            target = prm.p_max if mode == 1 else prm.p_min
            for _ in range(TRIM_ITERATIONS):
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
                x, t_pm = pm_solve(req, w_pm, dp, disp, p0l, p1l, x_cap)
                stepped = False
            q_pm = x * q_full
            if mode == 2:
                delivered = dp * q_pm * h
            else:
                absorbed = dp * q_pm * h
    pto_eff = prm.pto_eff
    t_pm_ref = t_pm * prm.pto_ratio * (pto_eff if t_pm > 0.0 else 1.0 / pto_eff)
    return Hydraulics(x, t_pm, q_pm, q_leak, t_pm_ref, delivered, absorbed, stepped, t_next, v_next)
