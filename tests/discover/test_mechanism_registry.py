"""The mechanism registry: one module per catalogue mechanism, declared consistently with the vehicle
file and the rig, and discovery's stages calling hooks instead of branching on mechanism ids."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from hhvalid.discover import idle_id, mechanisms, roadload_id
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.mechanisms.registry import REGISTRY, register, where_metric_definitions
from hhvalid.errors import HhvalidError
from hhvalid.rig import effects
from hhvalid.vehicle import MECHANISM_PARAMETERS, load_vehicle

DISCOVER = Path(mechanisms.__file__).resolve().parents[1]
#: the stages that must call a mechanism's hooks rather than branch on its id
STAGES = ("signatures.py", "final.py", "fitting.py", "engine.py")
#: an id compared with a literal, or tested against a literal/constant set of ids
ID_BRANCH = re.compile(r"\.id\s*(==|!=)\s*[\"']|\.id\s+(not\s+)?in\s+(\(|\[|\{|[\"']|[A-Z][A-Z_]+\b|\w+\.[A-Z][A-Z_]+\b)")


def test_every_catalogue_mechanism_has_its_module_in_catalogue_order() -> None:
    assert [m.__name__.rsplit(".", 1)[1] for m in mechanisms.MODULES] == list(CATALOGUE)
    assert [m.MECHANISM.id for m in mechanisms.MODULES] == list(CATALOGUE)
    # the vehicle file's mechanism parameters and the catalogue name the same mechanisms
    assert set(CATALOGUE) == set(MECHANISM_PARAMETERS)
    assert CATALOGUE is REGISTRY and mechanisms.CATALOGUE is CATALOGUE


def test_the_registry_refuses_a_second_mechanism_with_an_id() -> None:
    before = dict(REGISTRY)
    clone = dataclasses.replace(CATALOGUE["pump_leakage"])
    with pytest.raises(HhvalidError, match="registered twice"):
        register(clone)
    assert REGISTRY == before  # refused, not replaced
    fresh: dict[str, Mechanism] = {}
    register(clone, fresh)
    with pytest.raises(HhvalidError, match="pump_leakage"):
        register(clone, fresh)
    assert list(fresh) == ["pump_leakage"]


@pytest.mark.parametrize("mid", list(CATALOGUE))
def test_declared_parameters_bounds_and_rig_effect(mid: str) -> None:
    m = CATALOGUE[mid]
    assert m.parameters == MECHANISM_PARAMETERS[mid]
    assert m.rig_effect in effects.EFFECTS
    assert m.interval_method
    if m.kind == "structural":
        assert m.bound_rules == ()
        assert type(m).agreement is not Mechanism.agreement, "a switch needs its direct signature"
    else:
        assert len(m.bound_rules) == len(m.parameters) == len(m.step) == len(m.log)
        veh = load_vehicle("paper-truck")
        for p, (lo, hi) in zip(m.parameters, m.bounds(veh)):
            assert lo < float(veh.get(p)) < hi  # the bounds hold the stated value


def test_the_logged_identifications_name_their_mechanisms_parameters() -> None:
    # final.py takes the values and intervals by parameter name, the road load's uncertainty too
    assert roadload_id.PARAMETERS == CATALOGUE["road_load_error"].parameters
    assert (idle_id.PARAMETER,) == CATALOGUE["idle_fuel_offset"].parameters


def test_held_out_metrics_where_the_mechanism_acts_are_all_defined() -> None:
    defs = where_metric_definitions()
    assert {m.metric_key for m in CATALOGUE.values() if m.held_out_metric} == set(defs)
    for m in CATALOGUE.values():
        assert m.metric_definition(m.metric_key)  # own metric or its channel's


def test_the_stages_hold_no_mechanism_id_branch() -> None:
    # the check can fail: it sees the shapes of branch the registry replaced
    for branch in ('if m.id == "pump_leakage":', 'm.id in ("a", "b")', "m.id in WINDOWED",
                   "m.id not in SCREEN_ESTIMATORS", "m.id in sig.COMMON_SCALE", "x.id != 'road_load_error'"):
        assert ID_BRANCH.search(branch), branch
    for ok in ("a[0].id in failing", "m.id in refined_ci", "last[m.id] = s"):
        assert not ID_BRANCH.search(ok), ok
    found = [f"{name}:{i}: {line.strip()}" for name in STAGES
             for i, line in enumerate((DISCOVER / name).read_text(encoding="utf-8").splitlines(), 1)
             if ID_BRANCH.search(line)]
    assert not found, found
