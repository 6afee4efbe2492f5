"""The accumulator identified from its logged inputs, apart from the closed-loop vehicle model.

Each hybrid cycle's logged oil flow into the accumulator, ``Q = −x·D·ω/2π`` (x the logged DDPM
displacement fraction, + motoring, i.e. oil out of the accumulator; D the displacement per rev; ω the
logged shaft speed), is replayed from the cycle's logged start pressure (gas at the wall temperature)
through the model's own accumulator (:func:`hhvalid.model.accumulator.simulate_gas`: BWR nitrogen,
single thermal τ), less the DDPM leakage ``s·Q_leak(Δp)`` of the model's loss law at the logged pressure
difference where the stated unit leaks (behind a stated isolation valve, docs/physics.md §3.4: while the
logged displacement strokes and for the valve's close delay after). Pre-charge (the gas mass), τ and the leakage scale s are fitted jointly to the logged
pressure by least squares (:func:`hhvalid.stats.least_squares.solve`).

No controller, PTO position or road load enters: a mis-modelled controller cannot imitate a leak,
which it can through the closed-loop pressure (issue 12, cause 2).

Intervals: the residual is sampled once a second; its samples are autocorrelated (an open-loop replay
drifts), so the degrees of freedom are the sum over cycles of each cycle's AR(1) effective sample
size (cycles as clusters, :func:`hhvalid.stats.least_squares.effective_n`). τ and the leakage scale are
log-mapped, so their intervals are on the log scale (positive, asymmetric); the pre-charge is linear.

Start value of the gas mass: a pooled p–V regression of the charging events (oil added against the
change of gas specific volume, through the origin), the events of every cycle in one regression.

Limits, measured on rig campaigns (warm-up + 1–2 cycles, 50 Hz; tests/discover/test_accumulator_id.py):
on the existing plant (the model's own gas law) the intervals cover a hidden pre-charge loss, τ and
leakage. The independent plant's wall heat transfer is not a single τ (natural convection ∝ ΔT^⅓,
stirred by the oil flow) and its unit sits behind an isolation valve (stated in its vehicle file). With
the valve rule the replay's leak acts only while the unit strokes and for 4 s after, exactly where the
stirred gas cools faster than a single τ: a clean truck's leakage scale reads 5.5–11 for a truth of
0.9, τ 270–380 s for 500 s (seeds 0–4; the always-on rule read 2.1–4.5 and 315–415 s), and hidden
leaks of 8–53 × nominal read 1–7 above the truth, typically 5 (bench/bench_leak_isolation.py). Those are model form: what
the model's single-τ gas can express of that truck. Behind a stated valve discovery therefore reads the
leak where the valve closes (:mod:`hhvalid.discover.valve_leak`), and the replay's leakage scale is a
nuisance that keeps τ and the pre-charge from absorbing a leak.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hhvalid.errors import HhvalidError
from hhvalid.model import gas
from hhvalid.model.accumulator import effective_volume_m3, simulate_gas
from hhvalid.model.ddpm import coefficients_for, isolation_valve_open, leaks_when_idle
from hhvalid.stats.least_squares import CoreFit, ParamSpec, effective_n, solve
from hhvalid.validate.cooling import gas_temperature_k

NEED = ("hp_pressure_pa", "pm_displacement_fraction", "pm_shaft_speed_rad_per_s")
PRECHARGE = "accumulator.precharge_pa"
TAU = "accumulator.tau_s"
LEAKAGE = "ddpm.leakage_scale"
#: residual sampling interval [s]: the gas and the controller act over seconds; finer samples add
#: only autocorrelated copies (the effective-n correction would discount them anyway)
RESIDUAL_STEP_S = 1.0
#: |x| above which the unit strokes (validate's charging-event threshold)
STROKE_X = 0.02
#: pre-charge bounds as fractions of the stated value: a nitrogen loss of up to half, an over-fill of 30 %
PRECHARGE_BOUNDS = (0.5, 1.3)
#: τ bounds [s]: a bare steel accumulator (~5 s) to a foam-filled one (~1 h), docs/physics.md §2.1
TAU_BOUNDS_S = (5.0, 5000.0)
#: leakage-scale bounds as multiples of the stated one: a hundredth (tighter than stated) to 10⁴ (worn)
LEAKAGE_BOUNDS = (1.0e-2, 1.0e4)
#: a charging event for the pooled p–V regression: at least this long and this much oil (validate's)
MIN_EVENT_S = 1.0
MIN_EVENT_OIL_M3 = 0.2e-3
#: relative standard uncertainty of the commanded flow x·D·ω/2π (a Digital Displacement unit's volumetric
#: efficiency is 97–99 %, docs/physics.md §3.2; the p–V screen's PV_FLOW_U_REL): shared by every sample,
#: so it is a Type-B term the residuals cannot show; added to the interval through a refit at 1 + u
FLOW_U_REL = 0.015
#: finite-difference step (fraction of each parameter's unit range): the replay is smooth in its
#: parameters (no controller switches), so a fine step; solve's 2 % default would move τ by 14 %
DIFF_STEP = 1.0e-3
Z95 = 1.959964  # two-sided 95 % normal quantile, for the Type-B term
#: lead-in [s] over which the start pressure is taken: long enough to average the sensor's noise over
#: a few samples, short against τ (a gas warmer than the wall cools, and its pressure falls, at standstill)
START_S = 0.5
#: nuisance parameter: a cycle's gas temperature at its start, within ± this of the wall [K] (a full
#: adiabatic charge from pre-charge to p_max warms nitrogen by well under 100 K; docs/physics.md §1.5)
T0_PREFIX = "initial_temp_k:"
T0_RANGE_K = 60.0


@dataclass(frozen=True)
class CycleInputs:
    """One hybrid cycle's logged accumulator inputs on its own time base."""

    key: str
    time_s: np.ndarray
    flow_in_m3_per_s: np.ndarray   # logged oil flow into the accumulator (+ charging)
    pressure_pa: np.ndarray        # logged HP pressure (NaN where not available)
    leak_dp_pa: np.ndarray         # pressure difference the leakage sees, from the logs
    leak_active: np.ndarray        # where the model's leakage flows (strokes, valve open, or always)
    start_pressure_pa: float       # the logged start state (median over the quiet lead-in)


@dataclass(frozen=True)
class AccumulatorId:
    """The joint fit: values and 95 % intervals by dotted vehicle parameter, and its bookkeeping."""

    fit: CoreFit
    stated: dict[str, float]
    start: dict[str, float]
    cycle_keys: tuple[str, ...]
    n_events: int
    rmse_pa: float
    #: the reported 95 % intervals: the fit's, with the commanded flow's Type-B uncertainty added
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: each parameter's shift when the logged flow is scaled by 1 + FLOW_U_REL (natural scale)
    flow_shift: dict[str, float] = field(default_factory=dict)

    @property
    def values(self) -> dict[str, float]:
        return dict(self.fit.values)

    @property
    def ci(self) -> dict[str, tuple[float, float]]:
        return {**self.fit.ci, **self.intervals}

    def excludes(self, name: str, value: float) -> bool:
        lo, hi = self.ci[name]
        return not lo <= value <= hi

    def to_json(self) -> dict[str, Any]:
        return {"values": self.values, "ci": {k: list(v) for k, v in self.ci.items()}, "stated": self.stated,
                "nuisance": "per cycle: the gas temperature at the cycle's start",
                "start": self.start, "scale": {PRECHARGE: "linear", TAU: "log", LEAKAGE: "log"},
                "cycles": list(self.cycle_keys), "n_events": self.n_events, "n_obs": self.fit.n_obs,
                "n_eff": self.fit.n_eff, "rmse_pa": self.rmse_pa, "at_bound": list(self.fit.at_bound),
                "ci_least_squares": {k: list(self.fit.ci[k]) for k in self.intervals},
                "flow_u_rel": FLOW_U_REL, "flow_shift": self.flow_shift,
                "method": "logged flow replayed through the model's accumulator, joint least squares, "
                          "cycles as clusters (AR(1) effective n)"}


def logged_inputs(key: str, frame: Any, vehicle: Any, leak_when_idle: bool | None = None) -> CycleInputs | None:
    """The accumulator inputs of one cycle's frame, or None when a needed channel is not logged.

    ``leak_when_idle``: does the unit leak while it does not stroke (None: the stated unit's rule, i.e.
    with a stated isolation valve while the logged displacement strokes and for the valve's close delay
    after, else its kind's rule; True: always; False: only while the logged displacement strokes).
    """
    if not all(c in frame.columns for c in NEED):
        return None
    t = frame.index.to_numpy(float)
    x = frame["pm_displacement_fraction"].to_numpy(float)
    w = frame["pm_shaft_speed_rad_per_s"].to_numpy(float)
    p = frame["hp_pressure_pa"].to_numpy(float)
    if np.isfinite(p).sum() < 10 or not np.isfinite(p[0]):
        return None
    # a displacement or speed that is not available moves no oil we know of: zero flow, and the
    # replay's pressure there is compared only where the pressure itself is logged
    q = -np.nan_to_num(x) * vehicle.ddpm.displacement_m3_per_rev * np.nan_to_num(w) / (2.0 * math.pi)
    lp = frame["lp_pressure_pa"].to_numpy(float) if "lp_pressure_pa" in frame.columns else np.full(t.size, np.nan)
    # the leakage sees HP − LP; a gap in either is bridged by the cycle's median HP / the stated LP
    lp_stated = float(vehicle.ddpm.lp_pressure_pa)
    dp = np.clip(np.nan_to_num(p, nan=float(np.nanmedian(p))) - np.nan_to_num(lp, nan=lp_stated), 0.0, None)
    stroking = np.abs(np.nan_to_num(x)) > STROKE_X
    delay = vehicle.ddpm.isolation_valve_close_delay_s
    if leak_when_idle is None and delay is not None:
        # the valve the supplier states: open from a stroke until the close delay has passed without one
        # (taken shut at the frame's start: a stroke before the frame is not in it)
        active = isolation_valve_open(t, stroking, float(delay))
    else:
        idle_leaks = leaks_when_idle(vehicle) if leak_when_idle is None else leak_when_idle
        active = np.ones(t.size, bool) if idle_leaks else stroking
    # one sample carries the sensor's noise into the whole replay: the start state is the median of the
    # logged pressure while no oil has yet moved (up to START_S), the first sample when oil moves at once
    moved = np.cumsum(np.abs(q)) > 0.0
    lead = (t - t[0] <= START_S) & ~moved & np.isfinite(p)
    p_start = float(np.median(p[lead])) if lead.any() else float(p[0])
    return CycleInputs(key, t, q, p, dp, active, p_start)


def leakage_flow(inputs: CycleInputs, vehicle: Any, scale: float) -> np.ndarray:
    """The model's leakage law, Q = s·k_leak·Δp^n, where it acts [m³/s]."""
    c = coefficients_for(vehicle)
    k, n = float(c[7]), float(c[8])
    return np.where(inputs.leak_active, scale * k * inputs.leak_dp_pa ** n, 0.0)


def replay_pressure_pa(inputs: CycleInputs, vehicle: Any, leakage_scale: float,
                       initial_temp_k: float | None = None) -> np.ndarray:
    """The model accumulator's pressure under the logged flow, from the logged start pressure (gas at
    ``initial_temp_k``, default the wall temperature)."""
    q = inputs.flow_in_m3_per_s - leakage_flow(inputs, vehicle, leakage_scale)
    p, _, _ = simulate_gas(vehicle, inputs.time_s, q, inputs.start_pressure_pa, initial_temp_k)
    return np.asarray(p, float)


def pooled_gas_mass_kg(cycles: Sequence[CycleInputs], vehicle: Any) -> tuple[float, int]:
    """Gas mass [kg] from the charging events of every cycle in one p–V regression, and the event count.

    ΔV_oil,i = m·(v_before,i − v_after,i), least squares through the origin; v from the logged pressure
    and the gas temperature reconstructed with the stated τ (validate's cooling model).
    """
    acc = vehicle.accumulator
    dv_oil, dv_gas = [], []
    for ci in cycles:
        temp = gas_temperature_k(ci.time_s, ci.pressure_pa, acc.tau_s, acc.wall_temp_k, acc.precharge_pa,
                                 acc.precharge_temp_k, tau_pressure_exponent=acc.tau_pressure_exponent)
        q = np.clip(ci.flow_in_m3_per_s, 0.0, None)
        charging = q > STROKE_X * vehicle.ddpm.displacement_m3_per_rev
        edges = np.flatnonzero(np.diff(np.r_[0, charging.astype(np.int8), 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            a0, b1 = max(a - 1, 0), min(b, ci.time_s.size - 1)
            if ci.time_s[b1] - ci.time_s[a0] < MIN_EVENT_S:
                continue
            oil = float(np.trapezoid(q[a0:b1 + 1], ci.time_s[a0:b1 + 1]))
            pa, pb = ci.pressure_pa[a0], ci.pressure_pa[b1]
            if oil < MIN_EVENT_OIL_M3 or not (np.isfinite(pa) and np.isfinite(pb)):
                continue
            va = float(gas.specific_volume_scalar(pa, temp[a0]))
            vb = float(gas.specific_volume_scalar(pb, temp[b1]))
            if va > vb:
                dv_oil.append(oil)
                dv_gas.append(va - vb)
    if len(dv_oil) < 2:
        return float("nan"), len(dv_oil)
    y, xg = np.asarray(dv_oil), np.asarray(dv_gas)
    return float(np.dot(xg, y) / np.dot(xg, xg)), len(dv_oil)


def precharge_from_mass_pa(mass_kg: float, vehicle: Any) -> float:
    """The pre-charge [Pa] at the stated pre-charge temperature that holds ``mass_kg`` in V0,eff."""
    return float(gas.pressure_pa_scalar(effective_volume_m3(vehicle) / mass_kg,
                                        vehicle.accumulator.precharge_temp_k))


def identify(cycles: Sequence[tuple[str, Any]], vehicle: Any, max_nfev: int = 40,
             leak_when_idle: bool | None = None, fixed: dict[str, float] | None = None) -> AccumulatorId:
    """Fit pre-charge, τ and the leakage scale to the logged pressure of ``cycles`` ((key, frame) pairs).

    ``vehicle`` is the stated model (its accumulator volume, foam fraction, wall temperature, τ
    exponent and DDPM loss law are kept; the three fitted parameters start from the pooled p–V gas
    mass and the stated τ and leakage scale). ``fixed`` holds some of the three at given values (a
    nested model: the cost difference against the full fit tests that parameter's freedom).
    """
    inputs = [ci for ci in (logged_inputs(k, f, vehicle, leak_when_idle) for k, f in cycles) if ci is not None]
    if not inputs:
        raise HhvalidError("no cycle logs the accumulator's inputs", field=",".join(NEED),
                           hint="identification needs HP pressure, DDPM displacement fraction and shaft speed")
    acc = vehicle.accumulator
    stated = {PRECHARGE: float(acc.precharge_pa), TAU: float(acc.tau_s), LEAKAGE: float(vehicle.ddpm.leakage_scale)}
    mass, n_events = pooled_gas_mass_kg(inputs, vehicle)
    p_lo, p_hi = PRECHARGE_BOUNDS[0] * stated[PRECHARGE], PRECHARGE_BOUNDS[1] * stated[PRECHARGE]
    p_start = precharge_from_mass_pa(mass, vehicle) if np.isfinite(mass) else stated[PRECHARGE]
    start = {PRECHARGE: float(np.clip(p_start, p_lo, p_hi)), TAU: float(np.clip(stated[TAU], *TAU_BOUNDS_S)),
             LEAKAGE: stated[LEAKAGE]}
    specs = [ParamSpec(PRECHARGE, p_lo, p_hi),
             ParamSpec(TAU, *TAU_BOUNDS_S, log=True),
             ParamSpec(LEAKAGE, LEAKAGE_BOUNDS[0] * stated[LEAKAGE], LEAKAGE_BOUNDS[1] * stated[LEAKAGE], log=True)]
    # the gas temperature at a cycle's start is not logged: a cycle that follows another (or the
    # warm-up) starts warm or cold of the wall, so each cycle's start temperature is a nuisance parameter
    t_wall = float(acc.wall_temp_k)
    t0_names = [f"{T0_PREFIX}{ci.key}" for ci in inputs]
    specs += [ParamSpec(n, t_wall - T0_RANGE_K, t_wall + T0_RANGE_K) for n in t0_names]
    start.update({n: t_wall for n in t0_names})
    picks = [_residual_samples(ci) for ci in inputs]
    bounds = np.cumsum([0] + [int(np.count_nonzero(m)) for m in picks])
    p_scale = 1.0e5  # residual in bar: O(1) numbers for the optimiser

    held = dict(fixed or {})
    specs = [s for s in specs if s.name not in held]

    def run(cases: list[CycleInputs], x0: dict[str, float]) -> CoreFit:
        def residual(free: dict[str, float]) -> np.ndarray:
            theta = {**free, **held}
            veh = vehicle.with_overrides({PRECHARGE: theta[PRECHARGE], TAU: theta[TAU]})
            parts = [(replay_pressure_pa(ci, veh, theta[LEAKAGE], theta[n]) - ci.pressure_pa)[m] / p_scale
                     for ci, m, n in zip(cases, picks, t0_names)]
            return np.concatenate(parts)

        def n_eff(r: np.ndarray) -> float:
            return float(sum(effective_n(r[a:b]) for a, b in zip(bounds[:-1], bounds[1:])))

        return solve(residual, specs, x0, n_eff=n_eff, max_nfev=max_nfev, diff_step=DIFF_STEP)

    fit = run(inputs, start)
    scaled = [replace(ci, flow_in_m3_per_s=ci.flow_in_m3_per_s * (1.0 + FLOW_U_REL)) for ci in inputs]
    alt = run(scaled, {**start, **fit.values})
    intervals, shift = {}, {}
    for sp in specs:
        if sp.name not in stated:
            continue
        v, v2 = fit.values[sp.name], alt.values[sp.name]
        lo, hi = fit.ci[sp.name]
        if sp.log:  # log-symmetric interval: add the shift in log units in quadrature
            shift[sp.name] = abs(math.log(v2 / v))
            z = math.hypot(math.log(hi / v), Z95 * shift[sp.name])
            intervals[sp.name] = (v * math.exp(-z), v * math.exp(z))
        else:
            shift[sp.name] = abs(v2 - v)
            hw = math.hypot(hi - v, Z95 * shift[sp.name])
            intervals[sp.name] = (v - hw, v + hw)
    return AccumulatorId(fit, stated, start, tuple(ci.key for ci in inputs), n_events,
                         float(np.sqrt(np.mean(fit.residuals**2))) * p_scale, intervals, shift)


def _residual_samples(ci: CycleInputs) -> np.ndarray:
    """One sample per ``RESIDUAL_STEP_S`` where the pressure is logged (the start sample is the state)."""
    slot = np.floor((ci.time_s - ci.time_s[0]) / RESIDUAL_STEP_S).astype(np.int64)
    first = np.r_[True, np.diff(slot) > 0]
    first[0] = False
    return first & np.isfinite(ci.pressure_pa)


#: the catalogue mechanisms whose estimate and interval come from this identification
MECHANISMS = {"precharge_loss": PRECHARGE, "accumulator_heat_loss": TAU, "pump_leakage": LEAKAGE}
# Leakage is fitted here (it must be, or τ would absorb it) but its reported estimate comes from elsewhere:
# τ and the leakage scale trade off against each other (on the shared plant with a 20× leak hidden, τ comes
# out 341 s for 600 s and the leak 5 % high, its interval [20.3, 21.8] missing the truth), so pump_leakage
# keeps the cooling fit's profile, or behind a stated isolation valve the valve-close estimate
# (discover.valve_leak); the mechanisms that report from this fit say so (``accumulator_identified``).
CI_METHOD = ("logged DDPM flow replayed through the model's accumulator from each hybrid cycle's start; "
             "pre-charge, τ and leakage fitted jointly (AR(1) effective n summed over cycles)")


def identify_campaign(model: Any, overrides: dict[str, Any], cycles: Sequence[Any]) -> AccumulatorId | None:
    """The identification over a campaign's hybrid ``cycles`` from the start model (``overrides`` less
    the three identified parameters), or None when no hybrid cycle logs the accumulator's inputs."""
    hybrid = [c for c in cycles if c.configuration != "baseline" and all(n in c.frame.columns for n in NEED)]
    if not hybrid:
        return None
    rest = {k: v for k, v in overrides.items() if k not in MECHANISMS.values()}
    try:
        return identify([(c.key, c.frame) for c in hybrid], model.vehicle_for(hybrid[0], rest))
    except HhvalidError:
        return None
