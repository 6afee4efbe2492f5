"""The PTO torque limit's direct signature: the logged DDPM torque's flat top (hhvalid.discover.direct),
including a limit the truck reaches only in one braking event a cycle (the held-back flat top).

Rig campaigns are the detection harness's (warm-up + 2 cycles + dyno coast-down), built once under the
harness cache."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid import harness
from hhvalid.discover import direct
from hhvalid.discover.acceptance import judge_interval
from hhvalid.discover.mechanisms.pto_torque_limit import MECHANISM
from hhvalid.discover.runner import CampaignModel
from hhvalid.model.roadload import coefficients, equivalent_mass_kg
from hhvalid.pipeline import prepare_campaign
from hhvalid.vehicle import load_vehicle

KW = {"cycles": 2, "coast_down": True}
PARAMETER = MECHANISM.parameters[0]


@pytest.fixture(autouse=True)
def _outputs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("HHVALID_CACHE", str(tmp_path / "cache"))


def _braking_event(capacity_nm: float, limit_nm: float, demand_nm: float, n: int = 40):
    """One braking event: the unit's capacity at full displacement ramps up (pressure rising), the motion
    asks ``demand_nm``; the unit gives min(demand, capacity, limit) with the displacement that takes."""
    cap = np.linspace(0.8, 1.0, n) * capacity_nm
    give = np.minimum(np.minimum(demand_nm, cap), limit_nm)
    x = -give / cap
    return -give, x, -np.full(n, demand_nm)


def test_a_torque_held_at_a_limit_below_the_demand_with_displacement_in_reserve_is_held_back():
    t, x, d = _braking_event(capacity_nm=470.0, limit_nm=410.0, demand_nm=550.0)
    hb = direct.held_back(t, x, d)
    on_limit = np.abs(np.abs(t) - 410.0) < 1e-9
    # every sample on the limit below the unit's capacity: the torque was held, the motion asked more
    assert hb[on_limit & (np.abs(x) < direct.RESERVE_FRACTION)].all() and hb.sum() >= 10


def test_a_torque_at_the_units_capacity_or_at_a_met_demand_is_not_held_back():
    # no limit below the capacity: full displacement, the torque is the unit's capacity
    t, x, d = _braking_event(capacity_nm=470.0, limit_nm=1e9, demand_nm=550.0)
    assert not direct.held_back(t, x, d).any()
    # the demand met within the demand proxy's model form (1.18 × on clean campaigns): a flat demand, no limit
    t, x, _d = _braking_event(capacity_nm=470.0, limit_nm=1e9, demand_nm=400.0)
    assert not direct.held_back(t, x, 1.18 * t).any()
    # the motion asks for driving while the unit pumps: not a held-back demand
    assert not direct.held_back(t, x, -2.0 * t).any()


def test_motion_demand_is_the_wheel_power_over_the_shaft_speed():
    veh = load_vehicle(harness.campaign(harness.Case("independent", 7, {}, KW))[1]["rig"]["vehicle"])
    dt = 0.1
    v = 15.0 - 1.0 * np.arange(100) * dt   # 1 m/s² braking
    w = np.full(v.size, 150.0)
    d = direct.motion_demand_nm(v, np.full(v.size, -1.0), w, veh)
    m = float(equivalent_mass_kg(veh, 0.0))
    f0, f1, f2 = coefficients(veh)
    k = 50
    expect = (-m * 1.0 + f0 + f1 * v[k] + f2 * v[k] ** 2) * v[k] / 150.0
    assert d[k] == pytest.approx(expect, rel=1e-9) and d[k] < 0


def _screen(plant: str, seed: int, effects: dict):
    folder, truth = harness.campaign(harness.Case(plant, seed, effects, KW))
    model = CampaignModel(prepare_campaign(folder), None)
    cycles = model.relevant_for(MECHANISM)
    s = MECHANISM.screen(model, {}, cycles, np.random.default_rng(0))
    return model, s, harness.model_vehicle_truth(truth)[PARAMETER]


@pytest.mark.slow
@pytest.mark.parametrize(("plant", "seed", "scale"), [("independent", 0, 0.8415), ("independent", 1, 0.8127),
                                                      ("shared", 0, 0.80)])
def test_a_limit_near_the_trucks_reach_is_a_flat_top_that_excludes_the_stated_limit(plant, seed, scale):
    # the study's missed cases (issue 12: independent seeds 0 and 1, reached in one braking event a cycle)
    # and the shared plant near its reach: its truck never asks more than ~370 N·m of the stated 450, so a
    # limit at 0.84 × (378 N·m) is never reached there and cannot be seen by any signature
    model, s, true_nm = _screen(plant, seed, {"pto_torque_limit": {"scale": scale}})
    stated = float(model.value(PARAMETER, {}))
    assert s.testable and s.sign_ok and s.p_value < 1e-3, s
    lo, hi = s.amplitude_ci[PARAMETER]
    v = judge_interval(PARAMETER, (stated + lo, stated + hi), stated)
    assert v.margin > 0.0, v
    assert v.ci[0] <= true_nm <= v.ci[1], (v, true_nm)


@pytest.mark.slow
@pytest.mark.parametrize(("plant", "seed", "effects"), [
    ("independent", 7, {}), ("independent", 8, {}), ("shared", 7, {}), ("shared", 8, {}),
    # the demand proxy's largest model form: the AMT in lower gears, the engine's drag taking more braking
    ("independent", 2, {"gear_strategy": {"strategy": "initial"}})])
def test_control_without_a_limit_has_no_flat_top_nor_held_back_torque(plant, seed, effects):
    _model, s, _true = _screen(plant, seed, effects)
    held = s.evidence.get("held_back_s", 0.0) if s.testable else 0.0
    assert not s.testable or not s.sign_ok, s
    assert held < direct.MIN_HELD_S
