"""Integrate step: the accumulator gas over the interval, the timers, the energy counters, and the
interval's record in the output arrays (the only step that writes results; the limits step keeps
its per-gear scratch in the record).

Output rows (``OUT_NAMES``) are interval values; the state rows (p, T, V_gas) are the state at each
sample, written at the end of the interval for the next sample.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from hhvalid.model import gas
from hhvalid.model.accumulator import step_gas
from hhvalid.model.steps.limits import Shift

OUT_NAMES = ("gear", "engine_speed", "engine_torque", "engine_on", "clutch", "fuel_rate", "pm_torque",
             "pm_speed", "pm_x", "mode", "friction_brake_force", "trace_miss_n", "downshift", "q_pm",
             "dp", "shifting")
# totals: fuel, delivered, absorbed, n_down, restarts, shift_fuel, rev_match_fuel, deficit_lost
TOTAL_NAMES = ("fuel_kg", "delivered_j", "absorbed_j", "n_downshifts", "n_restarts", "downshift_fuel_kg",
               "rev_match_fuel_kg", "deficit_lost_j")


class Carry(NamedTuple):
    """The state the loop carries into the next interval: the accumulator gas (p, T, V_gas), the gear and
    the shift window, the engine (on, cranking time left, traction owed) and the controller (its mode,
    its wanted mode and the time in it), and the time since the DDPM last stroked (an isolation valve
    closes on it)."""

    p: float
    t_gas: float
    v_gas: float
    gear: int
    shift: Shift
    engine_on: bool
    restart_timer_s: float
    deficit_j: float
    mode: int
    ctrl: int
    mode_timer_s: float
    pm_idle_s: float


@njit(cache=True)
def initial_carry(prm, m, p0_pa, t0_k):
    """The state before the first interval: the gas at p0 and T0 (its volume within the shell's), 1st
    gear, the engine on, the DDPM idle and free to change mode at once. Records the state of sample 0."""
    t_gas = t0_k
    v_gas = min(prm.gas_mass * gas.specific_volume_scalar(p0_pa, t0_k), prm.v_empty)
    p = gas.pressure_pa_scalar(v_gas / prm.gas_mass, t_gas)
    record_state(m.state, 0, p, t_gas, v_gas)
    # the DDPM has not stroked before the run: an isolation valve starts closed
    return Carry(p, t_gas, v_gas, 1, Shift(0.0, 0.0, prm.idle_speed, 0.0, 0.0, 0.0), True, 0.0, 0.0, 0, 0, 1e9,
                 1e9)


@njit(cache=True, forceinline=True)
def record_state(state, k, p, t_gas, v_gas):
    """The accumulator state at sample ``k``."""
    state[0, k], state[1, k], state[2, k] = p, t_gas, v_gas


@njit(cache=True, forceinline=True)
def integrate_step(prm, m, k, h, drv, lim, hyd, eng, sh, mode, ctrl, mode_timer, t_gas, v_gas, pm_idle_s):
    """Close interval ``k`` (of ``h`` s): step the gas with the DDPM's flow (or keep its trial step),
    count the energies and fuel, advance the timers, write the outputs. Returns :class:`Carry`."""
    tot = m.tot
    if hyd.stepped:
        t_gas, v_gas = hyd.t_next, hyd.v_next
    else:
        q_in = (hyd.q_pm if mode == 1 else -hyd.q_pm) - hyd.q_leak
        t_gas, v_gas = step_gas(t_gas, v_gas, q_in, h, prm.gas_mass, prm.v_empty, prm.t_wall, prm.tau, prm.tau_exp,
                                prm.rho_pre)
    p = gas.pressure_pa_scalar(v_gas / prm.gas_mass, t_gas)
    deficit_j = eng.deficit_j
    if not drv.moving and deficit_j > 0.0:
        tot[7] += deficit_j  # traction owed at a stop is lost
        deficit_j = 0.0
    tot[0] += eng.fuel * h
    tot[1] += hyd.delivered_j
    tot[2] += hyd.absorbed_j
    if drv.downshift:
        tot[3] += 1.0
    if eng.restarted:
        tot[4] += 1.0
    tot[5] += drv.downshift_fuel_kg
    tot[6] += drv.rev_match_fuel_kg
    _record(prm, m, k, drv, lim, hyd, eng, mode)
    record_state(m.state, k + 1, p, t_gas, v_gas)
    shift = Shift(max(sh.timer_s - h, 0.0), sh.length_s, sh.w_from, sh.fall_s, eng.extra_left_kg,
                  sh.extra_rate_kg_per_s)
    return Carry(p, t_gas, v_gas, drv.gear, shift, eng.on, max(eng.restart_timer_s - h, 0.0), deficit_j, mode, ctrl,
                 mode_timer + h, 0.0 if hyd.x > 0.0 else pm_idle_s + h)


@njit(cache=True, forceinline=True)
def _record(prm, m, k, drv, lim, hyd, eng, mode):
    out = m.out
    out[0, k] = drv.gear
    out[1, k] = eng.w_e if eng.on else 0.0
    out[2, k] = eng.t_e
    out[3, k] = 1.0 if eng.on else 0.0
    out[4, k] = 1.0 if drv.clutch else 0.0
    out[5, k] = eng.fuel
    out[6, k] = hyd.t_pm
    out[7, k] = lim.w_pm if prm.hybrid > 0.5 else 0.0
    out[8, k] = hyd.x if mode == 2 else -hyd.x
    out[9, k] = mode
    out[10, k] = eng.fb
    out[11, k] = eng.miss
    out[12, k] = 1.0 if drv.downshift else 0.0
    out[13, k] = hyd.q_pm
    out[14, k] = lim.dp
    out[15, k] = 1.0 if drv.shifting else 0.0
