"""Driveline state from J1939 signals as trucks send them (hhvalid.drivesignals)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid import drivesignals as ds

RASTER_S = 0.1


def _trace(*parts: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(gear, seconds) parts → time and gear on the 0.1 s raster."""
    g = np.concatenate([np.full(int(round(d / RASTER_S)), v) for v, d in parts])
    return np.arange(g.size) * RASTER_S, g


def test_neutral_between_gears_is_bridged_and_nan_kept():
    g = np.array([3, 3, 0, 0, 2, np.nan, 2, 0, 0])
    out = ds.engaged_gear(g)
    np.testing.assert_array_equal(out[:5], [3, 3, 3, 3, 2])
    assert np.isnan(out[5])
    np.testing.assert_array_equal(out[7:], [0, 0])      # trailing neutral: no gear after it, not bridged


def test_3_0_2_is_one_downshift_at_the_neutral_onset():
    t, g = _trace((3, 5.0), (0, 0.6), (2, 5.0))
    ev = ds.shift_events(t, g, np.full(t.size, 8.0))
    assert ev.n_downshifts == 1 and ev.n_upshifts == 0
    assert ev.downshift_s[0] == pytest.approx(5.0)      # neutral onset, not the re-engagement at 5.6 s
    np.testing.assert_array_equal(ev.downshift_gears, [[3, 2]])


def test_2_0_3_is_one_upshift_and_no_downshift():
    t, g = _trace((2, 5.0), (0, 0.6), (3, 5.0))
    ev = ds.shift_events(t, g, np.full(t.size, 8.0))
    assert ev.n_downshifts == 0 and ev.n_upshifts == 1
    assert ev.upshift_s[0] == pytest.approx(5.0)


def test_direct_downshift_without_neutral():
    t, g = _trace((3, 5.0), (2, 5.0))
    ev = ds.shift_events(t, g)
    assert ev.n_downshifts == 1 and ev.downshift_s[0] == pytest.approx(5.0)


def test_a_stop_is_not_a_shift():
    # 2 → neutral while the vehicle stands → 1 at the launch: no shift (control: the same gears while
    # rolling through a short neutral are one downshift)
    t, g = _trace((2, 5.0), (0, 1.0), (1, 5.0))
    v = np.where((t >= 5.0) & (t < 6.0), 0.0, 5.0)
    assert ds.shift_events(t, g, v).n_downshifts == 0
    assert ds.shift_events(t, g, np.full(t.size, 5.0)).n_downshifts == 1
    # without speed a long neutral (a stop of 20 s) is not bridged either
    t2, g2 = _trace((2, 5.0), (0, 20.0), (1, 5.0))
    assert ds.shift_events(t2, g2).n_downshifts == 0
    assert ds.engaged_gear(g2, t2)[60] == 0


def test_a_full_amt_drive_counts_each_shift_once():
    # launch 1, up 1→2→3→4 through neutral, down 4→3→2 through neutral, down 2→1 direct
    parts = [(1, 4), (0, .5), (2, 4), (0, .5), (3, 4), (0, .5), (4, 8), (0, .7), (3, 4), (0, .7), (2, 4), (1, 3)]
    t, g = _trace(*parts)
    ev = ds.shift_events(t, g, np.full(t.size, 6.0))
    assert ev.n_upshifts == 3 and ev.n_downshifts == 3
    np.testing.assert_array_equal(ev.downshift_gears, [[4, 3], [3, 2], [2, 1]])
    # the naive count of drops in the logged gear reads every shift through neutral as a downshift
    assert int(np.sum(np.diff(g) < 0)) == 6


def test_all_na_clutch_switch_is_absent_and_slip_is_used():
    n = 200
    switch = np.full(n, np.nan)
    assert ds.usable_bool(switch) is None
    w_in = np.r_[np.zeros(50), np.linspace(0, 150, 50), np.full(100, 150.0)]
    w_e = np.r_[np.full(50, 80.0), np.full(50, 90.0), np.full(100, 151.0)]
    st = ds.clutch_engaged(switch, w_e, w_in)
    assert st is not None and st.source == "slip"
    eng = st.engaged
    assert not eng[:50].any() and not np.ma.is_masked(eng[:50])    # engine idles, input stands: open
    assert eng[100:].all()                                          # 151 vs 150 rad/s: locked
    # control: a usable switch is taken as logged
    logged = np.r_[np.zeros(100), np.ones(100)]
    st2 = ds.clutch_engaged(logged, w_e, w_in)
    assert st2 is not None and st2.source == "switch"
    np.testing.assert_array_equal(st2.engaged.filled(False), logged.astype(bool))
    # the J1939 switch as sent (SPN 598: 1 = pedal pressed = open) is inverted; all-NA falls through to slip
    st3 = ds.clutch_engaged(None, w_e, w_in, clutch_switch_pressed=1.0 - logged)
    assert st3 is not None and st3.source == "switch"
    np.testing.assert_array_equal(st3.engaged.filled(False), logged.astype(bool))
    st4 = ds.clutch_engaged(switch, w_e, w_in, clutch_switch_pressed=switch)
    assert st4 is not None and st4.source == "slip"
    assert ds.clutch_engaged(switch, w_e, None) is None


def test_partly_na_is_masked_not_zero():
    col = np.array([1.0, np.nan, 1.0, 0.0, 2.0, 1.0])   # 2 = J1939 "error"
    b = ds.usable_bool(col)
    assert b is not None
    np.testing.assert_array_equal(np.ma.getmaskarray(b), [False, True, False, False, True, False])
    assert b.filled(True)[1] and not b.filled(False)[1]      # unknown stays unknown until the caller decides
    assert int(b.sum()) == 3


def test_slip_from_roller_speed():
    ratios = (5.0, 3.0, 2.0, 1.4, 1.0, 0.8)
    v = np.array([10.0, 10.0, 10.0, 0.0])
    g = np.array([3, 0, np.nan, 1])
    w_in = ds.gearbox_input_speed_rad_per_s(v, g, ratios, 4.0, 0.4)
    assert w_in[0] == pytest.approx(10.0 / 0.4 * 4.0 * 2.0)
    assert np.isnan(w_in[1]) and np.isnan(w_in[2]) and w_in[3] == 0.0
    eng = ds.clutch_engaged_from_slip(np.array([200.0 * 1.1, 200.0, 200.0, 80.0]), w_in)
    # 10 % slip is inside the 15 % threshold; neutral/unknown gear masked; standing input with idling engine open
    assert bool(eng[0]) and np.ma.getmaskarray(eng).tolist() == [False, True, True, False] and not bool(eng[3])
    assert not bool(ds.clutch_engaged_from_slip(np.array([200.0]), np.array([150.0]))[0])


def _pto_drive(position: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speeds of a drive through gears 1-4 with the PM on the given shaft (pto ratio 1.3, 1 % noise)."""
    rng = np.random.default_rng(seed)
    ratios, i_fd, r = np.array([5.0, 3.0, 2.0, 1.4]), 4.0, 0.4
    g = np.repeat([1, 2, 3, 4, 3, 2], 300)
    v = np.concatenate([np.linspace(1, 4, 300), np.linspace(4, 7, 300), np.linspace(7, 11, 300),
                        np.linspace(11, 14, 300), np.linspace(11, 8, 300), np.linspace(7, 4, 300)])
    w_out = v / r * i_fd
    w_e = w_out * ratios[g - 1]
    pm = 1.3 * (w_e if position == "gearbox_input" else w_out)
    noise = lambda x: x * (1 + 0.01 * rng.standard_normal(x.size))  # noqa: E731
    return noise(pm), noise(w_e), noise(w_out)


@pytest.mark.parametrize("position", ["gearbox_input", "gearbox_output"])
def test_pto_position_from_speeds(position):
    pm, w_e, w_out = _pto_drive(position)
    res = ds.pto_position_from_speeds(pm, w_e, w_out)
    assert res.position == position, res.reason
    assert res.evidence[position]["ratio"] == pytest.approx(1.3, rel=0.01)
    assert res.evidence[position]["residual"] < 0.02


def test_pto_position_undecided_in_one_gear_and_without_pm_speed():
    pm, w_e, w_out = _pto_drive("gearbox_input")
    one_gear = slice(0, 300)   # gear 1 only: both ratios constant, nothing tells them apart
    assert ds.pto_position_from_speeds(pm[one_gear], w_e[one_gear], w_out[one_gear]).position is None
    res = ds.pto_position_from_speeds(np.zeros(pm.size), w_e, w_out)   # PTO disengaged (baseline)
    assert res.position is None and res.evidence["n_samples"] == 0
