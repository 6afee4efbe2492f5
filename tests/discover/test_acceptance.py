"""Acceptance on the reported interval, session folds and the within-condition placebo."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hhvalid.discover import acceptance
from hhvalid.discover.engine import interval_failure
from hhvalid.discover.fitting import fold_groups
from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoSummary,
    ParameterEstimate,
    Rejected,
)
from hhvalid.discover.result import DiscoveryResult


@pytest.fixture
def no_file(monkeypatch):
    monkeypatch.setattr(acceptance, "discovery_allowance", lambda: {})


def test_log_scale_interval_must_clear_the_allowance(no_file):
    a = acceptance.MEASURED_ALLOWANCE["ddpm.leakage_scale"]
    # an interval of scale 2.27 [−11.2, 16.2] contains the stated 1: it cannot pass (issue 12)
    assert not acceptance.judge_interval("ddpm.leakage_scale", (-11.2, 16.2), 1.0).excludes
    # wholly above, but its near edge within the allowance of the stated value: not enough
    near = math.exp(0.5 * a)
    v = acceptance.judge_interval("ddpm.leakage_scale", (near, 5.0), 1.0)
    assert v.scale == "log" and not v.excludes and -a < v.margin < 0
    far = math.exp(2.0 * a)
    assert acceptance.judge_interval("ddpm.leakage_scale", (far, 5.0), 1.0).excludes
    # a leak is a mechanism only when larger than stated: an interval below it never passes
    assert not acceptance.judge_interval("ddpm.leakage_scale", (0.2, 1 / far), 1.0).excludes
    # τ may be off either way: below the stated value counts the same on the log scale
    t = acceptance.MEASURED_ALLOWANCE["accumulator.tau_s"]
    assert acceptance.judge_interval("accumulator.tau_s", (100.0, 500.0 * math.exp(-2 * t)), 500.0).excludes
    assert acceptance.judge_interval("accumulator.tau_s", (500.0 * math.exp(2 * t), 5e3), 500.0).excludes


def test_the_reported_interval_is_the_statistical_one_widened_by_the_allowance(no_file):
    a = acceptance.MEASURED_ALLOWANCE["ddpm.leakage_scale"]
    v = acceptance.judge_interval("ddpm.leakage_scale", (5.0, 2.0), 1.0)   # either order
    assert v.statistical == (2.0, 5.0)
    assert v.ci == pytest.approx((2.0 * math.exp(-a), 5.0 * math.exp(a)), rel=1e-12)  # log scale: a factor
    # the gate on the reported interval is the statistical near edge beyond the allowance
    assert v.margin == pytest.approx(math.log(2.0) - a, rel=1e-12)
    w = acceptance.MEASURED_ALLOWANCE["engine.idle_extra_power_w"]
    lin = acceptance.judge_interval("engine.idle_extra_power_w", (600.0, 900.0), 0.0)
    assert lin.ci == pytest.approx((600.0 - w, 900.0 + w)) and lin.margin == pytest.approx(600.0 - w)
    assert "statistical 600…900" in lin.describe() and "against the stated 0" in lin.describe()


def test_linear_scale_for_additive_parameters(no_file):
    a = acceptance.MEASURED_ALLOWANCE["engine.idle_extra_power_w"]
    v = acceptance.judge_interval("engine.idle_extra_power_w", (a + 10.0, 2000.0), 0.0)
    assert v.scale == "linear" and v.excludes
    assert not acceptance.judge_interval("engine.idle_extra_power_w", (a - 10.0, 2000.0), 0.0).excludes
    assert not acceptance.judge_interval("engine.idle_extra_power_w", None, 0.0).excludes


def test_allowance_file_overrides_the_measured_default(monkeypatch):
    monkeypatch.setattr(acceptance, "discovery_allowance", lambda: {"ddpm.leakage_scale": 0.9})  # [discovery.parameters]
    assert acceptance.allowance("ddpm.leakage_scale")[0] == 0.9
    assert not acceptance.judge_interval("ddpm.leakage_scale", (2.0, 3.0), 1.0).excludes  # log 2 = 0.69


def test_the_valve_close_route_is_judged_with_its_own_allowance(monkeypatch):
    # the valve closes and the sags' cooling fit read the leak by different routes: each its own allowance
    from hhvalid.discover.mechanisms.pump_leakage import VALVE_CLOSE_ROUTE

    monkeypatch.setattr(acceptance, "discovery_allowance",
                        lambda: {"ddpm.leakage_scale": 0.3, f"ddpm.leakage_scale@{VALVE_CLOSE_ROUTE}": 1.1})
    assert acceptance.allowance("ddpm.leakage_scale")[0] == 0.3
    a, src = acceptance.allowance("ddpm.leakage_scale", VALVE_CLOSE_ROUTE)
    assert a == 1.1 and VALVE_CLOSE_ROUTE in src
    ci = (2.0, 3.0)  # log 2 = 0.69: clears 0.3, not 1.1
    assert acceptance.judge_interval("ddpm.leakage_scale", ci, 1.0).excludes
    assert not acceptance.judge_interval("ddpm.leakage_scale", ci, 1.0, route=VALVE_CLOSE_ROUTE).excludes


def _finding(kind, parameters):
    gain = FindingGain("fuel", "fuel", 1.0, 0.5, 1.0, "", (), LocoSummary(0.5, 1.0, "cycle", ()))
    return Finding("road_load_error", kind, "", FindingEvidence("t", 3.0, 0.001, 0.01, 0.001, "cruise", 10),
                   tuple(parameters), gain)


def test_a_finding_fails_unless_one_of_its_intervals_clears(no_file):
    ok = acceptance.judge_interval("road_load.f0_scale", (1.08, 1.12), 1.0)
    bad = acceptance.judge_interval("road_load.f2_scale", (0.98, 1.12), 1.0)
    f0 = ParameterEstimate("road_load.f0_scale", 1.1, 1.0, (1.08, 1.12), interval=ok)
    f2 = ParameterEstimate("road_load.f2_scale", 1.05, 1.0, (0.98, 1.12), interval=bad)
    assert interval_failure(_finding("continuous", [f0, f2])) == ""
    why = interval_failure(_finding("continuous", [f2]))
    assert "holds the stated value" in why and "road_load.f2_scale " in why
    assert "(statistical 0.98…1.12 ± allowance" in why and "against the stated 1" in why
    no_ci = ParameterEstimate("road_load.f2_scale", 1.0, 1.0, None, interval=acceptance.judge_interval(
        "road_load.f2_scale", None, 1.0))
    assert "road_load.f2_scale: no reported interval" in interval_failure(_finding("continuous", [no_ci]))
    assert interval_failure(_finding("structural", [])) == ""


def test_folds_are_sessions_when_there_are_two():
    cyc = [SimpleNamespace(session_id=s, key=f"{s}/{i}") for s in ("a", "b") for i in range(2)]
    by, groups = fold_groups(cyc)
    assert by == "session" and [[c.key for c in g] for g in groups] == [["a/0", "a/1"], ["b/0", "b/1"]]
    by, groups = fold_groups(cyc[:2])
    assert by == "cycle" and len(groups) == 2


def _windows(rng, effect):
    """Standstill-like windows (residual referenced to each window's start), zeros between them."""
    n, r, x, mk = 4000, np.zeros(4000), np.zeros(4000), np.zeros(4000, bool)
    for a in range(100, n - 300, 400):
        L = int(rng.integers(150, 300))
        shape = np.arange(L) / L
        x[a:a + L] = shape * rng.uniform(0.5, 2.0)
        r[a:a + L] = effect * x[a:a + L] + np.cumsum(rng.normal(0, 0.02, L))
        r[a:a + L] -= r[a]
        mk[a + 1:a + L] = True
    return r, x, mk


def testwithin_condition_placebo_can_fail_and_can_reject():
    from hhvalid.discover.signatures import within_condition_placebo

    rng = np.random.default_rng(3)
    null = [_windows(rng, 0.0) for _ in range(3)]
    t0, tp0 = within_condition_placebo([(r, x[:, None], m) for r, x, m in null], [x for _, x, _ in null], rng)
    p0 = (1 + np.sum(np.abs(tp0) >= abs(t0))) / (1 + tp0.size)
    assert p0 > 0.05  # no effect: the placebo does not reject (it is not stuck at its floor)
    eff = [_windows(rng, 1.0) for _ in range(3)]
    t1, tp1 = within_condition_placebo([(r, x[:, None], m) for r, x, m in eff], [x for _, x, _ in eff], rng)
    assert (1 + np.sum(np.abs(tp1) >= abs(t1))) / (1 + tp1.size) < 0.01


def _clean(findings=(), rejected=()):
    return DiscoveryResult(campaign="clean", from_variant=None, findings=tuple(findings), measurement=(),
                           rejected=tuple(rejected), unexplained=(), gain=Gain((), {}), overrides={})


def _rejected(mechanism, parameter, change, stated):
    return Rejected(mechanism, "no held-out gain", 1.0, 0.5, 0.5, 0.5, {parameter: change}, {}, "", {parameter: stated})


def test_allowance_from_clean_takes_the_largest_deviation_on_the_natural_scale():
    def clean(leak_change, idle_change):
        return _clean(rejected=[_rejected("pump_leakage", "ddpm.leakage_scale", leak_change, 1.0),
                                _rejected("idle_fuel_offset", "engine.idle_extra_power_w", idle_change, 0.0),
                                _rejected("gear_strategy", "driveline.gear_strategy", "initial", "realistic")])
    a = acceptance.allowance_from_clean([clean(0.1, -40.0), clean(-0.2, 25.0)])
    assert a["ddpm.leakage_scale"] == pytest.approx(abs(math.log(0.8)))
    assert a["engine.idle_extra_power_w"] == pytest.approx(40.0)
    assert "driveline.gear_strategy" not in a


def test_a_finding_on_a_clean_campaign_counts_as_model_form():
    tau = ParameterEstimate("accumulator.tau_s", 408.0, 500.0, (390.0, 430.0),
                            interval=acceptance.judge_interval("accumulator.tau_s", (390.0, 430.0), 500.0))
    j = _clean(findings=[_finding("continuous", [tau])])
    assert acceptance.clean_deviations(j)["accumulator.tau_s"] == pytest.approx(math.log(500 / 408))


def test_a_second_session_is_held_out_before_screening_and_a_single_one_is_said_to_be():
    from hhvalid.discover.engine import session_holdout

    def cyc(session, cfg, i):
        return SimpleNamespace(key=f"{session}#{i}", session_id=session, configuration=cfg, index=i)

    cycles = [cyc("baseline-1", "baseline", 0), cyc("baseline-1", "baseline", 1), cyc("hybrid-1", "hybrid", 0),
              cyc("hybrid-1", "hybrid", 1), cyc("hybrid-2", "hybrid", 0), cyc("hybrid-2", "hybrid", 1)]
    screened, held, statement = session_holdout(cycles)
    assert [c.key for c in held] == ["hybrid-2#0", "hybrid-2#1"]
    assert all(c.session_id != "hybrid-2" for c in screened) and len(screened) == 4
    assert statement["hybrid"]["held_out_before_screening"] == "hybrid-2"
    assert statement["baseline"]["held_out_before_screening"] is None
    assert "one session" in statement["baseline"]["note"]
    # one session per configuration (the rig's and the sample's campaigns): nothing is held out
    screened, held, statement = session_holdout(cycles[:4])
    assert held == [] and len(screened) == 4 and all(v["held_out_before_screening"] is None for v in statement.values())


def test_a_route_with_its_own_measured_allowance_is_judged_on_it(monkeypatch):
    # the coast-down measures road load apart from the engine map: its clean-campaign deviation is its own
    table = {"road_load.f0_scale": 0.055, "road_load.f0_scale@coast_down": 0.004}
    monkeypatch.setattr(acceptance, "discovery_allowance", lambda: table)
    ci = (1.035, 1.055)  # a 4.5 % road load error, ± 1 %
    assert not acceptance.judge_interval("road_load.f0_scale", ci, 1.0).excludes      # cycle-fuel route
    v = acceptance.judge_interval("road_load.f0_scale", ci, 1.0, route="coast_down")
    assert v.excludes and v.allowance == 0.004 and "(coast_down)" in v.allowance_source
    # a route without its own measurement falls back on the parameter's general allowance
    assert acceptance.allowance("road_load.f2_scale", "coast_down") == acceptance.allowance("road_load.f2_scale")


def test_a_fold_without_evidence_is_reported_as_such_not_as_instability():
    from hhvalid.discover.engine import stability_failure
    from hhvalid.discover.fitting import Fold, Loco

    name = "ddpm.pto_torque_limit_nm"
    start = {f"{name}:start": 500.0}
    one = Loco("m", (Fold("hybrid-1#1", 10.0, 5.0, {name: 380.0}),), values=start, by="cycle",
               skipped=("hybrid-1#2",))
    assert stability_failure(one, {name: 385.0}).startswith("estimated in only 1 of 2 cycle folds")
    agree = Loco("m", (Fold("a", 10.0, 5.0, {name: 380.0}), Fold("b", 10.0, 5.0, {name: 390.0})), values=start)
    assert stability_failure(agree, {name: 385.0}) == ""
    # control: two folds that disagree in sign are unstable, whatever else
    split = Loco("m", (Fold("a", 10.0, 5.0, {name: 380.0}), Fold("b", 10.0, 5.0, {name: 520.0})), values=start)
    assert stability_failure(split, {name: 385.0}).startswith("unstable across folds")
