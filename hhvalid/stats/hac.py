"""Least squares with a heteroskedasticity- and autocorrelation-consistent covariance (Newey–West,
Bartlett kernel), summed within contiguous groups (panel HAC: two cycles are never one series), by
statsmodels' ``cov_nw_panel``.

A base-layer module: discovery's signature tests, the coast-down road load and calibration all regress
autocorrelated residuals of logged time series; the truncation lag is at least the residual's own
decorrelation length, which at 10–50 Hz is far longer than the textbook rule assumes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import statsmodels.api as sm
from scipy import stats
from statsmodels.stats.sandwich_covariance import cov_nw_panel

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
    # statsmodels' panel HAC needs each group's samples contiguous; a stable sort keeps time order inside
    order = np.argsort(g, kind="stable")
    ols = sm.OLS(y[order], x[order]).fit()
    beta = np.asarray(ols.params, dtype=float)
    e = y - x @ beta
    if maxlags is None:
        maxlags = newey_west_lags(n, decorrelation_samples(e))
    _, starts = np.unique(g[order], return_index=True)
    bounds = list(zip(starts.tolist(), [*starts[1:].tolist(), n], strict=True))
    # no small-sample factor: the intervals are asymptotic (normal), as the p-values below
    cov = np.asarray(cov_nw_panel(ols, maxlags, bounds, use_correction=False), dtype=float)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = beta / se
    p = 2.0 * stats.norm.sf(np.abs(t))
    return HacFit(beta, se, cov, t, p, n, maxlags, e)
