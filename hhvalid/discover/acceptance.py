"""Acceptance on the reported interval: it must exclude the stated value by more than a model-form allowance.

A mechanism's reported 95 % interval (the one in ``findings.json``) is judged on the parameter's natural
scale — log for scales, time constants and the other strictly positive multiplicative quantities, linear
for additive ones that may be zero (a downshift's extra fuel, an idle load). It must lie wholly on one
side of the stated value (the start model's) *and* its near edge must be farther from it than the
**model-form allowance**: the deviation discovery estimates for that parameter on clean campaigns, where
the truck has no hidden effect and any estimate off the stated value is the model's form (its equations
against the plant's), not a mechanism.

The allowance per parameter comes from the ``[discovery]`` table of ``hhvalid/data/model_form_allowance.toml``
when it has one (``"ddpm.leakage_scale" = 0.25``: measured with :func:`allowance_from_clean` on clean
campaigns of a plant that shares no code with the model), else from :data:`MEASURED_ALLOWANCE` below.
The file's cycle-level quantities (fuel-economy, accumulator-energy and pressure errors of ``validate``,
:mod:`hhvalid.allowance`) are not turned into parameter allowances: a cycle's model-form error is the sum
of every subsystem's, and charging all of it to one parameter would hide any mechanism smaller than it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal

Scale = Literal["log", "linear"]

#: parameters judged in log space (ratios): scales, τ, pressures and torque limits
LOG_PARAMETERS = frozenset({
    "accumulator.tau_s", "ddpm.leakage_scale", "road_load.f0_scale", "road_load.f2_scale",
    "accumulator.precharge_pa", "ddpm.pto_torque_limit_nm",
})

#: model-form allowance per parameter (natural scale: log units for LOG_PARAMETERS, else the parameter's
#: unit), measured on clean campaigns of the existing rig plant: seeds 0, 1, 2 of
#: ``hhvalid.rig.testing.cached_campaign()`` (baseline + hybrid session, warm-up + 2 cycles, 50 Hz, 5 ms
#: plant step), ``discover_campaign(prepare_campaign(folder))`` from the vehicle file, then
#: :func:`allowance_from_clean` over the three findings (the screens' |estimate − stated|, largest of the
#: seeds), rounded up. Measured (2026-12): downshift 0.049 g, idle load 245 W, F0 and F2 scales 0.0076,
#: τ 0.030, leakage scale 0.296, pre-charge 0.019 (log units). The PTO limit is never screened on a clean
#: campaign (the model never demands more than the logged ceiling): its allowance is the 3 % plateau width
#: below which a logged torque counts as clipped (discover/direct.py PLATEAU_WIDTH). The existing plant
#: shares the model's equations, so these bound its noise-level bias only; clean campaigns of a plant of
#: its own give larger values, for the ``[discovery]`` table of the data file.
MEASURED_ALLOWANCE: dict[str, float] = {
    "engine.downshift_fuel_g": 0.05,
    "engine.idle_extra_power_w": 250.0,
    "road_load.f0_scale": 0.01,
    "road_load.f2_scale": 0.01,
    "accumulator.tau_s": 0.03,
    "ddpm.leakage_scale": 0.30,
    "accumulator.precharge_pa": 0.02,
    "ddpm.pto_torque_limit_nm": 0.03,
}
ALLOWANCE_FILE = "model_form_allowance.toml"


def scale_of(parameter: str) -> Scale:
    return "log" if parameter in LOG_PARAMETERS else "linear"


def _file_allowance() -> dict[str, float]:
    """``{parameter: allowance}`` from the ``[discovery]`` table of the data file (none without it)."""
    path = resources.files("hhvalid") / "data" / ALLOWANCE_FILE
    if not path.is_file():
        return {}
    table = tomllib.loads(path.read_text(encoding="utf-8")).get("discovery", {})
    return {str(k): float(v) for k, v in table.items()
            if isinstance(v, int | float) and not isinstance(v, bool)}


def allowance(parameter: str) -> tuple[float, str]:
    """(allowance on the natural scale, its source)."""
    f = _file_allowance()
    if parameter in f:
        return f[parameter], f"hhvalid/data/{ALLOWANCE_FILE}"
    return MEASURED_ALLOWANCE.get(parameter, 0.0), "clean campaigns of the existing rig plant (acceptance.py)"


@dataclass(frozen=True)
class IntervalVerdict:
    parameter: str
    scale: Scale
    stated: float
    ci: tuple[float, float]
    allowance: float
    allowance_source: str
    #: distance of the interval's near edge from the stated value on the natural scale (<0: contains it)
    margin: float

    @property
    def excludes(self) -> bool:
        return bool(math.isfinite(self.margin) and self.margin > self.allowance)

    def to_json(self) -> dict[str, Any]:
        return {"scale": self.scale, "stated": self.stated, "ci": list(self.ci), "allowance": self.allowance,
                "allowance_source": self.allowance_source, "margin": self.margin,
                "excludes_stated_beyond_allowance": self.excludes}


def _natural(x: float, scale: Scale) -> float:
    if scale == "linear":
        return x
    return math.log(x) if x > 0 else -math.inf


def judge_interval(parameter: str, ci: tuple[float, float] | None, stated: float) -> IntervalVerdict:
    """Does the reported interval exclude the stated value by more than the model-form allowance?"""
    sc = scale_of(parameter)
    a, src = allowance(parameter)
    if ci is None or not all(math.isfinite(float(c)) for c in ci):
        return IntervalVerdict(parameter, sc, float(stated), (math.nan, math.nan), a, src, math.nan)
    lo, hi = sorted((float(ci[0]), float(ci[1])))
    s, nlo, nhi = _natural(float(stated), sc), _natural(lo, sc), _natural(hi, sc)
    margin = max(nlo - s, s - nhi)  # > 0 only when the interval lies wholly on one side
    return IntervalVerdict(parameter, sc, float(stated), (lo, hi), a, src, float(margin))


def allowance_from_clean(findings: list[dict[str, Any]]) -> dict[str, float]:
    """Per parameter the largest clean-campaign deviation (:func:`clean_deviations`) over ``findings``."""
    out: dict[str, float] = {}
    for j in findings:
        for p, d in clean_deviations(j).items():
            out[p] = max(out.get(p, 0.0), d)
    return out


def clean_deviations(findings_json: dict[str, Any]) -> dict[str, float]:
    """|screen estimate − stated| on the natural scale per parameter of a (clean) campaign's findings."""
    out: dict[str, float] = {}
    for r in findings_json.get("rejected", []):
        for p, d in (r.get("amplitude") or {}).items():
            if not isinstance(d, int | float) or isinstance(d, bool):
                continue
            stated = (r.get("stated") or {}).get(p)
            if scale_of(p) == "log":
                if stated is None or stated <= 0 or stated + d <= 0:
                    continue
                out[p] = abs(math.log((stated + d) / stated))
            else:
                out[p] = abs(float(d))
    return out
