"""Pre-charge loss: the accumulator's pre-charge is lower than stated.

Read from the logged p–V of charging events (discover.direct.screen_precharge: logs only, so a mis-modelled
regeneration or controller cannot imitate it); reported from the logged-input accumulator identification
when it runs (discover.accumulator_id); held out as the pre-charge from the held-out cycle's p–V.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover.direct import screen_precharge
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import Screen
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS


def pv_metric(model: CampaignModel, m: Mechanism, overrides: dict[str, Any], held: Any,
              est: dict[str, float]) -> tuple[float, float]:
    """|pre-charge from the held-out cycle's p–V − the model's| before and after [Pa]."""
    name = m.parameters[0]
    s = screen_precharge(m, model, overrides, [held], min_events=2)
    if not s.amplitude:
        return float("nan"), float("nan")
    p_hat = float(model.value(name, overrides)) + s.amplitude[name]
    return abs(p_hat - float(model.value(name, overrides))), abs(p_hat - est[name])


class PrechargeLoss(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        p0 = float(vehicle.accumulator.precharge_pa)
        return np.nan_to_num(tr.meas.get("hp_pressure_pa", np.zeros(tr.time_s.size))) > 1.05 * p0

    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        return screen_precharge(self, model, overrides, cycles)

    def held_out_pairs(self, model: CampaignModel, overrides: dict[str, Any], est: dict[str, Any],
                       cycles: Sequence[Any]) -> list[tuple[float, float]] | None:
        return [pv_metric(model, self, overrides, c, est) for c in cycles]


MECHANISM = PrechargeLoss(
    "precharge_loss", "continuous", MECHANISM_PARAMETERS["precharge_loss"], "pv", -1,
    "accumulator pre-charge lower than stated", "pressure vs stored volume (all charged samples)",
    configurations=("hybrid",), step=(0.9,), log=(True,),
    needs=("hp_pressure_pa", "pm_displacement_fraction", "pm_shaft_speed_rad_per_s"),
    bound_rules=(lambda v: (0.5 * v, 1.15 * v),),
    rig_effect="precharge_loss",
    interval_method="Student t over charging events (p–V)",
    direct_estimator=True, logged_inputs=True, accumulator_identified=True)
