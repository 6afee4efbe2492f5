"""The typed records of findings.json: frozen, the schema's keys in the schema's order, a JSON round trip."""

from __future__ import annotations

import dataclasses
import json
import math
from functools import cache

import pytest

from hhvalid.discover import records
from hhvalid.discover.acceptance import judge_interval
from hhvalid.discover.result import SCHEMA_VERSION, DiscoveryResult
from hhvalid.errors import HhvalidError
from hhvalid.jsonutil import jsonable

# findings.json as the builders wrote it before the records (schema 3; schema 4 changed only the interval) (final.py, measurement.py, engine.py,
# unexplained.py): keys in order; optional keys in brackets are absent when the builder had none
FINDING_KEYS = ["mechanism", "kind", "story", "evidence", "parameter", "parameters", "gain"]
EVIDENCE_KEYS = ["statistic", "value", "p_value", "p_placebo", "p_hac", "where", "n", "[split]"]
PARAMETER_KEYS = ["name", "value", "from_value", "ci", "[ci_method]", "[ci_least_squares]", "[interval]"]
INTERVAL_KEYS = ["scale", "stated", "ci_statistical", "allowance", "allowance_source", "ci", "margin",
                 "excludes_stated"]
GAIN_KEYS = ["metric", "metric_key", "before", "after", "from_variant", "attribution", "held_out", "loco"]
LOCO_KEYS = ["mean_gain", "share_improved", "by", "folds"]
FOLD_KEYS = ["held_out", "before", "after", "gain", "estimate", "guards"]
MEASUREMENT_KEYS = ["id", "estimate", "stated", "ci", "significant", "unit", "[sessions]", "[birge_ratio]",
                    "[note]", "[n_points]", "[offset_kept]", "[offset_test]", "[offset_kg_per_s]",
                    "[offset_ci_kg_per_s]"]
REJECTED_KEYS = ["mechanism", "why", "statistic", "p_value", "p_placebo", "p_hac", "amplitude", "amplitude_ci",
                 "where", "stated"]
UNEXPLAINED_KEYS = ["metric", "condition", "family", "size", "size_ci", "allowance", "p_value_holm",
                    "concentration", "time_share", "statement"]


def _in_schema_order(d: dict, schema: list[str]) -> bool:
    """The keys of ``d`` are the schema's required ones plus some optional ones, in the schema's order."""
    names = [k.strip("[]") for k in schema]
    required = [k for k in schema if not k.startswith("[")]
    keys = list(d)
    return set(required) <= set(keys) and set(keys) <= set(names) and keys == [k for k in names if k in d]


@cache
def _discovery() -> DiscoveryResult:
    """Discovery on a small cached rig campaign with a hidden idle load (the contract test's campaign)."""
    from hhvalid.discover import discover_campaign
    from hhvalid.pipeline import prepare_campaign
    from hhvalid.rig.testing import cached_campaign

    cdir, _ = cached_campaign(effects={"idle_fuel_offset": {}}, seed=0)
    return discover_campaign(prepare_campaign(cdir))


def _unexplained() -> records.Unexplained:
    return records.Unexplained(metric="fuel_rate_kg_per_s", condition="standstill", family="standstill",
                               size=2.0e-4, size_ci=(1.5e-4, 2.5e-4), allowance=5.0e-5, p_value_holm=1e-6,
                               concentration=3.2, time_share=0.2,
                               statement="unexplained residual, concentrated in standstill")


def test_records_are_frozen():
    res = _discovery()
    assert res.findings, res.rejected  # the hidden idle offset is found (the contract test's campaign)
    f = res.findings[0]
    for rec, name in ((f, "kind"), (f.parameter, "value"), (f.evidence, "p_value"), (f.gain, "before"),
                      (f.gain.loco, "mean_gain"), (res.measurement[0], "estimate"), (res.gain, "held_out"),
                      (_unexplained(), "size")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(rec, name, None)
    if res.rejected:
        with pytest.raises(dataclasses.FrozenInstanceError):
            res.rejected[0].why = ""  # type: ignore[misc]


def test_a_real_findings_json_has_the_schema_keys_in_order():
    res = _discovery()
    j = res.to_json()
    assert j["schema_version"] == SCHEMA_VERSION == 4
    for f in j["findings"]:
        assert _in_schema_order(f, FINDING_KEYS) and _in_schema_order(f["evidence"], EVIDENCE_KEYS)
        assert f["parameter"] == f["parameters"][0]
        for p in f["parameters"]:
            assert _in_schema_order(p, PARAMETER_KEYS), list(p)
            if f["kind"] != "structural":
                assert _in_schema_order(p["interval"], INTERVAL_KEYS) and p["interval"]["ci"] == p["ci"]
        assert _in_schema_order(f["gain"], GAIN_KEYS) and _in_schema_order(f["gain"]["loco"], LOCO_KEYS)
        assert f["gain"]["loco"]["folds"] and all(_in_schema_order(d, FOLD_KEYS) for d in f["gain"]["loco"]["folds"])
    assert [m["id"] for m in j["measurement"]] == ["can_time_offset", "can_fuel_gain", "logger_power"]
    assert all(_in_schema_order(m, MEASUREMENT_KEYS) for m in j["measurement"]), j["measurement"]
    assert all(_in_schema_order(r, REJECTED_KEYS) for r in j["rejected"])
    assert all(_in_schema_order(u, UNEXPLAINED_KEYS) for u in j["unexplained"])
    assert list(j["gain"]) == ["held_out", "metrics"] and j["gain"]["metrics"]
    assert all(list(v) == ["before", "after"] for v in j["gain"]["metrics"].values())
    # the typed reader sees what the file says
    f0, p0 = res.findings[0], j["findings"][0]["parameters"][0]
    assert f0.mechanism == j["findings"][0]["mechanism"] and f0.parameter.name == p0["name"]
    assert f0.parameter.ci is not None and list(f0.parameter.ci) == p0["ci"]
    assert res.measurement_entry("logger_power").unit == "W"


def test_findings_json_round_trips():
    res = _discovery()
    text = json.dumps(res.to_json(), indent=2, ensure_ascii=False)
    back = DiscoveryResult.from_json(json.loads(text))
    assert json.dumps(back.to_json(), indent=2, ensure_ascii=False) == text
    assert back.mechanisms == res.mechanisms
    assert back.findings[0].parameter.interval is not None
    assert back.findings[0].parameter.interval.excludes == res.findings[0].parameter.interval.excludes


def test_unexplained_and_a_nan_interval_round_trip():
    u = _unexplained()
    assert _in_schema_order(u.to_json(), UNEXPLAINED_KEYS)
    assert records.Unexplained.from_json(json.loads(json.dumps(u.to_json()))) == u
    # an interval the estimator could not give: NaN in the record, null in the file, NaN read back
    p = records.ParameterEstimate("engine.idle_extra_power_w", 0.0, 0.0, None,
                                  interval=judge_interval("engine.idle_extra_power_w", None, 0.0))
    j = jsonable(p.to_json())
    assert j["interval"]["ci"] == [None, None] and j["interval"]["margin"] is None
    back = records.ParameterEstimate.from_json(j)
    assert back.interval is not None and math.isnan(back.interval.margin) and not back.interval.excludes
    assert jsonable(back.to_json()) == j


def test_another_schema_version_is_refused_with_what_to_do():
    j = _discovery().to_json()
    with pytest.raises(HhvalidError, match="schema_version.*hhvalid discover"):
        DiscoveryResult.from_json({**j, "schema_version": 2})
