"""Road load from declutched coast-downs (hhvalid.discover.roadload_id)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.discover import roadload_id as rid
from hhvalid.model.roadload import equivalent_mass_kg
from hhvalid.vehicle import load_vehicle

RATE_HZ = 10.0


class _Cycle:
    def __init__(self, key: str, frame: pd.DataFrame) -> None:
        self.key, self.frame = key, frame


def _coast_cycle(veh, f0_scale: float, f2_scale: float, rng: np.random.Generator, key: str) -> _Cycle:
    """Coasts from 25, 18 and 12 m/s, each 25 s declutched, integrated with the true road load."""
    rl = veh.road_load
    m = float(equivalent_mass_kg(veh, 0.0))
    dt = 1.0 / RATE_HZ
    v_all, open_all = [], []
    for v0 in (25.0, 18.0, 12.0):
        v_all.append(np.full(int(5 * RATE_HZ), v0))  # in gear, held
        open_all.append(np.zeros(int(5 * RATE_HZ), bool))
        v = [v0]
        for _ in range(int(25 * RATE_HZ) - 1):
            x = v[-1]
            f = rl.f0_n * f0_scale + rl.f1_n_per_m_per_s * x + rl.f2_n_per_m2_per_s2 * f2_scale * x * x
            v.append(x - f / m * dt)
        v_all.append(np.array(v))
        open_all.append(np.ones(len(v), bool))
    v = np.concatenate(v_all)
    # roller speed noise 0.01 m/s (an encoder roller at 10 Hz)
    v = v + rng.normal(0.0, 0.01, v.size)
    t = np.arange(v.size) * dt
    frame = pd.DataFrame({"vehicle_speed_m_per_s": v, "brake": np.zeros(v.size), "pm_torque_nm": np.zeros(v.size),
                          "open": np.concatenate(open_all).astype(float)}, index=pd.Index(t))
    return _Cycle(key, frame)


@pytest.mark.parametrize("scales", [(1.0, 1.0), (1.1, 1.1), (0.9, 1.2)])
def test_round_trip_gives_f0_and_f2_back(scales):
    veh = load_vehicle("paper-truck")
    rng = np.random.default_rng(5)
    cycles = [_coast_cycle(veh, *scales, rng, f"baseline-1#{i}") for i in (1, 2)]
    res = rid.identify_road_load(cycles, lambda c: veh, lambda c: c.frame["open"].to_numpy() > 0.5)
    assert res.usable and res.n_windows == 6
    assert res.f0_ci[0] <= scales[0] <= res.f0_ci[1]
    assert res.f2_ci[0] <= scales[1] <= res.f2_ci[1]
    # the 1 s centred difference of an integrated curve is exact to O(dt²): a few % of F0 at most
    assert res.f0_scale == pytest.approx(scales[0], rel=0.05)
    assert res.f2_scale == pytest.approx(scales[1], rel=0.05)


def test_a_shift_neutral_is_not_a_coast():
    t = np.arange(200) / RATE_HZ
    open_ = (t > 5.0) & (t < 6.0)  # 1 s torque interruption
    assert not rid.coast_mask(t, np.full(t.size, 10.0), open_).any()


def test_braking_samples_are_not_a_coast():
    t = np.arange(300) / RATE_HZ
    brake = (t > 10.0).astype(float)
    mask = rid.coast_mask(t, np.full(t.size, 10.0), np.ones(t.size, bool), brake=brake)
    assert mask.any() and t[mask].max() < 10.0


def test_too_few_coasts_say_so():
    res = rid.fit_coasts([np.full(40, 10.0)], [np.full(40, -0.05)], 5000.0, 500.0, 5.0, 2.0)
    assert not res.usable and "need ≥" in res.note


@pytest.mark.slow
def test_independent_plant_without_coasts_says_so_instead_of_guessing():
    """The rig's JE05 cycles hold no declutched coast longer than an AMT shift neutral (≤ 0.7 s): the
    identification must report that F0/F2 are not identified, never a number from shift neutrals."""
    from hhvalid.discover.runner import CampaignModel
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _truth = cached_campaign(effects={"road_load_error": {}}, seed=0, plant="independent")
    model = CampaignModel(prepare_campaign(cdir))
    res = rid.identify_campaign(model, model.cycles)
    assert not res.usable and res.n_windows < rid.MIN_WINDOWS and "declutched coast" in res.note
