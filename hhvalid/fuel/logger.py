"""The datalogger's share of the fuel: its electrical power through alternator, belt and engine.

``ṁ_logger = P_logger / (η_alternator · η_belt · e_Willans · LHV)`` (physics.md §4.5: the *marginal*
engine efficiency, because the logger is a small extra load on a running engine). ``P_logger`` is the
mean logged supply voltage × current where both are logged, else the manifest's nominal power.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: engine speed above which the engine (and so the alternator) is taken to be running [rad/s] (~290 rpm,
#: below any idle speed and above cranking noise)
ENGINE_RUNNING_RAD_PER_S = 30.0


def mean_logged_power_w(frame: pd.DataFrame, flags: pd.DataFrame | None = None) -> float | None:
    """Mean U·I [W] over the samples where both are finite and unflagged; None when not logged."""
    if "logger_voltage_v" not in frame or "logger_current_a" not in frame:
        return None
    p = frame["logger_voltage_v"].to_numpy(float) * frame["logger_current_a"].to_numpy(float)
    ok = np.isfinite(p)
    if flags is not None and len(flags.columns):
        bad = [c for c in flags.columns if c.split(":")[0] in ("logger_voltage_v", "logger_current_a")]
        if bad:
            ok &= ~flags[bad].any(axis=1).to_numpy()
    if ok.sum() < 10:
        return None
    return float(p[ok].mean())


def engine_running_s(frame: pd.DataFrame, raster_s: float) -> float:
    """Time with the engine running [s]; the whole span when engine speed is not logged."""
    span = float(frame.index[-1] - frame.index[0]) if len(frame) > 1 else 0.0
    if "engine_speed_rad_per_s" not in frame:
        return span
    w = frame["engine_speed_rad_per_s"].to_numpy(float)
    if not np.isfinite(w).any():
        return span
    return float(np.count_nonzero(np.nan_to_num(w) > ENGINE_RUNNING_RAD_PER_S) * raster_s)


def logger_fuel_kg(power_w: float, running_s: float, *, alternator_efficiency: float, belt_efficiency: float,
                   willans_slope: float, lhv_j_per_kg: float) -> float:
    """Fuel the logger costs over ``running_s`` seconds of engine running [kg]."""
    return power_w * running_s / (alternator_efficiency * belt_efficiency * willans_slope * lhv_j_per_kg)
