"""Idle load from settled standstill fuel (hhvalid.discover.idle_id)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.discover import idle_id as iid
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
    return iid.identify_idle(model.cycles, lambda c: model.vehicle_for(c, {}), prep.fuel_fit), truth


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
    def __init__(self, b_free_se: float) -> None:
        self.a, self.b_kept, self.b_free_kg_per_s, self.b_free_se = 1.0, False, 0.0, b_free_se


def test_an_unknown_can_zero_gives_no_result_and_a_known_one_widens_the_interval():
    veh = load_vehicle("paper-truck")
    rng = np.random.default_rng(3)
    cycles = [_standstill_cycle(veh, 1000.0, rng, f"hybrid-1#{i}") for i in (1, 2)]
    unknown = iid.identify_idle(cycles, lambda c: veh, _Fit(float("nan")))
    assert not unknown.usable and "zero is not known" in unknown.note
    bare = iid.identify_idle(cycles, lambda c: veh)
    # a zero known to 5e-6 kg/s (≈ 0.02 l/h) and the 0.05 l/h resolution: both widen, neither moves it
    known = iid.identify_idle(cycles, lambda c: veh, _Fit(5e-6), density_kg_per_m3=832.0)
    assert known.usable and known.extra_power_w == pytest.approx(bare.extra_power_w)
    assert known.u_can_zero_w > 0.0
    assert known.ci_w[1] - known.ci_w[0] > bare.ci_w[1] - bare.ci_w[0]
