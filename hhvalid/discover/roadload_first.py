"""Road load decided from the logged coast-downs before the closed-loop rounds.

Where the campaign's sessions hold the test plan's dyno coast-downs (outside the cycles), road load is
identified directly (:mod:`hhvalid.discover.roadload_id`: F = −m_eff·a on the open driveline, apart from
the engine map and from the closed loop). Discovery then decides it first, from its logged inputs, and
does not blame it through the closed loop: a closed-loop fuel mechanism fitted first (a downshift's
extra fuel through cycle fuel) would absorb its fuel and make the road-load fix look worse on cycle fuel.

1. **interval**: the coast-down interval of F0 or F2 must exclude the stated scale by more than the
   model-form allowance (:func:`hhvalid.discover.acceptance.judge_interval`), as for every finding;
2. **held-out gain where it acts**: leave one session out, re-identify on the others, and compare the
   held-out session's coast force residual (:data:`COAST_METRIC`, RMS of −m_eff·a + F_pm − F1·v − road
   load over its coasts and its dyno coast-down) with the stated road load against the identified one:
   :attr:`hhvalid.discover.fitting.Loco.improves`, the rule every finding's held-out gain meets;
3. the override then enters the model the closed-loop rounds start from; the cycle-fuel guard is judged
   at the end, with every accepted mechanism in (:func:`cycle_fuel_guard`).

A campaign without a dyno coast-down (or with too few coast windows, or a single session) keeps the
closed-loop route unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from hhvalid.contracts import CycleData
from hhvalid.discover import roadload_id
from hhvalid.discover.acceptance import COAST_DOWN_ROUTE, judge_interval
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.discover.fitting import Fold, Loco
from hhvalid.discover.runner import METRIC_NAMES, CampaignModel, channel_metric
from hhvalid.discover.screen import Screen
from hhvalid.validate.uncertainty import fuel_measurement_u_kg

MECHANISM = "road_load_error"
#: the held-out metric key of the direct route (defined in runner.METRIC_NAMES)
COAST_METRIC = "coast_force"
ROUTE = "decided from the logged coasts before the closed-loop rounds (logged-input route)"


def _screen(rl: roadload_id.RoadLoadId, stated: dict[str, float]) -> Screen:
    """The coast-down identification as a screen record: z of each log scale against the stated one."""
    values = dict(zip(roadload_id.PARAMETERS, (rl.f0_scale, rl.f2_scale)))
    cis = dict(zip(roadload_id.PARAMETERS, (rl.f0_ci, rl.f2_ci)))
    q = float(stats.norm.ppf(0.975))
    z = {p: math.log(values[p] / stated[p]) / ((math.log(cis[p][1]) - math.log(cis[p][0])) / (2 * q))
         for p in values}
    zmax = max(abs(x) for x in z.values())
    # two parameters tested: Bonferroni over the pair
    p_value = min(1.0, 2.0 * float(2 * stats.norm.sf(zmax)))
    return Screen(MECHANISM, "max |z| of the coast-down F0/F2 scales (log) against the stated", zmax, p_value,
                  f"declutched coasts: {rl.ci_method}",
                  amplitude={p: values[p] - stated[p] for p in values},
                  amplitude_ci={p: (cis[p][0] - stated[p], cis[p][1] - stated[p]) for p in values},
                  sign_ok=True, n=rl.n_samples, note=ROUTE,
                  evidence={"route": ROUTE, "coast_down": rl.to_json()})


def _session_folds(model: CampaignModel, cycles: list[CycleData], stated: dict[str, float]) -> Loco:
    """Leave one session out: identify on the others, coast force residual of the held-out one."""
    sessions = list(dict.fromkeys(c.session_id for c in cycles))
    folds, notes = [], []
    for sid in sessions:
        rest = [c for c in cycles if c.session_id != sid]
        held = [c for c in cycles if c.session_id == sid]
        rl = roadload_id.identify_campaign(model, rest) if rest else None
        if rl is None or not rl.usable:
            notes.append(f"session {sid}: the other sessions do not identify the road load")
            continue
        p0, p2 = roadload_id.PARAMETERS
        before = roadload_id.coast_force_rms_n(model, held, stated[p0], stated[p2])
        after = roadload_id.coast_force_rms_n(model, held, rl.f0_scale, rl.f2_scale)
        if not (np.isfinite(before) and np.isfinite(after)):
            notes.append(f"session {sid}: no coast to measure on")
            continue
        folds.append(Fold(held_out=sid, before=before, after=after, estimate={p0: rl.f0_scale, p2: rl.f2_scale}))
    return Loco(metric=COAST_METRIC, folds=tuple(folds), notes=tuple(notes), by="session",
                values={f"{p}:start": v for p, v in stated.items()})


def decide_first(model: CampaignModel, cycles: list[CycleData]
                 ) -> tuple[dict[str, Any], tuple[Screen, Loco] | None, tuple[Screen, str] | None]:
    """(overrides the rounds start from, (screen, folds) when accepted, (screen, why) when rejected).

    ``({}, None, None)``: no dyno coast-down or no held-out session to judge on, the closed-loop route
    decides as before."""
    rl = roadload_id.identify_campaign(model, cycles)
    if not rl.usable or rl.n_coast_downs < 1:
        return {}, None, None
    stated = {p: float(model.value(p, {})) for p in roadload_id.PARAMETERS}
    lc = _session_folds(model, cycles, stated)
    if not lc.folds:
        return {}, None, None
    s = _screen(rl, stated)
    verdicts = [judge_interval(p, ci, stated[p], route=COAST_DOWN_ROUTE)
                for p, ci in zip(roadload_id.PARAMETERS, (rl.f0_ci, rl.f2_ci))]
    if not any(v.excludes for v in verdicts):
        parts = "; ".join(v.describe() for v in verdicts)
        return {}, None, (s, f"{ROUTE}: the coast-down interval (statistics ± model-form allowance) holds the "
                             f"stated value: {parts}")
    if not lc.improves:
        return {}, None, (s, f"{ROUTE}: no held-out gain: mean {100 * lc.mean_gain:.1f} % on "
                             f"{METRIC_NAMES[COAST_METRIC]}, improved in {100 * lc.share_improved:.0f} % of "
                             f"{len(lc.folds)} session folds")
    return {roadload_id.PARAMETERS[0]: rl.f0_scale, roadload_id.PARAMETERS[1]: rl.f2_scale}, (s, lc), None


def cycle_fuel_guard(model: CampaignModel, overrides: dict[str, Any], held: list[CycleData]) -> str:
    """Why the road load decided first makes the held-out cycle fuel worse with every other accepted
    mechanism in ("" when it does not): the extended model without its parameters → with them, within
    the cycles' mean measured-fuel standard uncertainty u_D."""
    params = CATALOGUE[MECHANISM].parameters
    without = {k: v for k, v in overrides.items() if k not in params}
    rel = [c for c in held if c.measured_fuel_kg is not None]

    def mean(ov: dict[str, Any]) -> float:
        vals = [channel_metric(model.trace(c, ov), "cumulative_fuel") for c in rel]
        vals = [v for v in vals if np.isfinite(v)]
        return float(np.mean(vals)) if vals else float("nan")

    b, a = mean(without), mean(overrides)
    if not (np.isfinite(b) and np.isfinite(a)):
        return ""
    tol = float(np.mean([fuel_measurement_u_kg(model.prep, c) for c in rel]))
    if a > b + tol:
        return (f"{ROUTE}, then with every accepted mechanism in: makes the held-out "
                f"{METRIC_NAMES['cumulative_fuel']} worse: {b:.4g} → {a:.4g} (tolerance {tol:.3g}, "
                f"{len(rel)} held-out cycles)")
    return ""


def coast_metric(model: CampaignModel, overrides: dict[str, Any], cycles: list[CycleData]) -> float:
    """:data:`COAST_METRIC` on ``cycles`` at the road load of ``overrides``."""
    p0, p2 = roadload_id.PARAMETERS
    return roadload_id.coast_force_rms_n(model, cycles, float(model.value(p0, overrides)),
                                         float(model.value(p2, overrides)))
