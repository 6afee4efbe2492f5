"""Simulating a measured cycle the way validation needs it (docs/design.md §2 "simulate").

A cycle is simulated on its *measured* roller speed (driver error is not model error), on the
campaign's dyno coefficients and test mass, with the model's own gear strategy (the measured gear is
not imposed), starting from the measured accumulator pressure at the cycle start (hybrid). Not
charge-sustaining: the net change in stored energy is corrected afterwards, for test and model alike
(:mod:`hhvalid.validate.energy`).

Calibrated vehicle files (``reports/<campaign>/calibrated-vehicle.toml``) mark each fitted parameter
in ``vehicle.sources`` with a value starting ``"calibrated"``; :func:`cycle_vehicle` re-applies those
after the variant preset, so a calibrated value is never overwritten by the preset it was fitted on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from hhvalid.contracts import Configuration, CycleData, PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.model.simulate import simulate
from hhvalid.model.variants import apply_variant
from hhvalid.pipeline import on_the_dyno
from hhvalid.vehicle import Vehicle

#: the pressure at the cycle start is the median over this first stretch (sensor noise) [s]
START_PRESSURE_WINDOW_S = 1.0
#: centred moving-average window applied to the roller speed before it drives the model [s]
SPEED_SMOOTHING_S = 1.0
CALIBRATED_TAG = "calibrated"
#: parameter sections that exist only with the DDPM engaged (hybrid cycles)
HYDRAULIC_SECTIONS = ("ddpm", "accumulator", "controller")


def campaign_vehicle(prep: PreparedCampaign, vehicle: Vehicle | None = None) -> Vehicle:
    """The vehicle to validate: ``prep.vehicle``, or ``vehicle`` with the campaign's dyno applied.

    A user-given vehicle file keeps its own parameters, but the road load and test mass of the
    campaign are those of the dyno (manifest), and the logger load is zero because the measured fuel
    is logger-corrected.
    """
    return prep.vehicle if vehicle is None else on_the_dyno(vehicle, prep.manifest)


def calibrated_overrides(vehicle: Vehicle) -> dict[str, Any]:
    """Dotted parameters that a calibration fixed in this vehicle (their ``sources`` say so)."""
    return {k: vehicle.get(k) for k, v in vehicle.vehicle.sources.items()
            if isinstance(v, str) and v.startswith(CALIBRATED_TAG) and "." in k}


def cycle_vehicle(prep: PreparedCampaign, configuration: Configuration, variant: str = "hybrid-improved",
                  vehicle: Vehicle | None = None) -> Vehicle:
    """The model vehicle for a cycle: the ``baseline`` preset for baseline cycles, ``variant`` for hybrid.

    Calibrated parameters of ``vehicle`` (see module docstring) are applied after the preset.
    """

    base = campaign_vehicle(prep, vehicle)
    name = "baseline" if configuration == "baseline" else variant
    if configuration == "hybrid" and variant == "baseline":
        raise HhvalidError("the baseline variant has no hybrid system to validate hybrid cycles with",
                           field="variant", hint="choose hybrid-initial, hybrid-improved, ...")
    out = apply_variant(base, name)
    cal = calibrated_overrides(base)
    if configuration == "baseline":
        # hydraulic parameters mean nothing with the DDPM disengaged; keep the rest
        cal = {k: v for k, v in cal.items() if k.split(".")[0] not in HYDRAULIC_SECTIONS}
    return out.with_overrides(cal) if cal else out


def measured_speed(cycle: CycleData) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, speed_m_per_s) of the roller: gaps bridged linearly, smoothed, negatives clipped.

    The roller speed is smoothed with a centred (zero-phase) moving average over SPEED_SMOOTHING_S:
    a backward model differentiates speed into acceleration, and sensor noise would make it hunt
    gears and burn fuel the truck did not (on a clean rig cycle at 50 Hz: 63 model downshifts against
    the AMT's 39 unsmoothed, 40 smoothed; fuel 2 % high). A centred average keeps the distance.
    """
    frame = cycle.frame
    if "vehicle_speed_m_per_s" not in frame.columns:
        raise HhvalidError("the roller speed is needed to simulate the cycle", field="vehicle_speed_m_per_s",
                           hint=f"map vehicle_speed_m_per_s in the manifest (cycle {cycle.key})")
    v = frame["vehicle_speed_m_per_s"].astype(float)
    if v.isna().mean() > 0.05:
        raise HhvalidError(f"{v.isna().mean():.0%} of the roller speed is missing in cycle {cycle.key}",
                           field="vehicle_speed_m_per_s", hint="check the logger file or exclude the cycle")
    v = v.interpolate(limit_direction="both")
    t = frame.index.to_numpy(dtype=float)
    raster = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n = max(1, int(round(SPEED_SMOOTHING_S / raster)) | 1)  # odd, so the window is centred
    if n > 1:
        v = v.rolling(n, center=True, min_periods=1).mean()
    return t - t[0], np.clip(v.to_numpy(), 0.0, None)


def start_pressure_pa(cycle: CycleData) -> float | None:
    """Median HP pressure over the first START_PRESSURE_WINDOW_S of the cycle [Pa] (None if not logged)."""
    frame = cycle.frame
    if "hp_pressure_pa" not in frame.columns:
        return None
    t = frame.index.to_numpy(dtype=float)
    p = frame["hp_pressure_pa"].to_numpy(dtype=float)[t <= t[0] + START_PRESSURE_WINDOW_S]
    p = p[np.isfinite(p)]
    return float(np.median(p)) if p.size else None


def simulate_cycle(vehicle: Vehicle, cycle: CycleData, *, raster_s: float | None = None) -> Any:
    """Simulate ``cycle`` on its measured speed with ``vehicle`` (from :func:`cycle_vehicle`).

    Parameters
    ----------
    vehicle : the model vehicle (dyno coefficients applied).
    cycle : a measured cycle.
    raster_s : simulate on this step instead of the cycle's own raster [s] (the measured speed is
        interpolated linearly); used by the step-halving estimate of the numerical uncertainty.

    Returns
    -------
    The model's ``SimResult`` (``summary``, a :class:`~hhvalid.model.simulate.SimSummary`; ``series``,
    a frame indexed by cycle time [s]).
    """

    t, v = measured_speed(cycle)
    if raster_s is not None:
        tt = np.arange(0.0, t[-1] + 1e-9, raster_s)
        v = np.interp(tt, t, v)
        t = tt
    p0 = None
    if cycle.configuration == "hybrid" and vehicle.ddpm.enabled:
        p0 = start_pressure_pa(cycle)
        if p0 is None:
            raise HhvalidError(f"hybrid cycle {cycle.key} has no HP pressure for the initial state",
                               field="hp_pressure_pa", hint="map hp_pressure_pa in the manifest")
    return simulate(vehicle, t, v, initial_pressure_pa=p0)


def cumulative_fuel_kg(frame: pd.DataFrame, rule: str = "trapezoid") -> np.ndarray:
    """∫ fuel_rate dt [kg] over the frame's time index.

    ``rule="trapezoid"`` for measured (sampled) rates; ``"left"`` for the model's series, whose rows
    are interval values stamped at the interval start (hhvalid.model.simulate), so the last value is
    the model's total.
    """
    t = frame.index.to_numpy(dtype=float)
    q = np.nan_to_num(frame["fuel_rate_kg_per_s"].to_numpy(dtype=float))
    out = np.zeros_like(t)
    inc = q[:-1] * np.diff(t) if rule == "left" else 0.5 * (q[1:] + q[:-1]) * np.diff(t)
    out[1:] = np.cumsum(inc)
    return out
