"""One-pass quality flags for long, time-ordered channels (numba): NaN, out-of-range and stale samples
counted and carried straight onto the raster, without building ten full-length numpy masks.

Same rules as :mod:`hhvalid.ingest.flags` + :func:`hhvalid.ingest.flags.raster_flags`: a raster point
is flagged when a flagged raw sample lies within half a raster step of it, or when it lies between the
flagged sample's neighbours (the samples it is interpolated from). Used only when time is strictly
increasing; otherwise the numpy path handles the broken time axis. Compiled without the GIL, so the
channels of one file are flagged on both cores.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _mark(t, i, raster_s, out):  # pragma: no cover - compiled
    n_grid = out.size
    lo_t = t[i - 1] if i > 0 else t[i] - raster_s / 2
    hi_t = t[i + 1] if i + 1 < t.size else t[i] + raster_s / 2
    lo_t = min(lo_t, t[i] - raster_s / 2)
    hi_t = max(hi_t, t[i] + raster_s / 2)
    k0 = int(np.ceil(lo_t / raster_s - 1e-9))
    k1 = int(np.floor(hi_t / raster_s + 1e-9))
    for k in range(max(k0, 0), min(k1, n_grid - 1) + 1):
        out[k] = True


@njit(cache=True, nogil=True)
def _close_run(t, start, end, stale_s, raster_s, out):  # pragma: no cover - compiled
    """Mark a run of repeated values as stale when it lasts at least ``stale_s``; its sample count or 0."""
    if t[end] - t[start] < stale_s:
        return 0
    _mark(t, start, raster_s, out)
    _mark(t, end, raster_s, out)
    k0 = int(np.ceil(t[start] / raster_s))
    k1 = int(np.floor(t[end] / raster_s))
    for k in range(max(k0, 0), min(k1, out.size - 1) + 1):
        out[k] = True
    return end - start + 1


@njit(cache=True, nogil=True)
def channel_flags(t, v, lo, hi, stale_s, raster_s, n_grid, check_stale):  # pragma: no cover - compiled
    """(nan, out_of_range, stale) raster masks and their raw-sample counts."""
    f_nan = np.zeros(n_grid, dtype=np.bool_)
    f_oor = np.zeros(n_grid, dtype=np.bool_)
    f_stale = np.zeros(n_grid, dtype=np.bool_)
    n_nan = 0
    n_oor = 0
    n_stale = 0
    run_start = -1
    n = t.size
    prev = v[0] if n else 0
    for i in range(n):
        x = v[i]
        if not (x >= lo and x <= hi):   # the rare path: NaN fails both comparisons
            if x != x:
                n_nan += 1
                _mark(t, i, raster_s, f_nan)
            else:
                n_oor += 1
                _mark(t, i, raster_s, f_oor)
        if check_stale:
            same = i > 0 and x == prev and x != 0
            if same:
                if run_start < 0:
                    run_start = i - 1
            elif run_start >= 0:
                n_stale += _close_run(t, run_start, i - 1, stale_s, raster_s, f_stale)
                run_start = -1
        prev = x
    if check_stale and run_start >= 0:
        n_stale += _close_run(t, run_start, n - 1, stale_s, raster_s, f_stale)
    return f_nan, f_oor, f_stale, n_nan, n_oor, n_stale
