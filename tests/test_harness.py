"""The detection harness and the model-form allowance file (no campaign is built here)."""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

from hhvalid import harness
from hhvalid.allowance import discovery_allowance, load_allowance, unexplained_allowance
from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoSummary,
    MeasurementEntry,
    ParameterEstimate,
    Unexplained,
)
from hhvalid.discover.result import DiscoveryResult
from hhvalid.errors import HhvalidError
from hhvalid.rig.effects import EFFECTS, OUT_OF_CATALOGUE


def test_every_effect_has_a_physical_range():
    assert set(harness.PHYSICAL_RANGES) == set(EFFECTS) | set(OUT_OF_CATALOGUE)


@pytest.mark.parametrize("mechanism", sorted(harness.PHYSICAL_RANGES))
def test_amplitudes_lie_in_their_range_and_near_limit_at_the_mild_end(mechanism):
    rng = np.random.default_rng(3)
    for _ in range(50):
        for near in (False, True):
            amp = harness.draw_amplitude(mechanism, rng, near_limit=near)
            for name, spec in harness.PHYSICAL_RANGES[mechanism].items():
                if len(spec) == 1:
                    assert amp[name] == spec[0]
                    continue
                lo, hi, _ = spec
                x = abs(amp[name]) if mechanism == "can_time_offset" else amp[name]
                assert min(lo, hi) - 1e-12 <= x <= max(lo, hi) + 1e-12
                if near:  # the first quarter from the mild end (log scale for log ranges)
                    f = (np.log(x / lo) / np.log(hi / lo)) if spec[2] else (x - lo) / (hi - lo)
                    assert f <= 0.25 + 1e-9


def test_cases_have_clean_controls_and_no_out_of_catalogue_effect_on_the_shared_plant():
    cs = harness.cases(seeds=range(5), amplitudes=2, clean_seeds=range(3))
    for plant in harness.PLANTS:
        mine = [c for c in cs if c.plant == plant]
        assert sum(not c.hidden for c in mine) == 3
        for m in ("pump_leakage", "precharge_loss"):
            assert sum(c.hidden == {m} for c in mine) == 10       # 5 seeds × 2 amplitudes
        assert sum(c.hidden == {"gear_strategy"} for c in mine) == 5  # a fixed value: one per seed
    assert not any("coolant_fan" in c.hidden for c in cs if c.plant == "shared")
    assert any("coolant_fan" in c.hidden for c in cs if c.plant == "independent")
    pair = harness.cases(plants=["independent"], mechanisms=[], seeds=[0], clean_seeds=[],
                         pairs=[("pump_leakage", "idle_fuel_offset")])
    assert [c.hidden for c in pair] == [frozenset({"pump_leakage", "idle_fuel_offset"})]


def test_the_harness_never_caches_under_reports(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(HhvalidError, match="reports"):
        harness.harness_root(tmp_path / "reports" / "x")
    monkeypatch.setenv("HHVALID_HARNESS_CACHE", str(tmp_path / "reports"))
    with pytest.raises(HhvalidError):
        harness.harness_root()
    monkeypatch.setenv("HHVALID_HARNESS_CACHE", str(tmp_path / "cache"))
    assert harness.harness_root() == (tmp_path / "cache").resolve()


def _results():
    c = harness.Case
    return [
        (c("independent", 0, {}), set()),                                              # clean, nothing named
        (c("independent", 1, {}), {"pump_leakage"}),                                   # clean, a false alarm
        (c("independent", 0, {"pump_leakage": {"k": 20.0}}), {"pump_leakage"}),        # hit
        (c("independent", 1, {"pump_leakage": {"k": 9.0}}), set()),                    # miss
        (c("independent", 0, {"coolant_fan": {"power_w": 3000.0}}), {"unexplained"}),  # out of catalogue
        (c("shared", 0, {"idle_fuel_offset": {"power_w": 900.0}}), {"idle_fuel_offset", "pump_leakage"}),
    ]


def test_detection_table_counts_hits_and_false_alarms_per_plant():
    rows = {(r["plant"], r["mechanism"]): r for r in harness.detection_table(_results())}
    leak = rows[("independent", "pump_leakage")]
    assert (leak["named_where_hidden"], leak["hidden"]) == (1, 2)
    assert (leak["named_where_not_hidden"], leak["not_hidden"]) == (1, 3)
    fan = rows[("independent", "coolant_fan")]
    assert (fan["named_where_hidden"], fan["hidden"], fan["named_where_not_hidden"]) == (1, 1, 0)
    assert rows[("independent", "(exact)")]["named_where_hidden"] == 3   # clean-0, hit, fan
    idle = rows[("shared", "idle_fuel_offset")]
    assert (idle["named_where_hidden"], idle["hidden"]) == (1, 1)
    assert rows[("shared", "pump_leakage")]["named_where_not_hidden"] == 1
    assert rows[("shared", "(exact)")]["named_where_hidden"] == 0
    text = harness.format_table(list(rows.values()))
    assert "| independent | pump_leakage | 1 of 2 | 1 of 3 |" in text


def test_the_fuel_rate_gain_every_ecu_has_does_not_spoil_an_exact_match():
    c = harness.Case
    rows = {r["plant"]: r for r in harness.detection_table([
        (c("shared", 0, {}), {"can_fuel_gain"}),                                       # exact: the ECU's own error
        (c("shared", 1, {}), {"can_fuel_gain", "pump_leakage"}),                       # not exact: a false alarm
        (c("shared", 2, {"can_fuel_gain": {"gain": 1.1}}), set()),                     # not exact: a hidden gain missed
    ]) if r["mechanism"] == "(exact)"}
    assert rows["shared"]["named_where_hidden"] == 1


def test_a_discovery_that_names_everything_shows_every_false_alarm():
    everything = set(harness.PHYSICAL_RANGES) | {harness.UNEXPLAINED}
    res = [(c, everything) for c, _ in _results()]
    for r in harness.detection_table(res):
        if r["mechanism"] != "(exact)":
            assert r["named_where_not_hidden"] == r["not_hidden"]


def _discovery(findings=(), measurement=(), unexplained=()):
    gain = FindingGain("fuel", "fuel", 1.0, 0.5, 1.0, "", (), LocoSummary(0.5, 1.0, "cycle", ()))
    ev = FindingEvidence("t", 3.0, 0.001, 0.01, 0.001, "standstill", 10)
    found = tuple(Finding(m, "continuous", "", ev, (ParameterEstimate("ddpm.leakage_scale", 2.0, 1.0, None),), gain)
                  for m in findings)
    return DiscoveryResult(campaign="c", from_variant=None, findings=found, measurement=tuple(measurement),
                           rejected=(), unexplained=tuple(unexplained), gain=Gain((), {}), overrides={})


def test_named_in_findings_reads_a_discovery_result():
    fan = Unexplained("fuel_rate_kg_per_s", "speed > 50 km/h", "speed", 2e-4, (1e-4, 3e-4), 5e-5, 1e-6, 3.0, 0.2,
                      "unexplained residual, concentrated in speed > 50 km/h")
    res = _discovery(["pump_leakage"], [MeasurementEntry("can_time_offset", 0.3, 0.0, (0.25, 0.35), True, "s"),
                                        MeasurementEntry("logger_power", 300.0, 300.0, (290.0, 310.0), False, "W")],
                     [fan])
    assert harness.named_in_findings(res) == {"pump_leakage", "can_time_offset", "unexplained"}
    assert harness.named_in_findings(DiscoveryResult.from_json(res.to_json())) == harness.named_in_findings(res)
    assert harness.named_in_findings(_discovery()) == set()


def test_the_shipped_allowance_loads():
    a = load_allowance()
    for q in ("fuel_economy_pct.baseline", "fuel_economy_pct.hybrid", "accumulator_energy_pct", "pressure_rmse_pa"):
        s = a.get(q)
        assert 0 < s.rms <= s.max_abs and s.n >= 6   # ≥ 3 seeds × 2 cycles
    assert "bench_model_form.py" in a.command and len(a.campaigns) >= 6
    with pytest.raises(HhvalidError, match="no model-form allowance"):
        a.get("fuel_rate_pct")


def test_allowance_round_trip_and_bad_files(tmp_path):
    m = {"fuel_economy_pct": {"hybrid": {"rms": 2.0, "max_abs": 3.0, "n": 4}},
         "pressure_rmse_pa": {"rms": 1e5, "max_abs": 2e5, "n": 4}, "rows": []}
    p = harness.write_allowance(m, tmp_path / "a.toml", "cmd x", ["c1", "c2"])
    a = load_allowance(p)
    assert a.get("fuel_economy_pct.hybrid").max_abs == 3.0 and a.campaigns == ("c1", "c2")
    (tmp_path / "b.toml").write_text("schema_version = 7\n", encoding="utf-8")
    with pytest.raises(HhvalidError, match="schema_version"):
        load_allowance(tmp_path / "b.toml")
    with pytest.raises(HhvalidError, match="not found"):
        load_allowance(tmp_path / "none.toml")


def test_discovery_allowance_round_trip_keeps_the_validate_part(tmp_path):
    m = {"fuel_economy_pct": {"hybrid": {"rms": 2.0, "max_abs": 3.0, "n": 4}}, "rows": []}
    p = harness.write_allowance(m, tmp_path / "a.toml", "cmd v", ["c1"])
    d = {"parameters": {"accumulator.tau_s": 0.5}, "unexplained": {"hp_pressure_pa | standstill": 1e5}, "rows": []}
    harness.write_discovery_allowance(d, p, "cmd d", ["c1", "c2"])
    assert load_allowance(p).get("fuel_economy_pct.hybrid").max_abs == 3.0   # validate part kept
    assert discovery_allowance(p) == {"accumulator.tau_s": 0.5}
    assert unexplained_allowance(p) == {"hp_pressure_pa | standstill": 1e5}
    harness.write_allowance(m, p, "cmd v2", ["c1"])   # and the other way round
    assert discovery_allowance(p) == {"accumulator.tau_s": 0.5} and load_allowance(p).command == "cmd v2"
    assert "# [discovery] measured with: cmd d" in p.read_text(encoding="utf-8")


def test_the_shipped_discovery_allowance_names_its_measurement():
    doc = tomllib.loads((resources.files("hhvalid") / "data" / "model_form_allowance.toml").read_text(encoding="utf-8"))
    disc = doc["discovery"]
    assert "bench_model_form.py --part discovery" in disc["command"]
    # clean controls of both plants, ≥ 3 seeds each
    assert sum(c.startswith("shared/") for c in disc["campaigns"]) >= 3
    assert sum(c.startswith("independent/") for c in disc["campaigns"]) >= 3
    params = discovery_allowance()
    assert {"accumulator.tau_s", "ddpm.leakage_scale", "accumulator.precharge_pa"} <= set(params)
    assert all(v >= 0 for v in params.values()) and unexplained_allowance()


def _leak_finding(ci, value=2.0):
    gain = FindingGain("fuel", "fuel", 1.0, 0.5, 1.0, "", (), LocoSummary(0.5, 1.0, "cycle", ()))
    ev = FindingEvidence("t", 3.0, 0.001, 0.01, 0.001, "standstill", 10)
    return Finding("pump_leakage", "continuous", "", ev, (ParameterEstimate("ddpm.leakage_scale", value, 1.0, ci),),
                   gain)


def _with(findings):
    return DiscoveryResult(campaign="c", from_variant=None, findings=tuple(findings), measurement=(), rejected=(),
                           unexplained=(), gain=Gain((), {}), overrides={})


def test_truth_in_interval_reads_the_rigs_true_value():
    truth = {"ddpm.leakage_scale": 14.0}
    assert harness.truth_in_interval(_with([_leak_finding((12.0, 16.0))]), truth) == {"pump_leakage"}
    assert harness.truth_in_interval(_with([_leak_finding((16.0, 12.0))]), truth) == {"pump_leakage"}  # any order
    assert harness.truth_in_interval(_with([_leak_finding((2.0, 5.0))]), truth) == frozenset()   # misses the truth
    assert harness.truth_in_interval(_with([_leak_finding(None)]), truth) == frozenset()          # no interval
    assert harness.truth_in_interval(_with([_leak_finding((12.0, 16.0))]), {}) == frozenset()     # truth unknown
    # a parameter without a recorded truth is not judged; the others still are
    two = _leak_finding((12.0, 16.0))
    extra = ParameterEstimate("driveline.upshift_engine_speed_rad_per_s", 230.0, 200.0, (220.0, 240.0))
    both = _with([Finding(two.mechanism, two.kind, two.story, two.evidence, (*two.parameters, extra), two.gain)])
    assert harness.truth_in_interval(both, truth) == {"pump_leakage"}
    assert harness.truth_in_interval(both, {"ddpm.leakage_scale": 3.0}) == frozenset()


def test_the_table_counts_named_alone_with_the_truth_in_its_interval():
    c = harness.Case
    leak = {"pump_leakage": {"k": 14.0}}
    truth = {"vehicle_truth": {"ddpm.leakage_scale": 14.0}}
    results = [
        harness.outcome(c("shared", 0, leak), _with([_leak_finding((12.0, 16.0))]), truth),   # alone, covered
        harness.outcome(c("shared", 1, leak), _with([_leak_finding((2.0, 5.0))]), truth),     # alone, missed
        (c("shared", 2, leak), {"pump_leakage", "idle_fuel_offset"}, {"pump_leakage"}),     # covered, not alone
        (c("shared", 3, leak), {"pump_leakage", "can_fuel_gain"}, {"pump_leakage"}),        # the ECU's gain aside
    ]
    # hidden with another: counted where hidden, not among the cases hidden alone
    pair = (c("shared", 4, {**leak, "idle_fuel_offset": {"power_w": 900.0}}), {"pump_leakage"}, {"pump_leakage"})
    row = next(r for r in harness.detection_table(results + [pair]) if r["mechanism"] == "pump_leakage")
    assert (row["named_where_hidden"], row["hidden"], row["hidden_alone"]) == (5, 5, 4)
    assert row["named_alone_truth_in_interval"] == 2
    row = next(r for r in harness.detection_table(results) if r["mechanism"] == "pump_leakage")
    assert (row["named_where_hidden"], row["named_alone_truth_in_interval"], row["hidden"]) == (4, 2, 4)
    assert "| shared | pump_leakage | 4 of 4 | 0 of 0 | 2 of 4 |" in harness.format_table([row])
    # names only (no findings record): the column is left out rather than counted as misses
    names_only = harness.detection_table([(c("shared", 0, leak), {"pump_leakage"})])
    assert "named_alone_truth_in_interval" not in next(r for r in names_only if r["mechanism"] == "pump_leakage")


def test_random_amplitudes_are_drawn_over_the_whole_range():
    cs = harness.cases(plants=["shared"], mechanisms=["pump_leakage"], seeds=range(40), amplitudes=1,
                       clean_seeds=[], near_limit_first=False)
    lo, hi, _ = harness.PHYSICAL_RANGES["pump_leakage"]["k"]
    f = [np.log(c.effects["pump_leakage"]["k"] / lo) / np.log(hi / lo) for c in cs]
    # 40 uniform draws: none above the first quarter has probability 0.25**40
    assert max(f) > 0.25 and all(0.0 <= x <= 1.0 for x in f)
