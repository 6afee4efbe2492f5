"""The detectability table's logic on a stub runner whose detection rule is known exactly."""

import pytest

from hhvalid.discover import detectability as det
from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoSummary,
    MeasurementEntry,
    ParameterEstimate,
)
from hhvalid.discover.result import DiscoveryResult


def _result(findings=(), measurement=()):
    """A discovery result naming ``findings`` (mechanism ids) with the ``measurement`` entries."""
    gain = FindingGain("fuel", "fuel", 1.0, 0.5, 1.0, "", (), LocoSummary(0.5, 1.0, "cycle", ()))
    ev = FindingEvidence("t", 3.0, 0.001, 0.01, 0.001, "downshifts", 10)
    found = tuple(Finding(m, "event", "", ev, (ParameterEstimate("engine.downshift_fuel_g", 0.4, 0.0, None),), gain)
                  for m in findings)
    return DiscoveryResult(campaign="c", from_variant=None, findings=found, measurement=tuple(measurement),
                           rejected=(), unexplained=(), gain=Gain((), {}), overrides={})


def _runner(design, effects, seed, from_variant):
    # detects downshift fuelling when fuel_g ≥ 0.4 g, or at 0.2 g for even seeds only (50 % power)
    (mech, params), = effects.items()
    g = params.get("fuel_g", 0.0)
    hit = g >= 0.4 or (g >= 0.2 and seed % 2 == 0)
    return _result([mech] if hit else [])


def test_smallest_amplitude_with_80_percent_power():
    rows = det.detectability_table({"cycles": 2}, {"downshift_fuelling": [0.1, 0.2, 0.4, 0.8]},
                                   seeds=range(4), runner=_runner)
    (row,) = rows
    assert [p["power"] for p in row["grid"]] == [0.0, 0.5, 1.0, 1.0]
    assert row["min_detectable"] == 0.4 and row["reached"]


def test_effect_parameters():
    assert det.effect_for("road_load_error", 1.1) == {"road_load_error": {"f0_scale": 1.1, "f2_scale": 1.1}}
    assert det.effect_for("gear_strategy", None) == {"gear_strategy": {}}
    assert det.effect_for("pump_leakage", {"k": 3.0}) == {"pump_leakage": {"k": 3.0}}
    from hhvalid.errors import HhvalidError

    with pytest.raises(HhvalidError, match="unknown mechanism"):
        det.effect_for("no_such", 1.0)


def test_measurement_mechanisms_count_when_significant():
    res = _result(measurement=[MeasurementEntry("logger_power", 420.0, 300.0, (400.0, 440.0), True, "W"),
                               MeasurementEntry("can_time_offset", 0.01, 0.0, (-0.02, 0.04), False, "s")])
    assert det.detected(res, "logger_power") and not det.detected(res, "can_time_offset")
    assert det.detected(_result(["pump_leakage"]), "pump_leakage") and not det.detected(_result(), "pump_leakage")
