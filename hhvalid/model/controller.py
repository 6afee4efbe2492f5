"""The hybrid controller: which way the DDPM works, how much torque it is asked for, whether the engine runs.

One interface for every law (numba, called by the core loop once per step, docs/physics.md §6):

    inputs   demand  the torque at the DDPM reference shaft ``t_ref`` [N·m] (> 0 traction), what the
                     engine's overrun drag already covers ``drag_ref`` [N·m], the vehicle speed [m/s]
             state   accumulator pressure p [Pa], the law's own state (its wanted mode ``ctrl`` and the
                     time in it ``mode_timer`` [s]), the engine on/off, moving, clutch closed, shifting
             limits  whether the DDPM can work this step (``pm_avail``: hybrid, moving, within its speed
                     range), p_min/p_max, the PTO torque limit, the law's bands (the record ``prm``)
    outputs  mode (0 idle, 1 regen, 2 motor), the DDPM shaft torque request [N·m] (> 0 motoring,
             within the PTO torque limit), engine on (the stop-start off rule), and the law's new state.

The restart of a stopped engine needs the torque the DDPM actually delivered (the engine's share after
it), so it is the second call of the interface, :func:`stop_start_restart`, made by the solve step.

Laws are chosen by name in the vehicle file (``controller.law``); :data:`CONTROLLERS` maps the names
to the ids the compiled core dispatches on. Sign conventions as the core: torque > 0 motoring.
"""

from __future__ import annotations

from numba import njit

from hhvalid.errors import VehicleError

GREEDY = 0
CONTROLLERS: dict[str, int] = {"greedy": GREEDY}
MODE_IDLE, MODE_REGEN, MODE_MOTOR = 0, 1, 2
# starter-motor restart of a warm diesel to idle: 0.3-0.5 s (docs/physics.md §6 gives its fuel; mid value)
RESTART_TIME_S = 0.4


def law_id(name: str) -> int:
    """The id of the controller law ``name`` (vehicle field ``controller.law``)."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise VehicleError(f"unknown controller law {name!r}", field="controller.law",
                           hint=f"use one of {', '.join(sorted(CONTROLLERS))}") from None


@njit(cache=True)
def greedy_mode(prm, ctrl, mode_timer, req_pm, speed_m_per_s, p, clutch, pm_avail):
    """The greedy law (the paper's, docs/physics.md §6): regenerate whenever braking, motor whenever
    driving, within dead bands and with hysteresis.

    Regen is wanted when the DDPM request ``req_pm`` is below −torque_band, the truck is faster than
    regen_min_speed and p < p_max (to re-enter regen after leaving it, p < p_max − pressure_band); motor
    is wanted when ``req_pm`` > torque_band, the clutch is closed (if ``clutched_motoring``: no motoring
    through an open launch clutch) and p > p_min (to re-enter, p > p_min + pressure_band). A change of
    wanted mode takes effect after min_mode_time in the current one; a change requested earlier goes to
    idle first (dropping to idle is always at once). Returns (ctrl, mode_timer)."""
    want = MODE_IDLE
    band_t, band_p = prm.torque_band, prm.pressure_band
    if pm_avail:
        if req_pm < -band_t and speed_m_per_s > prm.regen_min_speed and p < prm.p_max and (
                ctrl == MODE_REGEN or p < prm.p_max - band_p):
            want = MODE_REGEN
        motor_ok = clutch or prm.clutched_motoring < 0.5
        if req_pm > band_t and motor_ok and p > prm.p_min and (ctrl == MODE_MOTOR or p > prm.p_min + band_p):
            want = MODE_MOTOR
    if want != ctrl:
        if want == MODE_IDLE or mode_timer >= prm.min_mode_time:
            ctrl = want
            mode_timer = 0.0
        elif ctrl != MODE_IDLE:
            ctrl = MODE_IDLE
            mode_timer = 0.0
    return ctrl, mode_timer


@njit(cache=True)
def split(law, prm, t_ref, drag_ref, speed_m_per_s, p, ctrl, mode_timer, engine_on, moving, clutch,
          shifting, pm_avail):
    """The controller step (module docstring). Returns (mode, ctrl, mode_timer, pm_request_nm, engine_on).

    With the PTO on the gearbox input the torque path is open through a shift: the DDPM idles and the law
    keeps its state. The request: motoring asks for the demand (with the engine stopped the DDPM is the
    only source and asks for the PTO's loss too); regeneration absorbs what the engine's overrun drag
    leaves of the braking demand; both within the PTO torque limit."""
    req_pm = t_ref / prm.pto_ratio
    if pm_avail and shifting and not prm.pto_output > 0.5:
        mode = MODE_IDLE
    else:
        if law == GREEDY:
            ctrl, mode_timer = greedy_mode(prm, ctrl, mode_timer, req_pm, speed_m_per_s, p, clutch, pm_avail)
        mode = ctrl
    engine_on = engine_on and not stop_start_off(prm, engine_on, moving, p)
    lim = prm.pto_limit / prm.pto_ratio
    req_mot = req_pm if engine_on else req_pm / prm.pto_eff
    req = req_mot if mode == MODE_MOTOR else min(t_ref - drag_ref, 0.0) * prm.pto_eff / prm.pto_ratio
    req = max(min(req, lim), -lim)
    return mode, ctrl, mode_timer, req, engine_on


@njit(cache=True)
def stop_start_off(prm, engine_on, moving, p):
    """Stop-start: the engine goes off at standstill when the accumulator can launch the truck
    (p > p_min + pressure band, the controller's threshold to start motoring)."""
    if prm.stop_start < 0.5 or not engine_on or moving:
        return False
    return p > prm.p_min + prm.pressure_band


@njit(cache=True)
def stop_start_restart(prm, engine_on, moving, t_e_in, demand_w, e_left_j):
    """Stop-start: a stopped engine restarts when the DDPM cannot meet the demand (the engine's share
    ``t_e_in`` [N·m] exceeds the torque band), or when traction is demanded (``demand_w`` [W] at the DDPM
    port) and the energy left above p_min (``e_left_j``) no longer carries it through a restart."""
    if engine_on:
        return False
    if t_e_in > prm.torque_band:
        return True
    return moving and demand_w > 0.0 and e_left_j <= demand_w * RESTART_TIME_S
