"""Fuel fit round trips (known a, b → recovered within their CIs), the b decision, logger correction."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest

from hhvalid.fuel.fit import calibrated_rate_kg_per_s, fit_fuel, integral
from hhvalid.fuel.logger import (
    fuelled_mask,
    logger_fuel_rate_kg_per_s,
    mean_logged_power_w,
    reported_cut_offset_nm,
)


def engine_running_s(frame: pd.DataFrame, raster_s: float, **cuts: Any) -> float:
    """Fuelled time [s] the mask gives (the whole span when nothing shows it)."""
    on = fuelled_mask(frame, **cuts)
    return float(frame.index[-1] - frame.index[0]) if on is None else float(on.sum() * raster_s)


def _points(a: float, b: float, n: int, noise_kg: float, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    can = rng.uniform(0.35, 0.6, n)                   # kg per cycle (JE05-midtown scale, ~0.45 kg)
    dur = rng.uniform(700, 1500, n)                   # s: cycles of different lengths make b identifiable
    disp = a * can + b * dur + noise_kg * rng.standard_normal(n)
    return pd.DataFrame({"key": [f"s#{i}" for i in range(n)], "can_integral_kg": can, "duration_s": dur,
                         "dispensed_kg": disp})


def test_round_trip_gain_only() -> None:
    # one campaign, a 99 % interval (the 95 % coverage over many campaigns is tested below)
    fit = fit_fuel(_points(1.06, 0.0, 6, 0.002, 0), alpha=0.01)
    assert fit is not None and not fit.b_kept and fit.b_kg_per_s == 0.0
    assert fit.a_ci[0] < 1.06 < fit.a_ci[1]
    assert fit.a == pytest.approx(1.06, abs=0.02)
    assert "p =" in fit.b_test and "not kept" in fit.b_test
    assert fit.points["residual_kg"].abs().max() < 0.01
    # the dropped b is still reported from the two-parameter fit: zero within its 99 % interval (t, 4 dof)
    assert np.isfinite(fit.b_free_se) and fit.b_free_se > 0
    assert abs(fit.b_free_kg_per_s) < 4.604 * fit.b_free_se


def test_round_trip_gain_and_offset_keeps_b() -> None:
    b = 2.0e-5                                        # 20 mg/s: a 0.07 l/h ECU offset
    fit = fit_fuel(_points(0.97, b, 12, 0.001, 1))
    assert fit is not None and fit.b_kept
    assert fit.b_ci[0] < b < fit.b_ci[1] and fit.a_ci[0] < 0.97 < fit.a_ci[1]
    assert fit.b_free_kg_per_s == fit.b_kg_per_s and fit.b_free_se == fit.b_se  # kept: the same fit
    assert fit.dof == 10


def test_coverage_of_the_gain_ci_over_many_campaigns() -> None:
    hits = 0
    for seed in range(200):
        fit = fit_fuel(_points(1.03, 0.0, 6, 0.003, 100 + seed))
        assert fit is not None
        hits += fit.a_ci[0] < 1.03 < fit.a_ci[1]
    # a 95 % interval: 190 of 200 expected, binomial sd ≈ 3; the one-parameter fit is used when b is dropped
    assert 178 <= hits <= 200


def test_small_samples() -> None:
    one = fit_fuel(_points(1.1, 0.0, 1, 0.0, 2))
    assert one is not None and one.a == pytest.approx(1.1) and one.dof == 0
    two = fit_fuel(_points(1.1, 0.0, 2, 0.001, 2))
    assert two is not None and "n = 2" in two.b_test
    assert fit_fuel(_points(1.0, 0.0, 0, 0.0, 0)) is None


def test_calibrated_rate_and_integral() -> None:
    fit = fit_fuel(_points(1.05, 0.0, 5, 0.0, 3))
    assert fit is not None
    q = np.full(101, 5.0e-3 / 3600)                   # 5 l/h
    r = calibrated_rate_kg_per_s(q, fit, 832.0)
    assert r[0] == pytest.approx(1.05 * 832.0 * 5.0e-3 / 3600, rel=1e-6)
    t = np.arange(101.0)
    x = np.ones(101)
    x[40:45] = np.nan                                  # a flagged gap is bridged, not zero
    assert integral(t, x) == pytest.approx(100.0)


def test_logger_fuel_matches_physics_reference() -> None:
    # physics.md §4.5: 500 W with η_alt 0.55, η_belt 0.98, e 0.42, H_l 42.8 MJ/kg costs ≈ 0.052 g/s
    nothing_logged = pd.DataFrame(index=pd.Index([0.0], name="time_s"))
    kg_per_s = logger_fuel_rate_kg_per_s(nothing_logged, 500.0, alternator_efficiency=0.55, belt_efficiency=0.98,
                                         willans_slope=0.42, lhv_j_per_kg=42.8e6)[0]
    assert kg_per_s * 1e3 == pytest.approx(0.052, abs=0.001)


def test_logged_power_and_fuelled_time() -> None:
    idx = pd.Index(np.arange(0, 100, 0.1), name="time_s")
    fr = pd.DataFrame({"logger_voltage_v": 27.6, "logger_current_a": 10.0,
                       "engine_speed_rad_per_s": 75.0, "can_fuel_rate_m3_per_s": 1.0e-3 / 3600}, index=idx)
    fr.loc[50:60, "can_fuel_rate_m3_per_s"] = 0.0      # overrun fuel cut: the logger costs nothing
    fr.loc[80:, "engine_speed_rad_per_s"] = 0.0        # engine off
    assert mean_logged_power_w(fr) == pytest.approx(276.0)
    assert engine_running_s(fr, 0.1) == pytest.approx(100 - 10.1 - 20, abs=0.15)
    assert mean_logged_power_w(fr.drop(columns=["logger_current_a"])) is None


def test_fuel_cuts_the_filtered_fuel_rate_misses_are_read_from_the_torque() -> None:
    # an ECU's filtered fuel rate stays above 0.2 l/h through a short cut; EEC1's torque sits on the
    # motoring curve then (here −40 N·m at any speed; 1 % of a 430 N·m reference is one bit)
    idx = pd.Index(np.arange(0, 100, 0.1), name="time_s")
    fr = pd.DataFrame({"engine_speed_rad_per_s": 150.0, "can_fuel_rate_m3_per_s": 1.0e-3 / 3600,
                       "engine_torque_nm": 120.0}, index=idx)
    fr.loc[20:24.95, "engine_torque_nm"] = -40.0 + 2.0    # cut, read within the bit's rounding
    fr.loc[60:61.95, "engine_torque_nm"] = -40.0          # a 2 s cut in a shift
    fr.loc[80:, "engine_torque_nm"] = np.nan              # torque not available: the fuel rate decides
    curve = (np.array([50.0, 250.0]), np.array([-40.0, -40.0]))
    assert engine_running_s(fr, 0.1) == pytest.approx(100.0, abs=0.15)
    assert engine_running_s(fr, 0.1, motoring_curve=curve, torque_resolution_nm=4.3) == pytest.approx(93.0, abs=0.15)
    # an ECU that reports 0 % in a cut never reaches the curve: the torque then marks nothing
    fr.loc[20:24.95, "engine_torque_nm"] = 0.0
    assert engine_running_s(fr, 0.1, motoring_curve=curve, torque_resolution_nm=4.3) == pytest.approx(98.0, abs=0.15)


def _willans_map(e: float, lhv: float, friction_w: float):
    """A Willans engine: fuel affine in the indicated power, ṁ = (T·ω + P_f) / (e·H_l)."""
    return lambda w, t: np.maximum(np.asarray(t) * np.asarray(w) + friction_w, 0.0) / (e * lhv)


def test_the_loggers_fuel_is_the_engines_marginal_at_each_sample() -> None:
    idx = pd.Index(np.arange(0, 100, 0.1), name="time_s")
    fr = pd.DataFrame({"engine_speed_rad_per_s": 150.0, "can_fuel_rate_m3_per_s": 2.0e-3 / 3600,
                       "engine_torque_nm": 120.0}, index=idx)
    fr.loc[20:24.95, "engine_torque_nm"] = -40.0          # fuel cut on the motoring curve: nothing
    fr.loc[80:, "engine_torque_nm"] = np.nan              # torque not available: the Willans line
    curve = (np.array([50.0, 250.0]), np.array([-40.0, -40.0]))
    chain = dict(alternator_efficiency=0.55, belt_efficiency=0.98, lhv_j_per_kg=42.8e6)
    willans = 300.0 / (0.55 * 0.98 * 0.42 * 42.8e6)       # physics.md §4.5 with 300 W
    # an engine whose map is the Willans line of the stated slope costs exactly the Willans share
    r = logger_fuel_rate_kg_per_s(fr, 300.0, willans_slope=0.42, fuel_map=_willans_map(0.42, 42.8e6, 6e3),
                                  motoring_curve=curve, torque_resolution_nm=4.3, **chain)
    assert np.all(r[(idx >= 20) & (idx < 25)] == 0.0)
    assert r[(idx < 20) | (idx >= 25)] == pytest.approx(willans, rel=1e-12)
    # a more efficient engine (e = 0.48 at its operating points) costs less where its torque is logged
    r = logger_fuel_rate_kg_per_s(fr, 300.0, willans_slope=0.42, fuel_map=_willans_map(0.48, 42.8e6, 6e3),
                                  motoring_curve=curve, torque_resolution_nm=4.3, **chain)
    assert r[idx < 20] == pytest.approx(willans * 0.42 / 0.48, rel=1e-12)
    assert r[idx >= 80] == pytest.approx(willans, rel=1e-12)
    # a map curved in torque is read at the logged torque: ṁ(T) − ṁ(T − T_log)
    t_log = 300.0 / (0.55 * 0.98) / 150.0
    curved = lambda w, t: 1e-3 + 1e-7 * np.asarray(t) ** 2  # noqa: E731
    r = logger_fuel_rate_kg_per_s(fr, 300.0, willans_slope=0.42, fuel_map=curved, **chain)
    assert r[0] == pytest.approx(1e-7 * (120.0**2 - (120.0 - t_log) ** 2), rel=1e-12)


def test_a_cut_is_read_at_the_level_the_ecu_reports_in_the_cuts_its_fuel_rate_confirms() -> None:
    # an ECU whose torque estimate sits 6 N·m above the stated motoring curve in a cut (its own offset
    # and gain, as real ECUs' do): one bit (4.3 N·m) above the stated curve would miss every cut; the
    # level is read from the long cut the filtered fuel rate shows (10 s), and then marks the short one
    idx = pd.Index(np.arange(0, 100, 0.1), name="time_s")
    fr = pd.DataFrame({"engine_speed_rad_per_s": 150.0, "can_fuel_rate_m3_per_s": 1.0e-3 / 3600,
                       "engine_torque_nm": 120.0}, index=idx)
    fr.loc[10:19.95, ["engine_torque_nm", "can_fuel_rate_m3_per_s"]] = (-40.0 + 6.0, 0.0)   # long cut
    fr.loc[60:61.95, "engine_torque_nm"] = -40.0 + 6.0                                     # 2 s cut in a shift
    curve = (np.array([50.0, 250.0]), np.array([-40.0, -40.0]))
    assert reported_cut_offset_nm(fr, np.full(len(fr), -40.0)) == pytest.approx(6.0)
    assert engine_running_s(fr, 0.1, motoring_curve=curve, torque_resolution_nm=4.3) == pytest.approx(88.0, abs=0.15)
    # fewer than MIN_CUT_SAMPLES confirmed by the fuel rate: the stated curve decides (nothing marked here)
    fr.loc[10:19.95, "can_fuel_rate_m3_per_s"] = 1.0e-3 / 3600
    fr.loc[10:10.05, "can_fuel_rate_m3_per_s"] = 0.0
    assert engine_running_s(fr, 0.1, motoring_curve=curve, torque_resolution_nm=4.3) == pytest.approx(99.8, abs=0.15)
