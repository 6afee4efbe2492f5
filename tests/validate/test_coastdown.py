"""Road load from declutched coast-downs on synthetic coasts with known coefficients
(hhvalid.validate.coastdown)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.model.roadload import equivalent_mass_kg
from hhvalid.validate import coastdown as rid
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
    # six coasts, each cut into its 10 km/h bands (a 25 s coast from 25 m/s crosses two band borders)
    assert res.usable and res.n_coasts == 6 and res.n_windows >= 6 and res.n_coast_downs == 0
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


def test_a_coast_is_cut_into_speed_bands_each_a_window_of_min_length():
    t = np.arange(0.0, 150.0, 0.1)
    v = 22.0 - 0.13 * t  # 22 → 2.5 m/s: the coast-down's range
    bands = rid.speed_bands(t, v)
    assert len(bands) == 7  # 79 → 9 km/h: the bands 70-80, ..., 10-20 and the 9-10 piece joined to its neighbour
    assert np.array_equal(np.concatenate(bands), np.arange(t.size))  # every sample in one window, in order
    assert all(t[b[-1]] - t[b[0]] >= rid.MIN_COAST_S for b in bands)


def test_a_torque_sensor_spike_does_not_break_a_coast():
    t = np.arange(0.0, 60.0, 0.1)
    tq = np.zeros(t.size)
    tq[300] = 6.0  # one 100 ms spike above the zero-torque limit
    mask = rid.coast_mask(t, 20.0 - 0.1 * t, np.ones(t.size, bool), pm_torque_nm=tq)
    assert mask[280:320].all()
    tq[300:320] = 30.0  # a torque held for 2 s is a torque
    mask = rid.coast_mask(t, 20.0 - 0.1 * t, np.ones(t.size, bool), pm_torque_nm=tq)
    assert not mask[300:320].any()


def test_the_test_mass_uncertainty_widens_both_intervals_on_the_log_scale():
    veh = load_vehicle("paper-truck")
    rng = np.random.default_rng(5)
    cycles = [_coast_cycle(veh, 1.0, 1.0, rng, f"baseline-1#{i}") for i in (1, 2)]
    args = (cycles, lambda c: veh, lambda c: c.frame["open"].to_numpy() > 0.5)
    bare, with_u = rid.identify_road_load(*args), rid.identify_road_load(*args, mass_u_kg=60.0)
    m = float(equivalent_mass_kg(veh, 0.0))
    for ci0, ci1 in ((bare.f0_ci, with_u.f0_ci), (bare.f2_ci, with_u.f2_ci)):
        h0, h1 = 0.5 * np.log(ci0[1] / ci0[0]), 0.5 * np.log(ci1[1] / ci1[0])
        assert h1 == pytest.approx(np.hypot(h0, 1.96 * 60.0 / m), rel=1e-3)


#: a coast-down campaign of each plant: the warm-up and one cycle per session, 20 Hz logging
def test_the_ddpm_drag_at_the_wheels_is_its_power_over_the_speed():
    t = np.arange(0.0, 10.0, 0.1)
    v = np.full(t.size, 20.0)
    f = rid.pm_wheel_force_n(t, v, np.full(t.size, -3.0), np.full(t.size, 300.0))
    assert f == pytest.approx(np.full(t.size, -3.0 * 300.0 / 20.0))  # T·ω/v: −45 N of drag
    assert np.all(rid.pm_wheel_force_n(t, v, None, None) == 0.0)  # no DDPM logged: none fitted
    assert np.all(rid.pm_wheel_force_n(t, v, np.zeros(t.size), None) == 0.0)  # no shaft speed: no correction
    w = np.full(t.size, 300.0)
    w[50] = np.nan  # a logged channel's missing sample: unknown there (±0.5 s around it)
    f = rid.pm_wheel_force_n(t, v, np.full(t.size, -3.0), w)
    assert np.isnan(f[50]) and np.isfinite(f[:40]).all() and np.isfinite(f[60:]).all()
