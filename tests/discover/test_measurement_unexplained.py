"""Measurement-chain section and the unexplained-residual scan on synthetic inputs with a known answer."""

import numpy as np
import pandas as pd
import pytest

from hhvalid.contracts import ClockOffset, FuelFit, SessionData
from hhvalid.discover import measurement, unexplained
from hhvalid.discover.traces import CycleTrace


def _session(sid, offset=None, power_w=None, rng=None, n=6000):
    idx = pd.Index(np.arange(n) * 0.1, name="time_s")
    frame = pd.DataFrame(index=idx)
    if power_w is not None:
        frame["logger_voltage_v"] = 27.5 + rng.normal(0, 0.05, n)
        frame["logger_current_a"] = power_w / 27.5 + rng.normal(0, 0.3, n)
    return SessionData("c", sid, "hybrid", 0.1, frame, pd.DataFrame(index=idx), (), offset)


def test_pooled_offset_inflates_by_birge_ratio():
    offs = [ClockOffset(0.30, 0.01, "xcorr"), ClockOffset(0.40, 0.01, "xcorr")]
    mean, se, birge = measurement.pooled_offset(offs)
    assert mean == pytest.approx(0.35)
    # chi² = 2·(0.05/0.01)² = 50 on 1 dof → Birge ratio √50
    assert birge == pytest.approx(np.sqrt(50.0))
    assert se == pytest.approx(0.01 / np.sqrt(2) * np.sqrt(50.0))


def test_can_time_offset_significance():
    s = [_session("a", ClockOffset(0.35, 0.01, "xcorr")), _session("b", ClockOffset(0.34, 0.012, "xcorr"))]
    e = measurement.can_time_offset(s)
    assert e.significant and e.ci[0] < 0.345 < e.ci[1]
    s0 = [_session("a", ClockOffset(0.004, 0.01, "xcorr")), _session("b", ClockOffset(-0.003, 0.01, "xcorr"))]
    assert not measurement.can_time_offset(s0).significant
    assert measurement.can_time_offset([_session("a")]).estimate is None


def test_logger_power_against_stated():
    rng = np.random.default_rng(0)
    stated = 300.0
    hi = measurement.logger_power([_session("a", power_w=500.0, rng=rng), _session("b", power_w=500.0, rng=rng)],
                                  stated)
    assert hi.significant and hi.estimate == pytest.approx(500.0, rel=0.01)
    ok = measurement.logger_power([_session("a", power_w=300.0, rng=rng), _session("b", power_w=300.0, rng=rng)],
                                  stated)
    assert not ok.significant and ok.ci[0] < stated < ok.ci[1]


def test_can_fuel_gain_from_fit():
    pts = pd.DataFrame()
    fit = FuelFit(1.08, 0.01, 0.0, 0.0, False, "F-test p=0.6", 6, 5, 0.002, pts, a_ci=(1.055, 1.105))
    e = measurement.can_fuel_gain(fit)
    assert e.significant and e.estimate == 1.08
    fit1 = FuelFit(1.004, 0.01, 0.0, 0.0, False, "F-test p=0.6", 6, 5, 0.002, pts)
    e1 = measurement.can_fuel_gain(fit1)  # CI from a_se with Student t on 5 dof
    assert not e1.significant and e1.ci[1] - e1.ci[0] == pytest.approx(2 * 2.5706 * 0.01, rel=1e-3)


def _trace(rng, n=6000, offset_at_standstill=0.0):
    t = np.arange(n) * 0.1
    v = np.where((t % 120) < 30, 0.0, 8.0 + 4 * np.sin(t / 7))
    fuel_m = 1e-3 + rng.normal(0, 2e-4, n)
    fuel_m = fuel_m + np.where(v < 0.1, offset_at_standstill, 0.0)
    meas = {"vehicle_speed_m_per_s": v, "fuel_rate_kg_per_s": fuel_m,
            "engine_speed_rad_per_s": np.full(n, 90.0)}
    sim = {"fuel_rate_kg_per_s": np.full(n, 1e-3)}
    return CycleTrace("s#1", "s", "hybrid", 1, 0.1, t, meas, sim)


def test_unexplained_finds_standstill_offset_and_nothing_on_noise():
    rng = np.random.default_rng(1)
    hit = unexplained.scan([_trace(rng, offset_at_standstill=2e-4), _trace(rng, offset_at_standstill=2e-4)],
                           idle_rad_per_s=80.0)
    assert hit and hit[0].condition == "standstill"
    assert hit[0].size_ci[0] < 2e-4 < hit[0].size_ci[1]
    assert unexplained.scan([_trace(rng), _trace(rng)], idle_rad_per_s=80.0) == []


def test_resting_accumulator_of_baseline_cycles_is_not_a_pressure_residual():
    # with the PTO disengaged the accumulator rests (here 30 bar above the model's initial pressure);
    # on a hybrid cycle the same offset is a residual
    from types import SimpleNamespace

    from hhvalid.discover.traces import make_trace

    rng = np.random.default_rng(2)

    def with_pressure(tr: CycleTrace, configuration: str) -> CycleTrace:
        n = tr.time_s.size
        meas = {**tr.meas, "hp_pressure_pa": np.full(n, 250e5) + rng.normal(0, 0.2e5, n)}
        sim = pd.DataFrame({"fuel_rate_kg_per_s": tr.sim["fuel_rate_kg_per_s"],
                            "hp_pressure_pa": np.full(n, 220e5)}, index=tr.time_s)
        cycle = SimpleNamespace(frame=pd.DataFrame(index=tr.time_s), key=tr.key, session_id=tr.session_id,
                                configuration=configuration, index=tr.index, measured_fuel_kg=None)
        return make_trace(cycle, sim, meas, tr.dt_s)

    base = [with_pressure(_trace(rng), "baseline") for _ in range(2)]
    assert all(tr.pressure_residual() is None for tr in base)
    assert not [h for h in unexplained.scan(base, idle_rad_per_s=80.0) if h.metric == "hp_pressure_pa"]
    hyb = with_pressure(_trace(rng), "hybrid")
    assert np.allclose(hyb.pressure_residual(), hyb.meas["hp_pressure_pa"] - 220e5)


def test_unexplained_must_clear_the_model_form_allowance_of_its_condition():
    # a 2e-4 kg/s standstill offset is found with no allowance; the same offset within the model-form
    # allowance measured for that metric and condition family is model form, not an unexplained load
    rng = np.random.default_rng(3)
    traces = [_trace(rng, offset_at_standstill=2e-4), _trace(rng, offset_at_standstill=2e-4)]
    key = unexplained.family_key("fuel_rate_kg_per_s", "standstill")
    hit = unexplained.scan(traces, idle_rad_per_s=80.0, allowance={})
    assert hit and hit[0].condition == "standstill" and hit[0].allowance == 0.0
    assert not [h for h in unexplained.scan(traces, idle_rad_per_s=80.0, allowance={key: 2.5e-4})
                if h.condition == "standstill"]
    # a family the clean campaigns did not measure takes the metric's largest allowance
    other = unexplained.family_key("fuel_rate_kg_per_s", "braking")
    assert unexplained.allowance_of("fuel_rate_kg_per_s", "standstill", {other: 3e-4}) == 3e-4
    assert unexplained.allowance_of("hp_pressure_pa", "standstill", {other: 3e-4}) == 0.0


def test_quantile_bands_are_grouped_by_their_third():
    rng = np.random.default_rng(4)
    traces = [_trace(rng), _trace(rng)]
    for tr in traces:
        tr.meas["coolant_temp_k"] = np.linspace(350.0, 365.0, tr.time_s.size)
    fams = {name: fam for name, (fam, _fn) in unexplained.conditions(traces, 80.0).items()}
    assert sorted(f for f in fams.values() if f.startswith("coolant")) == [
        "coolant temperature: lower third", "coolant temperature: middle third", "coolant temperature: switched",
        "coolant temperature: top tenth", "coolant temperature: upper third"]
    assert fams["standstill"] == "standstill"


def test_a_condition_holding_too_little_of_the_time_is_not_reported():
    # the same standstill offset confined to 60 samples of 12000 (0.5 % of the time, e.g. a pressure band
    # squeezed between tied quantiles) is significant and concentrated, but not a condition to act on
    rng = np.random.default_rng(5)
    traces = []
    for _ in range(2):
        tr = _trace(rng)
        v = tr.meas["vehicle_speed_m_per_s"]
        v[(v < 0.1) & (np.arange(v.size) >= 30)] = 1.0  # only the first 30 samples stay at standstill
        tr.meas["fuel_rate_kg_per_s"][:30] += 2e-3
        traces.append(tr)
    rows = [r for r in unexplained.condition_rows(traces, 80.0) if r["condition"] == "standstill"]
    assert rows and rows[0]["time_share"] < 0.02 and rows[0]["p"] < 1e-6
    assert not [h for h in unexplained.scan(traces, 80.0, allowance={}) if h.condition == "standstill"]
    assert [h for h in unexplained.scan(traces, 80.0, allowance={}, min_time_share=0.0)
            if h.condition == "standstill"]
