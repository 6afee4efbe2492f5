"""Charge-sustaining predictive runs: start and end at the same stored energy (docs/design.md §4).

The initial pressure is iterated by the secant method (a few runs) on
f(p0) = E_end(p0) − E_start(p0), with E the stored energy of :func:`accumulator.stored_energy_j`.
Where that fails (no root inside [p_min, p_max], or no convergence), the run whose |f| is smallest is
kept and its fuel corrected by the equivalent fuel of the stored-energy change,
Δm = −ΔE / (η_path · e · H_l), with e the engine's Willans (marginal) slope and η_path the DDPM and
driveline efficiency at which stored energy replaces engine work; the method is reported.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hhvalid.model import accumulator
from hhvalid.model.simulate import ChargeSustaining, SimResult, fuel_economy, simulate
from hhvalid.vehicle import Vehicle

MAX_RUNS = 8
# stored energy replaces engine work through the DDPM (~0.93) and the PTO (~0.97): assumed path efficiency
PATH_EFFICIENCY = 0.9


def _imbalance(res: SimResult) -> float:
    s = res.summary
    return float(s.stored_energy_end_j - s.stored_energy_start_j)


def simulate_charge_sustaining(vehicle: Vehicle, time_s, speed_m_per_s, grade_rad=None,
                               tolerance_j: float | None = None, *, with_series: bool = True) -> SimResult:
    """:func:`simulate` with the initial pressure chosen so the stored energy ends where it started.

    ``summary.charge_sustaining`` (:class:`ChargeSustaining`): method ("secant", "equivalent_fuel" or "not_hybrid"), runs,
    converged, initial_pressure_pa, delta_stored_energy_j, fuel_correction_kg.
    """
    if not vehicle.ddpm.enabled:
        res = simulate(vehicle, time_s, speed_m_per_s, grade_rad, with_series=with_series)
        cs = ChargeSustaining(method="not_hybrid", runs=1, converged=True, initial_pressure_pa=None,
                              delta_stored_energy_j=0.0, fuel_correction_kg=0.0)
        return dataclasses.replace(res, summary=dataclasses.replace(res.summary, charge_sustaining=cs))
    lo, hi = accumulator.pressure_limits_pa(vehicle)

    def run(p0: float) -> tuple[float, SimResult, float]:
        r = simulate(vehicle, time_s, speed_m_per_s, grade_rad, initial_pressure_pa=p0, with_series=False)
        return p0, r, _imbalance(r)

    def tol(r: SimResult) -> float:
        return tolerance_j if tolerance_j is not None else 2e-3 * max(r.summary.acc_delivered_j, 1e5)

    tried = [run(lo + 0.35 * (hi - lo)), run(lo + 0.65 * (hi - lo))]
    converged = any(abs(f) <= tol(r) for _, r, f in tried)
    while not converged and len(tried) < MAX_RUNS:
        (x0, _, f0), (x1, _, f1) = tried[-2], tried[-1]
        if f1 == f0:
            break
        x2 = float(np.clip(x1 - f1 * (x1 - x0) / (f1 - f0), lo, hi))
        if x2 == x1:
            break
        tried.append(run(x2))
        converged = abs(tried[-1][2]) <= tol(tried[-1][1])
    p0, best, delta = min(tried, key=lambda item: abs(item[2]))
    runs = len(tried)
    if converged:
        corr, method = 0.0, "secant"
    else:
        e = vehicle.engine
        corr = -delta / (PATH_EFFICIENCY * e.willans_slope * e.lhv_j_per_kg)
        method = "equivalent_fuel"
    final = best
    if with_series:
        final = simulate(vehicle, time_s, speed_m_per_s, grade_rad, initial_pressure_pa=p0, with_series=True)
        runs += 1
    s = final.summary
    if corr:
        fuel_kg = s.fuel_kg + corr
        fuel_l, km_per_l = fuel_economy(vehicle, fuel_kg, s.distance_m)
        s = dataclasses.replace(s, fuel_kg_uncorrected=s.fuel_kg, fuel_kg=fuel_kg, fuel_l=fuel_l, km_per_l=km_per_l)
    cs = ChargeSustaining(method=method, runs=runs, converged=converged, initial_pressure_pa=float(p0),
                          delta_stored_energy_j=float(delta), fuel_correction_kg=float(corr))
    return dataclasses.replace(final, summary=dataclasses.replace(s, charge_sustaining=cs))
