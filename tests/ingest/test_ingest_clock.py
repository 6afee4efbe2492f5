"""CAN↔logger clock offset by cross-correlation: sub-sample recovery with an honest uncertainty."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.cycles import load_cycle
from hhvalid.ingest.clock import estimate_clock_offset


def _speed(t: np.ndarray) -> np.ndarray:
    c = load_cycle("je05-midtown")
    return np.interp(t % c.duration_s, c.time_s, c.speed_m_per_s)


@pytest.mark.parametrize("true_offset_s", [0.0, 0.137, -0.62, 3.3])
def test_offset_recovered_sub_sample(true_offset_s: float) -> None:
    rng = np.random.default_rng(1)
    t_log = np.arange(0, 1500, 0.02)
    v_log = _speed(t_log) + 0.01 * rng.standard_normal(t_log.size)
    # CAN wheel speed at 10 Hz, quantised to 1/256 km/h (J1939 SPN 84), clock reading t_logger − offset
    t_true = np.arange(0.05, 1500, 0.1)
    v_can = np.round(_speed(t_true) * 3.6 * 256) / 256 / 3.6
    co = estimate_clock_offset(t_log, v_log, t_true - true_offset_s, v_can)
    assert co is not None and co.peak_ratio > 1.2
    # sub-sample: far below the 0.02 s grid step
    assert co.offset_s == pytest.approx(true_offset_s, abs=0.005)
    assert np.isfinite(co.u_s) and co.u_s < 0.01


def test_uncertainty_grows_with_noise_and_covers_the_truth() -> None:
    rng = np.random.default_rng(7)
    t_log = np.arange(0, 1500, 0.02)
    t_can = np.arange(0.0, 1500, 0.1)
    clean = estimate_clock_offset(t_log, _speed(t_log), t_can - 0.3, _speed(t_can))
    noisy = estimate_clock_offset(t_log, _speed(t_log) + 0.3 * rng.standard_normal(t_log.size),
                                  t_can - 0.3, _speed(t_can) + 0.3 * rng.standard_normal(t_can.size))
    assert clean is not None and noisy is not None
    assert noisy.u_s > clean.u_s
    assert abs(noisy.offset_s - 0.3) < 4 * noisy.u_s + 0.005


def test_too_little_overlap_gives_none() -> None:
    t = np.arange(0, 30, 0.1)
    assert estimate_clock_offset(t, _speed(t), t, _speed(t)) is None
