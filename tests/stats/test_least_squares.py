"""The bounded least-squares core on toy models with known parameters (round trips and CI coverage)."""

import numpy as np
import pytest

from hhvalid.errors import HhvalidError
from hhvalid.stats.least_squares import ParamSpec, effective_n, solve


def _exp_decay(theta, t):
    return theta["amp"] * np.exp(-t / theta["tau_s"])


def test_round_trip_recovers_known_parameters_within_ci():
    t = np.linspace(0, 300, 60)
    truth = {"amp": 2.0, "tau_s": 80.0}
    rng = np.random.default_rng(3)
    sigma = 0.02
    y = _exp_decay(truth, t) + rng.normal(0, sigma, t.size)
    specs = [ParamSpec.auto("amp", 0.5, 5.0), ParamSpec.auto("tau_s", 5.0, 2000.0)]
    assert specs[1].log and not specs[0].log
    fit = solve(lambda th: (_exp_decay(th, t) - y) / sigma, specs, diff_step=1e-4, max_nfev=200)
    for k, v in truth.items():
        lo, hi = fit.ci[k]
        assert lo < v < hi, (k, fit.ci[k])
    # residuals were divided by the true sigma, so s² ≈ 1 (chi-square with 58 dof: 95 % in [0.67, 1.37])
    assert 0.6 < fit.s2 < 1.4
    assert fit.ci["tau_s"][0] > 0


def test_ci_coverage_is_near_nominal():
    # 95 % intervals on a linear-in-parameters model must cover the truth in ~95 % of noise draws;
    # with 200 draws the binomial 99 % band is [0.90, 0.99].
    x = np.linspace(0, 1, 12)
    specs = [ParamSpec("a", -5, 5), ParamSpec("b", -5, 5)]
    rng = np.random.default_rng(11)
    hits = 0
    n = 200
    for _ in range(n):
        y = 1.0 + 2.0 * x + rng.normal(0, 0.3, x.size)
        # unknown sigma: residuals in data units, s² estimated from the fit
        fit = solve(lambda th, y=y: th["a"] + th["b"] * x - y, specs, diff_step=1e-3)
        hits += fit.ci["a"][0] < 1.0 < fit.ci["a"][1]
    assert 0.90 <= hits / n <= 0.99


def test_flat_direction_is_reported_not_identifiable():
    x = np.linspace(0, 1, 10)
    specs = [ParamSpec("a", 0, 2), ParamSpec("b", 0, 2)]
    # only a + b enters the model: a and b are not separable
    fit = solve(lambda th: (th["a"] + th["b"]) * x - 1.5 * x, specs)
    assert not all(fit.identifiable.values())


def test_bad_bounds_name_the_parameter():
    with pytest.raises(HhvalidError, match="road_load.f0_scale"):
        ParamSpec("road_load.f0_scale", 1.2, 0.8)


def test_effective_n_of_white_and_correlated_noise():
    rng = np.random.default_rng(0)
    white = rng.normal(size=5000)
    assert effective_n(white) == pytest.approx(5000, rel=0.1)
    # AR(1) with rho = 0.9: n_eff = n (1-0.9)/(1+0.9) ≈ 0.0526 n
    ar = np.zeros(5000)
    for i in range(1, ar.size):
        ar[i] = 0.9 * ar[i - 1] + white[i]
    assert effective_n(ar) == pytest.approx(5000 * 0.1 / 1.9, rel=0.2)


def test_a_parameter_held_at_its_bound_leaves_the_others_intervals_finite():
    # a decay plus a leak-like drift whose true rate (0) lies below the drift's lower bound: the fit holds
    # the drift at that bound, and the amplitude and τ keep the intervals of a fit with the drift fixed there
    t = np.linspace(0, 300, 60)
    truth = {"amp": 2.0, "tau_s": 80.0}
    rng = np.random.default_rng(3)
    sigma = 0.02
    y = _exp_decay(truth, t) + rng.normal(0, sigma, t.size)
    specs = [ParamSpec.auto("amp", 0.5, 5.0), ParamSpec.auto("tau_s", 5.0, 2000.0),
             ParamSpec("drift_per_s", 3e-5, 1e-2, log=True)]

    def model(th):
        return (_exp_decay(th, t) - th["drift_per_s"] * t - y) / sigma

    fit = solve(model, specs, x0={"drift_per_s": 1e-3}, diff_step=1e-4, max_nfev=300)
    assert fit.at_bound == ("drift_per_s",) and not fit.identifiable["drift_per_s"]
    fixed = solve(lambda th: model({**th, "drift_per_s": fit.values["drift_per_s"]}), specs[:2],
                  diff_step=1e-4, max_nfev=300)
    for k, v in truth.items():
        lo, hi = fit.ci[k]
        assert np.isfinite(lo) and np.isfinite(hi) and lo < v < hi, (k, fit.ci[k])
        # the same interval as the fit with the bound parameter fixed (rtol: the two optimisers' end points)
        np.testing.assert_allclose(fit.ci[k], fixed.ci[k], rtol=0.02)
        assert fit.identifiable[k]
