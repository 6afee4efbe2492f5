"""PTO torque limit: the DDPM torque is clipped lower than modelled.

A flat top of the logged DDPM torque below the model's limit is the limit's own evidence, whether or not
the model's controller demands as much (discover.direct.screen_torque_plateau): the top 1 % of the logged
torque within 5 %, or, for a limit the truck reaches only now and then (one braking event a cycle), a
second of torque held on its top with displacement in reserve while the logged motion asked for more
(discover.direct.held_back). The held-out metric is the logged flat top against the model's limit at the
unit's shaft.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover.direct import screen_torque_plateau
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import Screen
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS

PLATEAU_SHARE = 0.97  # a logged torque within 3 % of its 99.5 % level sits on the flat top


def flat_top_mask(tr: CycleTrace) -> np.ndarray | None:
    """Samples where the logged |T| sits within 3 % of its 99.5 % level (None: too little DDPM activity)."""
    a = np.abs(np.nan_to_num(tr.meas["pm_torque_nm"]))
    active = a > 5.0
    if active.sum() < 20:
        return None
    return a >= PLATEAU_SHARE * float(np.quantile(a[active], 0.995))


def flat_top_limit_metric(tr: CycleTrace, limit_nm: float, pto_ratio: float) -> float:
    """RMS of (logged |T| − the model's limit at the unit's shaft) on the logged flat top [N·m].

    Where the truck's torque sits on its ceiling it was at its limit; the model's limit predicts that
    ceiling whether or not the model's own controller demands as much (a truck that asks less than the
    model would leave a closed-loop torque residual blind to the limit)."""
    if "pm_torque_nm" not in tr.meas:
        return float("nan")
    mask = flat_top_mask(tr)
    if mask is None or mask.sum() < 10:
        return float("nan")
    a = np.abs(np.nan_to_num(tr.meas["pm_torque_nm"]))[mask]
    return float(np.sqrt(np.mean((a - limit_nm / pto_ratio) ** 2)))


class PtoTorqueLimit(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        return np.abs(phi) > 1.0  # [N·m]: where lowering the limit changes the model's torque

    def metric_mask(self, tr: CycleTrace, vehicle: Any) -> np.ndarray | None:
        return flat_top_mask(tr)

    def where_metric(self, model: CampaignModel, tr: CycleTrace, cycle: Any, overrides: dict[str, Any],
                     vehicle: Any) -> float:
        # the limit under test against the logged flat top
        veh = model.vehicle_for(cycle, overrides)
        return flat_top_limit_metric(tr, float(veh.ddpm.pto_torque_limit_nm), float(veh.ddpm.pto_ratio))

    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        return screen_torque_plateau(self, model, overrides, cycles)


MECHANISM = PtoTorqueLimit(
    "pto_torque_limit", "continuous", MECHANISM_PARAMETERS["pto_torque_limit"], "pm_torque", -1,
    "the DDPM torque is clipped lower than modelled", "DDPM torque where the model is at its limit",
    configurations=("hybrid",), step=(0.75,), log=(True,), needs=("pm_torque_nm",),
    bound_rules=(lambda v: (0.2 * v, 1.3 * v),),
    rig_effect="pto_torque_limit",
    held_out_metric="pm_torque_flat_top_rms_nm (logged |T| within 3 % of its ceiling against the model's "
                    "limit ÷ PTO ratio)",
    interval_method="plateau level ± torque uncertainty",
    direct_estimator=True, logged_inputs=True)
