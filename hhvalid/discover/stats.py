"""Statistics for discovery: superposed epochs, placebos, HAC regression, Holm, n_eff, VIF.

Everything here is a pure function over numpy arrays. Time series are sampled on a uniform raster
(``dt_s``); several cycles are passed as a list of arrays and are never concatenated across a cycle
boundary (a window, a lag or a shift never reaches from one cycle into the next).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hhvalid.stats.least_squares import effective_n as effective_sample_size

__all__ = [
    "SeaResult",
    "excess_kernel",
    "superposed_epoch",
    "matched_placebo_draws",
    "holm",
    "effective_sample_size",
    "variance_inflation",
    "circular_shift_placebo",
]


@dataclass(frozen=True)
class SeaResult:
    """Superposed-epoch analysis of a residual around events.

    ``excess`` is ``∫₀^T2 R̄ dτ − (T2/T1)∫_{−T1}^0 R̄ dτ`` in [residual unit · s] per event (for a fuel-rate
    residual in kg/s it is kg per event). ``placebo_excess`` holds the same statistic at placebo times,
    ``p_value`` the two-sided share of placebo draws at least as extreme (with the +1 correction).
    """

    lags_s: np.ndarray
    mean: np.ndarray
    n_events: int
    excess: float
    excess_ci: tuple[float, float]
    placebo_excess: np.ndarray
    placebo_band: tuple[np.ndarray, np.ndarray]
    p_value: float


def excess_kernel(residual: np.ndarray, dt_s: float, pre_s: float, post_s: float,
                  lead_s: float = 0.0) -> np.ndarray:
    """Excess ``a(t)`` an event at every sample would have (NaN where the window leaves the array).

    Response window ``[t − lead, t + post]``, baseline window ``[t − lead − pre, t − lead]`` scaled to
    the response window's length. ``lead = 0`` is the textbook excess ``∫₀^T2 r − (T2/T1)∫_{−T1}^0 r``;
    a lead keeps a response that may come slightly *before* the logged event time (the model's own
    event, a logging latency) inside the response window instead of in the baseline.
    Computed with cumulative sums, so evaluating thousands of placebo draws costs one fancy index.
    """
    r = np.asarray(residual, dtype=float)
    n1 = max(int(round(pre_s / dt_s)), 1)
    n2 = max(int(round(post_s / dt_s)), 1)
    nl = max(int(round(lead_s / dt_s)), 0)
    c = np.concatenate([[0.0], np.cumsum(np.nan_to_num(r))])
    bad = np.concatenate([[0], np.cumsum(~np.isfinite(r))])
    out = np.full(r.size, np.nan)
    idx = np.arange(n1 + nl, r.size - n2 + 1)
    if idx.size == 0:
        return out
    post = c[idx + n2] - c[idx - nl]
    pre = c[idx - nl] - c[idx - nl - n1]
    nbad = bad[idx + n2] - bad[idx - nl - n1]
    val = (post - ((n2 + nl) / n1) * pre) * dt_s
    val[nbad > 0] = np.nan
    out[idx] = val
    return out


def _epochs(residuals: Sequence[np.ndarray], events: Sequence[np.ndarray], n1: int, n2: int) -> np.ndarray:
    rows = []
    for r, ev in zip(residuals, events):
        for j in np.asarray(ev, dtype=int):
            if j - n1 >= 0 and j + n2 <= len(r):
                rows.append(np.asarray(r[j - n1:j + n2], dtype=float))
    return np.array(rows) if rows else np.empty((0, n1 + n2))


def superposed_epoch(residuals: Sequence[np.ndarray], events: Sequence[np.ndarray], dt_s: float,
                     pre_s: float, post_s: float, placebo_events: Sequence[np.ndarray] | None = None,
                     n_boot: int = 999, seed: int = 0, lead_s: float = 0.0) -> SeaResult:
    """Superposed-epoch analysis with a bootstrap CI over events and a placebo p-value.

    Parameters
    ----------
    residuals : one residual array per cycle [any unit].
    events : per cycle, sample indices of the events.
    dt_s : raster [s].
    pre_s, post_s : window before and after the event (T1, T2) [s].
    lead_s : the response window starts this long before the event (see :func:`excess_kernel`) [s].
    placebo_events : per cycle, an array (n_draws, n_events_in_cycle) of placebo sample indices
        (see :func:`matched_placebo_draws`); ``None`` skips the placebo (p = NaN).
    """
    n1 = max(int(round((pre_s + lead_s) / dt_s)), 1)
    n2 = max(int(round(post_s / dt_s)), 1)
    ep = _epochs(residuals, events, n1, n2)
    lags = (np.arange(-n1, n2)) * dt_s
    kern = [excess_kernel(r, dt_s, pre_s, post_s, lead_s) for r in residuals]
    a = np.concatenate([k[np.asarray(ev, dtype=int)] for k, ev in zip(kern, events)]) if events else np.empty(0)
    a = a[np.isfinite(a)]
    if a.size == 0:
        nan2 = (np.full(lags.size, np.nan), np.full(lags.size, np.nan))
        return SeaResult(lags, np.full(lags.size, np.nan), 0, float("nan"), (float("nan"),) * 2,
                         np.empty(0), nan2, float("nan"))
    rng = np.random.default_rng(seed)
    boot = a[rng.integers(0, a.size, size=(n_boot, a.size))].mean(axis=1)
    ci = (float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975)))
    mean = np.nanmean(ep, axis=0) if len(ep) else np.full(lags.size, np.nan)
    excess = float(a.mean())
    placebo = np.empty(0)
    band = (np.full(lags.size, np.nan), np.full(lags.size, np.nan))
    p = float("nan")
    if placebo_events is not None:
        draws = [np.asarray(pe, dtype=int) for pe in placebo_events]
        n_draws = max((d.shape[0] for d in draws if d.size), default=0)
        if n_draws:
            vals = np.concatenate([k[d] for k, d in zip(kern, draws) if d.size], axis=1)
            placebo = np.nanmean(vals, axis=1)
            centre = np.nanmean(placebo)
            p = float((1 + np.sum(np.abs(placebo - centre) >= abs(excess - centre))) / (1 + placebo.size))
            band = _placebo_band(residuals, draws, n1, n2)
    return SeaResult(lags, mean, int(a.size), excess, ci, placebo, band, p)


def _placebo_band(residuals: Sequence[np.ndarray], draws: Sequence[np.ndarray], n1: int, n2: int,
                  max_draws: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """2.5–97.5 % band of the placebo mean response, for the report's SEA plot."""
    means = []
    for i in range(min(max_draws, max((d.shape[0] for d in draws if d.size), default=0))):
        ep = _epochs(residuals, [d[i] if d.size else np.empty(0, int) for d in draws], n1, n2)
        if len(ep):
            means.append(np.nanmean(ep, axis=0))
    if not means:
        nan = np.full(n1 + n2, np.nan)
        return nan, nan
    m = np.array(means)
    return np.quantile(m, 0.025, axis=0), np.quantile(m, 0.975, axis=0)


def matched_placebo_draws(event_idx: np.ndarray, strata: np.ndarray, eligible: np.ndarray,
                          n_draws: int, rng: np.random.Generator, min_pool: int = 5) -> np.ndarray:
    """Placebo event times matched on operating condition.

    For each event, draws ``n_draws`` sample indices among the ``eligible`` samples that share its
    stratum label (e.g. speed band × gear); where fewer than ``min_pool`` samples share it, the whole
    eligible pool is used. Returns an int array (n_draws, n_events).
    """
    event_idx = np.asarray(event_idx, dtype=int)
    out = np.empty((n_draws, event_idx.size), dtype=int)
    pool_all = np.flatnonzero(eligible)
    if pool_all.size == 0:
        return np.empty((0, event_idx.size), dtype=int)
    for k, j in enumerate(event_idx):
        pool = np.flatnonzero(eligible & (strata == strata[j]))
        if pool.size < min_pool:
            pool = pool_all
        out[:, k] = pool[rng.integers(0, pool.size, size=n_draws)]
    return out


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm–Bonferroni step-down adjusted p-values (monotone, capped at 1; NaN stays NaN)."""
    p = np.asarray(p_values, dtype=float)
    adj = np.full(p.size, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = ok.size
    if m == 0:
        return adj
    order = ok[np.argsort(p[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    return adj


def variance_inflation(x: np.ndarray) -> np.ndarray:
    """VIF of each column: 1/(1 − R²) of that column regressed on the others (with intercept)."""
    x = np.asarray(x, dtype=float)
    x = x[np.all(np.isfinite(x), axis=1)]
    n, k = x.shape
    out = np.full(k, np.nan)
    if k == 1:
        return np.ones(1)
    for j in range(k):
        yj = x[:, j]
        others = np.column_stack([np.ones(n), np.delete(x, j, axis=1)])
        b, *_ = np.linalg.lstsq(others, yj, rcond=None)
        ss_res = float(np.sum((yj - others @ b) ** 2))
        ss_tot = float(np.sum((yj - yj.mean()) ** 2))
        r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
        out[j] = np.inf if r2 >= 1.0 else 1.0 / (1.0 - r2)
    return out


def circular_shift_placebo(ys: Sequence[np.ndarray], xs: Sequence[np.ndarray], n_draws: int,
                           min_shift: int, rng: np.random.Generator,
                           masks: Sequence[np.ndarray] | None = None) -> tuple[float, np.ndarray]:
    """t-statistic of ``y ~ x`` (through the origin) and its distribution under circular shifts.

    Each cycle's regressor (and its mask) is rotated by an independent random shift of at least
    ``min_shift`` samples, which keeps each series' autocorrelation but breaks their alignment: the
    placebo for continuous mechanisms. Returns (observed t, placebo t array). All shifts of a cycle
    are evaluated at once by FFT circular correlation.
    """
    ms = [np.ones(len(y), bool) for y in ys] if masks is None else [np.asarray(m, bool) for m in masks]
    parts = []
    for y, x, m in zip(ys, xs, ms):
        y = np.asarray(y, float)
        ok = np.isfinite(y)
        y0 = np.where(ok, y, 0.0)
        x0 = np.where(m & np.isfinite(x), np.asarray(x, float), 0.0)
        mk = (m & np.isfinite(x)).astype(float)
        n = y0.size
        fy, fy2, fok = np.fft.rfft(y0), np.fft.rfft(y0**2), np.fft.rfft(ok.astype(float))
        # rotating x by s: Σ_t x[t−s]·y[t] = circular correlation at lag s
        cxy = np.fft.irfft(fy * np.conj(np.fft.rfft(x0)), n)
        cmy2 = np.fft.irfft(fy2 * np.conj(np.fft.rfft(mk)), n)
        cmn = np.fft.irfft(fok * np.conj(np.fft.rfft(mk)), n)
        cxx = np.fft.irfft(fok * np.conj(np.fft.rfft(x0**2)), n)
        parts.append((n, cxy, cmy2, np.rint(cmn), cxx))

    def tstat(shifts: list[np.ndarray]) -> np.ndarray:
        sxy = sum(p[1][s] for p, s in zip(parts, shifts))
        sy2 = sum(p[2][s] for p, s in zip(parts, shifts))
        nn = sum(p[3][s] for p, s in zip(parts, shifts))
        sxx = sum(p[4][s] for p, s in zip(parts, shifts))
        with np.errstate(divide="ignore", invalid="ignore"):
            b = np.where(sxx > 0, sxy / sxx, 0.0)
            sig2 = (sy2 - 2 * b * sxy + b * b * sxx) / np.maximum(nn - 1, 1)
            t = np.where((sxx > 0) & (sig2 > 0), b / np.sqrt(sig2 / sxx), 0.0)
        return np.asarray(t, float)

    t_obs = float(tstat([np.zeros(1, int) for _ in parts])[0])
    shifts = []
    for n, *_ in parts:
        hi = n - min_shift
        shifts.append(rng.integers(min_shift, hi + 1, size=n_draws) if hi > min_shift
                      else np.full(n_draws, n // 2))
    return t_obs, tstat(shifts)
