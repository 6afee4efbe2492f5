"""CAN fuel rate calibrated against dispensed fuel, one point per cycle.

Model (no intercept): ``dispensed_kg = a · ∫ρ·q_CAN dt + b · T_cycle``. ``a`` absorbs the ECU's gain error
(and density), ``b`` [kg/s] a constant offset while the engine runs. Cycle totals are close to independent
samples (1 Hz samples are not, docs/methods.md §3.3), so ordinary least squares on the totals is appropriate.
``b`` is kept only when a t-test rejects b = 0 at 5 % (needs n ≥ 3); otherwise the through-origin
one-parameter fit is used. The test and its p-value are recorded in :attr:`FuelFit.b_test`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hhvalid.contracts import FuelFit

ALPHA = 0.05


def fit_fuel(points: pd.DataFrame, *, alpha: float = ALPHA) -> FuelFit | None:
    """Fit ``points`` (columns key, can_integral_kg, duration_s, dispensed_kg); None without points."""
    import statsmodels.api as sm

    pts = points.dropna(subset=["can_integral_kg", "duration_s", "dispensed_kg"]).reset_index(drop=True)
    n = len(pts)
    if n == 0:
        return None
    y = pts["dispensed_kg"].to_numpy(float)
    x_i = pts["can_integral_kg"].to_numpy(float)
    x_t = pts["duration_s"].to_numpy(float)
    nan2 = (float("nan"), float("nan"))
    b_kept, b, b_se, b_ci, test = False, 0.0, float("nan"), nan2, "n < 3: b not estimable, fixed at 0"
    b_free = b_free_se = float("nan")
    if n >= 3:
        full = sm.OLS(y, np.column_stack([x_i, x_t])).fit()
        b_free, b_free_se = float(full.params[1]), float(full.bse[1])
        p = float(full.pvalues[1])
        test = f"t-test of b = 0 in the two-parameter OLS fit: t = {full.tvalues[1]:.2f}, p = {p:.3g}, dof = {int(full.df_resid)}"
        if np.isfinite(p) and p < alpha:
            b_kept = True
    if b_kept:
        res = full
        a, b = float(res.params[0]), float(res.params[1])
        a_se, b_se = float(res.bse[0]), float(res.bse[1])
        ci = res.conf_int(alpha)
        a_ci, b_ci = (float(ci[0, 0]), float(ci[0, 1])), (float(ci[1, 0]), float(ci[1, 1]))
        fitted = res.fittedvalues
        dof = int(res.df_resid)
    elif n >= 2:
        res = sm.OLS(y, x_i[:, None]).fit()
        a, a_se = float(res.params[0]), float(res.bse[0])
        ci = res.conf_int(alpha)
        a_ci = (float(ci[0, 0]), float(ci[0, 1]))
        fitted = res.fittedvalues
        dof = int(res.df_resid)
        if n < 3:
            test = "n = 2: b not estimable, fixed at 0"
        else:
            test += f" → b not kept (p ≥ {alpha:g})"
    else:
        a, a_se, a_ci = float(y[0] / x_i[0]), float("nan"), nan2
        fitted = a * x_i
        dof = 0
    resid = y - np.asarray(fitted)
    rse = float(np.sqrt(np.sum(resid**2) / dof)) if dof > 0 else float("nan")
    out = pts.copy()
    out["fitted_kg"] = np.asarray(fitted)
    out["residual_kg"] = resid
    return FuelFit(a=a, a_se=a_se, b_kg_per_s=b, b_se=b_se, b_kept=b_kept, b_test=test, n=n, dof=dof,
                   residual_se_kg=rse, points=out, a_ci=a_ci, b_ci=b_ci, b_free_kg_per_s=b_free,
                   b_free_se=b_free_se)


def calibrated_rate_kg_per_s(can_fuel_rate_m3_per_s: np.ndarray, fit: FuelFit, density_kg_per_m3: float
                             ) -> np.ndarray:
    """Instantaneous fuel [kg/s] = a · ρ · q_CAN + b (b = 0 unless kept)."""
    return fit.a * density_kg_per_m3 * np.asarray(can_fuel_rate_m3_per_s, float) + fit.b_kg_per_s


def integral(t_s: np.ndarray, x: np.ndarray) -> float:
    """Trapezoidal integral over finite samples (flagged gaps are bridged linearly, and flagged)."""
    ok = np.isfinite(x)
    if ok.sum() < 2:
        return float("nan")
    return float(np.trapezoid(np.interp(t_s, t_s[ok], x[ok]), t_s))
