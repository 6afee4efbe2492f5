"""Least-squares calibration of named model parameters shared across measured cycles.

``fit_parameters`` simulates every given cycle (measured speed, campaign dyno, measured start pressure:
:func:`hhvalid.validate.simulation.simulate_cycle`) for candidate values of the dotted parameters and
minimises the weighted residuals with scipy ``least_squares`` inside the bounds
(:mod:`hhvalid.stats.least_squares`).

Default residual blocks per cycle (weights in :data:`DEFAULT_WEIGHTS`):

=================  ====================================================  ==================  =====
block              residual                                              scale σ             level
=================  ====================================================  ==================  =====
``fuel``           (model − measured) cycle fuel [kg]                    u_D of the cycle    1
``cumulative_fuel``shape of the cumulative fuel, model − test, every     u_D of the cycle    2
                   TRACE_STEP_S (each as a fraction of its own total,
                   times the measured total) [kg]
``pressure``       model − measured HP pressure every TRACE_STEP_S [Pa]  max(PRESSURE_SCALE  2 (3)
                   (only when a hydraulic parameter is fitted)           _PA, RMS at start)
=================  ====================================================  ==================  =====

A trace block is divided by √(number of points), so it weighs as one RMS observation: trace samples are
strongly autocorrelated, and counting each as independent would make the intervals far too narrow.
The intervals therefore use ``n_eff`` = number of blocks, and ``s² = max(1, Σr²/(n_eff − p))``:
blocks are in units of their stated uncertainty, so the scatter can widen the interval but never
narrow it below what those uncertainties allow. FASTSim's calibration level is 1 with the
fuel block alone, 2 with time-resolved traces, 3 when a thermal parameter (accumulator τ) is fitted on
the pressure trace. An optional bootstrap over cycles re-fits on resampled cycle sets and reports
percentile intervals.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.model.simulate import SimResult
from hhvalid.stats.least_squares import CoreFit, ParamSpec, solve
from hhvalid.validate.simulation import HYDRAULIC_SECTIONS, cumulative_fuel_kg, simulate_cycle
from hhvalid.validate.uncertainty import fuel_measurement_u_kg
from hhvalid.vehicle import Vehicle

TRACE_STEP_S = 5.0
#: pressure residual scale [Pa]: the standstill sag of a foam accumulator over a minute or so (a few
#: bar); trace errors below it say nothing the fuel does not, errors above it carry τ and losses
PRESSURE_SCALE_PA = 2.0e5
DEFAULT_WEIGHTS: dict[str, float] = {"fuel": 1.0, "cumulative_fuel": 1.0, "pressure": 1.0}
THERMAL_PARAMETERS = ("accumulator.tau_s", "accumulator.tau_pressure_exponent")

#: residual_fn(cycle, sim_result, prep) -> list of residual blocks (each counts as one observation)
ResidualFn = Callable[[CycleData, Any, PreparedCampaign], list[np.ndarray]]


@dataclass(frozen=True)
class CycleFit:
    """One calibration cycle at the fitted values: model vs measured fuel and the trace misfits (RMS)."""

    model_fuel_kg: float
    measured_fuel_kg: float | None = None
    rms_cumulative_fuel_kg: float | None = None   # the cumulative-fuel shape block, where fuel rate is logged
    rms_pressure_pa: float | None = None          # the HP pressure block, hybrid cycles

    @property
    def fuel_error_pct(self) -> float:
        """(model / measured − 1) [%], NaN without a measured fuel."""
        m = self.measured_fuel_kg
        return float("nan") if m is None else 100.0 * (self.model_fuel_kg / m - 1.0)

    def to_json(self) -> dict[str, float]:
        out = {"model_fuel_kg": self.model_fuel_kg}
        if self.measured_fuel_kg is not None:
            out["measured_fuel_kg"] = self.measured_fuel_kg
            out["fuel_error_pct"] = self.fuel_error_pct
        for key, value in (("rms_cumulative_fuel", self.rms_cumulative_fuel_kg), ("rms_pressure", self.rms_pressure_pa)):
            if value is not None:
                out[key] = value
        return out

    @classmethod
    def from_json(cls, j: dict[str, float]) -> CycleFit:
        return cls(model_fuel_kg=j["model_fuel_kg"], measured_fuel_kg=j.get("measured_fuel_kg"),
                   rms_cumulative_fuel_kg=j.get("rms_cumulative_fuel"), rms_pressure_pa=j.get("rms_pressure"))


@dataclass(frozen=True)
class FitResult:
    """Fitted values, 95 % intervals, covariance and per-cycle residuals of a calibration."""

    names: tuple[str, ...]
    values: dict[str, float]
    ci: dict[str, tuple[float, float]]
    se: dict[str, float]
    cov: np.ndarray
    level: int
    cycles: tuple[str, ...]
    residuals: dict[str, CycleFit]        # cycle key → the cycle at the fitted values
    success: bool
    message: str
    nfev: int
    n_eff: float
    s2: float
    at_bound: tuple[str, ...] = ()
    identifiable: dict[str, bool] = field(default_factory=dict)
    ci_method: str = "jacobian"
    bootstrap_values: dict[str, list[float]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"parameters": {n: {"value": self.values[n], "ci": list(self.ci[n]), "se": self.se[n],
                                   "at_bound": n in self.at_bound,
                                   "identifiable": self.identifiable.get(n, True)} for n in self.names},
                "cov": self.cov.tolist(), "level": self.level, "cycles": list(self.cycles),
                "residuals": {k: r.to_json() for k, r in self.residuals.items()}, "success": self.success, "message": self.message,
                "nfev": self.nfev, "n_eff": self.n_eff, "s2": self.s2, "ci_method": self.ci_method}


_CORE_FIELDS = frozenset(f.name for f in fields(CoreFit))


def _sample(frame_t: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    ok = np.isfinite(y)
    return np.interp(grid, frame_t[ok], y[ok]) if ok.sum() >= 2 else np.full(grid.size, np.nan)


def trace_errors(cycle: CycleData, sim: Any, prep: PreparedCampaign) -> dict[str, np.ndarray]:
    """Model − test on the TRACE_STEP_S grid: cumulative fuel [kg] and HP pressure [Pa] (when hybrid).

    The cumulative fuel compares shapes (module docstring): the total is the ``fuel`` block's.
    """
    t_test = cycle.frame.index.to_numpy(float)
    t_test = t_test - t_test[0]
    series = sim.series
    t_model = series.index.to_numpy(float)
    grid = np.arange(0.0, min(t_test[-1], t_model[-1]) + 1e-9, TRACE_STEP_S)
    out: dict[str, np.ndarray] = {}
    if "fuel_rate_kg_per_s" in cycle.frame.columns:
        # shape only: both traces as fractions of their own total, times the measured total; the
        # total itself is the ``fuel`` block, so the two blocks carry independent information
        cum_test = cumulative_fuel_kg(cycle.frame)
        cum_model = cumulative_fuel_kg(series, rule="left")
        total = float(cycle.measured_fuel_kg) if cycle.measured_fuel_kg else float(cum_test[-1])
        if cum_test[-1] > 0 and cum_model[-1] > 0:
            out["cumulative_fuel"] = total * (_sample(t_model, cum_model / cum_model[-1], grid)
                                              - _sample(t_test, cum_test / cum_test[-1], grid))
    if cycle.configuration == "hybrid" and "hp_pressure_pa" in cycle.frame.columns:
        out["pressure"] = (_sample(t_model, series["hp_pressure_pa"].to_numpy(float), grid)
                           - _sample(t_test, cycle.frame["hp_pressure_pa"].to_numpy(float), grid))
    return out


def pressure_scales(prep: PreparedCampaign, cycles: Sequence[CycleData], vehicles: dict[str, Vehicle]
                    ) -> dict[str, float]:
    """Per hybrid cycle: max(PRESSURE_SCALE_PA, RMS pressure error at ``vehicles``) [Pa].

    A model whose pressure trace is structurally off by tens of bar (not a parameter's doing) would
    otherwise let that trace outweigh every fuel observation; scaled by its own start misfit, the trace
    weighs about one observation and still pulls towards a better fit.
    """
    out = {}
    for c in cycles:
        if c.configuration == "hybrid" and "hp_pressure_pa" in c.frame.columns:
            e = trace_errors(c, simulate_cycle(vehicles[c.configuration], c), prep).get("pressure")
            rms = float(np.sqrt(np.nanmean(e**2))) if e is not None and np.isfinite(e).any() else 0.0
            out[c.key] = max(PRESSURE_SCALE_PA, rms)
    return out


def default_residuals(weights: dict[str, float] | None = None, names: Sequence[str] | None = None,
                      pressure_scale: dict[str, float] | None = None) -> ResidualFn:
    """The default residual blocks (module docstring) with ``weights`` per block name.

    The pressure block is used only when a hydraulic parameter (``ddpm.*``, ``accumulator.*``,
    ``controller.*``) is among ``names`` (None: always): the pressure trace says nothing about road
    load or engine parameters, and its structural model error would otherwise leak into them.
    """
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    if names is not None and not any(n.split(".")[0] in HYDRAULIC_SECTIONS for n in names):
        w["pressure"] = 0.0

    def fn(cycle: CycleData, sim: Any, prep: PreparedCampaign) -> list[np.ndarray]:
        if cycle.measured_fuel_kg is None:
            raise HhvalidError(f"cycle {cycle.key} has no measured fuel", field="fuel_sheet",
                               hint="the fuel stage must run before calibration")
        u_d = fuel_measurement_u_kg(prep, cycle)
        blocks = []
        if w["fuel"] > 0:
            blocks.append(np.array([w["fuel"] * (sim.summary.fuel_kg - cycle.measured_fuel_kg) / u_d]))
        tr = trace_errors(cycle, sim, prep)
        p_scale = (pressure_scale or {}).get(cycle.key, PRESSURE_SCALE_PA)
        for name, scale in (("cumulative_fuel", u_d), ("pressure", p_scale)):
            if w[name] > 0 and name in tr:
                e = np.nan_to_num(tr[name])
                blocks.append(w[name] * e / scale / np.sqrt(max(e.size, 1)))
        return blocks

    return fn


def calibration_level(names: Sequence[str], weights: dict[str, float] | None = None,
                      residual_fn: ResidualFn | None = None) -> int:
    """FASTSim calibration level: 0 nothing fitted, 1 aggregates, 2 time-resolved, 3 with thermal."""
    if not names:
        return 0
    if residual_fn is not None:
        return 2  # custom residuals are time-resolved by convention (discovery's)
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    if w["cumulative_fuel"] <= 0 and w["pressure"] <= 0:
        return 1
    if w["pressure"] > 0 and any(n in THERMAL_PARAMETERS for n in names):
        return 3
    return 2


def _cycle_summary(cycle: CycleData, sim: SimResult, prep: PreparedCampaign) -> CycleFit:
    rms = {k: float(np.sqrt(np.nanmean(e**2))) for k, e in trace_errors(cycle, sim, prep).items()}
    return CycleFit(model_fuel_kg=float(sim.summary.fuel_kg),
                    measured_fuel_kg=None if cycle.measured_fuel_kg is None else float(cycle.measured_fuel_kg),
                    rms_cumulative_fuel_kg=rms.get("cumulative_fuel"), rms_pressure_pa=rms.get("pressure"))


def fit_parameters(prep: PreparedCampaign, cycles: Sequence[CycleData], params: dict[str, tuple[float, float]],
                   base_vehicles: dict[str, Vehicle], residual_fn: ResidualFn | None = None, *,
                   x0: dict[str, float] | None = None, weights: dict[str, float] | None = None,
                   bootstrap: int = 0, seed: int = 0, max_nfev: int = 40,
                   diff_step: float = 0.03,
                   extra_residual: Callable[[dict[str, float]], np.ndarray] | None = None) -> FitResult:
    """Fit ``params`` (dotted name → (lo, hi)) shared by ``cycles``.

    Parameters
    ----------
    prep : the prepared campaign (for u_D and the manifest).
    cycles : the calibration cycles (usable, with measured fuel).
    params : parameters and their bounds; positive bounds spanning > 10× are fitted in log space.
    base_vehicles : model vehicle per configuration (``"baseline"``, ``"hybrid"``), e.g. from
        :func:`hhvalid.validate.simulation.cycle_vehicle`; hydraulic parameters are applied to hybrid
        cycles only.
    residual_fn : residual blocks per cycle (default :func:`default_residuals` with ``weights``).
    x0 : start values (default: the base vehicle's values, clipped into the bounds).
    bootstrap : number of bootstrap re-fits over cycles (0: Jacobian intervals only).
    extra_residual : θ → further residuals in units of their standard uncertainty, each counted as
        one observation (e.g. the standstill-sag τ as a direct observation of ``accumulator.tau_s``).
    """
    cycles = list(cycles)
    if not cycles:
        raise HhvalidError("no cycles to calibrate on", hint="check the split and the quarantine")
    for c in cycles:
        if c.configuration not in base_vehicles:
            raise HhvalidError(f"no base vehicle for {c.configuration} cycle {c.key}", field="base_vehicles")
    specs = [ParamSpec.auto(n, lo, hi) for n, (lo, hi) in params.items()]
    hydraulic = any(n.split(".")[0] in HYDRAULIC_SECTIONS for n in params)
    fn = residual_fn or default_residuals(
        weights, list(params), pressure_scales(prep, cycles, base_vehicles) if hydraulic else None)
    ref = next(iter(base_vehicles.values()))
    start = {s.name: float(np.clip(float((x0 or {}).get(s.name, ref.get(s.name))), s.lo, s.hi)) for s in specs}

    def vehicles_for(theta: dict[str, float]) -> dict[str, Vehicle]:
        out = {}
        for cfg, veh in base_vehicles.items():
            th = theta if cfg == "hybrid" else {k: v for k, v in theta.items()
                                               if k.split(".")[0] not in HYDRAULIC_SECTIONS}
            out[cfg] = veh.with_overrides(th) if th else veh
        return out

    def blocks_for(theta: dict[str, float], subset: Sequence[CycleData]) -> list[np.ndarray]:
        vehs = vehicles_for(theta)
        blocks: list[np.ndarray] = []
        for c in subset:
            blocks.extend(fn(c, simulate_cycle(vehs[c.configuration], c), prep))
        return blocks

    def residual(theta: dict[str, float]) -> np.ndarray:
        r = np.concatenate(blocks_for(theta, cycles))
        return r if extra_residual is None else np.concatenate([r, extra_residual(theta)])

    n_blocks = len(blocks_for(start, cycles)) + (0 if extra_residual is None else len(extra_residual(start)))
    core = solve(residual, specs, start, n_eff=float(n_blocks), diff_step=diff_step, max_nfev=max_nfev,
                 s2_floor=1.0)
    vehs = vehicles_for(core.values)
    per_cycle = {c.key: _cycle_summary(c, simulate_cycle(vehs[c.configuration], c), prep) for c in cycles}
    ci, method = core.ci, "jacobian"
    boot: dict[str, list[float]] = {}
    if bootstrap > 0:
        ci, boot = _bootstrap(core, specs, cycles, blocks_for, bootstrap, seed, diff_step)
        method = f"bootstrap over cycles ({bootstrap} re-fits, percentile) widened by the Jacobian interval"
    level = calibration_level(core.names, weights, residual_fn)
    if extra_residual is not None and any(n in THERMAL_PARAMETERS for n in core.names):
        level = 3
    # the optimiser's fields carry over; the interval may be the bootstrap's and the residuals are per cycle
    from_core = {f.name: getattr(core, f.name) for f in fields(FitResult) if f.name in _CORE_FIELDS}
    return FitResult(**{**from_core, "ci": ci, "residuals": per_cycle}, level=level,
                     cycles=tuple(c.key for c in cycles), ci_method=method, bootstrap_values=boot)


def _bootstrap(core: CoreFit, specs: list[ParamSpec], cycles: list[CycleData],
               blocks_for: Callable[[dict[str, float], Sequence[CycleData]], list[np.ndarray]], n: int,
               seed: int, diff_step: float) -> tuple[dict[str, tuple[float, float]], dict[str, list[float]]]:
    """Percentile intervals from re-fits on cycle sets drawn with replacement (each started at the optimum)."""
    rng = np.random.default_rng(seed)
    draws: dict[str, list[float]] = {s.name: [] for s in specs}
    for _ in range(n):
        idx = rng.integers(0, len(cycles), len(cycles))
        subset = [cycles[i] for i in idx]
        def resid(th: dict[str, float], sub: list[CycleData] = subset) -> np.ndarray:
            return np.concatenate(blocks_for(th, sub))

        fit = solve(resid, specs, core.values, n_eff=None, diff_step=diff_step, max_nfev=15)
        for s in specs:
            draws[s.name].append(fit.values[s.name])
    ci = {}
    for s in specs:
        lo, hi = np.percentile(draws[s.name], [2.5, 97.5])
        jl, jh = core.ci[s.name]
        ci[s.name] = (float(min(lo, jl)), float(max(hi, jh)))
    return ci, draws
