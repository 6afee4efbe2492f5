"""Foam-filled nitrogen accumulator: BWR gas with the thermal time-constant energy equation.

State (T [K], V_gas [m³]) (docs/physics.md §1.5). Pressure follows from the BWR equation of state
(:mod:`hhvalid.model.gas`), so integration needs no root-finding; only the pre-charge (p0, T0) is
inverted once, for the gas mass m = V0,eff / v(p0, T0). The foam's solid fraction reduces the usable
gas volume, V0,eff = V0·(1 − solid fraction) (docs/physics.md §1.6); its thermal effect is represented by a
long time constant τ (the paper's single-τ approach), optionally pressure dependent,
τ(ρ) = τ·(ρ/ρ_precharge)^exponent (docs/physics.md §2.1: τ grows with gas density).

    dT/dt = (T_w − T)/τ − (T/cv)·(∂P/∂T)_v·dv/dt ,   v = V_gas/m ,   dV_gas/dt = −Q_oil,in

Stored energy is the isothermal expansion work from the current state to the empty state (gas back
at V0,eff) at the gas temperature: the work the gas would deliver if discharged slowly. It is a state
function of (p, T), so a charge-sustaining run compares start and end with it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hhvalid.model import gas

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def effective_volume_m3(vehicle) -> float:
    acc = vehicle.accumulator
    return acc.volume_m3 * (1.0 - acc.foam_solid_fraction)


def precharge_state(vehicle) -> tuple[float, float]:
    """(gas mass [kg], pre-charge specific volume [m³/kg]) from (p0, T0) and V0,eff."""
    acc = vehicle.accumulator
    v0 = float(gas.specific_volume(acc.precharge_pa, acc.precharge_temp_k))
    return effective_volume_m3(vehicle) / v0, v0


def pressure_limits_pa(vehicle) -> tuple[float, float]:
    """(p_min, p_max) [Pa] of the controller; p_min = p_min_factor × the pre-charge the controller was
    calibrated for (bladder must not bottom, docs/physics.md §6): ``controller_precharge_pa``, unset for a
    controller set up for the gas's own ``precharge_pa``. A truck that lost nitrogen keeps its thresholds."""
    acc = vehicle.accumulator
    calibrated = acc.precharge_pa if acc.controller_precharge_pa is None else acc.controller_precharge_pa
    return acc.p_min_factor * calibrated, acc.p_max_pa


def gas_volume_m3(vehicle, pressure_pa, gas_temp_k=None) -> np.ndarray:
    """Gas volume [m³] at (p, T), capped at V0,eff (below that pressure the accumulator is empty)."""
    mass, _ = precharge_state(vehicle)
    t = vehicle.accumulator.wall_temp_k if gas_temp_k is None else gas_temp_k
    v = gas.specific_volume(np.asarray(pressure_pa, float), np.asarray(t, float))
    return np.minimum(mass * v, effective_volume_m3(vehicle))


def gas_pressure_pa(vehicle, gas_volume, gas_temp_k) -> np.ndarray:
    mass, _ = precharge_state(vehicle)
    return gas.pressure_pa(np.asarray(gas_volume, float) / mass, np.asarray(gas_temp_k, float))


def stored_energy_j(vehicle, pressure_pa, gas_temp_k=None) -> np.ndarray | float:
    """Energy stored in the gas above the empty state [J]: ∫ P dV, isothermal at the gas temperature,
    from the current gas volume to V0,eff. ``gas_temp_k`` None = the wall temperature (equilibrium)."""
    mass, _ = precharge_state(vehicle)
    v_empty = effective_volume_m3(vehicle)
    t = np.asarray(vehicle.accumulator.wall_temp_k if gas_temp_k is None else gas_temp_k, float)
    p = np.asarray(pressure_pa, float)
    v_now = gas_volume_m3(vehicle, p, t)
    half = 0.5 * (v_empty - v_now)
    mid = 0.5 * (v_empty + v_now)
    nodes = mid[..., None] + half[..., None] * _GL_X
    work = half * np.sum(_GL_W * gas.pressure_pa(nodes / mass, t[..., None]), axis=-1)
    out = np.maximum(work, 0.0)
    return float(out) if out.ndim == 0 else out


@njit(cache=True)
def _dtdv(v: float, t: float) -> float:
    return -t / gas.cv_scalar(v, t) * gas.dpdt_v_scalar(v, t)


@njit(cache=True)
def step_gas(t_k: float, v_gas_m3: float, q_in_m3_per_s: float, dt_s: float, mass_kg: float,
             v_empty_m3: float, t_wall_k: float, tau_s: float, tau_exponent: float,
             rho_precharge: float) -> tuple[float, float]:
    """Advance (T, V_gas) over dt with oil inflow q_in (negative = outflow) (numba).

    Compression/expansion along the real-gas adiabat (midpoint rule in v), then exact exponential
    relaxation to the wall temperature with τ(ρ) (operator splitting, first order in dt).
    """
    v_new_gas = v_gas_m3 - q_in_m3_per_s * dt_s
    if v_new_gas > v_empty_m3:
        v_new_gas = v_empty_m3
    if v_new_gas < 0.02 * v_empty_m3:
        v_new_gas = 0.02 * v_empty_m3
    v0 = v_gas_m3 / mass_kg
    v1 = v_new_gas / mass_kg
    dv = v1 - v0
    if abs(dv) > 1e-4 * v0:
        t_mid = t_k + 0.5 * dv * _dtdv(v0, t_k)
        t1 = t_k + dv * _dtdv(0.5 * (v0 + v1), t_mid)
    elif dv != 0.0:  # leakage-sized steps: Euler, its O(dv²) error is below 1e-8 K
        t1 = t_k + dv * _dtdv(v0, t_k)
    else:
        t1 = t_k
    tau = tau_s
    if tau_exponent != 0.0:
        tau = tau_s * ((1.0 / v1) / rho_precharge) ** tau_exponent
    t2 = t_wall_k + (t1 - t_wall_k) * math.exp(-dt_s / tau)
    return t2, v_new_gas


@njit(cache=True)
def _run_gas(time_s, q_in, t0, vg0, mass, v_empty, t_wall, tau, tau_exp, rho_pre):
    n = time_s.shape[0]
    t_out = np.empty(n)
    v_out = np.empty(n)
    t_out[0], v_out[0] = t0, vg0
    for i in range(n - 1):
        t_out[i + 1], v_out[i + 1] = step_gas(t_out[i], v_out[i], q_in[i], time_s[i + 1] - time_s[i], mass,
                                              v_empty, t_wall, tau, tau_exp, rho_pre)
    return t_out, v_out


def simulate_gas(vehicle, time_s, flow_in_m3_per_s, initial_pressure_pa: float,
                 initial_temp_k: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gas response to an oil inflow history (held over each interval): (pressure_pa, temp_k, volume_m3)."""
    acc = vehicle.accumulator
    mass, v_pre = precharge_state(vehicle)
    t0 = acc.wall_temp_k if initial_temp_k is None else initial_temp_k
    vg0 = float(gas_volume_m3(vehicle, initial_pressure_pa, t0))
    t, vg = _run_gas(np.asarray(time_s, float), np.asarray(flow_in_m3_per_s, float), t0, vg0, mass,
                     effective_volume_m3(vehicle), acc.wall_temp_k, acc.tau_s, acc.tau_pressure_exponent,
                     1.0 / v_pre)
    return gas.pressure_pa(vg / mass, t), t, vg
