"""Quality flags as boolean masks with reasons; they mark samples, they never drop or edit them.

Each function takes raw samples on their own timebase and returns a mask of the same length
(pvanalytics style). :func:`raster_flags` carries raw-sample masks onto the resampling raster: a raster
point is flagged when a flagged raw sample lies within half a raster step of it, or when one of the two
raw samples it is interpolated (or held) from is flagged.
"""

from __future__ import annotations

import numpy as np

#: the reasons a flag column can carry (``"<signal>:<reason>"``, hhvalid.contracts)
REASONS = ("gap", "duplicate_time", "non_monotonic", "nan", "stale", "out_of_range", "not_available",
           "never_available")
#: what each reason means, for notes and reports
REASON_TEXT = {
    "gap": "time gap", "duplicate_time": "duplicate timestamp", "non_monotonic": "time goes backwards",
    "nan": "NaN sample", "stale": "value frozen", "out_of_range": "outside the plausible range",
    "not_available": "J1939 not available (error or not-available code)",
    # the signal is left out of the session: a state that is never sent is absent, not 0
    "never_available": "J1939 not available on every sample",
}

#: a value repeated exactly for this long is "stale" (a frozen sensor; noisy analogue signals never repeat)
STALE_S = 10.0
#: a time step longer than this many nominal steps (and longer than the raster) is a gap
GAP_FACTOR = 3.0


def duplicate_time(t_s: np.ndarray) -> np.ndarray:
    """True where a timestamp equals the previous one."""
    out = np.zeros(t_s.size, dtype=bool)
    if t_s.size > 1:
        out[1:] = t_s[1:] == t_s[:-1]
    return out


def non_monotonic(t_s: np.ndarray) -> np.ndarray:
    """True where time goes backwards (below the running maximum of earlier samples)."""
    out = np.zeros(t_s.size, dtype=bool)
    if t_s.size > 1:
        out[1:] = t_s[1:] < np.maximum.accumulate(t_s)[:-1]
    return out


def nominal_step_s(t_s: np.ndarray) -> float:
    """Median positive time step (the channel's nominal sample period)."""
    if t_s.size < 2:
        return float("nan")
    d = np.diff(t_s)
    d = d[d > 0]
    return float(np.median(d)) if d.size else float("nan")


def gap_after(t_s: np.ndarray, min_gap_s: float) -> np.ndarray:
    """True on the sample *before* a forward time step longer than ``min_gap_s`` (a time jump)."""
    out = np.zeros(t_s.size, dtype=bool)
    if t_s.size > 1:
        out[:-1] = np.diff(t_s) > min_gap_s
    return out


def stale(values: np.ndarray, t_s: np.ndarray, min_duration_s: float = STALE_S) -> np.ndarray:
    """True on runs of exactly repeated non-zero values lasting at least ``min_duration_s``.

    Zero is excluded because a standing roller or a closed valve legitimately reads exactly 0.
    """
    n = values.size
    out = np.zeros(n, dtype=bool)
    if n < 2:
        return out
    same = np.zeros(n, dtype=bool)
    same[1:] = (values[1:] == values[:-1]) & (values[1:] != 0)
    # runs of 'same'; each run also covers the sample before it
    edges = np.flatnonzero(np.diff(np.r_[0, same.astype(np.int8), 0]))
    first, end = edges[::2] - 1, edges[1::2]
    long_ = (t_s[end - 1] - t_s[first]) >= min_duration_s
    if long_.any():
        mark = np.zeros(n + 1, dtype=np.int64)
        np.add.at(mark, first[long_], 1)
        np.add.at(mark, end[long_], -1)
        out = np.cumsum(mark[:n]) > 0
    return out


def out_of_range(values_si: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """True where a finite SI value is outside the signal's plausibility range."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(values_si) & ((values_si < lo) | (values_si > hi))


def raster_flags(t_raw: np.ndarray, mask: np.ndarray, t_grid: np.ndarray, raster_s: float) -> np.ndarray:
    """Carry a raw-sample mask onto the raster (see module docstring). ``t_raw`` must be increasing."""
    if not mask.any():
        return np.zeros(t_grid.size, dtype=bool)
    c = np.r_[0, np.cumsum(mask, dtype=np.int64)]
    lo = np.searchsorted(t_raw, t_grid - raster_s / 2, "left")
    hi = np.searchsorted(t_raw, t_grid + raster_s / 2, "right")
    hit = (c[hi] - c[lo]) > 0
    right = np.clip(np.searchsorted(t_raw, t_grid, "right"), 1, t_raw.size - 1) if t_raw.size > 1 else None
    if right is not None:
        hit |= mask[right - 1] | mask[right]
    return hit


def gap_on_raster(t_raw: np.ndarray, t_grid: np.ndarray, min_gap_s: float,
                  right: np.ndarray | None = None) -> np.ndarray:
    """Raster points inside a raw gap longer than ``min_gap_s`` or outside the raw coverage
    (``right``: ``searchsorted(t_raw, t_grid, "right")`` when already known)."""
    if t_raw.size == 0:
        return np.ones(t_grid.size, dtype=bool)
    out = (t_grid < t_raw[0] - min_gap_s / 2) | (t_grid > t_raw[-1] + min_gap_s / 2)
    if t_raw.size > 1:
        right = np.clip(np.searchsorted(t_raw, t_grid, "right") if right is None else right, 1, t_raw.size - 1)
        inside = (t_grid > t_raw[right - 1]) & (t_grid < t_raw[right])
        out |= inside & ((t_raw[right] - t_raw[right - 1]) > min_gap_s)
    return out


def never_available(not_available: np.ndarray) -> bool:
    """True when every raw sample of a channel carries the J1939 not-available (or MDF invalid) mark:
    the signal was never sent, so it is left out of the session (absent), not read as 0."""
    return bool(not_available.size) and bool(np.all(not_available))


def runs(mask: np.ndarray) -> int:
    """Number of contiguous True runs (how many separate events a flag marks)."""
    if mask.size == 0:
        return 0
    return int(np.count_nonzero(np.diff(np.r_[0, mask.astype(np.int8)]) == 1))
