"""Clutched motoring: the DDPM can motor only with the engine clutched in, or also declutched (structural).

Tested on the episodes where the two settings' models disagree (the only samples that carry information
about the choice): per episode the mean of agree(alternative) − agree(current) with the logged
motoring-while-declutched (discover.signatures.screen_structural).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hhvalid.discover.mechanisms.base import Agreement, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.signatures import episode_means
from hhvalid.discover.traces import (
    STANDSTILL_M_PER_S,
    CycleTrace,
    motoring_declutched_measured,
    motoring_declutched_simulated,
)
from hhvalid.vehicle import MECHANISM_PARAMETERS


class ClutchedMotoring(Mechanism):
    def agreement(self, model: CampaignModel, cycle: Any, base: CycleTrace, other: CycleTrace,
                  overrides: dict[str, Any]) -> Agreement | None:
        logged = motoring_declutched_measured(base, model.vehicle_for(cycle, overrides).driveline)
        if logged is None:
            return None
        meas, known = logged
        mb, mo = motoring_declutched_simulated(base), motoring_declutched_simulated(other)
        moving = (base.speed() > STANDSTILL_M_PER_S) & known
        e = episode_means((mo == meas).astype(float) - (mb == meas), moving & (mb != mo))
        d = ((mo == meas).astype(float) - (mb == meas))[moving]
        return d, bool(np.any(mb != mo)), e


MECHANISM = ClutchedMotoring(
    "clutched_motoring", "structural", MECHANISM_PARAMETERS["clutched_motoring"], "declutched_motoring", 0,
    "the DDPM can motor only with the engine clutched in (or also declutched)",
    "DDPM motoring while declutched during launches", configurations=("hybrid",),
    needs=("hp_pressure_pa",), rig_effect="clutched_motoring")
