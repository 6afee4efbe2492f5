"""Idle load identified from settled standstill fuel, apart from the closed-loop model.

At a settled standstill with the engine on and the DDPM idle, the engine carries only its idle loads
(auxiliaries, the logger through the alternator, any unknown extra). The engine map states the fuel
for the stated loads at the *logged* idle speed; what the calibrated fuel rate shows above it, divided
by the map's marginal fuel per watt at that point, is the extra load:

    ΔP = (ṁ_logged − ṁ_map(ω, P_stated/ω)) / (∂ṁ_map/∂P)

Only samples ≥ ``SETTLE_S`` after the vehicle stopped count (the CAN fuel rate lags the engine by its
reporting delay and hold). Each standstill window gives one mean; the interval is the Student t over
windows (a window's samples are one correlated run, so windows are the clusters) combined in
quadrature with the terms that every window shares: the CAN fuel rate's zero (the campaign's
two-parameter fuel fit, :func:`can_zero_u_kg_per_s`; unknown → no result), the CAN rate's resolution
(one J1939 bit, rectangular) and the map's marginal efficiency (±4 %, the Willans slope's rectangular
0.40–0.46 range, docs/physics.md §4.1).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid import units
from hhvalid.drivesignals import STANDSTILL_M_PER_S
from hhvalid.model.engine import EngineMap, fuel_rate_scalar

#: [s] guard after each stop (and before each start): the CAN fuel rate's delay and 100 ms hold
SETTLE_S = 1.0
#: a window needs this much settled time [s] to give a mean: longer than the CAN fuel rate's own
#: smoothing (~1 s on the J1939 LFE1 broadcast), so one window's mean is more than one update
MIN_WINDOW_S = 2.0
#: the DDPM idles below this displacement fraction / |torque| (the discovery traces' motoring threshold)
PM_IDLE_FRACTION = 0.05
PM_IDLE_TORQUE_NM = 10.0
#: engine on above this share of the stated idle speed (as the discovery traces' ``engine_on``)
ENGINE_ON_SHARE = 0.5
#: map torque step [N·m] for the marginal fuel per watt (the map is linear in torque between nodes)
DTORQUE_NM = 20.0
#: u(e)/e of the map's marginal efficiency: 0.03/√3/0.43 ≈ 4 % (docs/physics.md §4.1)
MARGINAL_U_REL = 0.04
#: J1939 LFE1 engine fuel rate (SPN 183) resolution: 0.05 L/h per bit (SAE J1939-71). A near-constant idle
#: rate is quantised once, so its rounding is one systematic error per campaign, rectangular over a bit:
#: u = q/√12
CAN_RESOLUTION_L_PER_H = 0.05

FuelMap = Callable[[float, float], float]


@dataclass(frozen=True)
class IdleWindow:
    """One settled standstill: its key, settled length [s], mean engine speed and extra load [W]."""

    key: str
    duration_s: float
    engine_speed_rad_per_s: float
    extra_power_w: float


@dataclass(frozen=True)
class IdleId:
    """The extra idle load [W] (above the stated one) with its 95 % interval and how it was built."""

    extra_power_w: float
    ci_w: tuple[float, float]
    windows: list[IdleWindow] = field(default_factory=list)
    u_can_zero_w: float = 0.0
    note: str = ""

    @property
    def usable(self) -> bool:
        return bool(np.isfinite(self.extra_power_w) and np.all(np.isfinite(self.ci_w)))

    def to_json(self) -> dict[str, Any]:
        return {"extra_power_w": self.extra_power_w, "ci_w": list(self.ci_w), "n_windows": len(self.windows),
                "settled_s": float(sum(w.duration_s for w in self.windows)),
                "u_can_zero_w": self.u_can_zero_w, "note": self.note,
                "method": "settled standstill fuel − engine map at the logged idle speed, / marginal fuel "
                          "per watt; Student t over standstill windows ⊕ CAN zero ⊕ marginal efficiency"}


def settled_standstill(time_s: np.ndarray, speed_m_per_s: np.ndarray, engine_speed_rad_per_s: np.ndarray,
                       idle_speed_rad_per_s: float, pm_idle: np.ndarray | None = None,
                       settle_s: float = SETTLE_S) -> np.ndarray:
    """Samples standing, engine on, DDPM idle and ≥ ``settle_s`` from any other sample (bool mask)."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    w = np.asarray(engine_speed_rad_per_s, float)
    ok = np.isfinite(v) & (v < STANDSTILL_M_PER_S) & np.isfinite(w) & (w > ENGINE_ON_SHARE * idle_speed_rad_per_s)
    if pm_idle is not None:
        ok &= np.asarray(pm_idle, bool)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    guard = int(round(settle_s / dt))
    if guard > 0:
        ok = ndimage.binary_erosion(ok, np.ones(2 * guard + 1, bool), border_value=0)
    return np.asarray(ok, bool)


def pm_is_idle(pm_torque_nm: Any = None, pm_displacement_fraction: Any = None) -> np.ndarray | None:
    """DDPM idle from the logged torque, else the displacement fraction; None without either."""
    if pm_torque_nm is not None:
        x = np.asarray(pm_torque_nm, float)
        return np.isfinite(x) & (np.abs(x) < PM_IDLE_TORQUE_NM)
    if pm_displacement_fraction is not None:
        x = np.asarray(pm_displacement_fraction, float)
        return np.isfinite(x) & (np.abs(x) < PM_IDLE_FRACTION)
    return None


def extra_power_w(fuel_rate_kg_per_s: np.ndarray, engine_speed_rad_per_s: np.ndarray, stated_load_w: float,
                  fuel_map: FuelMap) -> np.ndarray:
    """Per sample: the load [W] above ``stated_load_w`` that the logged fuel shows through the map."""
    q = np.asarray(fuel_rate_kg_per_s, float)
    w = np.asarray(engine_speed_rad_per_s, float)
    out = np.full(q.size, np.nan)
    for i in np.flatnonzero(np.isfinite(q) & np.isfinite(w) & (w > 0)):
        t0 = stated_load_w / w[i]
        f0 = fuel_map(float(w[i]), float(t0))
        slope_kg_per_j = (fuel_map(float(w[i]), float(t0 + DTORQUE_NM)) - f0) / (DTORQUE_NM * w[i])
        if slope_kg_per_j > 0:
            out[i] = (q[i] - f0) / slope_kg_per_j
    return out


def windows_of(key: str, time_s: np.ndarray, mask: np.ndarray, extra_w: np.ndarray,
               engine_speed_rad_per_s: np.ndarray, min_window_s: float = MIN_WINDOW_S) -> list[IdleWindow]:
    """One :class:`IdleWindow` per contiguous run of ``mask`` at least ``min_window_s`` long."""
    t = np.asarray(time_s, float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    lab, n = ndimage.label(np.asarray(mask, bool) & np.isfinite(extra_w))
    out = []
    for i in range(1, n + 1):
        idx = np.flatnonzero(lab == i)
        if idx.size * dt < min_window_s:
            continue
        out.append(IdleWindow(f"{key}@{t[idx[0]]:.1f}s", float(idx.size * dt),
                              float(np.mean(engine_speed_rad_per_s[idx])), float(np.mean(extra_w[idx]))))
    return out


def combine(windows: Sequence[IdleWindow], u_can_zero_w: float = 0.0, level: float = 0.95,
            u_resolution_w: float = 0.0) -> IdleId:
    """Mean over windows (weighted by settled time) with its interval (module docstring); the shared
    terms (CAN zero, CAN resolution, marginal efficiency) in quadrature with the between-window t."""
    if len(windows) < 2:
        return IdleId(float("nan"), (float("nan"), float("nan")), list(windows), u_can_zero_w,
                      f"{len(windows)} settled standstill window(s): need ≥ 2")
    x = np.array([w.extra_power_w for w in windows])
    wt = np.array([w.duration_s for w in windows])
    mean = float(np.sum(wt * x) / np.sum(wt))
    # cluster-robust variance of a weighted mean with windows as clusters (small-sample t quantile)
    n = x.size
    var = float(n / (n - 1) * np.sum((wt * (x - mean)) ** 2) / np.sum(wt) ** 2)
    q = float(stats.norm.ppf(0.5 + level / 2))
    half_t = float(stats.t.ppf(0.5 + level / 2, n - 1)) * np.sqrt(var)
    u_shared = float(np.sqrt(u_can_zero_w**2 + u_resolution_w**2 + (MARGINAL_U_REL * mean) ** 2))
    half = float(np.hypot(half_t, q * u_shared))
    return IdleId(mean, (mean - half, mean + half), list(windows), u_can_zero_w,
                  f"{n} settled standstill windows")


def can_zero_u_kg_per_s(fuel_fit: Any) -> float:
    """Standard uncertainty of the CAN fuel rate's zero [kg/s] from the campaign's two-parameter fit.

    Over a cycle the fuel fit absorbs the rate's offset (its b term), but a load read from the rate at
    one operating point carries it whole: its standard error when b is kept, else √(b̂² + se²) (the
    estimate that was set to zero counts too). NaN when the campaign cannot tell (no fit, or fewer than
    three cycles for the two-parameter fit): the zero is then unknown, not zero.
    """
    if fuel_fit is None:
        return float("nan")
    u = fuel_fit.b_free_se if fuel_fit.b_kept else float(np.hypot(fuel_fit.b_free_kg_per_s, fuel_fit.b_free_se))
    return float(u)


def map_fuel(vehicle: Any) -> FuelMap:
    """The vehicle's engine map as ``fuel(ω [rad/s], torque [N·m]) → kg/s`` (fuel cut on motoring)."""
    em = EngineMap.for_vehicle(vehicle)
    sg, tg, fg, mot = em.speed_grid_rad_per_s, em.torque_grid_nm, em.fuel_grid_kg_per_s, em.motoring_torque_nm
    return lambda w, t: float(fuel_rate_scalar(w, t, sg, tg, fg, mot))


def stated_idle_load_w(vehicle: Any, logger_power_w: float | None = None) -> float:
    """The engine's stated load at idle [W]: auxiliaries, the logger through alternator and belt (the
    cycle's measured logger power when known) and the stated idle extra (as the model's core)."""
    aux = vehicle.auxiliary
    p_log = aux.logger_power_w if logger_power_w is None else logger_power_w
    return float(aux.power_w + p_log / (aux.alternator_efficiency * aux.belt_efficiency)
                 + vehicle.engine.idle_extra_power_w)


def identify_idle(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], fuel_fit: Any = None,
                  density_kg_per_m3: float | None = None) -> IdleId:
    """The extra idle load over ``cycles`` (:class:`hhvalid.contracts.CycleData`) from their logs.

    ``vehicle_for(cycle)`` is the stated vehicle of a cycle (its map, idle speed and loads). Uses the
    calibrated ``fuel_rate_kg_per_s`` as logged (logger included; the logger's load is in the stated
    load) and the logged engine speed. With ``fuel_fit`` the CAN zero's uncertainty enters (an unknown
    zero makes the result not usable); with ``density_kg_per_m3`` the CAN rate's resolution does.
    """
    windows: list[IdleWindow] = []
    u_zero = 0.0 if fuel_fit is None else float("nan")
    u_res = 0.0
    gain = float(getattr(fuel_fit, "a", 1.0) or 1.0)
    for c in cycles:
        f = c.frame
        if "fuel_rate_kg_per_s" not in f or "engine_speed_rad_per_s" not in f or "vehicle_speed_m_per_s" not in f:
            continue
        veh = vehicle_for(c)
        t = f.index.to_numpy(float)
        w = f["engine_speed_rad_per_s"].to_numpy(float)
        pm = pm_is_idle(f["pm_torque_nm"].to_numpy(float) if "pm_torque_nm" in f else None,
                        f["pm_displacement_fraction"].to_numpy(float) if "pm_displacement_fraction" in f else None)
        mask = settled_standstill(t, f["vehicle_speed_m_per_s"].to_numpy(float), w,
                                  float(veh.engine.idle_speed_rad_per_s), pm)
        if not mask.any():
            continue
        fm = map_fuel(veh)
        load = stated_idle_load_w(veh, getattr(c, "logger_power_w", None))
        extra = np.full(t.size, np.nan)
        extra[mask] = extra_power_w(f["fuel_rate_kg_per_s"].to_numpy(float)[mask], w[mask], load, fm)
        windows.extend(windows_of(c.key, t, mask, extra, w))
        w_idle = float(np.nanmedian(w[mask]))
        t0 = load / w_idle
        slope = (fm(w_idle, t0 + DTORQUE_NM) - fm(w_idle, t0)) / (DTORQUE_NM * w_idle)
        if slope > 0:
            if fuel_fit is not None:
                u = can_zero_u_kg_per_s(fuel_fit) / slope
                u_zero = u if not np.isfinite(u_zero) else max(u_zero, u)
            if density_kg_per_m3 is not None:
                q_kg_per_s = gain * density_kg_per_m3 * CAN_RESOLUTION_L_PER_H * units.L_PER_H
                u_res = max(u_res, q_kg_per_s / np.sqrt(12.0) / slope)
    if not np.isfinite(u_zero):
        return IdleId(float("nan"), (float("nan"), float("nan")), windows, float("nan"),
                      "the CAN fuel rate's zero is not known from this campaign's fuel fit (fewer than three "
                      "cycles for its two-parameter fit): a load read from the idle rate carries it whole")
    return combine(windows, u_zero, u_resolution_w=u_res)


#: the parameter this module identifies and how its interval is formed (findings.json ci_method)
PARAMETER = "engine.idle_extra_power_w"
CI_METHOD = ("settled standstill fuel − the engine map at the logged idle speed, / the map's marginal fuel per "
             "watt; Student t over standstill windows ⊕ CAN fuel-rate zero ⊕ CAN resolution ⊕ marginal "
             "efficiency (idle_id)")


def identify_campaign(model: Any, cycles: Sequence[Any]) -> tuple[float, tuple[float, float], IdleId]:
    """(idle extra power [W], its 95 % interval, the identification) over a discovery model's ``cycles``:
    the stated idle extra plus what the logs show above it."""
    res = identify_idle(cycles, lambda c: model.vehicle_for(c, {}), model.prep.fuel_fit,
                        float(model.prep.manifest.fuel.density_kg_per_m3))
    stated = float(model.value(PARAMETER, {}))
    return stated + res.extra_power_w, (stated + res.ci_w[0], stated + res.ci_w[1]), res
