"""The typed validation records (hhvalid.validate.records): frozen, and validation.json in the former schema."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from hhvalid.stats.comparison import VV20
from hhvalid.validate import ValidationResult, validate_campaign
from hhvalid.validate.records import CycleRecord

#: the keys (in order) validation.json had when its blocks were built as dicts (schema_version 1,
#: hhvalid/validate/__init__.py); a rig campaign of both configurations fills every block
TOP = ["schema_version", "campaign", "variant", "vehicle", "calibration_level", "configurations", "fuel_fit",
       "improvement", "accumulator_energy", "cooling", "repeatability"]
CONFIGURATION = ["n_cycles", "test_km_per_l", "model_km_per_l", "error_pct", "u_val_pct", "u_D_pct", "u_input_pct",
                 "u_num_pct", "resolved", "repeatability_cov_pct", "distance_cov_pct", "cycles"]
CYCLE = ["key", "session", "cycle", "distance_m", "test_fuel_kg", "model_fuel_kg", "test_km_per_l", "model_km_per_l",
         "error_pct", "u_D_pct", "u_input_pct", "u_num_pct", "model_downshifts", "trace_miss_s", "j2951", "u_val_pct",
         "resolved", "test_downshifts"]
CYCLE_CORRECTED = ["test_km_per_l", "model_km_per_l", "error_pct", "test_stored_change_j", "model_stored_change_j",
                   "test_fuel_kg", "model_fuel_kg"]
CYCLE_ACCUMULATOR = ["method", "test_delivered_j", "model_delivered_j", "test_absorbed_j", "model_absorbed_j", "u_D_j",
                     "u_input_j", "u_num_j", "test_closure_pct", "model_closure_pct"]
IMPROVEMENT = ["test_pct", "model_pct", "error_points", "error_rel_pct", "u_D_pct", "u_input_pct", "u_num_pct",
               "u_val_pct", "u_test_pct", "test_ci_pct", "resolved", "corrected"]
ACCUMULATOR = ["test_mj", "model_mj", "error_pct", "u_val_pct", "resolved", "method", "note", "absorbed", "closure"]
COOLING = ["tau_s", "tau_ci_s", "model_tau_s", "method", "sessions", "windows", "precharge"]
COOLING_PLOT = ["session", "t_start_s", "time_s", "test_pa", "model_pa"]


@pytest.fixture(scope="module")
def result(clean_prep) -> ValidationResult:  # noqa: ANN001
    prep, _ = clean_prep
    return validate_campaign(prep, sensitivity=False)


def test_result_and_records_are_frozen(result: ValidationResult) -> None:
    hybrid = result.configurations["hybrid"]
    rec = hybrid.cycles[0]
    objs = [(result, "variant"), (hybrid, "distance_cov_pct"), (rec, "model_fuel_kg"), (rec.fuel_economy, "s"),
            (rec.corrected, "test_km_per_l"), (rec.accumulator, "method"), (result.improvement, "u_test_pct"),
            (result.accumulator_energy, "method"), (result.cooling, "tau_s"), (result.cycles[0], "record")]
    for obj, name in objs:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, None)


def test_json_has_the_former_schema_and_is_plain_json(result: ValidationResult) -> None:
    j = result.to_json()
    assert list(j) == TOP and j["schema_version"] == 1
    assert list(j["configurations"]) == ["baseline", "hybrid"]
    assert list(j["configurations"]["baseline"]) == CONFIGURATION
    assert list(j["configurations"]["hybrid"]) == CONFIGURATION + ["corrected"]
    assert list(j["configurations"]["hybrid"]["corrected"]) == ["test_km_per_l", "model_km_per_l", "error_pct", "note"]
    assert all(list(r) == CYCLE for r in j["configurations"]["baseline"]["cycles"])
    for r in j["configurations"]["hybrid"]["cycles"]:
        assert list(r) == CYCLE + ["corrected", "accumulator"]
        assert list(r["corrected"]) == CYCLE_CORRECTED and list(r["accumulator"]) == CYCLE_ACCUMULATOR
    assert list(j["improvement"]) == IMPROVEMENT
    assert list(j["accumulator_energy"]) == ACCUMULATOR
    assert list(j["cooling"]) == COOLING and all(list(w) == COOLING_PLOT for w in j["cooling"]["windows"])
    assert list(j["repeatability"]) == ["baseline", "hybrid"]
    # written as JSON and read back, nothing changes: lists, not tuples; Python numbers, not numpy ones
    assert json.loads(json.dumps(j)) == j


def test_derived_numbers_are_the_vv20_of_each_comparison(result: ValidationResult) -> None:
    j = result.to_json()
    for cfg, c in result.configurations.items():
        fe = c.fuel_economy
        assert j["configurations"][cfg]["error_pct"] == 100.0 * (fe.s / fe.d - 1.0)
        assert j["configurations"][cfg]["u_val_pct"] == math.sqrt(fe.u_d**2 + fe.u_input**2 + fe.u_num**2)
        assert j["configurations"][cfg]["resolved"] == (abs(fe.e) > 2.0 * fe.u_val)
    imp = result.improvement
    assert imp is not None and j["improvement"]["error_points"] == imp.model_pct - imp.test_pct
    assert j["improvement"]["resolved"] == (abs(imp.comparison.e) > 2.0 * imp.comparison.u_val)


def test_cycle_rows_round_trip(result: ValidationResult) -> None:
    for c in result.configurations.values():
        for rec in c.cycles:
            back = CycleRecord.from_json(json.loads(json.dumps(rec.to_json())))
            assert back == rec and back.to_json() == rec.to_json()


def test_relative_vv20_reads_e_in_percent_of_the_data() -> None:
    c = VV20(s=6.3, d=6.0, u_num=0.5, u_input=1.0, u_d=1.5, relative=True)
    assert c.e == pytest.approx(5.0)                        # 100·(6.3/6.0 − 1)
    assert c.u_val == pytest.approx(math.sqrt(0.25 + 1.0 + 2.25)) and c.resolved     # 5 > 2·1.87
    assert not VV20(s=6.1, d=6.0, u_num=0.5, u_input=1.0, u_d=1.5, relative=True).resolved  # 1.67 < 3.74
