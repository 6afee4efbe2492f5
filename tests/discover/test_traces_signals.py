"""Discovery's traces read J1939 signals as trucks send them (hhvalid.drivesignals)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hhvalid.discover.traces import CycleTrace, motoring_declutched_measured

DT = 0.1


def _trace(gear, speed=None, **meas) -> CycleTrace:
    n = len(gear)
    t = np.arange(n) * DT
    m = {"gear": np.asarray(gear, float),
         "vehicle_speed_m_per_s": np.full(n, 8.0) if speed is None else np.asarray(speed, float)}
    m.update({k: np.asarray(v, float) for k, v in meas.items()})
    return CycleTrace("s/0", "s", "hybrid", 0, DT, t, m, {"gear": np.asarray(gear, float)})


def test_a_downshift_through_neutral_is_one_downshift_at_the_neutral_onset():
    tr = _trace([3] * 20 + [0] * 6 + [2] * 20)
    assert tr.measured_downshifts().tolist() == [20]
    # and the engaged gear is bridged, so the gear residual sees no phantom "neutral" gear
    assert np.all(tr.engaged_gear[20:26] == 3)


def test_an_upshift_through_neutral_is_no_downshift():
    tr = _trace([2] * 20 + [0] * 6 + [3] * 20)
    assert tr.measured_downshifts().size == 0


def test_a_stop_in_neutral_is_no_shift():
    speed = np.r_[np.full(20, 5.0), np.zeros(30), np.full(20, 5.0)]
    tr = _trace([3] * 20 + [0] * 30 + [1] * 20, speed)
    assert tr.measured_downshifts().size == 0


_DRIVELINE = SimpleNamespace(gear_ratios=(6.0, 3.5, 2.0, 1.4, 1.0), final_drive_ratio=4.0, wheel_radius_m=0.4)


def test_all_na_clutch_switch_falls_back_to_slip():
    n = 60
    v = np.full(n, 4.0)
    w_in = v / 0.4 * 4.0 * 2.0           # gear 3 engaged: 80 rad/s at the gearbox input
    w_e = np.r_[w_in[:30], np.full(30, 80.0 * 1.6)]  # clutched, then slipping hard (declutched)
    tr = _trace([3] * n, v, engine_speed_rad_per_s=w_e, pm_torque_nm=np.full(n, 50.0),
                clutch_engaged=np.full(n, np.nan))
    state, known = motoring_declutched_measured(tr, _DRIVELINE)
    # NaN must not read as 0 = "declutched everywhere": the clutched half is not declutched motoring
    assert not state[:30].any()
    assert state[30:].all()
    assert known.all()


def test_usable_clutch_switch_is_read_and_its_unknown_samples_stay_unknown():
    n = 40
    sw = np.r_[np.ones(10), np.zeros(10), np.full(20, np.nan)]
    tr = _trace([3] * n, engine_speed_rad_per_s=np.full(n, 80.0), pm_torque_nm=np.full(n, 50.0),
                clutch_engaged=sw)
    state, known = motoring_declutched_measured(tr, _DRIVELINE)
    assert not state[:10].any() and state[10:20].all()
    assert known[:20].all() and not known[20:].any()


def test_the_j1939_clutch_switch_as_sent_means_pressed_is_open():
    n = 20
    pressed = np.r_[np.zeros(10), np.ones(10)]  # SPN 598: 1 = pedal pressed = clutch open
    tr = _trace([3] * n, engine_speed_rad_per_s=np.full(n, 80.0), pm_torque_nm=np.full(n, 50.0),
                clutch_switch=pressed)
    state, known = motoring_declutched_measured(tr, _DRIVELINE)
    assert not state[:10].any() and state[10:].all() and known.all()
