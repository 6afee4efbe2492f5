"""Quality-flag masks and the compiled one-pass path (must agree with the numpy reference path)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.ingest import flags as fl
from hhvalid.ingest import raw


def test_time_masks() -> None:
    t = np.array([0.0, 1.0, 1.0, 2.0, 1.5, 3.0, 10.0, 11.0])
    assert fl.duplicate_time(t).tolist() == [False, False, True, False, False, False, False, False]
    assert fl.non_monotonic(t).tolist() == [False, False, False, False, True, False, False, False]
    assert fl.gap_after(t, 3.0).tolist() == [False] * 5 + [True, False, False]
    grid = np.arange(0, 12, 1.0)
    gap = fl.gap_on_raster(np.array([0.0, 1.0, 2.0, 3.0, 10.0, 11.0]), grid, 3.0)
    assert gap.tolist() == [False] * 4 + [True] * 6 + [False, False]


def test_stale_ignores_zero_and_short_repeats() -> None:
    t = np.arange(0, 40, 0.5)
    v = np.sin(t)
    v[10:40] = 3.0                      # 15 s frozen at a non-zero value
    v[50:80] = 0.0                      # 15 s of exact zero: a standing roller, not a frozen sensor
    m = fl.stale(v, t, 10.0)
    assert m[10:40].all() and not m[:9].any() and not m[50:].any()


def _channel(seed: int) -> raw.RawChannel:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 300, 0.02)
    v = (40 + 10 * np.sin(t / 9) + 0.1 * rng.standard_normal(t.size)).astype("f4")
    v[2000:2100] = np.nan
    v[5000:5003] = 900.0                 # 900 km/h: out of range
    v[8000:8800] = 55.0                  # 16 s frozen
    return raw.RawChannel("vehicle_speed_m_per_s", t, v, "Speed", "km/h", factor=1 / 3.6)


@pytest.mark.parametrize("raster_s", [0.1, 0.013, 1.0])
def test_compiled_path_matches_numpy_path(raster_s: float) -> None:
    grid = raw.grid(300.0, raster_s)
    a = _channel(1)
    vals_fast, m_fast, counts = raw.resample_fast(a, grid, raster_s, check_stale=True)
    b = _channel(1)
    raw.raw_masks(b, raster_s, check_stale=True)
    vals_ref, m_ref = raw.resample(b, grid, raster_s)
    np.testing.assert_allclose(vals_fast, vals_ref, equal_nan=True)
    for reason in ("nan", "out_of_range", "stale"):
        np.testing.assert_array_equal(m_fast[reason], m_ref.get(reason, np.zeros(grid.size, bool)), err_msg=reason)
    assert counts == {"nan": 100, "out_of_range": 3, "stale": 800}
    raw.clear_timebases()
