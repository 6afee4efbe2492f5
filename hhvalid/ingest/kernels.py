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
    for i in range(n):
        x = v[i]
        if x != x:
            n_nan += 1
            _mark(t, i, raster_s, f_nan)
        elif x < lo or x > hi:
            n_oor += 1
            _mark(t, i, raster_s, f_oor)
        if check_stale:
            same = i > 0 and x == v[i - 1] and x != 0
            if same and run_start < 0:
                run_start = i - 1
            if run_start >= 0 and (not same or i == n - 1):
                end = i if same else i - 1
                if t[end] - t[run_start] >= stale_s:
                    n_stale += end - run_start + 1
                    for j in (run_start, end):
                        _mark(t, j, raster_s, f_stale)
                    k0 = int(np.ceil(t[run_start] / raster_s))
                    k1 = int(np.floor(t[end] / raster_s))
                    for k in range(max(k0, 0), min(k1, n_grid - 1) + 1):
                        f_stale[k] = True
                run_start = -1
    return f_nan, f_oor, f_stale, n_nan, n_oor, n_stale
