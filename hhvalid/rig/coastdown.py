"""The dyno coast-down of the rig's test plan: the road-load setting checked after the last cycle.

A chassis dyno's road-load setting is verified by a coast-down (SAE J2263; the WLTP dyno-setting check,
UN GTR No. 15 Annex 4): accelerate to a set speed, hold it until steady, shift to neutral and coast
without brake to a low speed, then stop. The rig drives it in the session's tail, after the last
cycle's idle, so the warm-up and the cycles keep their places on the time axis. The demand shown to
the driver stays 0 through it (the speed trace shows cycles only); the coast is found from the logged
signals (current gear 0, clutch switch, brake switch), never from the truth.

Pure functions over arrays, shared by both plants (no plant physics here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhvalid import units as u

#: the set speed the coast starts from [m/s]: the coast covers every speed JE05 midtown drives (≤ 45 km/h)
#: and most of the whole JE05 (≤ 88 km/h)
SET_SPEED_M_PER_S = 80.0 * u.KMH
#: the coast ends at this roller speed [m/s] (J2263 stops timing at 15 km/h; 10 km/h keeps the F0 end)
END_SPEED_M_PER_S = 10.0 * u.KMH
#: the driver's acceleration to the set speed [m/s²] (within a laden light truck's power at 80 km/h)
ACCEL_M_PER_S2 = 0.4
#: the set speed is held this long before neutral [s] (the driver settles, the AMT stops shifting)
HOLD_S = 15.0
#: the coast's time budget is the stated-load estimate × this (road load up to 50 % low still ends)
COAST_MARGIN = 1.5
#: braking to a stop and standing after the coast [s]
STOP_S = 30.0


@dataclass(frozen=True)
class CoastDownTail:
    """The tail appended to a session: time, driver target, feed-forward and the coast request."""

    time_s: np.ndarray               # (m,) continuing the session's time axis
    target_m_per_s: np.ndarray       # (m,) the driver's target speed (0 from the neutral shift on)
    accel_m_per_s2: np.ndarray       # (m,) its feed-forward acceleration
    coast_end_m_per_s: np.ndarray    # (m,) > 0 while the coast-down is requested: its end speed
    t_neutral_s: float               # the shift to neutral


def coast_time_s(mass_eff_kg: float, f0_n: float, f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float,
                 v_from_m_per_s: float = SET_SPEED_M_PER_S, v_to_m_per_s: float = END_SPEED_M_PER_S) -> float:
    """Duration of a coast from ``v_from`` to ``v_to`` under F0 + F1·v + F2·v²: ∫ m_eff / F(v) dv [s]."""
    v = np.linspace(v_to_m_per_s, v_from_m_per_s, 400)
    f = f0_n + f1_n_per_m_per_s * v + f2_n_per_m2_per_s2 * v * v
    return float(np.trapezoid(mass_eff_kg / f, v))


def tail(t_last_s: float, dt: float, coast_s: float, set_speed_m_per_s: float = SET_SPEED_M_PER_S,
         end_speed_m_per_s: float = END_SPEED_M_PER_S) -> CoastDownTail:
    """Acceleration ramp to the set speed, hold, coast budget (``coast_s`` × margin) and stop, from the
    step after ``t_last_s``."""
    ramp_s = set_speed_m_per_s / ACCEL_M_PER_S2
    budget_s = COAST_MARGIN * coast_s
    n = int(round((ramp_s + HOLD_S + budget_s + STOP_S) / dt))
    t = t_last_s + dt * np.arange(1, n + 1)
    tau = t - t[0]
    t_n = ramp_s + HOLD_S
    target = np.where(tau < t_n, np.minimum(ACCEL_M_PER_S2 * tau, set_speed_m_per_s), 0.0)
    accel = np.where(tau < ramp_s, ACCEL_M_PER_S2, 0.0)
    coast = np.where((tau >= t_n) & (tau < t_n + budget_s), end_speed_m_per_s, 0.0)
    return CoastDownTail(t, target, accel, coast, float(t[0] + t_n))


def coast_window(time_s: np.ndarray, speed_m_per_s: np.ndarray, coast_end_m_per_s: np.ndarray
                 ) -> tuple[float, float, float, float]:
    """(start, end [s], speed at start, at end [m/s]) of the coast the plant drove: from the neutral
    shift to the step the roller reached the end speed (truth bookkeeping)."""
    req = np.flatnonzero(coast_end_m_per_s > 0.0)
    if req.size == 0:
        nan = float("nan")
        return nan, nan, nan, nan
    i0 = int(req[0])
    below = np.flatnonzero(speed_m_per_s[req] <= coast_end_m_per_s[req])
    i1 = int(req[below[0]]) if below.size else int(req[-1])
    return float(time_s[i0]), float(time_s[i1]), float(speed_m_per_s[i0]), float(speed_m_per_s[i1])


def truth_entry(window: tuple[float, float, float, float]) -> dict[str, float]:
    """The truth JSON's ``sessions.<id>.coast_down``: logger times and roller speeds at its ends."""
    t0, t1, v0, v1 = window
    return {"t_start_s": t0, "t_end_s": t1, "speed_start_m_per_s": v0, "speed_end_m_per_s": v1,
            "set_speed_m_per_s": SET_SPEED_M_PER_S, "end_speed_m_per_s": END_SPEED_M_PER_S}
