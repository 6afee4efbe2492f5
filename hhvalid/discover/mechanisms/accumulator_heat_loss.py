"""Accumulator heat loss: the gas cools after a charge with another time constant than the model's.

Tested on the pressure sag within each standstill with the DDPM idle (the sag's dwell-time shape); sized
by validate's cooling fit of the logged sags, pooled over cycles, and reported from the logged-input
accumulator identification when it runs (discover.accumulator_id).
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
    windowed=True, direct_estimator=True, accumulator_identified=True)
