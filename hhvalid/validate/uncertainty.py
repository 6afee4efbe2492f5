"""Uncertainty algebra of the validation (ASME V&V 20-2009, GUM JCGM 100).

Comparison error ``E = S − D``; validation uncertainty ``u_val = √(u_num² + u_input² + u_D²)`` (the
three taken as independent). The model error lies in ``E ± k·u_val``; with k = 2 (≈ 95 %) the error is
*resolved* by the data when ``|E| > 2 u_val``, otherwise it cannot be told from zero with these data.

Measured fuel D of a cycle (dispensed, logger-corrected), standard uncertainty ``u_D``:

* dispensing: the fuel fit's residual standard error (scatter of dispensed fuel about the CAN
  integral, which contains the dispensing noise) when the fit has ≥ 3 degrees of freedom, else the
  manifest's ``uncertainty.dispensed_g``;
* scale resolution r: two readings (before/after), each uniform ±r/2 → variance 2·r²/12 (GUM 4.3.7);
* the logger share: 10 % of it (the alternator efficiency, 55 % typical, is known to about ±5 points,
  docs/physics.md §0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

from hhvalid import units as u
from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.stats.comparison import relative_change_pct

LOGGER_SHARE_REL_U = 0.10


def fuel_measurement_u_kg(prep: PreparedCampaign, cycle: CycleData) -> float:
    """Standard uncertainty of a cycle's measured fuel D [kg] (module docstring)."""
    unc = prep.manifest.uncertainty
    fit = prep.fuel_fit
    if fit is not None and fit.dof >= 3 and np.isfinite(fit.residual_se_kg):
        u_disp = float(fit.residual_se_kg)
    else:
        u_disp = unc.dispensed_g * u.G
    res = unc.scale_resolution_g * u.G
    u_log = fuel_measurement_shared_u_kg(cycle)
    return math.sqrt(u_disp**2 + 2.0 * res**2 / 12.0 + u_log**2)


def fuel_measurement_shared_u_kg(cycle: CycleData) -> float:
    """The part of a cycle's u_D [kg] every cycle shares: the logger share's (one alternator efficiency
    for the campaign). Dispensing scatter and scale resolution are drawn afresh at each weighing, so a
    statistic over several cycles' balances already holds them in its spread."""
    return LOGGER_SHARE_REL_U * float(cycle.logger_fuel_kg or 0.0)


def km_per_l(distance_m: float | np.ndarray, fuel_kg: float | np.ndarray,
             density_kg_per_m3: float) -> float | np.ndarray:
    """Fuel economy [km/l] from distance [m] and fuel mass [kg] at ``density_kg_per_m3``."""
    litres = np.asarray(fuel_kg, float) / density_kg_per_m3 / u.LITRE
    km = u.from_si(distance_m, "km", u.LENGTH)
    out = km / litres
    return float(out) if np.ndim(out) == 0 else out


def fe_u_from_fuel_u(fe: float, fuel_kg: float, u_fuel_kg: float) -> float:
    """u(FE) from u(fuel): FE ∝ 1/m, so u_FE/FE = u_m/m (distance from the roller: negligible)."""
    return abs(fe) * u_fuel_kg / fuel_kg


def mean_and_u(values: Sequence[float], u_each: Sequence[float]) -> tuple[float, float]:
    """Mean of per-cycle values and its standard uncertainty from independent per-cycle u."""
    v = np.asarray(values, float)
    uu = np.asarray(u_each, float)
    return float(v.mean()), float(np.sqrt(np.sum(uu**2)) / v.size)


def cov_pct(values: Sequence[float]) -> float:
    """Coefficient of variation [%] (sample std / mean); NaN for fewer than two values."""
    v = np.asarray(values, float)
    if v.size < 2:
        return float("nan")
    return float(100.0 * v.std(ddof=1) / v.mean())


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Student-t interval of the mean of repeated values (NaN with fewer than two)."""
    v = np.asarray(values, float)
    if v.size < 2:
        return float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return float(v.mean() - half), float(v.mean() + half)


def improvement_pct(fe_hybrid: float, fe_baseline: float) -> float:
    """Fuel economy improvement of the hybrid over the baseline [%]."""
    return float(relative_change_pct(fe_hybrid, fe_baseline))


def improvement_u_pct(fe_h: float, u_h: float, fe_b: float, u_b: float) -> float:
    """u of the improvement [percentage points]: GUM first-order propagation of FE_h/FE_b."""
    ratio = fe_h / fe_b
    return 100.0 * ratio * math.sqrt((u_h / fe_h) ** 2 + (u_b / fe_b) ** 2)
