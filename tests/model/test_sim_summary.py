"""The typed run summary (hhvalid.model.simulate.SimSummary): frozen, and its JSON the former dict schema."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hhvalid.model import apply_variant, simulate, simulate_charge_sustaining
from hhvalid.model.simulate import ChargeSustaining, SimSummary, TraceMiss

#: the keys of the former summary dict, in its order (docs/architecture.md "Model API"); a
#: charge-sustaining correction appended fuel_kg_uncorrected, then charge_sustaining came last
FORMER_KEYS = ["distance_m", "duration_s", "fuel_kg", "fuel_l", "km_per_l", "acc_delivered_j", "acc_absorbed_j",
               "stored_energy_start_j", "stored_energy_end_j", "n_downshifts", "n_restarts", "downshift_fuel_kg",
               "rev_match_fuel_kg", "initial_pressure_pa", "final_pressure_pa", "final_gas_temp_k", "trace_miss",
               "friction_brake_energy_j", "engine_on_time_s"]
#: appended since: the DDPM's shaft energies, the model's side of a test that logs only the DDPM torque
SHAFT_KEYS = ["pm_shaft_delivered_j", "pm_shaft_absorbed_j"]
FORMER_TRACE_MISS_KEYS = ["n_samples", "duration_s", "max_shortfall_n", "times_s", "episodes"]
FORMER_CHARGE_KEYS = ["method", "runs", "converged", "initial_pressure_pa", "delta_stored_energy_j",
                      "fuel_correction_kg"]


def test_summary_and_its_parts_are_frozen(truck, midtown) -> None:  # noqa: ANN001
    res = simulate_charge_sustaining(apply_variant(truck, "hybrid-improved"), *midtown, with_series=False)
    s = res.summary
    assert isinstance(s, SimSummary) and isinstance(s.trace_miss, TraceMiss)
    assert isinstance(s.charge_sustaining, ChargeSustaining)
    for obj, name in ((s, "fuel_kg"), (s.trace_miss, "duration_s"), (s.charge_sustaining, "runs"), (res, "summary")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, 0)


def test_plain_run_json_is_the_former_schema_and_round_trips(truck) -> None:  # noqa: ANN001
    # 2.5 m/s² to 90 km/h is beyond the truck: the trace-miss block is not empty
    t = np.arange(0.0, 40.0, 0.1)
    s = simulate(apply_variant(truck, "baseline"), t, np.minimum(2.5 * t, 25.0)).summary
    j = s.to_json()
    assert list(j) == FORMER_KEYS + SHAFT_KEYS
    assert list(j["trace_miss"]) == FORMER_TRACE_MISS_KEYS and j["trace_miss"]["episodes"]
    assert list(j["trace_miss"]["episodes"][0]) == ["t_start_s", "t_end_s", "max_shortfall_n"]
    assert j["trace_miss"]["times_s"] == [ep["t_start_s"] for ep in j["trace_miss"]["episodes"]]
    assert type(j["n_downshifts"]) is int and type(j["trace_miss"]["n_samples"]) is int
    back = SimSummary.from_json(json.loads(json.dumps(j)))
    assert back == s and back.to_json() == j


def test_charge_sustaining_json_appends_its_blocks_as_before(truck) -> None:  # noqa: ANN001
    # a trace that only brakes cannot end where it started: the equivalent-fuel correction is applied
    t = np.arange(0.0, 60.0, 0.1)
    s = simulate_charge_sustaining(apply_variant(truck, "hybrid-improved"), t, np.clip(11.0 - 0.5 * t, 0.0, None),
                                   with_series=False).summary
    j = s.to_json()
    assert list(j) == FORMER_KEYS + SHAFT_KEYS + ["fuel_kg_uncorrected", "charge_sustaining"]
    assert list(j["charge_sustaining"]) == FORMER_CHARGE_KEYS and j["charge_sustaining"]["method"] == "equivalent_fuel"
    assert j["fuel_kg"] == s.fuel_kg_uncorrected + s.charge_sustaining.fuel_correction_kg  # type: ignore[union-attr, operator]
    assert SimSummary.from_json(json.loads(json.dumps(j))) == s
