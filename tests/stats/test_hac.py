"""Newey–West least squares on synthetic AR(1) series with a known answer, and against statsmodels."""

import numpy as np
import pytest
from scipy import signal

from hhvalid.stats import hac


def _ar1(n, rho, sigma, rng):
    """AR(1) noise, x[i] = ρ·x[i−1] + e[i] with x[0] = e[0], as a recursive filter of white noise."""
    return signal.lfilter([1.0], [1.0, -rho], rng.normal(0.0, sigma, n))


def test_hac_matches_statsmodels_newey_west():
    import statsmodels.api as sm

    rng = np.random.default_rng(4)
    n = 3000
    x = np.column_stack([np.ones(n), _ar1(n, 0.8, 1.0, rng)])
    y = x @ np.array([0.3, -1.2]) + _ar1(n, 0.8, 0.5, rng)
    fit = hac.hac_ols(y, x, maxlags=20)
    ref = sm.OLS(y, x).fit(cov_type="HAC", cov_kwds={"maxlags": 20, "use_correction": False})
    np.testing.assert_allclose(fit.beta, ref.params, rtol=1e-10)
    np.testing.assert_allclose(fit.se, ref.bse, rtol=1e-8)
    assert fit.ci()[1, 0] < -1.2 < fit.ci()[1, 1]


def test_hac_ci_covers_truth_at_nominal_rate():
    # coverage of a 95 % HAC interval under AR(1) errors: 200 replications, expect 0.95 ± 3·SE
    rng = np.random.default_rng(5)
    hits = 0
    for _ in range(200):
        n = 1500
        x = np.column_stack([np.ones(n), _ar1(n, 0.6, 1.0, rng)])
        y = x @ np.array([0.0, 0.5]) + _ar1(n, 0.6, 1.0, rng)
        lo, hi = hac.hac_ols(y, x).ci()[1]
        hits += lo < 0.5 < hi
    assert abs(hits / 200 - 0.95) < 3 * np.sqrt(0.95 * 0.05 / 200)


def test_hac_groups_do_not_cross_cycles():
    rng = np.random.default_rng(6)
    y = rng.normal(size=200)
    x = np.ones((200, 1))
    g = np.repeat([0, 1], 100)
    a = hac.hac_ols(y, x, groups=g, maxlags=5)
    b = hac.hac_ols(y, x, maxlags=5)
    assert a.beta[0] == pytest.approx(b.beta[0])
    assert a.se[0] != pytest.approx(b.se[0], rel=1e-9)
