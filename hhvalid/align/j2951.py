"""SAE J2951 drive-quality indices (ER, DR, EER, ASCR, IWR, RMSSE) and the WLTP speed-trace tolerance.

Definitions follow the public EPA ALPHA/REVS implementation ``REVS_SAEJ2951.m`` (docs/formats.md §4): both
traces resampled to 10 Hz, two passes of a centred 5-point moving average, speeds ≤ 0.03 m/s set to 0,
central-difference acceleration, ``F_eng = max(F0 + F1·v + F2·v² + 1.015·m·a, 0)``. Each trace is masked
by itself (the EPA code masks the target with the driven mask; J2951's text compares each trace with
itself). The WLTP tolerance band (GTR 15 Annex 6) is ±2 km/h around the min/max of the target within ±1 s.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

from hhvalid import units as u
from hhvalid.roadload import road_load_force_n

DT_S = 0.1            # J2951 resampling step [s]
STANDSTILL_M_PER_S = 0.03
INERTIA_FACTOR = 1.015


def _prep(t_s: np.ndarray, v_m_per_s: np.ndarray) -> np.ndarray:
    tt = np.arange(0.0, t_s[-1] - t_s[0] + 1e-9, DT_S)
    v = np.interp(tt, t_s - t_s[0], np.nan_to_num(np.asarray(v_m_per_s, float)))
    for _ in range(2):
        f = uniform_filter1d(v, 5, mode="nearest")
        f[:2] = 0.0
        f[-2:] = 0.0
        v = f
    v[v <= STANDSTILL_M_PER_S] = 0.0
    return v


def _terms(v: np.ndarray, f0_n: float, f1: float, f2: float, mass_kg: float) -> dict[str, float]:
    a = np.zeros_like(v)
    a[1:-1] = (v[2:] - v[:-2]) / (2 * DT_S)
    d = v * DT_S
    d[0] = 0.0
    f_i = INERTIA_FACTOR * mass_kg * a
    # at standstill d = 0, so the road load's standstill rule cannot change CE
    f_eng = np.clip(road_load_force_n(v, f0_n, f1, f2) + f_i, 0, None)
    return {"D": float(d.sum()), "CE": float((f_eng * d).sum()), "ASC": float(np.abs(a).sum() * DT_S),
            "IW": float((np.clip(f_i, 0, None) * d).sum())}


def j2951(t_s: np.ndarray, target_m_per_s: np.ndarray, driven_m_per_s: np.ndarray, *, f0_n: float,
          f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float, mass_kg: float) -> dict[str, float]:
    """The J2951 indices of a driven trace against its target, both sampled at ``t_s`` [s].

    Returns ER_pct, DR_pct, EER_pct, ASCR_pct, IWR_pct [%], RMSSE_kmh [km/h], CE_target_j [J],
    distance_target_m and distance_driven_m [m].
    """
    vt = _prep(t_s, target_m_per_s)
    vd = _prep(t_s, driven_m_per_s)
    T = _terms(vt, f0_n, f1_n_per_m_per_s, f2_n_per_m2_per_s2, mass_kg)
    D = _terms(vd, f0_n, f1_n_per_m_per_s, f2_n_per_m2_per_s2, mass_kg)

    def pct(k: str) -> float:
        return 100.0 * (D[k] - T[k]) / T[k] if T[k] > 0 else float("nan")

    er, dr = pct("CE"), pct("D")
    return {"ER_pct": er, "DR_pct": dr, "EER_pct": 100.0 * (1 - (dr / 100 + 1) / (er / 100 + 1)),
            "ASCR_pct": pct("ASC"), "IWR_pct": pct("IW"),
            "RMSSE_kmh": float(np.sqrt(np.mean((vd - vt) ** 2))) / u.KMH,
            "CE_target_j": T["CE"], "distance_target_m": T["D"], "distance_driven_m": D["D"]}


def trace_tolerance(t_s: np.ndarray, target_m_per_s: np.ndarray, driven_m_per_s: np.ndarray, *,
                    dv_kmh: float = 2.0, dt_s: float = 1.0) -> dict[str, float]:
    """Excursions of the driven trace outside the WLTP band (±``dv_kmh`` around the target within ±``dt_s``)."""
    tt = np.arange(t_s[0], t_s[-1] + 1e-9, DT_S)
    vt = np.interp(tt, t_s, np.nan_to_num(target_m_per_s)) / u.KMH
    vd = np.interp(tt, t_s, np.nan_to_num(driven_m_per_s)) / u.KMH
    w = int(round(2 * dt_s / DT_S)) + 1
    hi = maximum_filter1d(vt, w, mode="nearest") + dv_kmh
    lo = minimum_filter1d(vt, w, mode="nearest") - dv_kmh
    out = (vd > hi) | (vd < lo)
    edges = np.flatnonzero(np.diff(np.r_[0, out.astype(np.int8), 0]))
    dur = (edges[1::2] - edges[::2]) * DT_S
    return {"n_excursions": float(dur.size), "longest_excursion_s": float(dur.max()) if dur.size else 0.0,
            "n_excursions_over_1s": float((dur > 1.0).sum()), "time_outside_s": float(dur.sum())}
