"""Cut a session into :class:`CycleData` (warm-up = index 0), with J2951 indices and quarantine reasons.

A cycle is quarantined (kept, marked, not validated) when its speed trace is outside the tolerance in
:data:`TRACE_TOLERANCE`, when a required signal is missing or flagged over more than
:data:`MAX_FLAGGED_FRACTION` of it, or when the demand-based cut disagrees with the fuel sheet's times by
more than :data:`MAX_SHEET_DISAGREEMENT_S`. Manifest exclusions are carried with their reasons.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from hhvalid.align.j2951 import j2951, trace_tolerance
from hhvalid.align.segment import Segment, driver_lag_s, segments
from hhvalid.contracts import CycleData, SessionData
from hhvalid.signals import REQUIRED, REQUIRED_HYBRID

#: speed-trace tolerance for a cycle to be analysed. WLTP (GTR 15) accepts no excursion of the ±2 km/h,
#: ±1 s band longer than 1 s; rolling-road practice for trucks that cannot always follow the trace is
#: looser, so a cycle is quarantined only when it is clearly not the cycle the model is asked to drive.
TRACE_TOLERANCE = {"max_abs_DR_pct": 2.0, "max_RMSSE_kmh": 3.0, "max_longest_excursion_s": 10.0}
MAX_FLAGGED_FRACTION = 0.05
MAX_SHEET_DISAGREEMENT_S = 5.0
BAD_REASONS = ("gap", "nan", "not_available", "non_monotonic", "out_of_range")


def _flagged_fraction(flags: pd.DataFrame, signal: str) -> float:
    cols = [f"{signal}:{r}" for r in BAD_REASONS if f"{signal}:{r}" in flags]
    if not cols or len(flags) == 0:
        return 0.0
    return float(flags[cols].any(axis=1).mean())


def _quarantine_reason(c_frame: pd.DataFrame, c_flags: pd.DataFrame, idx: dict[str, float],
                       tol: dict[str, float], configuration: str) -> str | None:
    required = REQUIRED + (REQUIRED_HYBRID if configuration == "hybrid" else ())
    missing = [s for s in required if s not in c_frame or not np.isfinite(c_frame[s]).any()]
    if missing:
        return f"required signal(s) not logged: {', '.join(missing)}"
    for s in required:
        f = _flagged_fraction(c_flags, s)
        if f > MAX_FLAGGED_FRACTION:
            return f"{s} flagged (gap/NaN/not available/out of range) over {f:.0%} of the cycle"
    if abs(idx["DR_pct"]) > TRACE_TOLERANCE["max_abs_DR_pct"]:
        return f"distance rating DR {idx['DR_pct']:+.2f} % outside ±{TRACE_TOLERANCE['max_abs_DR_pct']:g} %"
    if idx["RMSSE_kmh"] > TRACE_TOLERANCE["max_RMSSE_kmh"]:
        return f"RMSSE {idx['RMSSE_kmh']:.2f} km/h above {TRACE_TOLERANCE['max_RMSSE_kmh']:g} km/h"
    if tol["longest_excursion_s"] > TRACE_TOLERANCE["max_longest_excursion_s"]:
        return (f"speed outside the ±2 km/h / ±1 s band for {tol['longest_excursion_s']:.1f} s in one excursion "
                f"(limit {TRACE_TOLERANCE['max_longest_excursion_s']:g} s)")
    return None


def cut_session(session: SessionData, *, template_t_s: np.ndarray, template_m_per_s: np.ndarray,
                n_cycles: int, warmup: bool, dyno: Any, window_s: tuple[float, float] | None = None,
                sheet_times: dict[int, tuple[float, float]] | None = None,
                exclusions: dict[int, str] | None = None) -> tuple[list[CycleData], list[str]]:
    """Cut ``session`` into cycles (see module docstring). Returns the cycles and notes."""
    r = session.raster_s
    fr = session.frame
    t = fr.index.to_numpy()
    tmpl_t = np.arange(0.0, template_t_s[-1] + 1e-9, r)
    tmpl = np.interp(tmpl_t, template_t_s, template_m_per_s)
    demand = fr["demand_speed_m_per_s"].to_numpy() if "demand_speed_m_per_s" in fr else None
    sheet_starts = {k: v[0] for k, v in (sheet_times or {}).items()}
    segs, notes = segments(t, demand, tmpl, r, n_cycles, warmup, sheet_starts or None)
    lo, hi = window_s if window_s is not None else (0.0, float(tmpl_t[-1]))
    cycles = []
    for sg in segs:
        cycles.append(_one_cycle(session, sg, lo, hi, tmpl_t, tmpl, dyno, sheet_starts, exclusions or {}))
    found = {c.index for c in cycles}
    for k in range(0 if warmup else 1, n_cycles + 1):
        if k not in found:
            notes.append(f"cycle {k} not found in session {session.session_id}")
    return cycles, notes


def _one_cycle(session: SessionData, sg: Segment, lo: float, hi: float, tmpl_t: np.ndarray, tmpl: np.ndarray,
               dyno: Any, sheet_starts: dict[int, float], exclusions: dict[int, str]) -> CycleData:
    fr, fl, r = session.frame, session.flags, session.raster_s
    t0, t1 = sg.t_start_s + lo, sg.t_start_s + hi
    sel = (fr.index >= t0 - 1e-9) & (fr.index <= t1 + 1e-9)
    c_frame = fr.loc[sel].copy()
    c_flags = fl.loc[sel].copy()
    new_index = pd.Index(np.round((c_frame.index.to_numpy() - t0) / r) * r, name="time_s")
    c_frame.index = new_index
    c_flags.index = new_index
    t = new_index.to_numpy()
    target = np.interp(t + lo, tmpl_t, tmpl)
    demand = c_frame["demand_speed_m_per_s"].to_numpy() if "demand_speed_m_per_s" in c_frame else target
    measured = c_frame["vehicle_speed_m_per_s"].to_numpy() if "vehicle_speed_m_per_s" in c_frame else None
    idx: dict[str, float] = {}
    reason: str | None = None
    lag = float("nan")
    if measured is None or t.size < 10 or t[-1] < 0.9 * (hi - lo):
        reason = "the session ends before the cycle does" if t.size and t[-1] < 0.9 * (hi - lo) else \
            "vehicle speed not logged"
    else:
        idx = j2951(t, demand, measured, f0_n=dyno.f0_n, f1_n_per_m_per_s=dyno.f1_n_per_m_per_s,
                    f2_n_per_m2_per_s2=dyno.f2_n_per_m2_per_s2, mass_kg=dyno.test_mass_kg)
        tol = trace_tolerance(t, demand, measured)
        lag = driver_lag_s(t, demand, measured, r)
        idx.update(tol)
        idx["match"] = sg.match
        reason = _quarantine_reason(c_frame, c_flags, idx, tol, session.configuration)
    if reason is None and sg.index in sheet_starts and np.isfinite(sg.match):
        d = (sg.t_start_s + lo) - sheet_starts[sg.index]
        idx["sheet_start_disagreement_s"] = d
        if abs(d) > MAX_SHEET_DISAGREEMENT_S:
            reason = (f"the demand trace puts the cycle start {d:+.1f} s from the fuel sheet's start time "
                      f"(limit ±{MAX_SHEET_DISAGREEMENT_S:g} s)")
    return CycleData(session_id=session.session_id, configuration=session.configuration, index=sg.index,
                     t_start_logger_s=t0, t_end_logger_s=t1, frame=c_frame, flags=c_flags, j2951=idx,
                     lag_s=lag, quarantined=reason, excluded=exclusions.get(sg.index))


def distance_repeatability(cycles: list[CycleData]) -> dict[str, float]:
    """Spread of the driven distance over the usable cycles: n, mean [m], σ [m], CoV [%] (the paper: 0.3 %)."""
    d = np.array([c.j2951["distance_driven_m"] for c in cycles if c.usable and "distance_driven_m" in c.j2951])
    if d.size < 2:
        return {"n": float(d.size), "mean_m": float(d.mean()) if d.size else float("nan"),
                "sd_m": float("nan"), "cov_pct": float("nan")}
    return {"n": float(d.size), "mean_m": float(d.mean()), "sd_m": float(d.std(ddof=1)),
            "cov_pct": float(100 * d.std(ddof=1) / d.mean())}
