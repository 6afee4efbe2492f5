"""``discover_campaign``: find what the from-variant model gets wrong, name it, extend, measure the gain.

Forward stepwise over the catalogue (docs/methods.md §2.2). Each round screens every remaining mechanism on
the residuals of the current model; a mechanism is *accepted* only if all of these hold:

1. **significant**: its signature test (see :mod:`hhvalid.discover.signatures`) beats its placebo and
   its Newey–West test, Holm-adjusted across the mechanisms screened in the round, at ``ALPHA``
   (family-wise 5 %);
2. **physical sign**: the amplitude has the catalogue's sign and its 95 % interval excludes zero
   (structural: the alternative setting agrees better with the logs);
3. **held-out gain**: leave one session out (one cycle when the mechanism's cycles lie in one session;
   :mod:`hhvalid.discover.fitting`), its metric *where it acts* improves by ≥ ``MIN_GAIN`` (1 %) on
   average and on ≥ ``MIN_SHARE_IMPROVED`` (2/3) of the folds; for continuous mechanisms the held-out
   pressure RMS (within ``GUARD_PRESSURE_REL``) and, for fuel-side ones, the cycle fuel error (within
   u_D) are no worse (:func:`guard_failure`; not for those identified from the logs alone,
   ``Mechanism.logged_inputs``);
4. **stable**: fold estimates share the sign of the change, with a coefficient of variation < 0.5;
5. **separable**: a collinear candidate (VIF > ``VIF_LIMIT`` on a shared channel) that also passes
   makes both "not separable with these runs" unless a joint regression keeps only one significant;
6. **the reported interval**: after the joint re-fit, each continuous or event finding's reported 95 %
   interval must exclude the stated value by more than the model-form allowance on the parameter's
   natural scale (:mod:`hhvalid.discover.acceptance`); one that does not is rejected and the extended
   model re-fitted without it.

Held-out metrics (one per mechanism, its module's ``held_out_metric`` or its channel's metric,
:mod:`hhvalid.discover.mechanisms`; ``findings.json`` ``metrics`` defines every key):

=========================  ===========================================================================
downshift_fuelling         |fuel-rate excess per logged downshift| (superposed epochs) [kg]
gear_strategy              share of moving time in another gear than the engaged CAN gear
clutched_motoring          share of moving time where the model's motoring-while-declutched disagrees
accumulator_heat_loss      RMS of the standstill pressure sag residual (DDPM idle) [Pa]
road_load_error            RMS of the 2 s mean fuel-rate residual in steady cruise [kg/s]
pto_torque_limit           RMS of the DDPM torque residual on the logged flat top [N·m]
precharge_loss             |pre-charge from the held-out cycle's p–V − the model's| [Pa]
pump_leakage               RMS of the standstill pressure sag residual (DDPM idle) [Pa]
idle_fuel_offset           RMS of the 2 s mean fuel-rate residual at settled idle [kg/s]
=========================  ===========================================================================

The best accepted mechanism (largest held-out gain) is added as a parameter override, and the next
round screens the rest against the extended model. At the end the accepted trace-fitted parameters
(idle load) are re-fitted jointly on the calibration cycles with calibrate's ``fit_parameters``;
mechanisms with a direct estimator (per-event excess, p–V, torque plateau, leakage sag, validate's
cooling fit, the steady-cruise road-load regression) are re-estimated on the calibration cycles; the
gain is measured on the held-out cycles (:func:`hhvalid.pipeline.split_cycles`, the rule calibration uses too).

Road load is tested in steady cruise only (≥ 2.5 s from any other sample, so no transient's fuel
shifted by the CAN delay leaks in) and, when the runs cannot split F0 from F2 (collinear over a
low-speed cycle), as one common scale of both; the evidence carries the split regression and its
verdict. Clutched motoring is tested over the episodes where its two settings disagree.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.discover import signatures as sig
from hhvalid.discover.catalogue import CATALOGUE, Mechanism
from hhvalid.discover.final import final_findings
from hhvalid.discover.fitting import GUARD_CHANNELS, MIN_GAIN, MIN_SHARE_IMPROVED, Loco, estimate, loco
from hhvalid.discover.measurement import measurement_section
from hhvalid.discover.mechanisms import where_metric_definitions
from hhvalid.discover.records import Finding, Rejected
from hhvalid.discover.result import DiscoveryResult
from hhvalid.discover.roadload_first import COAST_METRIC, cycle_fuel_guard, decide_first
from hhvalid.discover.roadload_first import MECHANISM as DECIDED_FIRST
from hhvalid.discover.runner import METRIC_NAMES, CampaignModel, channel_metric
from hhvalid.discover.stats import holm, variance_inflation
from hhvalid.discover.unexplained import scan
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import split_cycles
from hhvalid.stats.hac import hac_ols
from hhvalid.validate.uncertainty import fuel_measurement_u_kg
from hhvalid.vehicle import Vehicle

ALPHA = 0.05
VIF_LIMIT = 5.0  # r² > 0.8 between two regressors: attribute with a joint regression
# one mechanism is accepted per round and the rounds stop when none passes, so the limit binds only on a
# truck with more differences than this (the catalogue's nine model mechanisms)
MAX_ROUNDS = 9

Progress = Callable[[str], None]


def _screen(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], rng: np.random.Generator
            ) -> sig.Screen:
    return sig.screen(m, model, overrides, model.relevant_for(m), rng)


def _ci_excludes_zero(s: sig.Screen) -> bool:
    if not s.amplitude_ci:
        return True  # structural: judged on the direction of the agreement
    return any(lo > 0 or hi < 0 for lo, hi in s.amplitude_ci.values())


def stability_failure(lc: Loco, full: dict[str, float]) -> str:
    """Why the fold estimates do not support the change to ``full`` ("" when they do)."""
    ok, cv = lc.stability(full)
    if ok:
        return ""
    n_est = min((sum(p in f.estimate for f in lc.folds) for p in full), default=0)
    if n_est < 2:  # too few folds carry an estimate to judge stability at all
        return (f"estimated in only {n_est} of {len(lc.folds) + len(lc.skipped)} {lc.by} folds (the others' "
                "training cycles hold no evidence of it): stability cannot be judged")
    return f"unstable across folds (CV of the change {cv:.2f})"


def _judge(m: Mechanism, s: sig.Screen, p_holm: float, model: CampaignModel, overrides: dict[str, Any]
           ) -> tuple[str | None, Loco | None]:
    """None when accepted, else the reason; with the fold results when they were computed."""
    if not s.testable:
        return f"not testable: {s.note}", None
    if not p_holm < ALPHA:
        return f"signature not significant (p = {s.p_value:.3g}, Holm-adjusted {p_holm:.3g})", None
    if not s.sign_ok:
        return "amplitude has the wrong physical sign", None
    if not _ci_excludes_zero(s):
        return "amplitude CI includes zero", None
    cycles = model.relevant_for(m)
    lc = loco(model, m, overrides, cycles, alternative=s.alternative or None, screen=s)
    if not lc.folds:
        return f"held-out gain not measurable ({'; '.join(lc.notes)})", lc
    if not lc.improves:
        return (f"no held-out gain: mean {100 * lc.mean_gain:.1f} % on {m.metric_definition(lc.metric)}, "
                f"improved in {100 * lc.share_improved:.0f} % of {len(lc.folds)} {lc.by} folds"), lc
    # guards on continuous mechanisms: a scale that shifts a whole trajectory can win on its own metric while
    # the cycle's fuel or pressure gets worse (a trajectory fudge). Event and structural mechanisms are
    # judged on their discrete logged evidence; from a preset they are parts of one story whose cycle fuel
    # moves only when all are in (gear strategy without downshift fuelling), so the guard is recorded for them.
    # Mechanisms identified from the logs alone (the p–V of logged flow and pressure, the logged torque's flat
    # top), not through the closed-loop model's sensitivity, are not guarded either: the closed loop's
    # pressure mixes every subsystem's mismatch, the controller's included; their guard values are recorded
    guarded = m.kind == "continuous" and not m.logged_inputs
    worse = guard_failure(lc, model, cycles, fuel_side=m.channel == "fuel") if guarded else ""
    if worse:
        return worse, lc
    if m.kind != "structural":
        full = {p: model.value(p, overrides) + s.amplitude[p] for p in m.parameters}
        if why := stability_failure(lc, full):
            return why, lc
    return None, lc


#: "no worse" on the held-out pressure RMS: within 1 % of it (the fold-to-fold scatter of a clean
#: campaign's pressure RMS under a fuel-side change is below 0.1 %); cycle fuel: within the cycle's
#: measured-fuel standard uncertainty u_D (hhvalid.validate.uncertainty.fuel_measurement_u_kg)
GUARD_PRESSURE_REL = 0.01


def guard_failure(lc: Loco, model: CampaignModel, cycles: list[CycleData], fuel_side: bool = True) -> str:
    """Why the fix makes a guard observable worse on the held-out folds ("" when it does not).

    ``fuel_side`` False (a mechanism of the accumulator or the DDPM) skips the cycle-fuel guard: a hybrid
    cycle's raw fuel carries the net change in stored energy, which such a parameter moves by itself
    (validate corrects it with the charge balance, this guard does not); its pressure guard stays.
    """
    us = [fuel_measurement_u_kg(model.prep, c) for c in cycles if c.measured_fuel_kg is not None]
    u_fuel = float(np.mean(us)) if us else 0.0
    for ch in GUARD_CHANNELS:
        if ch == "cumulative_fuel" and not fuel_side:
            continue
        pairs = [f.guards[ch] for f in lc.folds if ch in f.guards]
        if not pairs:
            continue
        b, a = float(np.mean([p[0] for p in pairs])), float(np.mean([p[1] for p in pairs]))
        tol = u_fuel if ch == "cumulative_fuel" else GUARD_PRESSURE_REL * b
        if a > b + tol:
            return (f"makes the held-out {METRIC_NAMES[ch]} worse: {b:.4g} → {a:.4g} "
                    f"(tolerance {tol:.3g}, {len(pairs)} {lc.by} folds)")
    return ""


def _separable(a: sig.Screen, b: sig.Screen, m_a: Mechanism, m_b: Mechanism) -> tuple[bool, str | None]:
    """(separable, the one to keep when a joint regression keeps only one).

    Two candidates on the same channel whose regressors are collinear (VIF > ``VIF_LIMIT``) are
    regressed jointly on the residual; a candidate survives if its coefficient stays significant
    and positive (the regressors are oriented by their own fits). One survivor explains the other
    away; none means the runs cannot tell them apart.
    """
    if m_a.channel != m_b.channel or not a.regressors or not b.regressors:
        return True, None
    common = [k for k in a.cycle_keys if k in b.cycle_keys]
    if not common:
        return True, None
    xa = np.concatenate([a.regressors[a.cycle_keys.index(k)] for k in common])
    xb = np.concatenate([b.regressors[b.cycle_keys.index(k)] for k in common])
    ya = np.concatenate([a.residuals[a.cycle_keys.index(k)] for k in common])
    yb = np.concatenate([b.residuals[b.cycle_keys.index(k)] for k in common])
    y = np.where(np.isfinite(ya), ya, yb)
    groups = np.concatenate([np.full(a.regressors[a.cycle_keys.index(k)].size, i) for i, k in enumerate(common)])
    sel = ((xa != 0) | (xb != 0)) & np.isfinite(y)
    if sel.sum() < 20 or variance_inflation(np.column_stack([xa[sel], xb[sel]]))[0] < VIF_LIMIT:
        return True, None
    fit = hac_ols(y[sel], np.column_stack([xa[sel], xb[sel]]), groups=groups[sel])
    keep = [i for i in (0, 1) if fit.p[i] < ALPHA and fit.beta[i] > 0]
    if len(keep) == 1:
        return True, (m_a.id, m_b.id)[keep[0]]
    if len(keep) == 2:
        # both survive: keep the one the residual loads on more (larger joint t)
        return True, (m_a.id, m_b.id)[int(np.argmax(fit.t))]
    return False, None


def discover_campaign(prep: PreparedCampaign, from_variant: str | None = None,
                      vehicle: Vehicle | None = None, *, seed: int = 0,
                      progress: Progress | None = None) -> DiscoveryResult:
    """Discovery on a prepared campaign (module docstring); ``vehicle`` replaces the campaign's file.

    ``from_variant=None`` starts from the vehicle file as stated; a variant name (e.g. the paper's
    ``"hybrid-initial"``) applies that preset on top of it first.
    """
    say = progress or (lambda _msg: None)
    model = CampaignModel(prep, from_variant, vehicle)
    if not model.cycles:
        raise HhvalidError("no usable cycle to analyse", file=prep.campaign_dir,
                           hint="run `hhvalid check` and look at the quarantine")
    rng = np.random.default_rng(seed)
    last: dict[str, tuple[sig.Screen, str]] = {}
    pool = [m for m in CATALOGUE.values()]
    every_cycle = model.cycles
    screened, held_sessions, holdout = session_holdout(every_cycle)
    model.cycles = screened  # held-out sessions stay unseen until the final gain
    try:
        # road load from the logged coast-downs first, when they identify it: the rounds then start with it
        rl = CATALOGUE[DECIDED_FIRST]
        start, first, no = decide_first(model, screened) if rl in pool else ({}, None, None)
        if first is not None or no is not None:
            say("road load decided from the logged coast-downs before the closed-loop rounds")
            pool = [m for m in pool if m is not rl]
        if no is not None:
            last[rl.id] = no
        pre = [(rl, *first)] if first is not None else []
        accepted, overrides = _stepwise(model, pool, rng, last, say, start, pre)
    finally:
        model.cycles = every_cycle
    return _finish(prep, model, from_variant, accepted, overrides, last, say, held_sessions, holdout)


def session_holdout(cycles: list[CycleData]) -> tuple[list[CycleData], list[CycleData], dict[str, Any]]:
    """(cycles discovery screens, cycles held out before screening, the statement for ``findings.json``).

    A configuration with two or more sessions gives its last session (in order of appearance) to the
    held-out set before any screen sees it; a configuration with one session cannot, and the statement
    says so (its held-out gain then comes from :func:`hhvalid.pipeline.split_cycles`' last cycle of the
    session, which shares the session's state with the cycles screened)."""
    order: dict[str, list[str]] = {}
    for c in cycles:
        ss = order.setdefault(c.configuration, [])
        if c.session_id not in ss:
            ss.append(c.session_id)
    held = {ss[-1] for ss in order.values() if len(ss) >= 2}
    statement = {cfg: {"sessions": ss, "held_out_before_screening": ss[-1] if len(ss) >= 2 else None,
                       "note": (f"session {ss[-1]} held out before screening" if len(ss) >= 2 else
                                "one session of this configuration: no session can be held out before "
                                "screening; the held-out gain uses its last cycle (split_cycles)")}
                 for cfg, ss in order.items()}
    return ([c for c in cycles if c.session_id not in held], [c for c in cycles if c.session_id in held],
            statement)


def _stepwise(model: CampaignModel, pool: list[Mechanism], rng: np.random.Generator,
              last: dict[str, tuple[sig.Screen, str]], say: Progress, start: dict[str, Any] | None = None,
              decided: list[tuple[Mechanism, sig.Screen, Loco]] | None = None
              ) -> tuple[list[tuple[Mechanism, sig.Screen, Loco]], dict[str, Any]]:
    """The forward stepwise rounds over ``model.cycles`` (module docstring): accepted, overrides.

    ``start``/``decided``: overrides and mechanisms decided from the logged inputs before the rounds."""
    overrides: dict[str, Any] = dict(start or {})
    accepted: list[tuple[Mechanism, sig.Screen, Loco]] = list(decided or [])
    for rnd in range(1, MAX_ROUNDS + 1):
        say(f"round {rnd}: screening {len(pool)} mechanisms")
        screens = {m.id: _screen(m, model, overrides, rng) for m in pool}
        adj = dict(zip(screens, holm([s.p_value for s in screens.values()])))
        passing: list[tuple[Mechanism, sig.Screen, Loco]] = []
        for m in pool:
            s = screens[m.id]
            why, lc = _judge(m, s, adj[m.id], model, overrides)
            last[m.id] = (s, why or "")
            if why is None and lc is not None:
                passing.append((m, s, lc))
        passing = _resolve_collinear(passing, model, last, overrides)
        if not passing:
            break
        m, s, lc = max(passing, key=lambda x: x[2].mean_gain)
        say(f"round {rnd}: accepted {m.id}")
        if m.kind == "structural":
            overrides.update(s.alternative)
        else:
            overrides.update(estimate(model, m, overrides, model.relevant_for(m)) or {})
        accepted.append((m, s, lc))
        last.pop(m.id, None)
        pool = [x for x in pool if x.id != m.id]
        if not pool:
            break
    else:
        for mid, (s, why) in list(last.items()):
            if not why:  # passed every test of the last round but another was accepted in it
                last[mid] = (s, f"passed its screen in round {MAX_ROUNDS}, the last one, but was not accepted")
    return accepted, overrides


def _resolve_collinear(passing: list[tuple[Mechanism, sig.Screen, Loco]], model: CampaignModel,
                       last: dict[str, tuple[sig.Screen, str]], overrides: dict[str, Any]
                       ) -> list[tuple[Mechanism, sig.Screen, Loco]]:
    drop: set[str] = set()
    for i in range(len(passing)):
        for j in range(i + 1, len(passing)):
            (ma, sa, _), (mb, sb, _) = passing[i], passing[j]
            ok, keep = _separable(sa, sb, ma, mb)
            if keep is not None:
                other = mb.id if keep == ma.id else ma.id
                drop.add(other)
                last[other] = (last[other][0], f"explained by {keep} in a joint regression")
            elif not ok:
                drop.update((ma.id, mb.id))
                for a, b in ((ma.id, mb.id), (mb.id, ma.id)):
                    last[a] = (last[a][0], f"not separable from {b} with these runs (VIF > {VIF_LIMIT:g})")
    return [x for x in passing if x[0].id not in drop]


def _finish(prep: PreparedCampaign, model: CampaignModel, from_variant: str | None,
            accepted: list[tuple[Mechanism, sig.Screen, Loco]], overrides: dict[str, Any],
            last: dict[str, tuple[sig.Screen, str]], say: Progress,
            held_sessions: list[CycleData] | None = None, holdout: dict[str, Any] | None = None) -> DiscoveryResult:
    keys = {c.key for c in held_sessions or []}
    if keys:  # sessions held out before screening: calibrate on the screened ones, gain on those
        cal, held = [c for c in model.cycles if c.key not in keys], list(held_sessions or [])
    else:
        cal, held = split_cycles(model.cycles)
    say("re-fitting the extended model on the calibration cycles")
    while True:
        findings, gain, final_overrides, refit = final_findings(model, accepted, overrides, cal, held)
        failing = {f.mechanism: why for f in findings if (why := interval_failure(f))}
        if not failing and any(lc.metric == COAST_METRIC for _, _, lc in accepted):
            # the road load decided first: the cycle-fuel guard with every accepted mechanism in (judged
            # once the others' intervals have passed, so "everything" is what the model ends with)
            if why := cycle_fuel_guard(model, final_overrides, held):
                failing[DECIDED_FIRST] = why
        if not failing:
            break
        # the reported interval is the gate: a mechanism whose interval does not clear the stated value by
        # more than the model-form allowance is rejected, and the extended model is re-fitted without it
        for m, s, _ in [a for a in accepted if a[0].id in failing]:
            last[m.id] = (s, failing[m.id])
            overrides = {k: v for k, v in overrides.items() if k not in m.parameters}
        accepted = [a for a in accepted if a[0].id not in failing]
    idle = float(next(iter(model.base.values())).engine.idle_speed_rad_per_s)
    unexplained = scan(model.traces(final_overrides), idle)
    rejected = tuple(Rejected(mechanism=mid, why=why, statistic=s.statistic, p_value=s.p_value,
                              p_placebo=s.p_placebo, p_hac=s.p_hac, amplitude=dict(s.amplitude),
                              amplitude_ci=dict(s.amplitude_ci), where=s.where,
                              stated={p: model.value(p, {}) for p in CATALOGUE[mid].parameters})
                     for mid, (s, why) in last.items())
    meas = measurement_section(prep.sessions, prep.fuel_fit, float(prep.manifest.logger.nominal_power_w))
    evidence = {m.id: s.evidence for m, s, _ in accepted}
    evidence.update({mid: s.evidence for mid, (s, _) in last.items() if s.evidence})
    return DiscoveryResult(campaign=str(prep.manifest.campaign), from_variant=from_variant,
                           findings=tuple(findings), measurement=meas, rejected=rejected,
                           unexplained=tuple(unexplained),
                           gain=gain, overrides=final_overrides, evidence=evidence,
                           calibration_cycles=[c.key for c in cal], held_out_cycles=[c.key for c in held],
                           n_simulations=model.n_simulations, refit=refit,
                           metric_definitions={**METRIC_NAMES, **where_metric_definitions()},
                           fit_note=_FIT_NOTE,
                           acceptance=_ACCEPTANCE, extended_vehicle=_extended(model, final_overrides),
                           ignored_sessions=dict(model.ignored_sessions), session_holdout=dict(holdout or {}))


def interval_failure(finding: Finding) -> str:
    """Why a finding's reported interval fails the gate ("" when it passes; structural: no interval)."""
    if finding.kind == "structural":
        return ""
    if any(p.interval is not None and p.interval.excludes for p in finding.parameters):
        return ""
    parts = []
    for p in finding.parameters:
        v = p.interval
        if v is None or p.ci is None:
            parts.append(f"{p.name}: no reported interval")
            continue
        parts.append(v.describe())
    return "reported interval (statistics ± model-form allowance) holds the stated value: " + "; ".join(parts)


def _extended(model: CampaignModel, overrides: dict[str, Any]) -> Vehicle | None:
    base = model.base.get("hybrid") or next(iter(model.base.values()))
    return base.with_overrides(overrides) if overrides else base


_FIT_NOTE = ("trace-fitted parameters: hhvalid.calibrate.fit_parameters on the mechanism's channel inside "
             "its condition (FASTSim level 2), interval from the Newey–West sensitivity regression united "
             "with the between-cycle Student-t interval; the reported idle load comes from settled "
             "standstill fuel against the same engine's rolling idle in the dyno coast-down, through the "
             "engine map's inverse (idle_id; without a coast-down, against the CAN zero at fuel cut), road "
             "load from declutched coast-downs (roadload_id) when the logs hold enough, else one "
             "Gauss–Newton step of the steady-cruise regression (a common F0/F2 scale unless the runs "
             "separate them), interval Newey–West ⊕ between-cycle spread; direct estimators carry their "
             "own interval (ci_method per parameter)")
_ACCEPTANCE = {"alpha_family": ALPHA, "multiple_testing": "Holm across the mechanisms screened per round",
               "min_held_out_gain": MIN_GAIN, "min_share_of_folds_improved": MIN_SHARE_IMPROVED,
               "folds": "leave one session out when a mechanism's cycles span ≥ 2 sessions, else one cycle "
                        "(each cycle starts from its measured state); per finding in gain.loco.by",
               "held_out_metric": "where the mechanism acts (metrics: where:<mechanism>); continuous ones: pressure "
                                  "RMS within 1 % and (fuel-side ones) cycle fuel within u_D no worse",
               "interval": "the reported 95 % interval, the statistical one widened on each side by the "
                           "model-form allowance on the natural scale (log for scales, τ, pressures, torque "
                           "limits), must exclude the stated value (parameters[].interval)",
               "stability": "fold changes share the sign, CV < 0.5", "vif_limit": VIF_LIMIT,
               "placebo_draws": sig.N_PLACEBO}


def metric_table(model: CampaignModel, overrides: dict[str, Any], cycles: list[CycleData]) -> dict[str, float]:
    """Mean per-cycle metric of every channel on ``cycles``."""
    out: dict[str, float] = {}
    for ch in ("fuel", "cumulative_fuel", "pressure", "gear"):
        vals = [channel_metric(model.trace(c, overrides), ch) for c in cycles]
        vals = [v for v in vals if np.isfinite(v)]
        if vals:
            out[METRIC_NAMES[ch]] = float(np.mean(vals))
    return out
