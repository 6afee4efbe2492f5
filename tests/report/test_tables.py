"""Designed tables and reader's names: digits set by the uncertainty, units in headers, no machine keys."""

from __future__ import annotations

import math

import pytest

from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoSummary,
    ParameterEstimate,
)
from hhvalid.discover.result import DiscoveryResult
from hhvalid.report.names import humanize, mechanism_name, metric_label, parameter_label
from hhvalid.report.tables import Column, designed_table, fmt_interval, fmt_num, key, pct_of, quantity_table
from hhvalid.report.verdict import findings_sentences, gain_phrase, summary_sentences


@pytest.mark.parametrize(("x", "u", "shown"), [
    (7.501930691398133, 0.0394, "7.502"),   # u to two significant digits (0.039): three decimals
    (0.3385028123930711, 0.8633, "0.34"),   # E with u_val 0.86 %
    (597.97, 3.5, "598.0"),
    (597.97, 35.0, "598"),
    (-0.0689, 0.865, "-0.07"),
    (1.5e-5, None, "1.50e-05"),             # no uncertainty: three significant digits
    (23.33, None, "23.3"),
])
def test_digits_follow_the_uncertainty(x: float, u: float | None, shown: str) -> None:
    assert fmt_num(x, u) == shown


def test_missing_values_are_a_dash_not_zero() -> None:
    assert fmt_num(None) == "–" and fmt_num(math.nan) == "–" and fmt_interval(None, 2.0) == "–"


def test_columns_scale_to_engineering_units_and_keep_si_precision_in_the_csv() -> None:
    cols = (Column("cycle", kind="text", get=key("key")),
            Column("test fuel", "g", get=key("test_fuel_kg"), scale=1e3, u=pct_of(key("test_fuel_kg"), key("u_pct"))),
            Column("95 % interval", "bar", kind="interval", get=key("ci_pa"), scale=1e-5))
    t = designed_table("t", "T", cols, [{"key": "hybrid-1#1", "test_fuel_kg": 0.3185249, "u_pct": 0.9,
                                         "ci_pa": [1.99e7, 2.01e7]}])
    assert t.columns == ("cycle", "test fuel [g]", "95 % interval [bar]")
    assert t.display == (("hybrid-1#1", "318.5", "199.0 to 201.0"),)  # u = 2.9 g: one decimal; interval ends to 1 digit of width/4
    assert t.rows[0][1] == pytest.approx(318.5249)
    assert t.numeric == (False, True, True)


def test_quantity_tables_carry_the_unit_in_the_row_name() -> None:
    t = quantity_table("q", "Q", [("downshift fuel", "g", 0.5094, 0.1), ("method", "", "hydraulic", None)])
    assert t.row_units and t.display == (("downshift fuel [g]", "0.51"), ("method", "hydraulic"))


def test_machine_keys_become_words() -> None:
    assert parameter_label("engine.downshift_fuel_g") == ("engine downshift fuel", "g", 1.0)
    assert parameter_label("accumulator.tau_s")[:2] == ("accumulator τ", "s")
    assert parameter_label("road_load.f0_scale")[:2] == ("road load F0 scale", "–")
    assert metric_label("hp_pressure_rmse_pa") == ("accumulator pressure RMS error", "bar", 1e-5)
    assert metric_label("gear_mismatch_fraction (moving)")[:2] == ("gear mismatch while moving", "% of moving time")
    assert metric_label("|fuel excess per logged downshift|_kg (SEA)") == ("fuel excess per downshift", "g", 1e3)
    # shaft speeds in rpm (an engineer's unit), a gear's number without one
    label, unit, k = parameter_label("driveline.upshift_engine_speed_rad_per_s")
    assert (label, unit) == ("driveline upshift engine speed", "rpm") and 2 * math.pi / 60 * k == pytest.approx(1.0)
    assert parameter_label("driveline.lowest_braking_gear")[:2] == ("driveline lowest braking gear", "–")
    # a metric with alternatives names both; one with a definition keeps it as the qualifier
    two = "standstill_pressure_sag_rms_pa (DDPM idle); valved: close_step_pressure_rms_pa (around each close)"
    assert metric_label(two) == ("standstill pressure sag RMS or pressure step RMS at valve closes", "bar", 1e-5)
    assert metric_label("post_shift_fuel_rms_kg_per_s (±4 s)")[:2] == ("post-shift fuel-rate RMS (±4 s)", "g/s")
    assert mechanism_name("downshift_fuelling") == "downshift fuelling"
    text = humanize("mean -4.0 % on fuel_rate_rmse_kg_per_s, road_load.f0_scale; file baseline-1.mf4")
    assert text == "mean -4.0 % on fuel rate RMS error [g/s], road load F0 scale; file baseline-1.mf4"


def _finding(mechanism, story, parameter, metric, before, after):
    gain = FindingGain(metric, "fuel", before, after, before, "", (), LocoSummary(0.5, 1.0, "cycle", ()))
    return Finding(mechanism, "event", story, FindingEvidence("t", 3.0, 1e-4, 1e-3, 1e-4, "", 10), (parameter,), gain)


def _discovery(findings=()):
    return DiscoveryResult(campaign="c", from_variant="hybrid-initial", findings=tuple(findings), measurement=(),
                           rejected=(), unexplained=(), gain=Gain((), {}), overrides={})


FINDINGS = _discovery([
    _finding("gear_strategy", "the AMT shifts differently from the model's map",
             ParameterEstimate("driveline.gear_strategy", "realistic", "initial", None),
             "gear_mismatch_fraction (moving)", 0.1704, 0.0387),
    _finding("downshift_fuelling", "the ECU adds fuel during downshifts",
             ParameterEstimate("engine.downshift_fuel_g", 0.509, 0.0, (0.277, 0.670)),
             "|fuel excess per logged downshift|_kg (SEA)", 5.53e-4, 3.6e-5)])


def test_the_verdict_names_each_cause_its_fix_and_its_held_out_gain() -> None:
    text = " ".join(findings_sentences(FINDINGS))
    assert "Starting from hybrid-initial, two causes were found: gear strategy (the AMT shifts" in text
    assert "gear mismatch while moving 17.0 → 3.9 % of moving time" in text
    assert "engine downshift fuel 0.509 g (95 % interval 0.28 to 0.67 g)" in text  # u = width/4 = 0.098
    assert "fuel excess per downshift 0.553 → 0.036 g" in text
    assert gain_phrase("x", None, 1.0) == ""


def test_no_finding_says_so_and_no_result_says_nothing() -> None:
    assert "no mechanism passed the held-out test" in findings_sentences(_discovery())[0]
    assert summary_sentences(None, None) == []
    v = {"variant": "hybrid-improved", "configurations": {"hybrid": {"error_pct": 2.5, "u_val_pct": 0.8}}}
    assert "within +2.50 % ± 0.80 % (resolved: |E| > 2·u_val)" in summary_sentences(v, None)[0]
