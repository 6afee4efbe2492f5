"""CAN clock vs logger clock: cross-correlation of one signal present in both, sub-sample, with uncertainty.

Both traces are put on a fine common grid, high-passed (the slope of a lightly smoothed trace, so the
correlation peak is narrow), and cross-correlated by FFT within ``±max_lag_s``. The peak is refined by a
parabola through its three neighbours (sub-sample). The uncertainty is the spread of the same estimate on
``n_blocks`` consecutive blocks of the session, divided by √n (blocks are far longer than the signal's
correlation time, so they are close to independent).
Convention (hhvalid.contracts.ClockOffset): ``t_logger = t_can + offset_s``.
"""

from __future__ import annotations

import numpy as np

from hhvalid.contracts import ClockOffset
from hhvalid.stats.xcorr import highpass, xcorr_peak

MIN_OVERLAP_S = 60.0


def _finite_interp(t_grid: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x) & np.isfinite(t)
    if ok.sum() < 2:
        return np.full(t_grid.size, np.nan)
    order = np.argsort(t[ok], kind="stable")
    return np.interp(t_grid, t[ok][order], x[ok][order])


def estimate_clock_offset(t_logger_s: np.ndarray, x_logger: np.ndarray, t_can_s: np.ndarray,
                          x_can: np.ndarray, *, max_lag_s: float = 20.0, step_s: float = 0.02,
                          n_blocks: int = 8, method: str = "xcorr") -> ClockOffset | None:
    """Offset that maps CAN time onto logger time, or None when the traces do not overlap enough.

    ``t_can_s`` must already be on the logger's time axis up to the unknown offset (i.e. CAN epoch time
    minus the logger's start epoch).
    """
    lo = max(np.nanmin(t_logger_s), np.nanmin(t_can_s))
    hi = min(np.nanmax(t_logger_s), np.nanmax(t_can_s))
    if not np.isfinite(lo) or hi - lo < MIN_OVERLAP_S:
        return None
    tg = np.arange(lo, hi, step_s)
    a = _finite_interp(tg, t_logger_s, x_logger)
    b = _finite_interp(tg, t_can_s, x_can)
    if not (np.isfinite(a).all() and np.isfinite(b).all()) or a.std() == 0 or b.std() == 0:
        return None
    smooth = int(round(0.2 / step_s))
    ha, hb = highpass(a, smooth), highpass(b, smooth)
    max_lag = int(round(max_lag_s / step_s))
    lag, ratio = xcorr_peak(ha, hb, max_lag)
    # per-block estimates around the global peak give the uncertainty
    block = tg.size // n_blocks
    local = int(round(2.0 / step_s))
    shift = int(round(lag))
    est = []
    for i in range(n_blocks):
        s0, s1 = max(i * block, -shift), min((i + 1) * block, tg.size - shift)
        if s1 - s0 < 10 * local:
            continue
        a_i, b_i = ha[s0:s1], hb[s0 + shift: s1 + shift]
        if a_i.std() == 0 or b_i.std() == 0:
            continue
        li, _ = xcorr_peak(a_i - a_i.mean(), b_i - b_i.mean(), local)
        if abs(li) < local:
            est.append(shift + li)
    u_s = float("nan")
    if len(est) >= 3:
        # floor: the resolution of a parabolic peak on quantised data, ~1 % of a grid step
        u_s = max(float(np.std(est, ddof=1) / np.sqrt(len(est))) * step_s, 0.01 * step_s)
    return ClockOffset(offset_s=float(-lag * step_s) + 0.0, u_s=u_s, method=method, peak_ratio=ratio)
