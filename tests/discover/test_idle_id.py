"""Idle load from settled standstill fuel (hhvalid.discover.idle_id)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.discover import can_zero as cz
from hhvalid.discover import idle_id as iid
from hhvalid.discover import idle_map as imap
from hhvalid.vehicle import load_vehicle

RATE_HZ = 10.0


class _Cycle:
    def __init__(self, key: str, frame: pd.DataFrame, logger_power_w: float | None = None) -> None:
        self.key, self.frame, self.logger_power_w = key, frame, logger_power_w


def _standstill_cycle(veh, extra_w: float, rng: np.random.Generator, key: str, n_stops: int = 4) -> _Cycle:
    """Stops of 20 s between 10 s drives; the fuel at the stops is the map's at the stated load + extra."""
    fm = iid.map_fuel(veh)
    w_idle = float(veh.engine.idle_speed_rad_per_s)
    load = iid.stated_idle_load_w(veh)
    q_idle = fm(w_idle, (load + extra_w) / w_idle)
    seg_v, seg_q = [], []
    for _ in range(n_stops):
        seg_v += [np.full(int(10 * RATE_HZ), 8.0), np.zeros(int(20 * RATE_HZ))]
        seg_q += [np.full(int(10 * RATE_HZ), 3 * q_idle), np.full(int(20 * RATE_HZ), q_idle)]
    v, q = np.concatenate(seg_v), np.concatenate(seg_q)
    # CAN-rate noise: 1 % of the idle rate, white (the mean over a 20 s window averages it out)
    q = q + rng.normal(0.0, 0.01 * q_idle, q.size)
    t = np.arange(v.size) / RATE_HZ
    frame = pd.DataFrame({"vehicle_speed_m_per_s": v, "engine_speed_rad_per_s": np.full(v.size, w_idle),
                          "fuel_rate_kg_per_s": q, "pm_torque_nm": np.zeros(v.size)}, index=pd.Index(t))
    return _Cycle(key, frame, veh.auxiliary.logger_power_w)


@pytest.mark.parametrize("extra_w", [0.0, 1500.0])
def test_round_trip_gives_the_extra_load_back(extra_w):
    veh = load_vehicle("paper-truck")
    rng = np.random.default_rng(3)
    cycles = [_standstill_cycle(veh, extra_w, rng, f"hybrid-1#{i}") for i in (1, 2)]
    res = iid.identify_idle(cycles, lambda c: veh)
    assert res.usable and len(res.windows) == 8
    lo, hi = res.ci_w
    assert lo <= extra_w <= hi
    # the map is piecewise linear in torque: the inverse is exact up to the 1 % rate noise (≈ 30 W here)
    assert res.extra_power_w == pytest.approx(extra_w, abs=50.0)


def test_moving_and_unsettled_samples_are_not_standstill():
    t = np.arange(100) / RATE_HZ
    v = np.where((t > 2.0) & (t < 7.0), 0.0, 5.0)
    mask = iid.settled_standstill(t, v, np.full(t.size, 80.0), 80.0)
    assert mask.any()
    assert t[mask].min() >= 2.0 + iid.SETTLE_S and t[mask].max() <= 7.0 - iid.SETTLE_S


def test_one_window_is_not_an_interval():
    res = iid.combine([iid.IdleWindow("a", 10.0, 80.0, 100.0)])
    assert not res.usable and "need ≥ 2" in res.note


def _campaign_idle(effects: dict, seed: int):
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, truth = cached_campaign(effects=effects, seed=seed, plant="independent")
    prep = prepare_campaign(cdir)
    model = CampaignModel(prep)
    return iid.identify_campaign(model, model.cycles)[2], truth


@pytest.mark.slow
def test_independent_plant_idle_load_interval_covers_the_truth():
    res, truth = _campaign_idle({"idle_fuel_offset": {}}, 0)
    true_w = float(truth["effects"]["idle_fuel_offset"]["power_w"])
    assert res.usable and res.ci_w[0] <= true_w <= res.ci_w[1]
    assert res.extra_power_w > 0.0


@pytest.mark.slow
def test_independent_plant_clean_control_interval_covers_zero():
    res, _ = _campaign_idle({}, 2)
    assert res.usable and res.ci_w[0] <= 0.0 <= res.ci_w[1]


class _Fit:
    """The fuel fit's fields identify_idle reads: gain, the two-parameter offset and its cycle points."""

    def __init__(self, b_free: float, b_free_se: float, points: pd.DataFrame | None = None, a: float = 1.0) -> None:
        self.a, self.b_kept, self.b_kg_per_s = a, False, 0.0
        self.b_free_kg_per_s, self.b_free_se = b_free, b_free_se
        self.points = points if points is not None else pd.DataFrame(
            {"can_integral_kg": [0.45, 0.47, 0.40, 0.42], "duration_s": [765.0] * 4, "dispensed_kg": [0.45, 0.47, 0.40, 0.42]})
        self.n = len(self.points)


BIT = 832.0 * cz.CAN_RESOLUTION_L_PER_H * 1e-3 / 3600.0  # one J1939 bit of the LFE1 rate [kg/s]


def test_a_read_bit_bounds_the_offset_and_the_fit_places_it_inside():
    # the fit says +3 bits (−b/a), the fuel cut reads 1 bit: the offset stays within that bit
    z = cz.can_offset(_Fit(-3 * BIT, 2 * BIT), BIT, BIT)
    assert z.known and 0.5 * BIT <= z.mean_kg_per_s <= 1.5 * BIT
    assert z.sd_kg_per_s <= BIT / np.sqrt(12.0) * 1.01  # never wider than the bit's rectangular u


def test_a_zero_reading_bounds_the_offset_above_only():
    # a negative offset is sent as 0 at fuel cut: only the fit's likelihood tells how far below it lies
    z = cz.can_offset(_Fit(2 * BIT, 1 * BIT), 0.0, BIT)
    assert z.known and z.mean_kg_per_s < -BIT and z.sd_kg_per_s > 0.3 * BIT
    # without the fit's likelihood (n < 3) a zero reading leaves the offset unknown
    assert not cz.can_offset(_Fit(float("nan"), float("nan")), 0.0, BIT).known
    # the stated dispensing uncertainty sets the floor of the fit's standard error: 4 equally long cycles of
    # 0.40–0.47 kg leave b nearly collinear with the gain, so 3 g per cycle is an offset of several bits;
    # cycles whose mean rates differ fourfold (idle-heavy against motorway) separate the two
    se = cz.stated_offset_se(_Fit(0.0, 1e-9), 3e-3)
    spread = pd.DataFrame({"can_integral_kg": [0.2, 0.9, 0.22, 0.88], "duration_s": [765.0] * 4,
                           "dispensed_kg": [0.2, 0.9, 0.22, 0.88]})
    assert se > 2 * BIT and cz.stated_offset_se(_Fit(0.0, 1e-9, spread), 3e-3) < 0.2 * se
    # a residual se far below it (2 dof, by chance) gives way to it
    assert cz.can_offset(_Fit(0.0, 1e-9), 0.0, BIT, 3e-3).sd_kg_per_s > 0.3 * se


def test_the_gain_is_refitted_without_the_offset():
    pts = pd.DataFrame({"can_integral_kg": [0.5, 0.4], "duration_s": [1000.0, 1000.0], "dispensed_kg": [0.49, 0.39]})
    # with the 1e-5 kg/s offset removed each CAN integral loses 0.01 kg, and then it matches the dispensed fuel
    assert cz.gain_without_offset(_Fit(0.0, 1.0, pts), 1e-5) == pytest.approx(1.0)


def test_the_map_reading_bound_is_the_linear_interpolation_bound():
    tg = np.array([-50.0, 0.0, 50.0, 100.0])
    # collinear segments: linear interpolation is exact
    assert imap.map_interpolation_w(lambda w, t: 1e-4 + 1e-6 * t, tg, 80.0, 12.0) == pytest.approx(0.0, abs=1e-9)  # [W]: rounding

    def kinked(w: float, t: float) -> float:  # fuel cut below 0 N·m, then 4e-6 kg/s per N·m, then 5e-6
        return 0.0 if t < 0 else (8e-5 + 4e-6 * t if t <= 50 else 8e-5 + 2e-4 + 5e-6 * (t - 50))

    # at 12 N·m in [0, 50]: f″ at 0 N·m = (4e-6 − 8e-5/50) / 50 = 4.8e-8 kg/s per (N·m)², larger than at 50;
    # bound ½·12·38·4.8e-8 kg/s over the segment's 4e-6/80 kg/J
    expect = 0.5 * 12.0 * 38.0 * (4e-6 - 8e-5 / 50.0) / 50.0 / (4e-6 / 80.0)
    assert imap.map_interpolation_w(kinked, tg, 80.0, 12.0) == pytest.approx(expect, rel=1e-9)
    assert imap.map_interpolation_w(kinked, tg, 80.0, 0.0) == 0.0  # at a node


def _raw_cycle(veh, extra_w: float, offset_kg_per_s: float, gain: float, key: str) -> tuple[_Cycle, float, float]:
    """Stops at idle, drives and overrun fuel cut, with the raw CAN rate an ECU sends: gain × true + offset,
    never below zero. Returns the cycle, its true fuel [kg] and duration [s]."""
    fm = iid.map_fuel(veh)
    w_idle = float(veh.engine.idle_speed_rad_per_s)
    q_idle = fm(w_idle, (iid.stated_idle_load_w(veh) + extra_w) / w_idle)
    n = int(RATE_HZ)
    v, w, tq, r = [], [], [], []
    for _ in range(4):  # 20 s stop, 10 s drive, 6 s overrun fuel cut
        v += [0.0] * 20 * n + [8.0] * 10 * n + [6.0] * 6 * n
        w += [w_idle] * 20 * n + [150.0] * 16 * n
        tq += [10.0] * 20 * n + [120.0] * 10 * n + [-30.0] * 6 * n
        r += [q_idle] * 20 * n + [8 * q_idle] * 10 * n + [0.0] * 6 * n
    r_a = np.array(r)
    q = np.maximum(gain * r_a + offset_kg_per_s, 0.0) / 832.0  # [m³/s]
    t = np.arange(r_a.size) / RATE_HZ
    frame = pd.DataFrame({"vehicle_speed_m_per_s": v, "engine_speed_rad_per_s": w, "engine_torque_nm": tq,
                          "can_fuel_rate_m3_per_s": q, "pm_torque_nm": np.zeros(t.size)}, index=pd.Index(t))
    return _Cycle(key, frame, veh.auxiliary.logger_power_w), float(r_a.sum() / RATE_HZ), float(t[-1] + 1 / RATE_HZ)


@pytest.mark.parametrize("offset_bits", [1.2, -1.5])
def test_raw_can_round_trip_reads_the_zero_at_fuel_cut(offset_bits):
    veh = load_vehicle("paper-truck")
    rows, cycles = [], []
    for i, gain in enumerate((1.02, 1.02, 1.02)):
        c, true_kg, dur = _raw_cycle(veh, 1000.0, offset_bits * BIT, gain, f"hybrid-1#{i + 1}")
        can_kg = float(c.frame["can_fuel_rate_m3_per_s"].sum() * 832.0 / RATE_HZ)
        rows.append({"can_integral_kg": can_kg, "duration_s": dur, "dispensed_kg": true_kg * (1 + 0.002 * (i - 1))})
        cycles.append(c)
    pts = pd.DataFrame(rows)
    # the fit's offset: as the dispensed-fuel fit of such cycles gives it, a few bits either way and loose
    fit = _Fit(-offset_bits * BIT + 0.5 * BIT, 2 * BIT, pts)
    res = iid.identify_idle(cycles, lambda c: veh, fit, density_kg_per_m3=832.0)
    assert res.usable and res.ci_w[0] <= 1000.0 <= res.ci_w[1]
    if offset_bits > 0:  # the sent bit is the offset to within half a bit
        assert abs(res.can_offset_kg_per_s - round(offset_bits) * BIT) <= 0.5 * BIT
    else:  # sent as 0: only bounded above
        assert res.can_offset_kg_per_s < 0.5 * BIT


def test_a_fit_without_the_raw_can_rate_gives_no_result():
    veh = load_vehicle("paper-truck")
    cycles = [_standstill_cycle(veh, 1000.0, np.random.default_rng(3), "hybrid-1#1")]
    res = iid.identify_idle(cycles, lambda c: veh, _Fit(0.0, 1e-6), density_kg_per_m3=832.0)
    assert not res.usable and "not logged raw" in res.note


def _reference_cycle(veh, extra_w: float, offset_kg_per_s: float, key: str, rolling: bool = True,
                     seed: int = 5) -> _Cycle:
    """Stops at idle (the map's fuel at the stated load + extra), declutched rolls at idle (the stated
    load without the standstill extra, neutral logged) and drives, all read with one rate offset and
    white noise of 1 % of the idle rate."""
    fm = iid.map_fuel(veh)
    w_idle = float(veh.engine.idle_speed_rad_per_s)
    q_stand = fm(w_idle, (iid.stated_idle_load_w(veh) + extra_w) / w_idle)
    q_roll = fm(w_idle, iid.stated_idle_load_w(veh, standing=False) / w_idle)
    n = int(RATE_HZ)
    v, w, g, q = [], [], [], []
    for _ in range(4):  # 20 s stop, 10 s drive, 15 s declutched roll at idle
        v += [0.0] * 20 * n + [8.0] * 10 * n + ([6.0] * 15 * n if rolling else [])
        w += [w_idle] * 20 * n + [150.0] * 10 * n + ([w_idle] * 15 * n if rolling else [])
        g += [0.0] * 20 * n + [3.0] * 10 * n + ([0.0] * 15 * n if rolling else [])
        q += [q_stand] * 20 * n + [8 * q_stand] * 10 * n + ([q_roll] * 15 * n if rolling else [])
    t = np.arange(len(v)) / RATE_HZ
    frame = pd.DataFrame({"vehicle_speed_m_per_s": v, "engine_speed_rad_per_s": w, "gear": g,
                          "fuel_rate_kg_per_s": np.array(q) + offset_kg_per_s
                          + np.random.default_rng(seed).normal(0.0, 0.01 * q_stand, t.size),
                          "pm_torque_nm": np.zeros(t.size)},
                         index=pd.Index(t))
    return _Cycle(key, frame, veh.auxiliary.logger_power_w)


@pytest.mark.parametrize("extra_w", [0.0, 900.0])
def test_the_rolling_idle_reference_cancels_the_rate_offset(extra_w):
    veh = load_vehicle("medium-lorry")
    w_idle = float(veh.engine.idle_speed_rad_per_s)
    offset = 2 * BIT  # a rate offset worth ~460 W at this idle, which the map alone would take for load
    res = iid.identify_idle([_reference_cycle(veh, extra_w, offset, f"hybrid-1#{i}", seed=i) for i in (1, 2)],
                            lambda c: veh)
    assert res.usable and res.n_reference_windows == 8 and res.method == iid.CI_METHOD
    # the offset cancels and the map's inverse is exact on its own piecewise-linear map: what is left is the
    # 1 % noise averaged over 8 windows of ~18 s at 10 Hz each side, a few W (0.01·q/√1400/slope ≈ 2 W)
    assert res.extra_power_w == pytest.approx(extra_w, abs=20.0)
    assert res.ci_w[0] <= extra_w <= res.ci_w[1]
    # without a rolling idle the same logs carry the offset whole into the load
    alone = iid.identify_idle([_reference_cycle(veh, extra_w, offset, f"hybrid-1#{i}", rolling=False, seed=i)
                               for i in (1, 2)], lambda c: veh)
    slope = imap.slope_kg_per_j(iid.map_fuel(veh), w_idle, iid.stated_idle_load_w(veh))
    assert alone.n_reference_windows == 0 and alone.method == iid.CI_METHOD_FUEL_CUT
    assert alone.extra_power_w - extra_w == pytest.approx(offset / slope, rel=0.05)  # 5 %: the map's node at 0 N·m


def test_rolling_idle_needs_an_open_driveline_near_idle_speed():
    t = np.arange(100) / RATE_HZ
    v = np.full(t.size, 6.0)
    w = np.where(t < 5.0, 80.0, 80.0 * (1 + 2 * iid.IDLE_BAND_SHARE))
    open_ = t > 1.0
    m = iid.rolling_idle(t, v, w, 80.0, open_)
    assert m.any() and t[m].min() >= 1.0 + iid.SETTLE_S and t[m].max() <= 5.0 - iid.SETTLE_S


def test_the_chord_slope_bound():
    tg = np.array([-50.0, 0.0, 50.0, 100.0])
    assert imap.map_slope_rel_bound(lambda w, t: 1e-4 + 1e-6 * t, tg, 80.0, 5.0, 30.0) == pytest.approx(0.0, abs=1e-12)

    def kinked(w: float, t: float) -> float:  # as above: 0 below 0 N·m, then 4e-6 kg/s per N·m, then 5e-6
        return 0.0 if t < 0 else (8e-5 + 4e-6 * t if t <= 50 else 8e-5 + 2e-4 + 5e-6 * (t - 50))

    # segment [0, 50]: M = 4.8e-8 (at 0 N·m, see the level bound above), h = 50, chord 4e-6 per N·m
    inside = 4.8e-8 * 50.0 / (2 * 4e-6)
    assert imap.map_slope_rel_bound(kinked, tg, 80.0, 5.0, 30.0) == pytest.approx(inside, rel=1e-9)
    # a load read across the node at 50 N·m takes the larger of the two segments' bounds
    assert imap.map_slope_rel_bound(kinked, tg, 80.0, 5.0, 70.0) == pytest.approx(inside, rel=1e-9)


def test_the_map_inverse_across_nodes():
    veh = load_vehicle("paper-truck")  # torque nodes every 10 N·m: 2.5 kW at idle crosses three of them
    fm = iid.map_fuel(veh)
    w = float(veh.engine.idle_speed_rad_per_s)
    load = iid.stated_idle_load_w(veh)
    for extra in (-150.0, 0.0, 2500.0):
        assert imap.inverse_load_w(fm, w, fm(w, (load + extra) / w), load) == pytest.approx(extra, abs=1e-3 * w)


def test_the_fuel_cut_route_is_judged_with_its_own_allowance():
    from hhvalid.allowance import discovery_allowance

    a, src = iid.fuel_cut_allowance_w()
    # the route carries the map's level and the CAN zero (its clean campaigns read up to 296 W off), which
    # the rolling-idle reference cancels: the general allowance, measured on that route, is far smaller
    general = discovery_allowance().get(iid.PARAMETER, 0.0)
    assert a > general and src
