"""What discovery reads off a clean campaign: the model-form deviations its allowances are measured from.

On a campaign with no hidden effect every deviation of an identified parameter from its stated value,
and every concentrated residual, is model form (the model's equations against the plant's), not a
mechanism. :func:`clean_deviations` measures, on the cycles the acceptance gate judges (the calibration
cycles of :func:`hhvalid.pipeline.split_cycles`, starting from the vehicle file as stated):

* the accumulator as discovery reports it, |estimate − stated| on the log scale: the pre-charge identified
  from its logged inputs (:mod:`hhvalid.discover.accumulator_id`); τ from the standstill sags' cooling fit
  (:func:`hhvalid.discover.fitting.cooling_tau`); the leakage scale behind a stated isolation valve from
  the valve closes (:mod:`hhvalid.discover.valve_leak`; a reading at or below zero, no leak seen, is left
  out as unidentified), else from the cooling fit with τ held at the stated value
  (:func:`hhvalid.discover.mechanisms.pump_leakage.leakage_from_cooling`); the valve-close route's under
  ``<parameter>@valve_close``, its own allowance;
* the idle load from settled standstill fuel (:mod:`hhvalid.discover.idle_id`), |estimate − stated| [W],
  and by its route without the rolling-idle reference (the CAN zero read at fuel cut) under
  ``<parameter>@fuel_cut``: that route carries the map's level and the zero, which the reference cancels;
* the fuel per downshift from the fuel at the logged downshifts (:mod:`hhvalid.discover.downshift_id`, the
  estimate and interval discovery's downshift screen and gate use), |estimate − stated| [g];
* where the sessions end with the dyno coast-down, the F0 and F2 scales it gives
  (:mod:`hhvalid.discover.roadload_id`), |log scale| under ``<parameter>@coast_down``: that route's own
  allowance, apart from the cycle-fuel route's;
* the unexplained-residual scan (:mod:`hhvalid.discover.unexplained`): per metric and condition family,
  |mean residual inside the condition| over all cycles, at the start model.

An estimate at its search bound is left out: it says the campaign cannot identify the parameter that way
(a leakage scale at 0.01 of the stated one is what a clean campaign with no visible leak gives), not how
far the model's form moves it. A deviation counts whatever its sign: an idle load read 300 W low on one
truck is the CAN fuel rate's zero, which on another truck errs the other way.

:func:`hhvalid.harness.measure_discovery_allowance` takes the largest over clean campaigns of both rig
plants and writes them to ``hhvalid/data/model_form_allowance.toml`` (``[discovery.parameters]`` and
``[discovery.unexplained]``), which :mod:`hhvalid.discover.acceptance` and the scan read.
"""

from __future__ import annotations

import math
from typing import Any

from hhvalid.contracts import PreparedCampaign
from hhvalid.discover import accumulator_id, downshift_id, idle_id, roadload_id
from hhvalid.discover.acceptance import COAST_DOWN_ROUTE, route_key
from hhvalid.discover.fitting import cooling_tau
from hhvalid.discover.mechanisms.pump_leakage import MECHANISM as PUMP_LEAKAGE
from hhvalid.discover.mechanisms.pump_leakage import leakage_from_cooling, valve_close_estimate
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.unexplained import condition_rows, family_key
from hhvalid.pipeline import split_cycles

TAU = "accumulator.tau_s"


def _log_change(value: float, stated: float) -> float:
    return math.log(value / stated) if value > 0 and stated > 0 else math.nan


def _reported_accumulator(model: CampaignModel, cal: list[Any]) -> dict[str, float]:
    """τ and leakage scale as discovery reports them: τ from the standstill sags' cooling fit; the leak
    from the valve closes behind a stated isolation valve, else from the cooling fit with τ held."""
    out: dict[str, float] = {}
    tau, _ci = cooling_tau(model, {}, cal)
    d = _log_change(float(tau), float(model.value(TAU, {})))
    if math.isfinite(d):
        out[TAU] = abs(d)
    hybrid = [c for c in cal if c.configuration != "baseline"]
    if not hybrid:
        return out
    stated_k = float(model.value(accumulator_id.LEAKAGE, {}))
    # the route the gate judges the leak by (discover.final): the closes have their own allowance
    route = PUMP_LEAKAGE.interval_route(model, hybrid)
    key = accumulator_id.LEAKAGE if route is None else route_key(accumulator_id.LEAKAGE, route)
    if route is not None:
        vl = valve_close_estimate(model, {}, hybrid)
        d = _log_change(vl.scale, vl.stated) if vl is not None else math.nan
    else:
        ref = model.base.get("hybrid") or next(iter(model.base.values()))
        k, _kci = leakage_from_cooling(model, {}, cal, stated_k, PUMP_LEAKAGE.bounds(ref)[0])
        d = _log_change(float(k), stated_k)
    if math.isfinite(d):
        out[key] = abs(d)
    return out


def clean_deviations(prep: PreparedCampaign) -> dict[str, Any]:
    """``{"parameters": {dotted name: deviation}, "unexplained": {family key: |size|}}`` of one campaign
    (module docstring); a quantity the campaign cannot identify is absent."""
    model = CampaignModel(prep, None)
    cal, _held = split_cycles(model.cycles)
    params: dict[str, float] = {}
    acc = accumulator_id.identify_campaign(model, {}, cal)
    if acc is not None:
        for name, stated in acc.stated.items():
            d = _log_change(float(acc.values[name]), float(stated))
            if math.isfinite(d) and name not in acc.fit.at_bound and name not in (TAU, accumulator_id.LEAKAGE):
                params[name] = abs(d)
    params.update(_reported_accumulator(model, cal))
    rl = roadload_id.identify_campaign(model, cal)
    if rl.usable and rl.n_coast_downs >= 1:  # the coast-down route has its own allowance
        for name, scale in zip(roadload_id.PARAMETERS, (rl.f0_scale, rl.f2_scale)):
            stated = float(model.value(name, {}))
            params[route_key(name, COAST_DOWN_ROUTE)] = abs(_log_change(float(scale), stated))
    v, _ci, res = idle_id.identify_campaign(model, cal)
    if res.usable:
        params[idle_id.PARAMETER] = abs(float(v) - float(model.value(idle_id.PARAMETER, {})))
    v, _ci, res = idle_id.identify_campaign(model, cal, reference=False)  # the route without a rolling idle
    if res.usable:
        params[route_key(idle_id.PARAMETER, idle_id.FUEL_CUT_ROUTE)] = abs(float(v) - float(model.value(idle_id.PARAMETER, {})))
    ds = downshift_id.identify(model, cal, {})
    if ds.usable:
        params[downshift_id.PARAMETER] = abs(ds.fuel_g - float(model.value(downshift_id.PARAMETER, {})))
    idle = float(next(iter(model.base.values())).engine.idle_speed_rad_per_s)
    unexplained: dict[str, float] = {}
    for row in condition_rows(model.traces({}), idle):
        k = family_key(row["metric"], row["family"])
        unexplained[k] = max(unexplained.get(k, 0.0), abs(float(row["size"])))
    return {"parameters": params, "unexplained": unexplained}
