"""Discovery from the vehicle file as stated on a truck the model has never seen (the rig's independent plant).

Small cached campaigns (baseline + hybrid session, warm-up + 2 cycles, 50 Hz; hhvalid.rig.testing); the
truth comes from the rig's truth file, never read by the pipeline. The clean control's seed (7) lies
outside the seeds 0–6 the model-form allowances were measured on, so it is a fresh draw.
"""

from __future__ import annotations

import json
from functools import cache

from hhvalid import harness
from hhvalid.discover import discover_campaign
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.discover.result import DiscoveryResult
from hhvalid.pipeline import prepare_campaign
from hhvalid.rig.testing import cached_campaign


@cache
def _run(effects_json: str, seed: int) -> tuple[DiscoveryResult, dict]:
    cdir, truth = cached_campaign(effects=json.loads(effects_json), seed=seed, plant="independent")
    return discover_campaign(prepare_campaign(cdir)), truth


def test_clean_truck_names_no_model_mechanism_and_no_unexplained_residual():
    res, _ = _run("{}", 7)
    assert not [m for m in res.mechanisms if m in CATALOGUE], res.findings
    assert res.unexplained == (), res.unexplained


def test_pto_limit_is_named_from_the_logged_flat_top_where_the_model_never_demands_it():
    # true limit 0.72 × the stated 500 N·m; the truck's controller asks less than the model's, so the model
    # never reaches the logged ceiling: the flat top itself is the evidence, its level the estimate
    res, truth = _run(json.dumps({"pto_torque_limit": {"scale": 0.7209}}), 0)
    assert [m for m in res.mechanisms if m in CATALOGUE] == ["pto_torque_limit"], res.rejected
    f = res.findings[0]
    assert "flat top" in f.evidence.where
    p = f.parameters[0]
    true_nm = truth["vehicle_truth"]["ddpm.pto_torque_limit_nm"]
    assert p.ci is not None and p.ci[0] <= true_nm <= p.ci[1], (true_nm, p.ci)
    assert p.interval is not None and p.interval.excludes
    assert f.gain.before is not None and f.gain.after is not None and f.gain.after < f.gain.before, f.gain


def test_out_of_catalogue_fan_is_unexplained_in_the_coolant_condition():
    # a 2.3 kW engine load a thermostatic switch turns on at 91 °C and off at 86 °C (hhvalid.rig.effects
    # CoolantFan, outside the catalogue), the detection harness's campaign with the dyno coast-down
    folder, _truth = harness.campaign(harness.Case("independent", 1, {"coolant_fan": {"power_w": 2305.0}},
                                                   {"cycles": 2, "coast_down": True}))
    res = discover_campaign(prepare_campaign(folder))
    assert not [m for m in res.mechanisms if m in CATALOGUE], res.findings
    assert res.unexplained, res.rejected
    top = res.unexplained[0]
    assert top.metric == "fuel_rate_kg_per_s" and top.condition.startswith("coolant temperature"), top
