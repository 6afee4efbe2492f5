"""Gear strategy: the AMT shifts differently from the model's map (structural).

Judged by its direct signature: the share of moving time the model's gear agrees with the engaged CAN
gear, alternative setting against current.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hhvalid.discover.mechanisms.base import Agreement, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.traces import STANDSTILL_M_PER_S, CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS


class GearStrategy(Mechanism):
    def alternative_value(self, current: Any) -> Any:
        return "realistic" if current == "initial" else "initial"

    def agreement(self, model: CampaignModel, cycle: Any, base: CycleTrace, other: CycleTrace,
                  overrides: dict[str, Any]) -> Agreement | None:
        if base.engaged_gear is None:
            return None
        gm = np.round(base.engaged_gear)  # NaN (unknown) agrees with neither setting
        moving = (base.speed() > STANDSTILL_M_PER_S) & np.isfinite(gm)
        d = ((np.round(other.sim["gear"]) == gm).astype(float) - (np.round(base.sim["gear"]) == gm))[moving]
        return d, bool(np.any(np.round(other.sim["gear"]) != np.round(base.sim["gear"]))), None


MECHANISM = GearStrategy(
    "gear_strategy", "structural", MECHANISM_PARAMETERS["gear_strategy"], "gear", 0,
    "the AMT shifts differently from the model's map",
    "gear trace of the model vs CAN gear while moving", needs=("gear",),
    rig_effect="gear_strategy")
