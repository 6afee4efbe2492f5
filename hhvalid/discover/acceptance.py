"""Acceptance on the reported interval: statistics widened by the model-form allowance, excluding the stated value.

A mechanism's reported 95 % interval (the one in ``findings.json`` and the report) is its estimator's
statistical interval widened on each side by the **model-form allowance** on the parameter's natural scale
(log for scales, time constants and the other strictly positive multiplicative quantities, linear for
additive ones that may be zero: a downshift's extra fuel, an idle load). Model form is a bias of unknown
sign bounded by what clean campaigns show, so it adds to the edges rather than in quadrature. That interval
is the one judged: it must lie wholly on one side of the stated value (the start model's; for a mechanism
with a physical sign, on the side it acts: a leak larger, a pre-charge lower, an idle load extra), which is
the statistical interval's near edge lying farther from it than the allowance. The allowance is the
deviation discovery estimates for that parameter on clean campaigns, where the truck has no hidden effect
and any estimate off the stated value is the model's form (its equations against the plant's), not a
mechanism.

The allowance per parameter comes from the ``[discovery.parameters]`` table of
``hhvalid/data/model_form_allowance.toml`` when it has one (measured by ``bench/bench_model_form.py --part
discovery`` with :mod:`hhvalid.discover.model_form` on clean campaigns of both rig plants, on the cycles
the gate judges), else from :data:`MEASURED_ALLOWANCE` below.
The file's cycle-level quantities (fuel-economy, accumulator-energy and pressure errors of ``validate``,
:mod:`hhvalid.allowance`) are not turned into parameter allowances: a cycle's model-form error is the sum
of every subsystem's, and charging all of it to one parameter would hide any mechanism smaller than it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hhvalid.allowance import discovery_allowance
from hhvalid.discover.catalogue import CATALOGUE
from hhvalid.discover.records import IntervalVerdict, Scale
from hhvalid.discover.result import DiscoveryResult

#: parameters judged in log space (ratios): scales, τ, pressures and torque limits
LOG_PARAMETERS = frozenset({
    "accumulator.tau_s", "ddpm.leakage_scale", "road_load.f0_scale", "road_load.f2_scale",
    "accumulator.precharge_pa", "ddpm.pto_torque_limit_nm",
})

#: model-form allowance per parameter (natural scale: log units for LOG_PARAMETERS, else the parameter's
#: unit) used where the data file's ``[discovery.parameters]`` has no key: the file's values, measured by
#: :mod:`hhvalid.discover.model_form` on 14 clean campaigns of both rig plants, replace these. Two keys are
#: measured nowhere else:
#:
#: * the road load's cycle-fuel route (F0, F2 scale, log): 0.055, the first clean-campaign measurement
#:   (independent plant, seeds 0 and 1, no coast-downs); the coast-down route has its own measured key;
#: * the PTO limit (log): 0.034. A clean truck shows neither a flat top of the logged DDPM torque nor a
#:   held-back one (:mod:`hhvalid.discover.direct`: no clean campaign of either plant has a plateau), so no
#:   clean deviation exists to measure. The route's error is measured instead where the true limit is known:
#:   the largest |log(estimate / truth)| of the flat top over the harness's campaigns with a hidden limit
#:   (``python bench/bench_model_form.py --part pto --seeds 0,1,2,3,4``: 15 of 20 campaigns read, both
#:   plants, random and near-limit amplitudes; rms 0.023). The independent plant logs its controller's
#:   torque estimate x·D·Δp/2π, which leaves out the unit's losses: its flat tops sit 2.1–3.4 % above a
#:   limit met motoring (the shaft gives less than the estimate) and 2.6–2.7 % below one met pumping.
#:
#: The other values are the first measurement (existing plant seeds 0–2, independent seeds 0–1, before the
#: logged-input estimators), kept as the fallback for a data file without a ``[discovery]`` table.
MEASURED_ALLOWANCE: dict[str, float] = {
    "engine.downshift_fuel_g": 0.23,
    "engine.idle_extra_power_w": 400.0,
    "road_load.f0_scale": 0.055,
    "road_load.f2_scale": 0.055,
    "accumulator.tau_s": 0.21,
    "ddpm.leakage_scale": 0.45,
    "accumulator.precharge_pa": 0.022,
    "ddpm.pto_torque_limit_nm": 0.034,
}
ALLOWANCE_FILE = "model_form_allowance.toml"


#: the physical sign of each parameter's mechanism (the catalogue's: +1 only larger than stated, −1 only
#: smaller, 0 either way): the gate asks the interval to clear the stated value on that side
SIGN: dict[str, int] = {p: m.sign for m in CATALOGUE.values() for p in m.parameters}


def scale_of(parameter: str) -> Scale:
    return "log" if parameter in LOG_PARAMETERS else "linear"


#: the identification route with its own model-form allowance (:func:`route_key` in the file): the dyno
#: coast-down measures road load apart from the engine map and the closed loop, so its clean-campaign
#: deviation is far smaller than that of the cycle-fuel route the general allowance is measured on
COAST_DOWN_ROUTE = "coast_down"


def route_key(parameter: str, route: str) -> str:
    """The allowance file's key of ``parameter`` identified by ``route``: ``<parameter>@<route>``."""
    return f"{parameter}@{route}"


def allowance(parameter: str, route: str | None = None) -> tuple[float, str]:
    """(allowance on the natural scale, its source); ``route``: the identification route
    (:data:`COAST_DOWN_ROUTE`), whose own measured allowance is used where the file has it, else the
    parameter's general one."""
    f = discovery_allowance()
    if route is not None and route_key(parameter, route) in f:
        return f[route_key(parameter, route)], f"hhvalid/data/{ALLOWANCE_FILE} [discovery.parameters] ({route})"
    if parameter in f:
        return f[parameter], f"hhvalid/data/{ALLOWANCE_FILE} [discovery.parameters]"
    return MEASURED_ALLOWANCE.get(parameter, 0.0), "clean campaigns of the existing rig plant (acceptance.py)"


def _natural(x: float, scale: Scale) -> float:
    if scale == "linear":
        return x
    return math.log(x) if x > 0 else -math.inf


def _from_natural(x: float, scale: Scale) -> float:
    return x if scale == "linear" else math.exp(x)


def judge_interval(parameter: str, ci: tuple[float, float] | None, stated: float,
                   route: str | None = None) -> IntervalVerdict:
    """The reported interval (the statistical ``ci`` widened by the model-form allowance of ``route`` on
    the natural scale) and whether it excludes the stated value (on the mechanism's side when it has a
    sign)."""
    sc = scale_of(parameter)
    a, src = allowance(parameter, route)
    nan = (math.nan, math.nan)
    if ci is None or not all(math.isfinite(float(c)) for c in ci):
        return IntervalVerdict(parameter, sc, float(stated), nan, a, src, math.nan, nan)
    lo, hi = sorted((float(ci[0]), float(ci[1])))
    s, nlo, nhi = _natural(float(stated), sc), _natural(lo, sc) - a, _natural(hi, sc) + a
    # > 0 only when the reported interval lies wholly on one side (a signed mechanism's: the side it acts)
    sign = SIGN.get(parameter, 0)
    margin = nlo - s if sign > 0 else s - nhi if sign < 0 else max(nlo - s, s - nhi)
    reported = (_from_natural(nlo, sc), _from_natural(nhi, sc))
    return IntervalVerdict(parameter, sc, float(stated), reported, a, src, float(margin), (lo, hi))


def allowance_from_clean(results: Sequence[DiscoveryResult]) -> dict[str, float]:
    """Per parameter the largest clean-campaign deviation (:func:`clean_deviations`) over the discovery
    ``results`` of clean campaigns (a ``findings.json`` read with ``DiscoveryResult.from_json``)."""
    out: dict[str, float] = {}
    for res in results:
        for p, d in clean_deviations(res).items():
            out[p] = max(out.get(p, 0.0), d)
    return out


def _deviation(parameter: str, value: float, stated: float) -> float | None:
    if scale_of(parameter) == "linear":
        return abs(value - stated)
    return abs(math.log(value / stated)) if value > 0 and stated > 0 else None


def clean_deviations(result: DiscoveryResult) -> dict[str, float]:
    """|estimate − stated| on the natural scale per parameter of a clean campaign: the screens' estimates
    (``rejected[].amplitude``, a change from ``rejected[].stated``) and any finding's value (on a clean
    campaign a finding is model form by definition)."""
    out: dict[str, float] = {}
    for f in result.findings:
        for est in f.parameters:
            if isinstance(est.value, int | float) and est.interval is not None:
                d = _deviation(est.name, float(est.value), float(est.interval.stated))
                if d is not None:
                    out[est.name] = max(out.get(est.name, 0.0), d)
    for r in result.rejected:
        for p, d in r.amplitude.items():
            if not isinstance(d, int | float) or isinstance(d, bool):
                continue
            stated = r.stated.get(p)
            if not isinstance(stated, int | float):
                continue
            dev = _deviation(p, float(stated) + float(d), float(stated))
            if dev is not None:
                out[p] = max(out.get(p, 0.0), dev)
    return out
