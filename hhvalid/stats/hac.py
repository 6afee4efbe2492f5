"""Least squares with a heteroskedasticity- and autocorrelation-consistent covariance (Newey–West,
Bartlett kernel), summed within contiguous groups (panel HAC: two cycles are never one series).

A base-layer module: discovery's signature tests, the coast-down road load and calibration all regress
autocorrelated residuals of logged time series; the truncation lag is at least the residual's own
decorrelation length, which at 10–50 Hz is far longer than the textbook rule assumes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["HacFit", "hac_ols", "newey_west_lags", "decorrelation_samples"]


def newey_west_lags(n: int, decorrelation_samples: float = 0.0) -> int:
    """HAC truncation lag: Newey–West's ⌊4(n/100)^(2/9)⌋, at least the residual's decorrelation length.

    At 10 Hz a fuel residual stays correlated over seconds, far longer than the textbook rule assumes.
    """
    nw = int(np.floor(4.0 * (max(n, 1) / 100.0) ** (2.0 / 9.0)))
    return int(max(nw, np.ceil(decorrelation_samples), 1))


def decorrelation_samples(e: np.ndarray) -> float:
    """Samples until the autocorrelation first drops below 1/e (AR(1): −1/ln ρ₁)."""
    e = e - e.mean()
    v = float(np.dot(e, e))
    if v <= 0 or e.size < 4:
        return 1.0
    rho1 = float(np.dot(e[1:], e[:-1]) / v)
    rho1 = min(max(rho1, 0.0), 0.999)
    return 1.0 if rho1 <= 0.0 else -1.0 / np.log(rho1)


def _xcorr(a: np.ndarray, b: np.ndarray, maxlag: int) -> np.ndarray:
    """``c[l] = Σ_t a[t+l]·b[t]`` for l = 0..maxlag (FFT, zero-padded: no wrap-around)."""
    n = a.size
    m = 1 << int(np.ceil(np.log2(2 * n)))
    c = np.fft.irfft(np.fft.rfft(a, m) * np.conj(np.fft.rfft(b, m)), m)
    return c[:maxlag + 1]


def _bartlett_meat(u: np.ndarray, maxlags: int) -> np.ndarray:
    """Σ_l w_l (Γ_l + Γ_lᵀ) with Bartlett weights w_l = 1 − l/(L+1), Γ_l = Σ_t u_{t+l} u_tᵀ."""
    n, k = u.shape
    L = min(maxlags, n - 1)
    w = 1.0 - np.arange(L + 1) / (maxlags + 1.0)
    w[0] = 0.5  # Γ_0 is counted once: 0.5·(Γ_0 + Γ_0ᵀ)
    meat = np.zeros((k, k))
    for i in range(k):
        for j in range(k):
            meat[i, j] += float(np.dot(w, _xcorr(u[:, i], u[:, j], L)))
    return meat + meat.T


@dataclass(frozen=True)
class HacFit:
    """OLS with a heteroskedasticity- and autocorrelation-consistent (Bartlett/Newey–West) covariance."""

    beta: np.ndarray
    se: np.ndarray
    cov: np.ndarray
    t: np.ndarray
    p: np.ndarray
    n: int
    maxlags: int
    resid: np.ndarray

    def ci(self, level: float = 0.95) -> np.ndarray:
        z = stats.norm.ppf(0.5 + level / 2)
        return np.column_stack([self.beta - z * self.se, self.beta + z * self.se])

    def wald_p(self, idx: Sequence[int] | None = None) -> float:
        """Joint Wald test that the selected coefficients are all zero (χ² with len(idx) dof)."""
        idx = list(range(self.beta.size)) if idx is None else list(idx)
        b = self.beta[idx]
        c = self.cov[np.ix_(idx, idx)]
        try:
            w = float(b @ np.linalg.solve(c, b))
        except np.linalg.LinAlgError:
            return float("nan")
        return float(stats.chi2.sf(w, len(idx)))


def hac_ols(y: np.ndarray, x: np.ndarray, groups: np.ndarray | None = None,
            maxlags: int | None = None) -> HacFit:
    """Least squares of ``y`` on the columns of ``x`` with Newey–West standard errors.

    ``groups`` labels contiguous segments (cycles); autocovariances are summed within a group only,
    so two cycles are never treated as one series (panel HAC). NaN rows are dropped.
    """
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    g = np.zeros(y.size, dtype=int) if groups is None else np.asarray(groups)
    ok = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    y, x, g = y[ok], x[ok], g[ok]
    n, k = x.shape
    if n <= k:
        nan = np.full(k, np.nan)
        return HacFit(nan, nan, np.full((k, k), np.nan), nan, nan, n, 0, np.empty(0))
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    e = y - x @ beta
    if maxlags is None:
        maxlags = newey_west_lags(n, decorrelation_samples(e))
    xtx_inv = np.linalg.pinv(x.T @ x)
    meat = np.zeros((k, k))
    for label in np.unique(g):
        sel = g == label
        meat += _bartlett_meat(x[sel] * e[sel, None], maxlags)
    cov = xtx_inv @ meat @ xtx_inv
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = beta / se
    p = 2.0 * stats.norm.sf(np.abs(t))
    return HacFit(beta, se, cov, t, p, n, maxlags, e)
