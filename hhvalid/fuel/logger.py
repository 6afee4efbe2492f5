"""The datalogger's share of the fuel: its electrical power through alternator, belt and engine.

The logger is a small extra torque ``T_log = P_logger / (η_alternator · η_belt · ω)`` on a running engine, so
it costs the engine's *marginal* fuel (docs/physics.md §4.5). Where the engine's speed and torque are logged
and its fuel map is known, that is the map's own ``ṁ(ω, T) − ṁ(ω, T − T_log)`` at each fuelled sample;
elsewhere the Willans line's ``P_logger / (η_alternator · η_belt · e_Willans · LHV)``. Nothing in an overrun
fuel cut. ``P_logger`` is the mean logged supply voltage × current where both are logged, else the
manifest's nominal power.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from hhvalid import units as u

#: an engine's fuel map: (engine speed [rad/s], engine torque [N·m]) → fuel rate [kg/s], over arrays
FuelMap = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: engine speed above which the engine (and so the alternator) is taken to be running [rad/s] (~290 rpm,
#: below any idle speed and above cranking noise)
ENGINE_RUNNING_RAD_PER_S = 30.0
#: CAN fuel rate below which the engine is in overrun fuel cut-off [m³/s] (0.2 l/h; idle is ≈ 1 l/h):
#: the alternator load is then carried by the vehicle's kinetic energy and costs no fuel
FUEL_CUT_M3_PER_S = 0.2 * u.LITRE / u.S_PER_H  # 0.2 l/h (written so, not 0.2 * L_PER_H, to keep the bits)
#: fewest samples the CAN fuel rate must show in a cut before the ECU's torque level in a cut is read from
#: them (2 s at the 10 Hz raster)
MIN_CUT_SAMPLES = 20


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


def fuelled_mask(frame: pd.DataFrame, *, motoring_curve: tuple[np.ndarray, np.ndarray] | None = None,
                 torque_resolution_nm: float = 0.0) -> np.ndarray | None:
    """Samples in which the engine runs *fuelled*: engine speed above cranking and not in overrun fuel
    cut-off, as the CAN fuel rate and the engine torque show it where they are logged (a sample either
    calls cut is cut; one neither knows counts as fuelled). None when none of them is logged.

    The torque marks a cut where it is at the level the ECU reports in a cut, within one bit of its CAN
    resolution ``torque_resolution_nm``: the engine's motoring curve ``motoring_curve`` (engine speed
    [rad/s], motoring torque [N·m], < 0) plus :func:`reported_cut_offset_nm`. EEC1 comes every 10–50 ms
    unfiltered, so it shows the short cuts of shifts and tip-outs in which the ECU's filtered fuel rate
    (LFE1, 100 ms) does not fall below FUEL_CUT_M3_PER_S. Where the fuel rate confirms too few cuts to read
    that level, the stated curve is the level; a torque that never reaches it (an ECU reporting 0 % in a
    cut, with no cut confirmed) then marks nothing and the fuel rate decides."""
    on = np.ones(len(frame), dtype=bool)
    known = False
    if "engine_speed_rad_per_s" in frame and np.isfinite(frame["engine_speed_rad_per_s"].to_numpy(float)).any():
        w = frame["engine_speed_rad_per_s"].to_numpy(float)
        on &= ~(np.nan_to_num(w, nan=np.inf) <= ENGINE_RUNNING_RAD_PER_S)
        known = True
    if "can_fuel_rate_m3_per_s" in frame and np.isfinite(frame["can_fuel_rate_m3_per_s"].to_numpy(float)).any():
        q = frame["can_fuel_rate_m3_per_s"].to_numpy(float)
        on &= ~(np.nan_to_num(q, nan=np.inf) <= FUEL_CUT_M3_PER_S)   # unknown samples count as fuelled
        known = True
    if motoring_curve is not None and "engine_torque_nm" in frame and "engine_speed_rad_per_s" in frame \
            and np.isfinite(frame["engine_torque_nm"].to_numpy(float)).any():
        tq = np.nan_to_num(frame["engine_torque_nm"].to_numpy(float), nan=np.inf)
        t_mot = np.interp(np.nan_to_num(frame["engine_speed_rad_per_s"].to_numpy(float)), *motoring_curve)
        on &= ~(tq <= t_mot + reported_cut_offset_nm(frame, t_mot) + torque_resolution_nm)
        known = True
    return on if known else None


def reported_cut_offset_nm(frame: pd.DataFrame, motoring_nm: np.ndarray) -> float:
    """Where the ECU's torque sits in a fuel cut, against the stated motoring curve ``motoring_nm`` (at each
    sample's speed) [N·m]: the median of logged torque − motoring over the samples the CAN fuel rate shows
    in a cut, 0 with fewer than MIN_CUT_SAMPLES of them. An ECU's actual-torque estimate carries its own
    gain and offset (and some report 0 % in a cut), so a cut is read at the level the ECU reports in the
    cuts its fuel rate confirms; the median because the filtered rate stays low a little past a cut's end,
    when the torque has already risen."""
    if "can_fuel_rate_m3_per_s" not in frame:
        return 0.0
    q = frame["can_fuel_rate_m3_per_s"].to_numpy(float)
    w = frame["engine_speed_rad_per_s"].to_numpy(float)
    tq = frame["engine_torque_nm"].to_numpy(float)
    sure = np.isfinite(q) & np.isfinite(tq) & np.isfinite(w) & (np.nan_to_num(q, nan=np.inf) <= FUEL_CUT_M3_PER_S) \
        & (np.nan_to_num(w) > ENGINE_RUNNING_RAD_PER_S)
    if np.count_nonzero(sure) < MIN_CUT_SAMPLES:
        return 0.0
    return float(np.median(tq[sure] - motoring_nm[sure]))


def electrical_j_per_kg_fuel(*, alternator_efficiency: float, belt_efficiency: float, willans_slope: float,
                             lhv_j_per_kg: float) -> float:
    """Electrical energy the alternator delivers per kg of extra fuel [J/kg]: η_alt · η_belt · e · LHV."""
    return alternator_efficiency * belt_efficiency * willans_slope * lhv_j_per_kg


def logger_fuel_rate_kg_per_s(frame: pd.DataFrame, power_w: float, *, alternator_efficiency: float,
                              belt_efficiency: float, willans_slope: float, lhv_j_per_kg: float,
                              fuel_map: FuelMap | None = None,
                              motoring_curve: tuple[np.ndarray, np.ndarray] | None = None,
                              torque_resolution_nm: float = 0.0) -> np.ndarray:
    """The logger's share of the fuel rate at each sample [kg/s] (module docstring): 0 where the engine is
    not fuelled (:func:`fuelled_mask`); the map's marginal where ``fuel_map`` is given and the engine speed
    and torque are logged; the Willans slope's elsewhere."""
    n = len(frame)
    on = fuelled_mask(frame, motoring_curve=motoring_curve, torque_resolution_nm=torque_resolution_nm)
    on = np.ones(n, dtype=bool) if on is None else on
    mech_w = power_w / (alternator_efficiency * belt_efficiency)
    rate = np.full(n, power_w / electrical_j_per_kg_fuel(alternator_efficiency=alternator_efficiency,
                                                         belt_efficiency=belt_efficiency,
                                                         willans_slope=willans_slope, lhv_j_per_kg=lhv_j_per_kg))
    if fuel_map is not None and "engine_speed_rad_per_s" in frame and "engine_torque_nm" in frame:
        w = frame["engine_speed_rad_per_s"].to_numpy(float)
        tq = frame["engine_torque_nm"].to_numpy(float)
        ok = on & np.isfinite(w) & np.isfinite(tq) & (np.nan_to_num(w) > ENGINE_RUNNING_RAD_PER_S)
        if ok.any():
            w_ok, t_ok = w[ok], tq[ok]
            rate[ok] = np.maximum(fuel_map(w_ok, t_ok) - fuel_map(w_ok, t_ok - mech_w / w_ok), 0.0)
    return np.where(on, rate, 0.0)
