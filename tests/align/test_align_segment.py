"""Segmentation into warm-up + cycles, driver lag, quarantine and exclusions."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hhvalid.align.cut import cut_session, distance_repeatability
from hhvalid.align.segment import driver_lag_s, find_cycles
from hhvalid.contracts import SessionData
from hhvalid.cycles import load_cycle
from hhvalid.manifest import Dyno

CYC = load_cycle("je05-midtown")
DYNO = Dyno(f0_n=505.0, f2_n_per_m2_per_s2=2.18, test_mass_kg=6600.0)


def _session(starts: list[float], *, lag_s: float = 0.6, scale: list[float] | None = None,
             drop_demand: bool = False) -> SessionData:
    r = 0.1
    t = np.arange(0, starts[-1] + CYC.duration_s + 30, r)
    demand = np.zeros_like(t)
    driven = np.zeros_like(t)
    for i, s in enumerate(starts):
        inside = (t >= s) & (t <= s + CYC.duration_s)
        demand[inside] = np.interp(t[inside] - s, CYC.time_s, CYC.speed_m_per_s)
        k = scale[i] if scale else 1.0
        driven[inside] = k * np.interp(t[inside] - s - lag_s, CYC.time_s, CYC.speed_m_per_s)
    cols = {"vehicle_speed_m_per_s": driven, "can_fuel_rate_m3_per_s": np.full(t.size, 1e-6)}
    if not drop_demand:
        cols["demand_speed_m_per_s"] = demand
    fr = pd.DataFrame(cols, index=pd.Index(t, name="time_s"))
    return SessionData("c", "s1", "baseline", r, fr, pd.DataFrame(index=fr.index), (), None)


def test_cycles_found_at_their_starts_with_the_driver_lag() -> None:
    starts = [15.0, 812.3, 1610.0]
    s = _session(starts)
    hits = find_cycles(s.frame.index.to_numpy(), s.frame["demand_speed_m_per_s"].to_numpy(),
                       np.interp(np.arange(0, CYC.duration_s, 0.1), CYC.time_s, CYC.speed_m_per_s), 0.1, 3)
    assert [h[0] for h in hits] == pytest.approx(starts, abs=0.051)
    cycles, notes = cut_session(s, template_t_s=CYC.time_s, template_m_per_s=CYC.speed_m_per_s, n_cycles=2,
                                warmup=True, dyno=DYNO)
    assert [c.index for c in cycles] == [0, 1, 2] and not notes
    assert all(c.quarantined is None for c in cycles)
    assert [c.lag_s for c in cycles] == pytest.approx([0.6] * 3, abs=0.02)
    assert cycles[1].frame.index[0] == 0.0 and cycles[1].t_start_logger_s == pytest.approx(812.3, abs=0.051)


def test_off_trace_cycle_is_quarantined_and_exclusions_carried() -> None:
    s = _session([15.0, 812.0, 1610.0], scale=[1.0, 1.0, 0.95])     # cycle 2 driven 5 % slow
    cycles, _ = cut_session(s, template_t_s=CYC.time_s, template_m_per_s=CYC.speed_m_per_s, n_cycles=2,
                            warmup=True, dyno=DYNO, exclusions={1: "driver distracted (log book)"})
    c0, c1, c2 = cycles
    assert c0.usable is False and c0.quarantined is None                # the warm-up is never "usable"
    assert c1.excluded == "driver distracted (log book)" and not c1.usable
    assert c2.quarantined is not None and "DR" in c2.quarantined
    assert c2.j2951["DR_pct"] == pytest.approx(-5.0, abs=0.2)


def test_fuel_sheet_times_used_without_demand_and_disagreement_quarantines() -> None:
    s = _session([15.0, 812.0], drop_demand=True)
    cycles, notes = cut_session(s, template_t_s=CYC.time_s, template_m_per_s=CYC.speed_m_per_s, n_cycles=1,
                                warmup=True, dyno=DYNO, sheet_times={0: (15.0, 780.0), 1: (812.0, 1577.0)})
    assert [c.t_start_logger_s for c in cycles] == [15.0, 812.0] and "fuel sheet" in notes[0]
    s2 = _session([15.0, 812.0])
    cycles2, _ = cut_session(s2, template_t_s=CYC.time_s, template_m_per_s=CYC.speed_m_per_s, n_cycles=1,
                             warmup=True, dyno=DYNO, sheet_times={0: (15.0, 780.0), 1: (830.0, 1595.0)})
    assert cycles2[0].quarantined is None
    assert cycles2[1].quarantined is not None and "fuel sheet" in cycles2[1].quarantined


def test_driver_lag_sign() -> None:
    t = np.arange(0, 300, 0.1)
    v = np.interp(t, CYC.time_s, CYC.speed_m_per_s)
    assert driver_lag_s(t, v, np.interp(t - 1.25, t, v), 0.1) == pytest.approx(1.25, abs=0.02)
    assert driver_lag_s(t, v, np.interp(t + 0.4, t, v), 0.1) == pytest.approx(-0.4, abs=0.02)


def test_distance_repeatability_cov() -> None:
    s = _session([15.0, 812.0, 1610.0, 2408.0], scale=[1.0, 1.0, 1.003, 0.997])
    cycles, _ = cut_session(s, template_t_s=CYC.time_s, template_m_per_s=CYC.speed_m_per_s, n_cycles=3,
                            warmup=True, dyno=DYNO)
    rep = distance_repeatability(cycles)
    d = np.array([1.0, 1.003, 0.997])
    assert rep["n"] == 3 and rep["cov_pct"] == pytest.approx(100 * d.std(ddof=1) / d.mean(), rel=0.05)


def test_analysis_window_cuts_the_midtown_part_of_a_full_je05() -> None:
    full = load_cycle("je05")
    r = 0.1
    starts = [10.0, 10.0 + full.duration_s + 20.0]
    t = np.arange(0, starts[-1] + full.duration_s + 20, r)
    demand = np.zeros_like(t)
    for s in starts:
        inside = (t >= s) & (t <= s + full.duration_s)
        demand[inside] = np.interp(t[inside] - s, full.time_s, full.speed_m_per_s)
    fr = pd.DataFrame({"vehicle_speed_m_per_s": np.interp(t - 0.5, t, demand), "demand_speed_m_per_s": demand,
                       "can_fuel_rate_m3_per_s": 1e-6}, index=pd.Index(t, name="time_s"))
    s = SessionData("c", "s1", "baseline", r, fr, pd.DataFrame(index=fr.index), (), None)
    cycles, _ = cut_session(s, template_t_s=full.time_s, template_m_per_s=full.speed_m_per_s, n_cycles=1,
                            warmup=True, dyno=DYNO, window_s=(644.0, 1409.0))
    # the paper analysed JE05's midtown part, 644–1409 s (765 s)
    assert [c.t_start_logger_s for c in cycles] == pytest.approx([s0 + 644.0 for s0 in starts], abs=0.051)
    assert cycles[1].frame.index[-1] == pytest.approx(765.0, abs=0.11)
    mid = load_cycle("je05-midtown")
    np.testing.assert_allclose(cycles[1].frame["demand_speed_m_per_s"].to_numpy(),
                               np.interp(cycles[1].frame.index.to_numpy(), mid.time_s, mid.speed_m_per_s), atol=0.05)
