"""Statistics of discovery on synthetic arrays with a known answer."""

import numpy as np
import pytest

from hhvalid.discover import stats


def _ar1(n, rho, sigma, rng):
    e = rng.normal(0.0, sigma, n)
    out = np.empty(n)
    out[0] = e[0]
    for i in range(1, n):
        out[i] = rho * out[i - 1] + e[i]
    return out


def test_excess_kernel_box_bump():
    # a box of height h and length L after t0 gives an excess of h·L exactly (no noise, flat baseline)
    dt = 0.1
    r = np.zeros(400)
    r[200:220] = 0.5  # 2 s at 0.5 → 1.0 unit·s
    a = stats.excess_kernel(r, dt, pre_s=3.0, post_s=3.0)
    assert a[200] == pytest.approx(1.0, rel=1e-12)
    assert np.isnan(a[:30]).all() and np.isnan(a[-29:]).all()


def test_sea_recovers_bump_and_beats_placebo():
    rng = np.random.default_rng(1)
    dt, n = 0.1, 6000
    residuals, events, draws = [], [], []
    for _ in range(3):
        r = _ar1(n, 0.7, 0.02, rng)
        ev = np.sort(rng.choice(np.arange(100, n - 100), 25, replace=False))
        for j in ev:
            r[j:j + 15] += 0.04  # 1.5 s × 0.04 → 0.06 per event
        residuals.append(r)
        events.append(ev)
        s = np.zeros(n, int)
        elig = np.ones(n, bool)
        for j in ev:
            elig[max(j - 40, 0):j + 40] = False
        draws.append(stats.matched_placebo_draws(ev, s, elig, 499, rng))
    res = stats.superposed_epoch(residuals, events, dt, 3.0, 3.0, placebo_events=draws)
    assert res.n_events == 75
    assert res.excess_ci[0] < 0.06 < res.excess_ci[1]
    assert res.excess == pytest.approx(0.06, abs=0.02)
    assert res.p_value < 0.01
    assert res.mean.shape == res.lags_s.shape == res.placebo_band[0].shape


def test_sea_without_bump_is_not_significant():
    rng = np.random.default_rng(2)
    dt, n = 0.1, 6000
    r = _ar1(n, 0.7, 0.02, rng)
    ev = np.sort(rng.choice(np.arange(100, n - 100), 60, replace=False))
    draws = stats.matched_placebo_draws(ev, np.zeros(n, int), np.ones(n, bool), 499, rng)
    res = stats.superposed_epoch([r], [ev], dt, 3.0, 3.0, placebo_events=[draws])
    assert res.excess_ci[0] < 0.0 < res.excess_ci[1]
    assert res.p_value > 0.05


def test_matched_placebo_respects_strata():
    rng = np.random.default_rng(3)
    strata = np.repeat([0, 1, 2], 100)
    ev = np.array([10, 150, 250])
    d = stats.matched_placebo_draws(ev, strata, np.ones(300, bool), 200, rng)
    assert d.shape == (200, 3)
    assert (strata[d[:, 0]] == 0).all() and (strata[d[:, 1]] == 1).all() and (strata[d[:, 2]] == 2).all()


def test_holm_matches_statsmodels():
    from statsmodels.stats.multitest import multipletests

    p = np.array([0.01, 0.04, 0.03, 0.005, 0.5])
    ref = multipletests(p, method="holm")[1]
    np.testing.assert_allclose(stats.holm(p), ref, rtol=1e-12)
    assert np.isnan(stats.holm([np.nan, 0.01])[0])


def test_effective_sample_size_ar1():
    # reference: n·(1−ρ)/(1+ρ) for AR(1) (methods.md §2.2)
    rng = np.random.default_rng(7)
    x = _ar1(200_000, 0.8, 1.0, rng)
    assert stats.effective_sample_size(x) == pytest.approx(200_000 * 0.2 / 1.8, rel=0.03)
    assert stats.effective_sample_size(rng.normal(size=50_000)) == pytest.approx(50_000, rel=0.03)


def test_variance_inflation():
    rng = np.random.default_rng(8)
    a = rng.normal(size=5000)
    b = rng.normal(size=5000)
    assert stats.variance_inflation(np.column_stack([a, b])) == pytest.approx([1.0, 1.0], abs=0.01)
    c = a + 0.1 * rng.normal(size=5000)  # R² = 1/1.01 → VIF ≈ 101
    v = stats.variance_inflation(np.column_stack([a, c]))
    assert v[0] == pytest.approx(101, rel=0.1)


def test_circular_shift_placebo():
    rng = np.random.default_rng(9)
    n = 4000
    xs = [_ar1(n, 0.95, 1.0, rng) for _ in range(2)]
    ys = [0.2 * x + _ar1(n, 0.9, 1.0, rng) for x in xs]
    t, placebo = stats.circular_shift_placebo(ys, xs, 299, 200, rng)
    p = (1 + np.sum(np.abs(placebo) >= abs(t))) / 300
    assert p < 0.01
    ys0 = [_ar1(n, 0.9, 1.0, rng) for _ in range(2)]
    t0, placebo0 = stats.circular_shift_placebo(ys0, xs, 299, 200, rng)
    p0 = (1 + np.sum(np.abs(placebo0) >= abs(t0))) / 300
    assert p0 > 0.05


def test_excess_kernel_lead_keeps_early_response():
    # a bump 1 s *before* the event: with no lead it lands in the baseline (negative excess),
    # with a 1.5 s lead it is counted in full (1.0 unit·s)
    dt = 0.1
    r = np.zeros(400)
    r[190:200] = 1.0
    assert stats.excess_kernel(r, dt, 3.0, 3.0)[200] == pytest.approx(-1.0, rel=1e-12)
    assert stats.excess_kernel(r, dt, 3.0, 3.0, lead_s=1.5)[200] == pytest.approx(1.0, rel=1e-12)
