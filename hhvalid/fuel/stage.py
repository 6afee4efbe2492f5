"""The fuel stage: per-cycle points → fit → calibrated instantaneous fuel and logger-corrected measured fuel."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.contracts import CycleData, FuelFit, SessionData
from hhvalid.fuel.fit import calibrated_rate_kg_per_s, fit_fuel, integral
from hhvalid.fuel.logger import FuelMap, logger_fuel_rate_kg_per_s, mean_logged_power_w
from hhvalid.fuelsheet import FuelSheet


def _window(s: SessionData, t0: float, t1: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    sel = (s.frame.index >= t0 - 1e-9) & (s.frame.index <= t1 + 1e-9)
    return s.frame.loc[sel], s.flags.loc[sel]


def fuel_points(sessions: dict[str, SessionData], cycles: list[CycleData], sheet: FuelSheet,
                density_kg_per_m3: float) -> pd.DataFrame:
    """One row per cycle with a fuel-sheet entry: CAN integral over the sheet's interval, duration, dispensed."""
    rows = []
    for c in cycles:
        e = sheet.entries.get((c.session_id, c.index))
        if e is None or c.session_id not in sessions:
            continue
        fr, _ = _window(sessions[c.session_id], e.start_s, e.end_s)
        can = float("nan")
        if "can_fuel_rate_m3_per_s" in fr and len(fr) > 1:
            can = density_kg_per_m3 * integral(fr.index.to_numpy(), fr["can_fuel_rate_m3_per_s"].to_numpy())
        rows.append({"key": c.key, "session": c.session_id, "cycle": c.index, "configuration": c.configuration,
                     "usable": c.usable, "can_integral_kg": can, "duration_s": e.end_s - e.start_s,
                     "dispensed_kg": e.dispensed_kg})
    return pd.DataFrame(rows, columns=["key", "session", "cycle", "configuration", "usable", "can_integral_kg",
                                       "duration_s", "dispensed_kg"])


def apply_fuel(sessions: dict[str, SessionData], cycles: list[CycleData], sheet: FuelSheet, *, manifest: Any,
               willans_slope: float, fuel_map: FuelMap | None = None,
               motoring_curve: tuple[np.ndarray, np.ndarray] | None = None,
               torque_resolution_nm: float = 0.0) -> tuple[list[CycleData], FuelFit | None]:
    """Fit on the usable cycles, then fill every cycle's fuel fields (new objects; inputs untouched).

    ``fuel_map``, ``motoring_curve`` and ``torque_resolution_nm``: the engine's, for the logger's marginal
    fuel and the fuel cuts the logged torque shows (:func:`hhvalid.fuel.logger.logger_fuel_rate_kg_per_s`)."""
    rho = manifest.fuel.density_kg_per_m3
    pts = fuel_points(sessions, cycles, sheet, rho)
    fit = fit_fuel(pts[pts["usable"]].drop(columns=["usable"])) if len(pts) else None
    out = []
    for c in cycles:
        e = sheet.entries.get((c.session_id, c.index))
        frame = c.frame
        if fit is not None and "can_fuel_rate_m3_per_s" in frame:
            frame = frame.copy()
            frame["fuel_rate_kg_per_s"] = calibrated_rate_kg_per_s(frame["can_fuel_rate_m3_per_s"].to_numpy(), fit, rho)
        if e is None or c.session_id not in sessions:
            out.append(dataclasses.replace(c, frame=frame))
            continue
        s = sessions[c.session_id]
        fr, fl = _window(s, e.start_s, e.end_s)
        p = mean_logged_power_w(fr, fl)
        power = p if p is not None else manifest.logger.nominal_power_w
        rate = logger_fuel_rate_kg_per_s(fr, float(power), fuel_map=fuel_map, motoring_curve=motoring_curve,
                                         torque_resolution_nm=torque_resolution_nm, willans_slope=willans_slope,
                                         **logger_chain(manifest))
        lg = float(rate.sum() * s.raster_s)
        out.append(dataclasses.replace(c, frame=frame, dispensed_fuel_kg=e.dispensed_kg, logger_fuel_kg=lg,
                                       measured_fuel_kg=e.dispensed_kg - lg, logger_power_w=float(power)))
    return out, fit


def logger_chain(manifest: Any) -> dict[str, Any]:
    """The manifest's logger supply chain and fuel: what turns the logger's watts into fuel."""
    return {"alternator_efficiency": manifest.logger.alternator_efficiency,
            "belt_efficiency": manifest.logger.belt_efficiency, "lhv_j_per_kg": manifest.fuel.lhv_j_per_kg}


def session_logger_power_w(session: SessionData) -> float | None:
    """Mean logged logger power over a whole session [W] (for the measurement-chain report)."""
    return mean_logged_power_w(session.frame, session.flags)


def fuel_fit_summary(fit: FuelFit | None) -> dict[str, Any] | None:
    if fit is None:
        return None
    return {"a": fit.a, "a_se": fit.a_se, "a_ci": list(fit.a_ci), "b_kg_per_s": fit.b_kg_per_s, "b_se": fit.b_se,
            "b_ci": list(fit.b_ci), "b_kept": fit.b_kept, "b_test": fit.b_test, "n": fit.n, "dof": fit.dof,
            "residual_se_kg": fit.residual_se_kg,
            "residuals_kg": {str(k): float(r) for k, r in zip(fit.points["key"], fit.points["residual_kg"])},
            "max_abs_residual_kg": float(np.nanmax(np.abs(fit.points["residual_kg"]))) if fit.n else None}
