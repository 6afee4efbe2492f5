"""What discovery reads off a clean campaign: the model-form deviations its allowances are measured from.

On a campaign with no hidden effect every deviation of an identified parameter from its stated value,
and every concentrated residual, is model form (the model's equations against the plant's), not a
mechanism. :func:`clean_deviations` measures, on the cycles the acceptance gate judges (the calibration
cycles of :func:`hhvalid.pipeline.split_cycles`, starting from the vehicle file as stated):

* the accumulator identified from its logged inputs (:mod:`hhvalid.discover.accumulator_id`): pre-charge,
  τ and leakage scale, on the natural scale (log for all three);
* the idle load from settled standstill fuel (:mod:`hhvalid.discover.idle_id`) [W];

each as the deviation in the direction its catalogue mechanism can be accepted in (``sign``: a leak only
larger, a pre-charge only lower, an idle load only extra; τ either way, |estimate − stated|): a deviation
the other way is rejected by the sign check whatever its size, so it says nothing about the allowance
(a leakage scale at its lower bound, 0.01 of the stated one, is what a clean campaign with no visible
leak gives);
* the unexplained-residual scan (:mod:`hhvalid.discover.unexplained`): per metric and condition family,
  |mean residual inside the condition| over all cycles, at the start model.

:func:`hhvalid.harness.measure_discovery_allowance` takes the largest over clean campaigns of both rig
plants and writes them to ``hhvalid/data/model_form_allowance.toml`` (``[discovery]`` and
``[discovery_unexplained]``), which :mod:`hhvalid.discover.acceptance` and the scan read.
"""

from __future__ import annotations

import math
from typing import Any

from hhvalid.contracts import PreparedCampaign
from hhvalid.discover import accumulator_id, idle_id
from hhvalid.discover.acceptance import directed
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.unexplained import condition_rows, family_key
from hhvalid.pipeline import split_cycles


def _log_change(value: float, stated: float) -> float:
    return math.log(value / stated) if value > 0 and stated > 0 else math.nan


def clean_deviations(prep: PreparedCampaign) -> dict[str, Any]:
    """``{"parameters": {dotted name: deviation}, "unexplained": {family key: |size|}}`` of one campaign
    (module docstring); a quantity the campaign cannot identify is absent."""
    model = CampaignModel(prep, None)
    cal, _held = split_cycles(model.cycles)
    params: dict[str, float] = {}
    acc = accumulator_id.identify_campaign(model, {}, cal)
    if acc is not None:
        for name, stated in acc.stated.items():
            d = _log_change(float(acc.values[name]), float(stated))
            if math.isfinite(d):
                params[name] = directed(name, d)
    v, _ci, res = idle_id.identify_campaign(model, cal)
    if res.usable:
        params[idle_id.PARAMETER] = directed(idle_id.PARAMETER, float(v) - float(model.value(idle_id.PARAMETER, {})))
    idle = float(next(iter(model.base.values())).engine.idle_speed_rad_per_s)
    unexplained: dict[str, float] = {}
    for row in condition_rows(model.traces({}), idle):
        k = family_key(row["metric"], row["family"])
        unexplained[k] = max(unexplained.get(k, 0.0), abs(float(row["size"])))
    return {"parameters": params, "unexplained": unexplained}
