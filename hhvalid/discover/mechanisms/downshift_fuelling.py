"""Downshift fuelling: the ECU adds fuel during downshifts to synchronise (event).

Tested, sized and held out on the fuel at the truck's own logged downshifts (discover.downshift_id): the
high-passed fuel residual against the model without its own downshift fuel, regressed on unit-mass pulses
after each logged neutral onset (a braking cascade's pulses add), baseline sessions where logged (the
engine alone). The screen's statistic is the per-shift fuel's change from the stated value, its p-value the
larger of the regression's Newey–West one and a placebo's (the same regression at non-shift times matched
on speed band × engaged gear); the estimate and its interval are the regression's; the held-out metric is
the post-shift fuel residual with the per-shift fuel placed at the held-out session's logged downshifts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover import downshift_id as did
from hhvalid.discover import stats
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import GEAR_GUARD_S, N_PLACEBO, SPEED_BIN_M_PER_S, Screen, untestable
from hhvalid.discover.traces import STANDSTILL_M_PER_S, CycleTrace
from hhvalid.vehicle import MECHANISM_PARAMETERS


def matched_placebo_events(tr: CycleTrace, events: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, events) sample indices away from every gear change (``GEAR_GUARD_S``) while moving, each
    matched to its event's speed band × the engaged gear before it."""
    eg = tr.engaged_gear
    g = np.round(np.nan_to_num(eg if eg is not None else np.zeros(tr.time_s.size))).astype(int)
    strata = np.floor(tr.speed() / SPEED_BIN_M_PER_S).astype(int) * 100 + np.clip(g, 0, 99)
    ev_strata = strata.copy()
    ev_strata[events] = strata[np.maximum(events - 1, 0)]  # the gear the event leaves
    guard = np.zeros(tr.time_s.size, bool)
    half = int(round(GEAR_GUARD_S / tr.dt_s))
    for j in tr.gear_changes():
        guard[max(j - half, 0):j + half + 1] = True
    eligible = (~guard) & (tr.speed() > STANDSTILL_M_PER_S)
    return stats.matched_placebo_draws(events, ev_strata, eligible, n, rng)


class DownshiftFuelling(Mechanism):
    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        seed = int(rng.integers(1 << 31))

        def draws(tr: CycleTrace, ev: np.ndarray, n: int) -> np.ndarray:
            return matched_placebo_events(tr, ev, n, np.random.default_rng(seed))

        t = did.stated_value_test(model, cycles, overrides, draws, N_PLACEBO)
        if not np.isfinite(t.change_g):
            return untestable(self, t.note or "no logged downshifts")
        if t.n_events < 5:
            return untestable(self, f"only {t.n_events} logged downshifts")
        name = self.parameters[0]
        p = float(np.nanmax([t.p_hac, t.p_placebo]))
        return Screen(self.id, "per-shift fuel change at the logged downshifts [g]", t.change_g, p,
                      f"{self.where}, {t.n_events} events ({t.note}), pulses −{did.RESPONSE_LEAD_S:g}…"
                      f"+{did.RESPONSE_POST_S:g} s",
                      amplitude={name: t.change_g}, amplitude_ci={name: t.ci_g},
                      sign_ok=bool(t.change_g * self.sign > 0), n=t.n_events, p_placebo=t.p_placebo,
                      p_hac=t.p_hac, cycle_keys=list(t.cycles),
                      evidence={"kind": "regression", "change_g": t.change_g, "ci_g": list(t.ci_g),
                                "placebo_q_g": list(t.placebo_q_g), "n_placebo": N_PLACEBO})

    def estimate(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                 max_nfev: int = 15) -> dict[str, float] | None:
        res = did.identify(model, cycles, overrides)
        return {self.parameters[0]: max(res.fuel_g, 0.0)} if res.usable else None

    def own_interval(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                     ) -> dict[str, tuple[float, float]] | None:
        res = did.identify(model, cycles, overrides)
        return {self.parameters[0]: res.ci_g} if res.usable else None

    def where_metric(self, model: CampaignModel, tr: CycleTrace, cycle: Any, overrides: dict[str, Any],
                     vehicle: Any) -> float:
        return did.post_shift_rms(model, cycle, float(model.value(self.parameters[0], overrides)), overrides)

    def held_out_pairs(self, model: CampaignModel, overrides: dict[str, Any], est: dict[str, Any],
                       cycles: Sequence[Any]) -> list[tuple[float, float]] | None:
        name = self.parameters[0]
        before, after = float(model.value(name, overrides)), float(est.get(name, model.value(name, overrides)))
        return [(did.post_shift_rms(model, c, before, overrides), did.post_shift_rms(model, c, after, overrides))
                for c in cycles]


MECHANISM = DownshiftFuelling(
    "downshift_fuelling", "event", MECHANISM_PARAMETERS["downshift_fuelling"], "sea", +1,
    "the ECU adds fuel during downshifts to synchronise",
    "fuel-rate residual after measured downshifts (CAN gear decrements)",
    step=(1.0,), log=(False,), needs=("gear",),
    bound_rules=(lambda v: (0.0, v + 6.0),),
    rig_effect="downshift_fuelling",
    held_out_metric=did.METRIC,
    interval_method=did.CI_METHOD)
