"""Pump leakage: DDPM leakage higher than the loss model.

Tested on the pressure decay ∝ p within each standstill with the DDPM idle, the model's sensitivity
rescaled to the logged pressure level; sized by the screen and refined by validate's cooling fit profiled
in the leakage scale with τ held at the model's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hhvalid.discover.fitting import cooling_tau
from hhvalid.discover.mechanisms.base import Mechanism
from hhvalid.discover.runner import CampaignModel
from hhvalid.discover.signatures import STANDSTILL_SAG_METRIC, standstill_pm_idle
from hhvalid.discover.traces import CycleTrace
from hhvalid.model.ddpm import coefficients_for
from hhvalid.vehicle import MECHANISM_PARAMETERS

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


class PumpLeakage(Mechanism):
    def where_mask(self, tr: CycleTrace, vehicle: Any, phi: np.ndarray) -> np.ndarray:
        return standstill_pm_idle(tr)

    def regressors(self, x: np.ndarray, tr: CycleTrace, vehicle: Any) -> np.ndarray:
        return x * leak_level_factor(tr, vehicle)[:, None]

    def refine(self, model: CampaignModel, overrides: dict[str, Any], cycles: Sequence[Any],
               est: dict[str, float]) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
        # the cooling fit's profile (τ held at the model's)
        name = self.parameters[0]
        ref = model.base.get("hybrid") or next(iter(model.base.values()))
        k, kci = leakage_from_cooling(model, overrides, cycles, est[name], self.bounds(ref)[0])
        if np.isfinite(k) and np.all(np.isfinite(kci)):
            return {name: k}, {name: kci}
        return est, {}


MECHANISM = PumpLeakage(
    "pump_leakage", "continuous", MECHANISM_PARAMETERS["pump_leakage"], "pressure", +1,
    "DDPM leakage higher than the loss model", "pressure decay ∝ p at standstill, PTO idle",
    # linear step: the leakage flow (and the sag it causes) is proportional to the scale
    configurations=("hybrid",), step=(3.0,), log=(False,), needs=("hp_pressure_pa",),
    bound_rules=(lambda v: (max(v, 0.05) / 5.0, max(v, 0.05) * 60.0),),
    rig_effect="pump_leakage",
    held_out_metric=STANDSTILL_SAG_METRIC,
    refined_interval_method="validate's cooling fit profiled in the leakage scale (τ held)",
    windowed=True, direct_estimator=True)
