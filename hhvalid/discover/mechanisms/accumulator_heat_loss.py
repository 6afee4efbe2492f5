"""Accumulator heat loss: the gas cools after a charge with another time constant than the model's.

Tested on the pressure sag within each standstill with the DDPM idle (the sag's dwell-time shape); sized
and reported by validate's cooling fit of the logged sags, pooled over cycles (value and interval).

Why the standstill sags and not the logged-input replay (discover.accumulator_id, which fits τ too, as a
nuisance beside the pre-charge): the replay integrates the logged flow over a whole cycle, and a flow
read at the 10 Hz raster is good to only about 0.4 % of the ~56 l a cycle moves each way (the logged
accumulator energy against the rig's), about the oil the stated leak loses; τ absorbs that drift. On
the 14 clean campaigns (seeds 0–6 of both plants) the replay read τ 0.57–1.23 × the stated, the cooling
fit 0.92–0.94 × on the shared plant (its own gas law) and 0.75–0.77 × on the independent one (its wall
heat transfer grows with ΔT^⅓, so a single τ reads short at a stop's ΔT): the model-form allowance of
τ falls from 0.555 to 0.284 (log), and every hidden heat loss of the detection cases (τ 33–143 s, seeds
0–4 of both plants, alone and beside a road-load error) lies inside the reported interval.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover.fitting import cooling_tau
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.signatures import STANDSTILL_SAG_METRIC, standstill_pm_idle
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS


class AccumulatorHeatLoss(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        return standstill_pm_idle(tr)

    def estimate(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                 max_nfev: int = 15) -> dict[str, float] | None:
        tau, _ci = cooling_tau(model, overrides, cycles)
        return None if not np.isfinite(tau) else {self.parameters[0]: tau}

    def own_interval(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                     ) -> dict[str, tuple[float, float]] | None:
        # the cooling fit's own interval (pooled over cycles), without the model's τ
        _tau, ci = cooling_tau(model, {k: v for k, v in overrides.items() if k not in self.parameters}, cycles)
        return {self.parameters[0]: ci} if np.all(np.isfinite(ci)) else {}


MECHANISM = AccumulatorHeatLoss(
    "accumulator_heat_loss", "continuous", MECHANISM_PARAMETERS["accumulator_heat_loss"], "pressure", 0,
    "the gas cools after a charge with another time constant than the model's",
    "pressure sag at standstill with the DDPM idle", configurations=("hybrid",),
    # a large step: the sag's *shape* over a dwell (fast, then levelling off) only appears
    # for τ near the dwell length; a small step gives a near-linear sag like leakage's
    step=(0.2,), log=(True,), needs=("hp_pressure_pa",),
    bound_rules=(lambda v: (max(v / 50.0, 2.0), v * 20.0),),
    rig_effect="accumulator_heat_loss",
    held_out_metric=STANDSTILL_SAG_METRIC,
    interval_method="validate's cooling fit of the standstill sags, pooled",
    windowed=True, direct_estimator=True)
