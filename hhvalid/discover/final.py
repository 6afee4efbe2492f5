"""The extended model: accepted mechanisms re-fitted jointly on the calibration cycles, gain on held-out ones."""

from __future__ import annotations

from typing import Any

import numpy as np

from hhvalid.contracts import CycleData
from hhvalid.discover import accumulator_id
from hhvalid.discover import signatures as sig
from hhvalid.discover.acceptance import COAST_DOWN_ROUTE, judge_interval
from hhvalid.discover.fitting import Loco, estimate, event_balance, fit_mechanisms, metric_of
from hhvalid.discover.mechanisms.base import Logged, Mechanism
from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoFold,
    LocoSummary,
    MetricChange,
    ParameterEstimate,
)
from hhvalid.discover.roadload_first import COAST_METRIC, ROUTE, coast_metric
from hhvalid.discover.runner import METRIC_NAMES, CampaignModel, channel_metric
from hhvalid.discover.traces import CycleTrace
from hhvalid.validate.uncertainty import fuel_measurement_shared_u_kg, t_interval


def _among(model: CampaignModel, m: Mechanism, cycles: list[CycleData]) -> list[CycleData]:
    keys = {c.key for c in model.relevant_for(m)}
    return [c for c in cycles if c.key in keys]


def _mean_metric(model: CampaignModel, overrides: dict[str, Any], cycles: list[CycleData], channel: str,
                 m: Mechanism | None = None) -> float:
    if channel.startswith("where:") and m is not None:  # the log-defined condition: one vehicle for the mask
        vals = [metric_of(model, m, channel, c, overrides, model.vehicle_for(c, {})) for c in cycles]
    else:
        vals = [channel_metric(model.trace(c, overrides), channel, model.vehicle_for(c, overrides)) for c in cycles]
    vals = [v for v in vals if np.isfinite(v)]
    return float(np.mean(vals)) if vals else float("nan")


def _logged_loads(model: CampaignModel, named: list[Mechanism], cycles: list[CycleData]
                  ) -> tuple[dict[str, Logged], dict[str, str]]:
    """Parameters identified from the logs alone (each mechanism's ``logged_identification``: idle load,
    road load), apart from the engine map's closed loop: ``{parameter: (value, 95 % interval, ci_method)}``
    and, per mechanism kept on its closed-loop estimate, why (road load without enough declutched coasts)."""
    out: dict[str, Logged] = {}
    kept: dict[str, str] = {}
    for m in named:
        values, why = m.logged_identification(model, cycles)
        out.update(values)
        if why is not None:
            kept[m.id] = why
    return out, kept


def _road_load_u_rel(logged: dict[str, Logged], parameters: tuple[str, ...]) -> float | None:
    """Relative standard uncertainty of a road load identified from the coasts (the larger of its
    ``parameters``' (F0's and F2's), from their log-scale 95 % intervals); None when the logs did not
    identify it."""
    us = [(np.log(ci[1]) - np.log(ci[0])) / (2 * 1.96) for p, (_v, ci, _m) in logged.items()
          if p in parameters and ci[0] > 0]
    return float(max(us)) if us else None


def _parameter_ci(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: list[CycleData],
                  road_load_u_rel: float | None = None) -> dict[str, tuple[float, float]]:
    """95 % interval of each parameter at its fitted value: the Newey–West sensitivity regression
    (event: the SEA bootstrap over events) of the remaining residual, around the fitted value.
    ``road_load_u_rel``: the road load's relative standard uncertainty when the logs identified it (the
    coast-downs), else the manifest's stated one is used (:func:`_per_cycle_events`)."""
    rel = _among(model, m, cycles)
    if not rel:
        return {}
    own = m.own_interval(model, overrides, rel)
    if own is not None:  # the mechanism's own estimator's interval (heat loss: the pooled cooling fit)
        return own
    if m.direct_estimator:  # logs-only estimators: screened without their own parameter
        overrides = {k: v for k, v in overrides.items() if k not in m.parameters}
    s = sig.screen(m, model, overrides, rel, np.random.default_rng(0))
    out = {}
    if m.common_scale:
        return {p: (float(model.value(p, overrides)) + lo, float(model.value(p, overrides)) + hi)
                for p, (lo, hi) in hac_between_cycles(m, s).items()}
    per_cycle = (_per_cycle_changes(m, s) if m.kind != "event" else
                 _per_cycle_events(m, model, overrides, road_load_u_rel))
    for p in m.parameters:
        if p in s.amplitude_ci:
            v = float(model.value(p, overrides))
            lo, hi = s.amplitude_ci[p]
            if p in per_cycle and m.kind == "event":
                # two estimators of the same per-shift fuel: the dispensed-fuel balance (biased by the
                # model's other cycle-fuel error) and the epochs (biased by the CAN rate's 100 ms hold
                # on short pulses); their disagreement is a method uncertainty, so the interval spans both
                lo, hi = min(lo, per_cycle[p][0]), max(hi, per_cycle[p][1])
            elif p in per_cycle:  # between-cycle scatter: what one cycle's noise model cannot see
                lo, hi = min(lo, per_cycle[p][0]), max(hi, per_cycle[p][1])
            if m.via_marginal_efficiency:
                lo, hi = _widened(lo, hi, WILLANS_U_REL * abs(v - float(model.value(p, {}))))
                lo, hi = _widened(lo, hi, _can_zero_u_w(model))
            out[p] = (v + lo, v + hi)
    return out


#: loads inferred from fuel through the engine's marginal (Willans) efficiency e (``via_marginal_efficiency``):
#: e within 0.40–0.46 for a diesel (docs/physics.md §4.1), rectangular: u(e)/e = 0.03/√3/0.43 ≈ 4 %
WILLANS_U_REL = 0.04


def _widened(lo: float, hi: float, u: float) -> tuple[float, float]:
    """A 95 % interval widened by a standard uncertainty ``u`` in quadrature."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = float(np.hypot(half, 1.96 * u))
    return mid - half, mid + half


def _can_zero_u_w(model: CampaignModel) -> float:
    """Standard uncertainty [W at the engine's marginal efficiency] of the CAN fuel rate's zero.

    Every ECU's rate has an offset; over a cycle the fuel fit absorbs it (its b term, or a when b is
    dropped), but a load read from the *rate* at one operating point (idle) carries it whole. The
    campaign's two-parameter fit says how well the offset is known: its standard error, and when b was
    not kept, the estimate that was set to zero too (√(b̂² + se²)).
    """
    fit = model.prep.fuel_fit
    if fit is None:
        return 0.0
    u_kg_per_s = fit.b_free_se if fit.b_kept else float(np.hypot(fit.b_free_kg_per_s, fit.b_free_se))
    if not np.isfinite(u_kg_per_s):
        return 0.0
    veh = next(iter(model.base.values()))
    return u_kg_per_s * float(veh.engine.willans_slope * veh.engine.lhv_j_per_kg)


def _two_method_value(m: Mechanism, model: CampaignModel, overrides: dict[str, Any],
                      cycles: list[CycleData]) -> dict[str, float]:
    """Mean of the fuel-balance value (``overrides``) and the superposed-epoch value at that model.

    Neither method is preferred (each has a known bias, see :func:`_parameter_ci`): the reported
    value is their mean and the interval spans both.
    """
    rel = _among(model, m, cycles) or _among(model, m, list(model.cycles))
    s = sig.screen_downshift(m, model.traces(overrides, rel), np.random.default_rng(0), n_placebo=0)
    out = {}
    for p in m.parameters:
        if p in s.amplitude and p in overrides:
            v = float(overrides[p])
            out[p] = max(v + 0.5 * s.amplitude[p], 0.0)
    return out


def _run_fuel_kg(tr: CycleTrace) -> float:
    """The simulated fuel of a trace's run [kg] (NaN when the trace holds no run summary)."""
    return float(tr.sim_summary.fuel_kg) if tr.sim_summary is not None else float("nan")


def _per_cycle_events(m: Mechanism, model: CampaignModel, overrides: dict[str, Any],
                      road_load_u_rel: float | None = None) -> dict[str, tuple[float, float]]:
    """95 % interval of the per-downshift fuel from the cycles' fuel balances, as a change from the
    current value: Student t over the usable cycles ⊕ the balance's systematic uncertainty — u_D of
    the dispensed fuel and u_input of the model's cycle fuel from the manifest's stated mass and
    road-load uncertainties (ASME V&V 20), per model downshift. Only u_D's shared part enters the
    systematic term (:func:`~hhvalid.validate.uncertainty.fuel_measurement_shared_u_kg`): its dispensing
    scatter and scale resolution differ from cycle to cycle and are already in the cycles' spread. A road
    load identified from the logged coast-downs carries its own (smaller) uncertainty, ``road_load_u_rel``,
    instead of the manifest's stated one: the model's road load is then the identified one."""
    cycles = model.relevant_for(m)
    per = event_balance(model, m, overrides, cycles)
    unc = model.prep.manifest.uncertainty
    u_sys = []
    for c in cycles:
        tr = model.trace(c, overrides)
        n = float(tr.sim_summary.n_downshifts if tr.sim_summary is not None else 0)
        if n < 5 or c.measured_fuel_kg is None:
            continue
        veh = model.vehicle_for(c, overrides)
        s0 = _run_fuel_kg(tr)
        dm = model.trace(c, {**overrides, "mass.test_mass_kg": veh.mass.test_mass_kg + unc.mass_kg})
        rl = 1.0 + (unc.road_load_pct / 100.0 if road_load_u_rel is None else road_load_u_rel)
        dr = model.trace(c, {**overrides, "road_load.f0_scale": veh.road_load.f0_scale * rl,
                             "road_load.f2_scale": veh.road_load.f2_scale * rl})
        u_s = float(np.hypot(_run_fuel_kg(dm) - s0, _run_fuel_kg(dr) - s0))
        u_sys.append(1000.0 * float(np.hypot(u_s, fuel_measurement_shared_u_kg(c))) / n)
    out = {}
    for p, vals in per.items():
        if len(vals) >= 2:
            v = float(model.value(p, overrides))
            lo, hi = t_interval(vals)
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            half = float(np.hypot(half, 1.96 * (np.mean(u_sys) if u_sys else 0.0)))
            out[p] = (mid - half - v, mid + half - v)
    return out


def hac_between_cycles(m: Mechanism, s: sig.Screen) -> dict[str, tuple[float, float]]:
    """95 % interval of each parameter change: the Newey–West standard error of the pooled steady-cruise
    regression ⊕ the between-cycle spread of the per-cycle estimates (random-effects style,
    s_b²/n over n cycles). A Student t over two or three cycles would use a quantile of 4–13 for
    a spread that the pooled HAC error already bounds; the sum in quadrature keeps both sources.
    """
    if not s.amplitude_ci:
        return {}
    per = [s.linearised_change(m, [k]) for k in s.design] if len(s.design) >= 2 else []
    out = {}
    for p in m.parameters:
        if p not in s.amplitude_ci:
            continue
        lo, hi = s.amplitude_ci[p]
        se_hac = 0.5 * (hi - lo) / 1.96
        vals = np.array([d[p] for d in per if d is not None and np.isfinite(d[p])])
        s_b2 = float(np.var(vals, ddof=1)) / vals.size if vals.size >= 2 else 0.0
        half = 1.96 * float(np.sqrt(se_hac**2 + s_b2))
        mid = float(s.amplitude[p])
        out[p] = (mid - half, mid + half)
    return out


def _per_cycle_changes(m: Mechanism, s: sig.Screen) -> dict[str, tuple[float, float]]:
    """Student-t interval of the parameter change estimated on each cycle alone (≥ 2 cycles)."""
    if not s.design or len(s.design) < 2:
        return {}
    per = [s.linearised_change(m, [k]) for k in s.design]
    out = {}
    for p in m.parameters:
        vals = [d[p] for d in per if d is not None and np.isfinite(d[p])]
        if len(vals) >= 2:
            out[p] = t_interval(vals)
    return out


def final_findings(model: CampaignModel, accepted: list[tuple[Mechanism, sig.Screen, Loco]],
                   overrides: dict[str, Any], cal: list[CycleData], held: list[CycleData]
                   ) -> tuple[list[Finding], Gain, dict[str, Any], dict[str, Any] | None]:
    """Findings, overall gain, final overrides and the joint re-fit (JSON) of the extended model."""
    structural = {k: v for m, s, _ in accepted if m.kind == "structural" for k, v in s.alternative.items()}
    fitted = [m for m, _, _ in accepted if m.kind == "continuous" and not m.direct_estimator]
    events = [m for m, _, _ in accepted if m.kind == "event" or m.direct_estimator]
    final = dict(overrides)
    refit_json = None
    fit_ci: dict[str, tuple[float, float]] = {}
    cal_cycles = cal or list(model.cycles)
    if fitted:
        start = {**structural, **{p: overrides[p] for m in fitted + events for p in m.parameters if p in overrides}}
        keys = {c.key for m in fitted for c in _among(model, m, cal_cycles)}
        rel = [c for c in cal_cycles if c.key in keys]
        fit = fit_mechanisms(model, fitted, start, rel or cal_cycles) if rel or cal_cycles else None
        if fit is not None:
            final = {**start, **fit.values}
            fit_ci = dict(fit.ci)
            refit_json = fit.to_json()
    refined_ci: dict[str, dict[str, tuple[float, float]]] = {}
    for m in events:  # event mechanisms and direct estimators: their own estimator (fitting.estimate)
        ov = {k: v for k, v in final.items() if k not in m.parameters} if m.direct_estimator else final
        rel = _among(model, m, cal_cycles) or _among(model, m, list(model.cycles))
        est = estimate(model, m, ov, rel)
        if est:  # a second method's refinement and its interval (leakage: the cooling fit's profile)
            est, own_ci = m.refine(model, ov, rel, est)
            if own_ci:
                refined_ci[m.id] = own_ci
            final.update(est)
    # accumulator mechanisms: estimate and interval identified from the logged inputs (accumulator_id),
    # not through the closed loop, whose pressure carries every other subsystem's mismatch
    acc_named = [m for m, _, _ in accepted if m.accumulator_identified]
    acc_fit = accumulator_id.identify_campaign(model, final, cal_cycles) if acc_named else None
    if acc_fit is not None:
        final.update({p: acc_fit.values[p] for m in acc_named for p in m.parameters})
    logged, kept_closed_loop = _logged_loads(model, [m for m, _, _ in accepted], cal_cycles)
    final.update({p: v for p, (v, _, _) in logged.items()})
    # a road load decided first from the coast-downs is the model's road load, known to its own interval
    decided_first = [m for m, _, lc in accepted if lc.metric == COAST_METRIC]
    rl_u = _road_load_u_rel(logged, decided_first[0].parameters) if decided_first else None
    findings = []
    for m, s, lc in accepted:
        params = [p for p in m.parameters]
        ci = _parameter_ci(m, model, final, cal_cycles, rl_u) if m.kind != "structural" else {}
        if m.kind == "event" and m.own_interval(model, final, cal_cycles) is None:  # else its own estimator's
            final.update(_two_method_value(m, model, final, cal_cycles))
        if m.id in refined_ci:
            ci = dict(refined_ci[m.id])
        if acc_fit is not None and m in acc_named:
            ci = {p: acc_fit.ci[p] for p in params if p in acc_fit.ci}
        if any(p in logged for p in params):
            ci = {p: logged[p][1] for p in params if p in logged}
        plist = []
        for p in params:
            ci_method: str | None = None
            if p in ci:
                ci_method = (logged[p][2] if p in logged else
                             accumulator_id.CI_METHOD if acc_fit is not None and m in acc_named else
                             m.refined_interval_method if m.id in refined_ci and m.refined_interval_method else
                             m.interval_method)
            if lc.metric == COAST_METRIC and ci_method:  # which route decided the mechanism
                ci_method = f"{ci_method}; {ROUTE}"
            if m.id in kept_closed_loop:  # the logs could not identify it apart from the engine map: say so
                ci_method = f"{ci_method or ''} ({kept_closed_loop[m.id]})".strip()
            # the gate's interval is the reported one: the statistical interval ⊕ the model-form allowance
            # decided from the coast-downs, or read by another route with its own allowance
            route = COAST_DOWN_ROUTE if lc.metric == COAST_METRIC else m.interval_route(model, cal_cycles)
            verdict = (judge_interval(p, ci.get(p), float(model.value(p, {})), route=route)
                       if m.kind != "structural" else None)
            reported = (verdict.ci if verdict is not None and p in ci else
                        (float(ci[p][0]), float(ci[p][1])) if p in ci else None)
            plist.append(ParameterEstimate(
                name=p, value=final.get(p, model.value(p, {})), from_value=model.value(p, {}),
                ci=reported, ci_method=ci_method,
                ci_least_squares=(float(fit_ci[p][0]), float(fit_ci[p][1])) if p in fit_ci else None,
                interval=verdict))
        rel_held = _among(model, m, held)
        channel = lc.metric
        without = {k: v for k, v in final.items() if k not in params}
        # attribution: the extended model without this mechanism → the extended model
        pairs = None
        if channel == COAST_METRIC:  # road load decided from the coasts: its gain where it acts alone
            before = coast_metric(model, without, rel_held) if rel_held else None
            after = coast_metric(model, final, rel_held) if rel_held else None
        elif (pairs := m.held_out_pairs(model, without, final, rel_held)) is not None:
            pairs = [x for x in pairs if np.all(np.isfinite(x))]  # an estimate against an estimate (p–V)
            before = float(np.mean([x[0] for x in pairs])) if pairs else None
            after = float(np.mean([x[1] for x in pairs])) if pairs else None
        else:
            before = _mean_metric(model, without, rel_held, channel, m) if rel_held else None
            after = _mean_metric(model, final, rel_held, channel, m) if rel_held else None
        from_variant = (coast_metric(model, {}, rel_held) if channel == COAST_METRIC else
                        _mean_metric(model, {}, rel_held, channel, m)) if rel_held and pairs is None else None
        gain = FindingGain(
            metric=m.metric_definition(channel), metric_key=channel, before=before, after=after,
            from_variant=from_variant, attribution="extended model without → with this mechanism",
            held_out=tuple(c.key for c in rel_held),
            loco=LocoSummary(mean_gain=lc.mean_gain, share_improved=lc.share_improved, by=lc.by,
                             folds=tuple(LocoFold(held_out=f.held_out, before=f.before, after=f.after,
                                                  gain=f.gain, estimate=f.estimate,
                                                  guards={METRIC_NAMES[k]: v for k, v in f.guards.items()})
                                         for f in lc.folds)))
        evidence = FindingEvidence(statistic=s.statistic_name, value=s.statistic, p_value=s.p_value,
                                   p_placebo=s.p_placebo, p_hac=s.p_hac, where=s.where, n=s.n,
                                   # F0/F2-style splits: the split regression and whether the runs separate it
                                   split=s.evidence.get("split"))
        findings.append(Finding(mechanism=m.id, kind=m.kind, story=m.story, evidence=evidence,
                                parameters=tuple(plist), gain=gain))
    metrics = {}
    for ch in ("fuel", "cumulative_fuel", "pressure", "gear"):
        b, a = _mean_metric(model, {}, held, ch), _mean_metric(model, final, held, ch)
        if np.isfinite(b):
            metrics[METRIC_NAMES[ch]] = MetricChange(before=b, after=a)
    overall = Gain(held_out=tuple(c.key for c in held), metrics=metrics)
    return findings, overall, final, refit_json
