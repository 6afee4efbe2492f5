"""Pump leakage: DDPM leakage higher than the loss model.

Tested on the pressure decay ∝ p within each standstill with the DDPM idle, the model's sensitivity
rescaled to the logged pressure level; sized by the screen and refined by validate's cooling fit profiled
in the leakage scale with τ held at the model's.

Behind a stated isolation valve (``ddpm.isolation_valve_close_delay_s``) a stop shows no sag to test: the
valve shuts a few seconds after the last stroke. The leak is then read from the logs alone at each valve
close (:mod:`hhvalid.discover.valve_leak`: the slope change of the logged pressure as the leak stops),
which gives the screen, the estimate and its interval; a mis-modelled controller or gas cannot imitate it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from scipy import stats

from hhvalid.discover.fitting import cooling_tau
from hhvalid.discover.mechanisms.base import Logged, Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.screen import Screen, untestable
from hhvalid.discover.signatures import STANDSTILL_SAG_METRIC, standstill_pm_idle
from hhvalid.discover.traces import CycleTrace
from hhvalid.discover.valve_leak import METHOD as VALVE_METHOD
from hhvalid.discover.valve_leak import (
    MIN_WINDOWS,
    ValveLeak,
    close_step_parts,
    reads_key,
    rms_along_pa,
    valve_leak,
)
from hhvalid.model.ddpm import coefficients_for
from hhvalid.vehicle import MECHANISM_PARAMETERS

#: held out where it acts: the standstill sag, or behind a stated isolation valve the valve closes
HELD_OUT_METRIC = (f"{STANDSTILL_SAG_METRIC}; behind a stated isolation valve: close_step_pressure_rms_pa (the "
                   "logged pressure around each valve close less its level, cooling and the leak at the model's scale, "
                   "its part along the leak's response)")
#: the valve-close route: its own model-form allowance under ``ddpm.leakage_scale@valve_close`` in the
#: allowance file (hhvalid.discover.acceptance.route_key), apart from the cooling fit's general one
VALVE_CLOSE_ROUTE = "valve_close"
GAS_STIFFNESS_EXPONENT = 1.7  # dp/dV of the gas ∝ p^(1 + 1/γ), γ ≈ 1.4 for a quick sag (docs/physics.md §1)


def leak_level_factor(tr: CycleTrace, vehicle: Any) -> np.ndarray:
    """Rescale the model's leakage sensitivity to the *logged* pressure level.

    Leakage flow ∝ Δp^n and the sag it causes ∝ flow · dp/dV; where the model's pressure level is
    off (a mis-modelled regeneration before the standstill), its sag per unit leakage would be too,
    so the regressor is evaluated at the logged level: × (p_logged/p_model)^(n + 1.7).
    """
    n = float(coefficients_for(vehicle)[8])
    pm, ps = tr.meas.get("hp_pressure_pa"), tr.sim.get("hp_pressure_pa")
    if pm is None or ps is None:
        return np.ones(tr.time_s.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where((ps > 1e5) & np.isfinite(pm), pm / ps, 1.0)
    return np.clip(ratio, 0.2, 5.0) ** (n + GAS_STIFFNESS_EXPONENT)


def leakage_from_cooling(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
                         start: float, bounds: tuple[float, float]) -> tuple[float, tuple[float, float]]:
    """Leakage scale at which validate's cooling fit of the logged sags returns the model's τ.

    The cooling fit accounts for the stated leakage; with τ held at the model's value, the sag it
    cannot explain by cooling is leakage: a secant search in log(scale) on log τ̂(scale) = log τ, within
    ``bounds``. The interval maps τ̂'s interval through the local slope d log τ̂ / d log scale.
    """
    name = "ddpm.leakage_scale"
    target = float(np.log(model.value("accumulator.tau_s", overrides)))

    def log_tau(log_k: float) -> tuple[float, tuple[float, float]]:
        tau, ci = cooling_tau(model, {**overrides, name: float(np.exp(log_k))}, cycles)
        return float(np.log(tau)), ci

    lo_b, hi_b = (float(np.log(b)) for b in bounds)
    x0 = float(np.log(max(start, 1e-3)))
    f0, _ = log_tau(x0)
    x1 = x0 + (0.1 if f0 < target else -0.1)
    f1, ci1 = log_tau(x1)
    for _ in range(6):
        if not (np.isfinite(f0) and np.isfinite(f1)) or f1 == f0:
            return float("nan"), (float("nan"), float("nan"))
        x2 = float(np.clip(x1 - (f1 - target) * (x1 - x0) / (f1 - f0), lo_b, hi_b))
        x0, f0 = x1, f1
        x1 = x2
        f1, ci1 = log_tau(x1)
        if abs(f1 - target) < 0.01:
            break
    slope = (f1 - f0) / (x1 - x0) if x1 != x0 else float("nan")
    if not (np.isfinite(slope) and slope > 0 and np.all(np.isfinite(ci1))):
        return float(np.exp(x1)), (float("nan"), float("nan"))
    se_logtau = (np.log(ci1[1]) - np.log(ci1[0])) / (2 * 1.96)
    half = 1.96 * se_logtau / slope + abs(f1 - target) / slope
    return float(np.exp(x1)), (float(np.exp(x1 - half)), float(np.exp(x1 + half)))


def valve_close_estimate(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                         ) -> ValveLeak | None:
    """The close-step leakage of ``cycles`` under the model with ``overrides`` (None: no stated
    isolation valve, or too few closes)."""
    hybrid = [c for c in cycles if c.configuration != "baseline"]
    if not hybrid:
        return None
    veh = model.vehicle_for(hybrid[0], overrides)
    if veh.ddpm.isolation_valve_close_delay_s is None:
        return None
    # the estimate reads the logs and reads_key's part of the vehicle only: the rounds and folds that
    # change other parameters reuse it (its stated scale is the one under test)
    key = ("pooled", tuple(c.key for c in hybrid), reads_key(veh))
    if key not in model.valve_fits:
        model.valve_fits[key] = valve_leak([(c.key, c.frame) for c in hybrid], veh)
    vl = model.valve_fits[key]
    return None if vl is None else replace(vl, stated=float(veh.ddpm.leakage_scale))


def close_step_metric_pa(model: CampaignModel, cycle: Any, overrides: dict[str, Any]) -> float:
    """The held-out close-step RMS of ``cycle`` at the leakage scale under test (valve_leak.close_step_rms_pa),
    the cycle's windows computed once per what they read of the vehicle."""
    veh = model.vehicle_for(cycle, overrides)
    key = ("windows", cycle.key, reads_key(veh))
    if key not in model.valve_fits:
        model.valve_fits[key] = close_step_parts(cycle.key, cycle.frame, veh)
    return rms_along_pa(model.valve_fits[key], float(veh.ddpm.leakage_scale))


def stated_valve(model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]) -> bool:
    hybrid = [c for c in cycles if c.configuration != "baseline"]
    return bool(hybrid) and model.vehicle_for(hybrid[0], overrides).ddpm.isolation_valve_close_delay_s is not None


def screen_valve_close(m: Mechanism, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any]
                       ) -> Screen:
    """The close-step leakage against the model's scale: a t test with the windows as clusters."""
    vl = valve_close_estimate(model, overrides, cycles)
    if vl is None:
        return untestable(m, f"fewer than {MIN_WINDOWS} isolation-valve closes with a leak response")
    name = m.parameters[0]
    s0 = float(model.value(name, overrides))
    half = 0.5 * (vl.ci[1] - vl.ci[0])
    se = half / float(stats.t.ppf(0.975, vl.n_windows - 1))
    diff = vl.scale - s0
    p = float(2.0 * stats.t.sf(abs(diff) / se, vl.n_windows - 1)) if se > 0 else 0.0
    return Screen(m.id, "leakage scale at the isolation valve's closes minus the model's", diff, p,
                  f"{m.where}; behind the stated isolation valve: {vl.n_windows} valve closes",
                  amplitude={name: diff}, amplitude_ci={name: (vl.ci[0] - s0, vl.ci[1] - s0)},
                  sign_ok=bool(np.sign(diff) == m.sign), n=vl.n_windows, p_hac=p,
                  note="direct signature (the pressure's slope change at each valve close), windows as clusters",
                  cycle_keys=list(vl.cycle_keys), evidence={"kind": "valve_close", **vl.to_json(), "model": s0})


class PumpLeakage(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        return standstill_pm_idle(tr)

    def where_metric(self, model: CampaignModel, tr: CycleTrace, cycle: Any, overrides: dict[str, Any],
                     vehicle: Any) -> float:
        if stated_valve(model, overrides, [cycle]):  # the closes, from the logs, at the scale under test
            return close_step_metric_pa(model, cycle, overrides)
        return super().where_metric(model, tr, cycle, overrides, vehicle)

    def screen(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               rng: np.random.Generator) -> Screen:
        if stated_valve(model, overrides, cycles):  # no standstill sag behind a closed valve
            return screen_valve_close(self, model, overrides, cycles)
        return super().screen(model, overrides, cycles, rng)

    def regressors(self, x: np.ndarray, tr: CycleTrace, vehicle: Any) -> np.ndarray:
        return x * leak_level_factor(tr, vehicle)[:, None]

    def refine(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               est: dict[str, float]) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
        name = self.parameters[0]
        if stated_valve(model, overrides, cycles):  # the close-step estimate (logged_identification's)
            return est, {}
        # the cooling fit's profile (τ held at the model's)
        ref = model.base.get("hybrid") or next(iter(model.base.values()))
        k, kci = leakage_from_cooling(model, overrides, cycles, est[name], self.bounds(ref)[0])
        if np.isfinite(k) and np.all(np.isfinite(kci)):
            return {name: k}, {name: kci}
        return est, {}

    def interval_route(self, model: CampaignModel, cycles: Sequence[Any]) -> str | None:
        # the valve closes read the leak apart from the sags' cooling fit: their own allowance
        return VALVE_CLOSE_ROUTE if stated_valve(model, {}, cycles) else None

    def logged_identification(self, model: CampaignModel, cycles: Sequence[Any]
                              ) -> tuple[dict[str, Logged], str | None]:
        # behind a stated isolation valve: value and interval from the valve closes (logs only)
        if not stated_valve(model, {}, cycles):
            return {}, None
        vl = valve_close_estimate(model, {}, cycles)
        if vl is None:
            return {}, f"fewer than {MIN_WINDOWS} isolation-valve closes: the screen's estimate is kept"
        return {self.parameters[0]: (vl.scale, vl.ci, VALVE_METHOD)}, None


MECHANISM = PumpLeakage(
    "pump_leakage", "continuous", MECHANISM_PARAMETERS["pump_leakage"], "pressure", +1,
    "DDPM leakage higher than the loss model", "pressure decay ∝ p at standstill, PTO idle",
    # linear step: the leakage flow (and the sag it causes) is proportional to the scale
    configurations=("hybrid",), step=(3.0,), log=(False,), needs=("hp_pressure_pa",),
    bound_rules=(lambda v: (max(v, 0.05) / 5.0, max(v, 0.05) * 60.0),),
    rig_effect="pump_leakage",
    held_out_metric=HELD_OUT_METRIC,
    refined_interval_method="validate's cooling fit profiled in the leakage scale (τ held)",
    windowed=True, direct_estimator=True)
