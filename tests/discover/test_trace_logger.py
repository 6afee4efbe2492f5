"""Discovery's measured fuel-rate trace has the datalogger's share removed exactly as the fuel stage books it."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.discover.runner import CampaignModel
from hhvalid.pipeline import prepare_campaign


@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_the_trace_removes_the_loggers_share_the_fuel_stage_booked(plant, rig_campaign, ingest_cache):
    folder, _ = rig_campaign(effects={}, seed=0, plant=plant)
    model = CampaignModel(prepare_campaign(folder, cache_dir=ingest_cache / folder.name), None)
    assert model.cycles
    for c in model.cycles:
        dt = float(np.median(np.diff(c.frame.index.to_numpy(float))))
        removed = float(np.nansum(c.frame["fuel_rate_kg_per_s"].to_numpy(float)
                                  - model.measured(c)["fuel_rate_kg_per_s"]) * dt)
        booked = c.dispensed_fuel_kg - c.measured_fuel_kg
        # the cycle's window and the fuel sheet's differ by the sheet's start and end reading (< 1 s of
        # 765 s): 1 % covers it; removing the Willans share through the fuel cuts too read 21–31 % more
        assert removed == pytest.approx(booked, rel=0.01), (c.key, removed, booked)
