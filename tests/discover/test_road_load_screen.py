"""The road-load and clutched-motoring screen helpers on synthetic arrays with a known answer."""

import numpy as np
import pytest

from hhvalid.discover import signatures as sig
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.discover.final import hac_between_cycles


def test_steady_drops_samples_near_the_mask_edge():
    mask = np.zeros(40, bool)
    mask[10:30] = True
    out = sig.steady(mask, 3)
    # 3 samples from each edge are dropped, the rest of the cruise is kept
    assert np.flatnonzero(out).tolist() == list(range(13, 27))
    assert sig.steady(mask, 0) is mask


def _cruise_design(rng, n, f0_phi, f2_phi, beta, sigma):
    x = np.column_stack([f0_phi, f2_phi])
    y = x @ beta + rng.normal(0.0, sigma, n)
    return y, x


def test_split_fit_calls_collinear_sensitivities_not_separable():
    # urban steady cruise: v² barely varies, so the F2 sensitivity is ~ a multiple of the F0 one
    rng = np.random.default_rng(0)
    n = 4000
    f0 = 1e-5 * (1.0 + 0.05 * rng.normal(size=n))
    f2 = 0.9 * f0 * (1.0 + 0.02 * rng.normal(size=n))
    y, x = _cruise_design(rng, n, f0, f2, np.array([0.6, 0.7]), 2e-6)
    split = sig._split_fit(y, x, np.zeros(n, int))
    assert split["vif"] > sig.COMMON_SCALE_VIF
    assert not split["separable"]
    assert "not separable" in split["verdict"]


def test_split_fit_separates_independent_sensitivities_round_trip():
    rng = np.random.default_rng(1)
    n = 4000
    f0 = 1e-5 * (1.0 + 0.3 * rng.normal(size=n))
    f2 = 1e-5 * rng.uniform(0.0, 2.0, n)  # a wide speed range: v² independent of the constant
    beta = np.array([0.6, 0.7])
    y, x = _cruise_design(rng, n, f0, f2, beta, 2e-6)
    split = sig._split_fit(y, x, np.zeros(n, int))
    assert split["separable"], split
    # white noise σ = 2e-6 over 4000 samples: se of each β ≈ 0.01; 5 se
    assert np.allclose(split["beta"], beta, atol=0.05)


def test_episode_means_one_value_per_run():
    d = np.array([1.0, 1.0, -1.0, 0.0, 1.0, 1.0, 1.0, -1.0])
    mask = np.array([True, True, True, False, False, True, True, False])
    assert sig.episode_means(d, mask).tolist() == pytest.approx([1.0 / 3.0, 1.0])


def _common_screen(per_cycle_beta, se_hac):
    """A common-scale road-load screen whose per-cycle designs carry known slopes (same regressor in
    every cycle, so the pooled slope is the mean of the cycles' slopes)."""
    m = CATALOGUE["road_load_error"]
    design = {}
    x = np.linspace(0.5, 1.5, 500)[:, None]
    for k, b in enumerate(per_cycle_beta):
        design[f"c{k}"] = (x[:, 0] * b, x)  # noise-free: each cycle's slope is exactly b
    amp = float(np.mean(per_cycle_beta)) * m.step[0]
    half = 1.96 * se_hac
    s = sig.Screen(m.id, "t", 0.0, 0.0, "", amplitude={p: amp for p in m.parameters},
                   amplitude_ci={p: (amp - half, amp + half) for p in m.parameters},
                   design=design, start={p: 1.0 for p in m.parameters}, common=True)
    return m, s


def test_common_screen_changes_every_parameter_alike():
    m, s = _common_screen([0.6, 0.8], 0.0)
    d = s.linearised_change(m, ["c0", "c1"])
    # the pooled slope 0.7 × the catalogue step 0.15 → +0.105 on both scales
    assert d == pytest.approx({p: 0.7 * 0.15 for p in m.parameters}, rel=1e-9)


def test_between_cycle_interval_adds_spread_in_quadrature():
    m, s = _common_screen([0.6, 0.8], 0.01)
    ci = hac_between_cycles(m, s)
    # per-cycle changes 0.09 and 0.12: s_b² / n = (0.0212)² / 2; ⊕ the HAC se 0.01
    s_b2 = np.var([0.09, 0.12], ddof=1) / 2
    half = 1.96 * np.sqrt(0.01**2 + s_b2)
    for p in m.parameters:
        lo, hi = ci[p]
        assert (lo + hi) / 2 == pytest.approx(0.105, rel=1e-9)
        assert (hi - lo) / 2 == pytest.approx(half, rel=1e-9)
        # narrower than the Student t over two cycles it replaces (t₀.₉₇₅,₁ = 12.7)
        assert (hi - lo) / 2 < 12.706 * np.sqrt(np.var([0.09, 0.12], ddof=1) / 2)
