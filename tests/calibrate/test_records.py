"""The typed calibration records: frozen, calibration.json in the former schema, held-out block round trip."""

import dataclasses
import json

import pytest

from hhvalid.calibrate.campaign import CalibrationResult, Holdout, HoldoutScore, calibrate_campaign
from hhvalid.calibrate.fit import CycleFit

from .model_data import model_campaign

#: the keys (in order) calibration.json had when its blocks were dicts (schema_version 1, hhvalid/calibrate/__init__.py)
TOP = ["schema_version", "campaign", "variant", "calibration_level", "calibration_level_text", "parameters", "split",
       "holdout", "fit", "notes"]
PARAMETER = ["value", "ci", "se", "at_bound", "identifiable", "stated", "bounds"]
HOLDOUT = ["cycles", "before", "after", "improved"]
SCORE = ["cost_per_cycle", "fuel_rms_error_pct", "fuel_error_pct"]
FIT = ["cov", "level", "cycles", "residuals", "success", "message", "nfev", "n_eff", "s2", "ci_method"]
HYBRID_RESIDUAL = ["model_fuel_kg", "measured_fuel_kg", "fuel_error_pct", "rms_cumulative_fuel", "rms_pressure"]


@pytest.fixture(scope="module")
def result(clean_prep) -> CalibrationResult:
    prep, _ = clean_prep
    data = model_campaign(prep, {"engine.idle_extra_power_w": 800.0}, seed=5)
    return calibrate_campaign(data, {"engine.idle_extra_power_w": None})


def test_records_are_frozen(result: CalibrationResult) -> None:
    assert result.fit is not None and result.holdout.before is not None
    cycle_fit = next(iter(result.fit.residuals.values()))
    for obj, name in ((result, "holdout"), (result.holdout, "cycles"), (result.holdout.before, "cost_per_cycle"),
                      (cycle_fit, "model_fuel_kg"), (result.fit, "values")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, None)


def test_json_has_the_former_schema_and_is_plain_json(result: CalibrationResult) -> None:
    j = result.to_json()
    assert list(j) == TOP and list(j["parameters"]) == ["engine.idle_extra_power_w"]
    assert list(j["parameters"]["engine.idle_extra_power_w"]) == PARAMETER
    assert list(j["holdout"]) == HOLDOUT and list(j["holdout"]["before"]) == SCORE == list(j["holdout"]["after"])
    assert set(j["holdout"]["before"]["fuel_error_pct"]) == set(j["holdout"]["cycles"]) == set(j["split"]["validation"])
    assert list(j["fit"]) == FIT
    hybrid = [r for k, r in j["fit"]["residuals"].items() if k.startswith("hybrid")]
    assert hybrid and all(list(r) == HYBRID_RESIDUAL for r in hybrid)
    assert json.loads(json.dumps(j)) == j


def test_held_out_and_per_cycle_blocks_round_trip(result: CalibrationResult) -> None:
    h = result.holdout
    assert Holdout.from_json(json.loads(json.dumps(h.to_json()))) == h
    assert h.improved == (h.after.cost_per_cycle < h.before.cost_per_cycle)  # type: ignore[union-attr]
    for r in result.fit.residuals.values():  # type: ignore[union-attr]
        assert CycleFit.from_json(json.loads(json.dumps(r.to_json()))) == r


def test_without_held_out_cycles_the_block_holds_the_cycles_only() -> None:
    h = Holdout(cycles=())
    assert h.to_json() == {"cycles": []} and h.improved is None and Holdout.from_json(h.to_json()) == h
    s = HoldoutScore(1.0, 2.0, {"a#1": 2.0})
    assert Holdout.from_json(Holdout(("a#1",), s, s).to_json()).improved is False   # equal cost: not improved
    assert CycleFit(0.5).to_json() == {"model_fuel_kg": 0.5}                         # nothing measured, no error
