"""Discovery from the vehicle file as stated on a truck the model has never seen (the rig's independent plant).

Small cached campaigns (baseline + hybrid session, warm-up + 2 cycles, 50 Hz; hhvalid.rig.testing); the
truth comes from the rig's truth file, never read by the pipeline. The clean control's seed (7) lies
outside the seeds 0–6 the model-form allowances were measured on, so it is a fresh draw.
"""

from __future__ import annotations

import json
from functools import cache

from hhvalid.discover import discover_campaign
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.pipeline import prepare_campaign
from hhvalid.rig.testing import cached_campaign


@cache
def _run(effects_json: str, seed: int) -> tuple[dict, dict]:
    cdir, truth = cached_campaign(effects=json.loads(effects_json), seed=seed, plant="independent")
    return discover_campaign(prepare_campaign(cdir)).to_json(), truth


def test_clean_truck_names_no_model_mechanism_and_no_unexplained_residual():
    j, _ = _run("{}", 7)
    assert not [f["mechanism"] for f in j["findings"] if f["mechanism"] in CATALOGUE], j["findings"]
    assert j["unexplained"] == [], j["unexplained"]


def test_pto_limit_is_named_from_the_logged_flat_top_where_the_model_never_demands_it():
    # true limit 0.72 × the stated 500 N·m; the truck's controller asks less than the model's, so the model
    # never reaches the logged ceiling: the flat top itself is the evidence, its level the estimate
    j, truth = _run(json.dumps({"pto_torque_limit": {"scale": 0.7209}}), 0)
    assert [f["mechanism"] for f in j["findings"] if f["mechanism"] in CATALOGUE] == ["pto_torque_limit"], j["rejected"]
    f = j["findings"][0]
    assert "flat top" in f["evidence"]["where"]
    p = f["parameters"][0]
    true_nm = truth["vehicle_truth"]["ddpm.pto_torque_limit_nm"]
    assert p["ci"][0] <= true_nm <= p["ci"][1], (true_nm, p["ci"])
    assert p["interval"]["excludes_stated_beyond_allowance"]
    assert f["gain"]["after"] < f["gain"]["before"], f["gain"]
