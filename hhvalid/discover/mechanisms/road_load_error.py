"""Road-load error: the dyno's real coefficients differ from the stated ones.

Tested on the fuel-rate residual in *steady* cruise, ∝ 1 (F0) and ∝ v² (F2), as one common scale unless
the runs separate the two; identified from declutched coast-downs (discover.roadload_id) when the logs
hold enough, else sized by the steady-cruise regression itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover import roadload_id
from hhvalid.discover.mechanisms.base import Logged, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.signatures import steady
from hhvalid.discover.traces import CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS

#: road load is tested in *steady* cruise: a cruise sample this close to a non-cruise one still carries
#: the transient's fuel misplaced in time — the CAN rate's ECU delay and smoothing (≤ 0.6 s), half the
#: 2 s residual mean and half the 1 s speed-difference stencil. On the rig's clean JE05-midtown
#: campaign (seed 0) all cruise samples give F0 × 1.11 (p ≈ 5e-19), steady ones F0 × 1.01 (p = 0.7);
#: with F0, F2 × 1.10 hidden, all cruise samples give F0 × 1.20, steady ones F0 × 1.10, F2 × 1.11.
STEADY_GUARD_S = 2.5


class RoadLoadError(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        return steady(tr.cruise(), int(round(STEADY_GUARD_S / tr.dt_s)))

    def logged_identification(self, model: CampaignModel, cycles: Sequence[Any]
                              ) -> tuple[dict[str, Logged], str | None]:
        rl = roadload_id.identify_campaign(model, cycles)
        if not rl.usable:
            return {}, f"steady-cruise fuel through the engine map kept: {rl.note}"
        # which coasts (the test plan's dyno coast-down, in-cycle coasts) and how many windows
        return {roadload_id.PARAMETERS[0]: (rl.f0_scale, rl.f0_ci, rl.ci_method),
                roadload_id.PARAMETERS[1]: (rl.f2_scale, rl.f2_ci, rl.ci_method)}, None


MECHANISM = RoadLoadError(
    "road_load_error", "continuous", MECHANISM_PARAMETERS["road_load_error"], "fuel", 0,
    "the dyno's real coefficients differ from the stated ones",
    "fuel-rate residual during steady cruise, ∝ 1 and ∝ v²", step=(0.15, 0.15), log=(False, False),
    bound_rules=(lambda v: (0.6 * v, 1.5 * v), lambda v: (0.6 * v, 1.5 * v)),
    rig_effect="road_load_error",
    held_out_metric="cruise_fuel_rate_rms_kg_per_s (steady cruise, 2 s mean)",
    interval_method="Newey–West steady-cruise regression ⊕ between-cycle spread",
    # F0 (∝ 1) and F2 (∝ v²) over a low-speed urban cycle's steady cruise are nearly collinear; a
    # regressor ∝ 1 over the whole drive has no null region for a circular shift to land in: its shifted
    # copies still carry the effect, so only the Newey–West Wald test (and the held-out gain) decide.
    # Sized by its screen: the fuel it costs is linear in the scales (Willans), and free least squares
    # would split a common scale arbitrarily
    common_scale=True, placebo=False, direct_estimator=True)
