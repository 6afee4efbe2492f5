"""Downshift fuelling: the ECU adds fuel during downshifts to synchronise (event).

Screened by superposed epochs of the fuel-rate residual around logged downshifts (placebo matched on
speed band × gear), sized by the dispensed-fuel balance per model downshift; the reported value and
interval span both methods (discover.final).
"""

from __future__ import annotations

from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.vehicle import MECHANISM_PARAMETERS

MECHANISM = Mechanism(
    "downshift_fuelling", "event", MECHANISM_PARAMETERS["downshift_fuelling"], "sea", +1,
    "the ECU adds fuel during downshifts to synchronise",
    "fuel-rate residual after measured downshifts (CAN gear decrements)",
    step=(1.0,), log=(False,), needs=("gear",),
    bound_rules=(lambda v: (0.0, v + 6.0),),
    rig_effect="downshift_fuelling",
    interval_method="hull of the per-downshift fuel balance (t over cycles ⊕ u_D, u_input) "
                    "and the superposed-epoch bootstrap")
