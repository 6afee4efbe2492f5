"""Split a session into warm-up + cycles against the demand trace, and lag-align measured to demand.

A session is one warm-up followed by back-to-back drives of the same cycle. The logged demand is matched
against the cycle's speed trace by normalised cross-correlation; the ``n`` best non-overlapping matches
are the cycles (in time order: the first is the warm-up when the session has one). Where the demand is not
logged, the fuel sheet's start times are used instead (and said so).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve

from hhvalid.stats.xcorr import highpass, xcorr_peak

#: a demand trace matching the cycle template worse than this is not a cycle
MIN_MATCH = 0.8
#: the driver's lag behind the demand is searched within ±this [s]
MAX_DRIVER_LAG_S = 5.0


@dataclass(frozen=True)
class Segment:
    index: int            # 0 = warm-up
    t_start_s: float      # logger time of the cycle's t = 0
    match: float          # normalised correlation with the template (nan when taken from the fuel sheet)
    method: str


def _normalised_xcorr(x: np.ndarray, tmpl: np.ndarray) -> np.ndarray:
    """Pearson correlation of ``tmpl`` with every window of ``x`` of the same length ("valid" lags)."""
    m = tmpl.size
    t0 = tmpl - tmpl.mean()
    num = fftconvolve(x, t0[::-1], mode="valid")
    c1 = np.r_[0.0, np.cumsum(x)]
    c2 = np.r_[0.0, np.cumsum(x * x)]
    s1 = c1[m:] - c1[:-m]
    s2 = c2[m:] - c2[:-m]
    var = np.maximum(s2 - s1 * s1 / m, 1e-12)
    return num / (np.sqrt(var) * np.linalg.norm(t0))


def find_cycles(t_s: np.ndarray, demand_m_per_s: np.ndarray, template_m_per_s: np.ndarray, raster_s: float,
                n_expected: int) -> list[tuple[float, float]]:
    """(start time [s], match) of up to ``n_expected`` non-overlapping matches, in time order."""
    x = np.nan_to_num(np.asarray(demand_m_per_s, float))
    m = template_m_per_s.size
    if x.size < m:
        return []
    r = _normalised_xcorr(x, np.asarray(template_m_per_s, float))
    found: list[tuple[float, float]] = []
    taken = np.zeros(r.size, dtype=bool)
    for _ in range(n_expected):
        cand = np.where(taken, -np.inf, r)
        k = int(np.argmax(cand))
        if not np.isfinite(cand[k]) or cand[k] < MIN_MATCH:
            break
        found.append((float(t_s[0] + k * raster_s), float(r[k])))
        taken[max(0, k - int(0.9 * m)): k + int(0.9 * m) + 1] = True
    return sorted(found)


def segments(t_s: np.ndarray, demand_m_per_s: np.ndarray | None, template_m_per_s: np.ndarray,
             raster_s: float, n_cycles: int, warmup: bool,
             sheet_starts_s: dict[int, float] | None = None) -> tuple[list[Segment], list[str]]:
    """Segments indexed 0 (warm-up) … n, and notes on anything that did not match."""
    first = 0 if warmup else 1
    want = n_cycles + (1 if warmup else 0)
    notes: list[str] = []
    if demand_m_per_s is not None and np.isfinite(demand_m_per_s).any():
        hits = find_cycles(t_s, demand_m_per_s, template_m_per_s, raster_s, want)
        if len(hits) < want:
            notes.append(f"found {len(hits)} of {want} cycles in the demand trace")
        if len(hits) == want or not sheet_starts_s:
            return [Segment(first + i, t, mt, "demand") for i, (t, mt) in enumerate(hits)], notes
        # partial match: place each hit at the fuel-sheet cycle nearest to it
        out = []
        for t, mt in hits:
            idx = min(sheet_starts_s, key=lambda k: abs(sheet_starts_s[k] - t))
            out.append(Segment(idx, t, mt, "demand"))
        return sorted(out, key=lambda s: s.index), notes
    if sheet_starts_s:
        notes.append("demand speed not logged: cycles cut at the fuel sheet's start times")
        return [Segment(i, t, float("nan"), "fuel sheet") for i, t in sorted(sheet_starts_s.items())], notes
    notes.append("neither a demand trace nor fuel-sheet times: the session cannot be segmented")
    return [], notes


def driver_lag_s(t_s: np.ndarray, demand_m_per_s: np.ndarray, measured_m_per_s: np.ndarray,
                 raster_s: float) -> float:
    """How far the measured speed lags the demand [s] (positive = behind), sub-sample by parabola."""
    a = np.nan_to_num(np.asarray(demand_m_per_s, float))
    b = np.nan_to_num(np.asarray(measured_m_per_s, float))
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    # correlate accelerations (smoothed over ~0.5 s): a sharp peak, unlike the broad one of the speeds
    n = max(int(round(0.5 / raster_s)), 1)
    lag, _ = xcorr_peak(highpass(a, n), highpass(b, n), int(round(MAX_DRIVER_LAG_S / raster_s)))
    return float(lag * raster_s)
