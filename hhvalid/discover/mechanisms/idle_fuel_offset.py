"""Idle fuel offset: an extra load at idle (auxiliaries).

Tested on the fuel-rate residual at settled idle; reported from settled standstill fuel through the
engine map (discover.idle_id): against the same engine's settled rolling idle (the dyno coast-down, the
stated loads without the standstill extra), so the CAN rate's offset and the map's level at idle cancel,
the difference read through the map's inverse with the marginal fuel's uncertainty bounded by the map's
curvature between its nodes. Without a rolling idle the CAN rate's zero is read at overrun fuel cut
(discover.can_zero) and the interval carries that route's own model-form allowance (the map's level and
the zero, which the rolling idle cancels), since the general one is measured on the rolling-idle route. Where the logs cannot give the zero (no raw CAN rate, or a zero reading with fewer
than three cycles) the trace fit is kept, its interval widened for the marginal efficiency and the fit's
own offset term.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover import idle_id
from hhvalid.discover.mechanisms.base import Logged, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.signatures import steady
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS

#: [s] guard around each standstill for the idle-load signature: the CAN fuel rate lags the engine by its
#: reporting delay and hold (a few tenths of a second), so the first samples of a stop still read the
#: overrun's fuel cut
IDLE_SETTLE_S = 1.0


class IdleFuelOffset(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        idle = float(vehicle.engine.idle_speed_rad_per_s)
        return steady(tr.standstill() & tr.engine_on(idle), int(round(IDLE_SETTLE_S / tr.dt_s)))

    def logged_identification(self, model: CampaignModel, cycles: Sequence[Any]
                              ) -> tuple[dict[str, Logged], str | None]:
        v, ci, res = idle_id.identify_campaign(model, cycles)
        if not res.usable:
            return {}, f"closed-loop estimate kept: {res.note}"
        if res.method == idle_id.CI_METHOD_FUEL_CUT:  # its own model form, apart from the general allowance
            a, src = idle_id.fuel_cut_allowance_w()
            return {idle_id.PARAMETER: (v, (ci[0] - a, ci[1] + a),
                                        f"{res.method} ± this route's model-form allowance {a:.0f} W ({src})")}, None
        return {idle_id.PARAMETER: (v, ci, res.method or idle_id.CI_METHOD)}, None


MECHANISM = IdleFuelOffset(
    "idle_fuel_offset", "continuous", MECHANISM_PARAMETERS["idle_fuel_offset"], "fuel", +1,
    "extra load at idle (auxiliaries)", "fuel-rate residual at standstill with the engine on",
    step=(1000.0,), log=(False,), needs=("engine_speed_rad_per_s",),
    bound_rules=(lambda v: (v - 3000.0, v + 8000.0),),
    rig_effect="idle_fuel_offset",
    held_out_metric="standstill_fuel_rate_rms_kg_per_s (settled idle, 2 s mean)",
    via_marginal_efficiency=True)
