"""``calibrate_campaign``: fit named parameters on calibration cycles, check them on held-out cycles.

Default parameter set (:data:`DEFAULT_PARAMETERS`, bounds chosen wide around the physical "nominal"):

===============================  =============  ==========================================================
parameter                        bounds         why
===============================  =============  ==========================================================
road_load.f0_scale               0.7 : 1.3      dyno F0 as applied vs as stated (road_load_error)
road_load.f2_scale               0.6 : 1.4      dyno F2 (speed² term)
engine.downshift_fuel_g          0 : 3 g        ECU synchronisation fuel per downshift (downshift_fuelling)
accumulator.tau_s                30 : 5000 s    gas thermal time constant (foam: hundreds of s)
ddpm.loss_scale                  0.3 : 3        DDPM mechanical losses vs the loss model
engine.idle_extra_power_w        −1000 : 3000 W auxiliary load at idle (idle_fuel_offset)
===============================  =============  ==========================================================

Split (FASTSim holds out 25–33 %): by default :func:`hhvalid.pipeline.split_cycles`, the rule discovery
uses too (the last usable cycle of every session with at least two is held out for validation, or the
last session's cycle when no session has two; the others calibrate); ``split`` may name the validation cycles
(``{"validation": [keys]}``) or both sets. The held-out cycles are scored before (the variant as
given) and after calibration with the same residual blocks, and by their fuel error.
The calibrated vehicle is the campaign vehicle with the fitted values; each carries
``vehicle.sources[name] = "calibrated on <campaign> ..."`` so ``--vehicle FILE`` re-applies it on top of
any variant preset (hhvalid.validate.simulation.cycle_vehicle).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hhvalid.calibrate.fit import FitResult, default_residuals, fit_parameters, pressure_scales
from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import split_cycles
from hhvalid.validate import coastdown, cooling
from hhvalid.validate.simulation import (
    CALIBRATED_TAG,
    HYDRAULIC_SECTIONS,
    campaign_vehicle,
    cycle_vehicle,
    simulate_cycle,
)
from hhvalid.vehicle import Vehicle

SCHEMA_VERSION = 1
DEFAULT_PARAMETERS: dict[str, tuple[float, float]] = {
    "road_load.f0_scale": (0.7, 1.3),
    "road_load.f2_scale": (0.6, 1.4),
    "engine.downshift_fuel_g": (0.0, 3.0),
    "accumulator.tau_s": (30.0, 5000.0),
    "ddpm.loss_scale": (0.3, 3.0),
    "engine.idle_extra_power_w": (-1000.0, 3000.0),
}
#: weak Gaussian priors at the stated value for *joint* fits (1 σ; "log" = a factor in log space):
#: several parameters from a few cycles are nearly degenerate (F0 against the idle load, F2 against F0),
#: and these plausibility widths keep a joint fit physical; each counts as one observation
PRIOR_SD: dict[str, tuple[str, float]] = {
    "road_load.f0_scale": ("lin", 0.10),        # dyno coefficients are good to ~10 %
    "road_load.f2_scale": ("lin", 0.15),
    "engine.downshift_fuel_g": ("lin", 1.0),    # g per downshift
    "accumulator.tau_s": ("log", 3.0),          # a factor of 3 (foam vs no foam is ~10×)
    "ddpm.loss_scale": ("log", 2.0),
    "engine.idle_extra_power_w": ("lin", 500.0),  # W, an auxiliary of a few hundred W
}
LEVEL_TEXT = {0: "0: parameters only (nothing fitted)", 1: "1: cycle aggregates (fuel per cycle)",
              2: "2: time-resolved traces (cumulative fuel, HP pressure)",
              3: "3: time-resolved with thermal (accumulator τ on the pressure trace)"}


@dataclass(frozen=True)
class HoldoutScore:
    """Held-out cycles scored with the calibration's residual blocks and by their fuel error."""

    cost_per_cycle: float                 # mean Σr² per cycle (residuals in units of their uncertainty)
    fuel_rms_error_pct: float
    fuel_error_pct: dict[str, float]      # cycle key → (model / measured − 1) [%]

    def to_json(self) -> dict[str, Any]:
        return {"cost_per_cycle": self.cost_per_cycle, "fuel_rms_error_pct": self.fuel_rms_error_pct,
                "fuel_error_pct": dict(self.fuel_error_pct)}

    @classmethod
    def from_json(cls, j: dict[str, Any]) -> HoldoutScore:
        return cls(j["cost_per_cycle"], j["fuel_rms_error_pct"], dict(j["fuel_error_pct"]))


@dataclass(frozen=True)
class Holdout:
    """The validation cycles before (the variant as given) and after calibration; scores None without any."""

    cycles: tuple[str, ...]
    before: HoldoutScore | None = None
    after: HoldoutScore | None = None

    @property
    def improved(self) -> bool | None:
        if self.before is None or self.after is None:
            return None
        return bool(self.after.cost_per_cycle < self.before.cost_per_cycle)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"cycles": list(self.cycles)}
        if self.before is not None and self.after is not None:
            out.update(before=self.before.to_json(), after=self.after.to_json(), improved=self.improved)
        return out

    @classmethod
    def from_json(cls, j: dict[str, Any]) -> Holdout:
        scores = [HoldoutScore.from_json(j[k]) if k in j else None for k in ("before", "after")]
        return cls(tuple(j["cycles"]), *scores)


@dataclass(frozen=True)
class Measured:
    """A parameter measured directly by a test-plan item (the dyno coast-down), not fitted to cycles: it is
    set to its measurement before the fit, so the cycles cannot trade it against the fitted ones."""

    name: str
    value: float
    ci: tuple[float, float]
    method: str

    def to_json(self, stated: float) -> dict[str, Any]:
        return {"value": self.value, "ci": list(self.ci), "stated": stated, "source": "measured",
                "method": self.method}


def coast_down_parameters(prep: PreparedCampaign, cycles: Sequence[CycleData], vehicle_for: Any
                          ) -> dict[str, Measured]:
    """F0 and F2 scales from the test plan's dyno coast-downs of the sessions of ``cycles``
    (:func:`hhvalid.validate.coastdown.identify_prepared`), or nothing where the sessions hold none."""
    rl = coastdown.identify_prepared(prep, cycles, vehicle_for)
    if not rl.usable or rl.n_coast_downs < 1:
        return {}
    f0, f2 = coastdown.PARAMETERS
    return {f0: Measured(f0, rl.f0_scale, rl.f0_ci, rl.ci_method),
            f2: Measured(f2, rl.f2_scale, rl.f2_ci, rl.ci_method)}


@dataclass(frozen=True)
class CalibrationResult:
    campaign: str
    variant: str
    fit: FitResult | None
    vehicle: Vehicle
    calibration_cycles: tuple[str, ...]
    validation_cycles: tuple[str, ...]
    holdout: Holdout
    stated: dict[str, float]
    bounds: dict[str, tuple[float, float]]
    notes: tuple[str, ...] = ()
    #: parameters measured directly (the dyno coast-down's road load) instead of fitted
    measured: dict[str, Measured] = field(default_factory=dict)

    @property
    def level(self) -> int:
        return self.fit.level if self.fit is not None else 0

    def to_json(self) -> dict[str, Any]:
        params: dict[str, Any] = {n: m.to_json(self.stated[n]) for n, m in self.measured.items()}
        if self.fit is not None:
            pj = self.fit.to_json()["parameters"]
            for n in self.fit.names:
                params[n] = {**pj[n], "stated": self.stated[n], "bounds": list(self.bounds[n])}
        return {"schema_version": SCHEMA_VERSION, "campaign": self.campaign, "variant": self.variant,
                "calibration_level": self.level, "calibration_level_text": LEVEL_TEXT[self.level],
                "parameters": params,
                "split": {"calibration": list(self.calibration_cycles), "validation": list(self.validation_cycles)},
                "holdout": self.holdout.to_json(),
                "fit": None if self.fit is None else {k: v for k, v in self.fit.to_json().items()
                                                       if k not in ("parameters",)},
                "notes": list(self.notes)}


def resolve_parameters(params: dict[str, tuple[float, float] | None] | None) -> dict[str, tuple[float, float]]:
    """Bounds for each named parameter (None → the default bounds of that name)."""
    if not params:
        return dict(DEFAULT_PARAMETERS)
    out = {}
    for name, b in params.items():
        if b is None:
            if name not in DEFAULT_PARAMETERS:
                raise HhvalidError(f"no default bounds for {name!r}", field=name,
                                   hint=f"give NAME=lo:hi; defaults exist for {', '.join(DEFAULT_PARAMETERS)}")
            b = DEFAULT_PARAMETERS[name]
        out[name] = (float(b[0]), float(b[1]))
    return out


def choose_split(cycles: Sequence[CycleData], split: dict[str, Sequence[str]] | Sequence[str] | None
                 ) -> tuple[list[CycleData], list[CycleData]]:
    """(calibration, validation) cycles: ``split`` as named, or by default
    :func:`hhvalid.pipeline.split_cycles` (the rule discovery uses too)."""
    if split is None:
        return split_cycles(cycles)
    by_key = {c.key: c for c in cycles}
    val = list(split.get("validation", [])) if isinstance(split, dict) else list(split)
    unknown = [k for k in val if k not in by_key]
    if unknown:
        raise HhvalidError(f"validation cycle(s) {', '.join(unknown)} are not usable cycles", field="split",
                           hint=f"usable: {', '.join(by_key)}")
    cal_keys = list(split["calibration"]) if isinstance(split, dict) and "calibration" in split else \
        [k for k in by_key if k not in val]
    if set(cal_keys) & set(val):
        raise HhvalidError("a cycle is in both the calibration and the validation set", field="split")
    if not cal_keys:
        raise HhvalidError("no calibration cycle left after the split", field="split")
    return [by_key[k] for k in cal_keys], [by_key[k] for k in val]


def _score(prep: PreparedCampaign, cycles: list[CycleData], vehs: dict[str, Vehicle],
           names: Sequence[str], p_scale: dict[str, float]) -> HoldoutScore:
    """Held-out score: mean residual cost per cycle (the calibration's blocks) and fuel errors."""
    fn = default_residuals(names=names, pressure_scale=p_scale)
    cost, errs = [], []
    for c in cycles:
        sim = simulate_cycle(vehs[c.configuration], c)
        cost.append(float(sum(np.sum(b**2) for b in fn(c, sim, prep))))
        errs.append(100.0 * (sim.summary.fuel_kg / float(c.measured_fuel_kg) - 1.0))  # type: ignore[arg-type]
    return HoldoutScore(cost_per_cycle=float(np.mean(cost)), fuel_rms_error_pct=float(np.sqrt(np.mean(np.square(errs)))),
                        fuel_error_pct=dict(zip([c.key for c in cycles], errs)))


def _prior_residual(bounds: dict[str, tuple[float, float]], stated: dict[str, float]) -> Any:
    names = [n for n in bounds if n in PRIOR_SD]
    if not names:
        return None

    def prior(theta: dict[str, float]) -> np.ndarray:
        out = []
        for n in names:
            kind, sd = PRIOR_SD[n]
            if kind == "log":
                out.append(np.log(theta[n] / stated[n]) / np.log(sd) if stated[n] > 0 else 0.0)
            else:
                out.append((theta[n] - stated[n]) / sd)
        return np.array(out)

    return prior


def _join(*fns: Any) -> Any:
    live = [f for f in fns if f is not None]
    if not live:
        return None
    return lambda theta: np.concatenate([f(theta) for f in live])


def _cooling_observation(prep: PreparedCampaign, cal: list[CycleData], veh: Vehicle) -> dict[str, float] | None:
    """Pooled standstill-sag τ over the calibration cycles' windows (hhvalid.validate.cooling)."""

    fits = []
    for sd in prep.sessions:
        spans = [(c.t_start_logger_s, c.t_end_logger_s) for c in cal
                 if c.session_id == sd.session_id and c.configuration == "hybrid"]
        if not spans or "hp_pressure_pa" not in sd.frame.columns:
            continue
        wins = [w for w in cooling.standstill_windows(sd.frame) if any(a <= w[0] and w[1] <= b for a, b in spans)]
        if len(wins) >= 3:
            f = cooling.fit_session_tau(sd.session_id, sd.frame, veh, windows=wins)
            if f is not None:
                fits.append(f)
    if not fits:
        return None
    tau, (lo, hi) = cooling.pooled_tau(fits)
    return {"tau_s": tau, "se_ln": float(np.log(hi / lo) / (2 * 1.96))}


def calibrate_campaign(prep: PreparedCampaign, params: dict[str, tuple[float, float] | None] | None = None,
                       variant: str = "hybrid-improved", split: Any = None, vehicle: Vehicle | None = None, *,
                       bootstrap: int = 0, weights: dict[str, float] | None = None,
                       max_nfev: int = 40) -> CalibrationResult:
    """Fit ``params`` (default :data:`DEFAULT_PARAMETERS`) on the calibration cycles of ``prep``."""
    cycles = [c for c in prep.usable_cycles() if c.measured_fuel_kg is not None]
    if not cycles:
        raise HhvalidError("no usable cycle with measured fuel to calibrate on", file=prep.campaign_dir)
    bounds = resolve_parameters(params)
    cal, val = choose_split(cycles, split)
    notes = []
    if not any(c.configuration == "hybrid" for c in cal):
        dropped = [n for n in bounds if n.split(".")[0] in HYDRAULIC_SECTIONS]
        if dropped:
            notes.append(f"no hybrid calibration cycle: {', '.join(dropped)} not fitted")
        bounds = {n: b for n, b in bounds.items() if n not in dropped}
    base = campaign_vehicle(prep, vehicle)
    vehs = {cfg: cycle_vehicle(prep, cfg, variant, vehicle) for cfg in ("baseline", "hybrid")
            if any(c.configuration == cfg for c in cycles) and not (cfg == "hybrid" and variant == "baseline")}
    stated = {n: float(vehs.get("hybrid", next(iter(vehs.values()))).get(n)) for n in bounds}
    # road load measured by the dyno coast-down is set, not fitted: cycle fuel would trade it against the
    # idle load and downshift fuel (hhvalid.validate.coastdown; discovery decides it first the same way)
    measured = {n: m for n, m in coast_down_parameters(prep, cal, lambda c: vehs.get(c.configuration) or next(iter(vehs.values()))).items()
                if n in bounds} if any(n in bounds for n in coastdown.PARAMETERS) else {}
    if measured:
        bounds = {n: b for n, b in bounds.items() if n not in measured}
    stated_vehs = vehs  # the held-out "before" score: the variant as given
    if measured:
        vehs = {cfg: v.with_overrides({n: m.value for n, m in measured.items()}) for cfg, v in vehs.items()}
        notes.append(f"{', '.join(measured)} measured by the dyno coast-down (set, not fitted): "
                     + next(iter(measured.values())).method)
    extra: Any = None
    tau_obs = None
    if "accumulator.tau_s" in bounds and "hybrid" in vehs:
        tau_obs = _cooling_observation(prep, cal, vehs["hybrid"])
        if tau_obs is not None:
            ln_tau, se_ln = np.log(tau_obs["tau_s"]), tau_obs["se_ln"]

            def extra(theta: dict[str, float]) -> np.ndarray:
                return np.array([(np.log(theta["accumulator.tau_s"]) - ln_tau) / se_ln])

            notes.append(f"accumulator.tau_s also observed by the standstill sag of the calibration cycles: "
                         f"{tau_obs['tau_s']:.4g} s (level 3, thermal)")
    prior = _prior_residual(bounds, stated) if len(bounds) > 1 else None
    if prior is not None:
        notes.append("joint fit: weak priors at the stated values (hhvalid.calibrate.campaign.PRIOR_SD) for "
                     + ", ".join(n for n in bounds if n in PRIOR_SD))
    fit = fit_parameters(prep, cal, bounds, vehs, x0=stated, weights=weights, bootstrap=bootstrap,
                         max_nfev=max_nfev, extra_residual=_join(extra, prior)) if bounds else None
    if fit is not None:
        weak = [n for n in fit.names if not fit.identifiable.get(n, True) or n in fit.at_bound]
        if weak:
            notes.append(f"not separable with these cycles (flat direction or at a bound): {', '.join(weak)}; "
                         "fit fewer parameters or add cycles")
    calibrated = base
    after = vehs
    if fit is not None or measured:
        sources = dict(base.vehicle.sources)
        values = {n: m.value for n, m in measured.items()}
        for n, m in measured.items():
            sources[n] = (f"{CALIBRATED_TAG} on {prep.manifest.campaign}: measured by the dyno coast-down, "
                          f"{m.value:.6g}, 95 % CI [{m.ci[0]:.6g}, {m.ci[1]:.6g}]")
        for n in fit.names if fit is not None else ():
            assert fit is not None
            lo, hi = fit.ci[n]
            values[n] = fit.values[n]
            sources[n] = (f"{CALIBRATED_TAG} on {prep.manifest.campaign} ({variant}, level {fit.level}, "
                          f"cycles {', '.join(fit.cycles)}): {fit.values[n]:.6g}, 95 % CI [{lo:.6g}, {hi:.6g}]")
        calibrated = base.with_overrides(values).model_copy(
            update={"vehicle": base.vehicle.model_copy(update={"sources": sources})})
        after = {cfg: cycle_vehicle(prep, cfg, variant, calibrated) for cfg in vehs}  # type: ignore[arg-type]
    holdout = Holdout(cycles=tuple(c.key for c in val))
    if val:
        p_scale = pressure_scales(prep, val, stated_vehs)  # the same scales before and after
        holdout = Holdout(cycles=holdout.cycles, before=_score(prep, val, stated_vehs, list(bounds), p_scale),
                          after=_score(prep, val, after, list(bounds), p_scale))
    else:
        notes.append("no held-out cycle (every session has a single usable cycle)")
    return CalibrationResult(campaign=prep.manifest.campaign, variant=variant, fit=fit, vehicle=calibrated,
                             calibration_cycles=tuple(c.key for c in cal), validation_cycles=tuple(c.key for c in val),
                             holdout=holdout, stated=stated, bounds=bounds, notes=tuple(notes), measured=measured)
