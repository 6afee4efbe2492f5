"""The engine map read at idle: the fuel at a load, its inverse and the bounds of its linear reading.

The model reads the map linearly in torque between its nodes (:mod:`hhvalid.model.engine`). A real engine
between two nodes is not linear; the classic bounds of linear interpolation, with |f″| taken from the
second divided differences at the bracketing nodes, size what that reading can miss: the level,
½·(T − T_a)·(T_b − T)·max|f″| (:func:`map_interpolation_w`), and the chord's slope, M·h/2 against the
derivative anywhere in a segment of length h (:func:`map_slope_rel_bound`). Both are zero on a map whose
neighbouring segments are collinear and largest near a kink (the fuel-cut corner).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import optimize

from hhvalid.model.engine import EngineMap, fuel_rate_scalar

#: ``fuel(ω [rad/s], torque [N·m]) → kg/s``
FuelMap = Callable[[float, float], float]
#: a settled idle point: (its vehicle, idle speed [rad/s], stated load [W], the logger's share of it [W])
Point = tuple[Any, float, float, float]
#: map torque step [N·m] for the local marginal fuel where the map cannot be inverted (fuel cut below)
DTORQUE_NM = 20.0


def map_fuel(vehicle: Any) -> FuelMap:
    """The vehicle's engine map as ``fuel(ω [rad/s], torque [N·m]) → kg/s`` (fuel cut on motoring)."""
    em = EngineMap.for_vehicle(vehicle)
    sg, tg, fg, mot = em.speed_grid_rad_per_s, em.torque_grid_nm, em.fuel_grid_kg_per_s, em.motoring_torque_nm
    return lambda w, t: float(fuel_rate_scalar(w, t, sg, tg, fg, mot))


def slope_kg_per_j(fm: FuelMap, w_idle: float, load_w: float) -> float:
    """The map's local marginal fuel per watt [kg/J] at ``load_w`` and this speed (a ``DTORQUE_NM`` step)."""
    t0 = load_w / w_idle
    return (fm(w_idle, t0 + DTORQUE_NM) - fm(w_idle, t0)) / (DTORQUE_NM * w_idle)


def inverse_load_w(fuel_map: FuelMap, speed_rad_per_s: float, fuel_rate_kg_per_s: float, stated_load_w: float
                   ) -> float:
    """The load [W] above ``stated_load_w`` at which the map gives ``fuel_rate_kg_per_s`` at this speed: the
    map's inverse (it rises in torque above fuel cut); where the rate lies below what the map can give
    above fuel cut, the local marginal at the stated load extrapolates. NaN without a rising map."""
    w, q = float(speed_rad_per_s), float(fuel_rate_kg_per_s)
    if not (np.isfinite(q) and np.isfinite(w) and w > 0):
        return float("nan")
    t0 = stated_load_w / w
    f0 = fuel_map(w, t0)
    slope = slope_kg_per_j(fuel_map, w, stated_load_w)
    if not slope > 0:
        return float("nan")
    lo = -0.5 * DTORQUE_NM
    while fuel_map(w, t0 + lo) >= q and lo > -4 * DTORQUE_NM:
        lo *= 2.0
    hi = DTORQUE_NM
    while fuel_map(w, t0 + hi) <= q and hi < 64 * DTORQUE_NM:
        hi *= 2.0
    f_lo, f_hi = fuel_map(w, t0 + lo), fuel_map(w, t0 + hi)
    if not (0.0 < f_lo < q < f_hi):  # in or across the fuel-cut step the map has no inverse
        return float((q - f0) / slope)
    dt = optimize.brentq(lambda x: fuel_map(w, t0 + x) - q, lo, hi, xtol=1e-6)
    return float(dt * w)


def second_differences(fuel_map: FuelMap, tg: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.array([fuel_map(w, float(x)) for x in tg])
    s = np.diff(f) / np.diff(tg)
    f2 = np.full(tg.size, 0.0)
    f2[1:-1] = np.abs(np.diff(s)) / (0.5 * (tg[2:] - tg[:-2]))
    return s, f2


def map_interpolation_w(fuel_map: FuelMap, torque_grid_nm: np.ndarray, speed_rad_per_s: float,
                        torque_nm: float) -> float:
    """Half-width [W] of the map's linear reading between the torque nodes that bracket ``torque_nm``:
    ½·(T − T_a)·(T_b − T)·max|f″| with f″ the second divided differences at T_a and T_b, over the map's
    marginal fuel per watt on that segment (module docstring). 0 at a node or without neighbours."""
    tg = np.asarray(torque_grid_nm, float)
    j = int(np.searchsorted(tg, torque_nm, side="right"))
    if j < 2 or j > tg.size - 2:
        return 0.0
    s, f2 = second_differences(fuel_map, tg[j - 2:j + 2], speed_rad_per_s)
    if not s[1] > 0:
        return 0.0
    bound_kg_per_s = 0.5 * (torque_nm - tg[j - 1]) * (tg[j] - torque_nm) * float(max(f2[1], f2[2]))
    return float(bound_kg_per_s / (s[1] / speed_rad_per_s))


def map_slope_rel_bound(fuel_map: FuelMap, torque_grid_nm: np.ndarray, speed_rad_per_s: float,
                        torque_a_nm: float, torque_b_nm: float) -> float:
    """Relative half-width of the map's chord slope on every segment touched by [T_a, T_b]: M·h/(2·s) with M
    the larger second divided difference at the segment's nodes (module docstring); inf on a flat segment."""
    tg = np.asarray(torque_grid_nm, float)
    s, f2 = second_differences(fuel_map, tg, speed_rad_per_s)
    lo, hi = sorted((torque_a_nm, torque_b_nm))
    j0 = int(np.clip(np.searchsorted(tg, lo, side="right") - 1, 0, tg.size - 2))
    j1 = int(np.clip(np.searchsorted(tg, hi, side="left") - 1, j0, tg.size - 2))
    out = 0.0
    for j in range(j0, j1 + 1):
        if not s[j] > 0:
            return float("inf")
        out = max(out, float(max(f2[j], f2[j + 1]) * (tg[j + 1] - tg[j]) / (2.0 * s[j])))
    return out


def marginal_u_rel(points: Sequence[Point], extra_w: float, marginal_u_rel_willans: float) -> float:
    """The marginal fuel's relative standard uncertainty at the idle ``points`` (vehicle, idle speed, stated
    load, ...): the Willans slope's ``marginal_u_rel_willans`` ⊕ the chord's bound over the loads read
    (stated to stated + extra), rectangular."""
    r = 0.0
    for veh, w_idle, load, _log in points:
        em = EngineMap.for_vehicle(veh)
        top = load + (extra_w if np.isfinite(extra_w) else 0.0)
        r = max(r, map_slope_rel_bound(map_fuel(veh), em.torque_grid_nm, w_idle, load / w_idle, top / w_idle))
    return float(np.hypot(marginal_u_rel_willans, r / np.sqrt(3.0)))


def map_level_u_w(points: Sequence[Point], extra_w: float) -> float:
    """Standard uncertainty [W] of the map's level at the settled idle points (fuel-cut route): the largest
    rectangular half-width of :func:`~hhvalid.discover.idle_map.map_interpolation_w` at the stated load and at the load the fuel
    shows, /√3."""
    out = 0.0
    for veh, w_idle, load, _log in points:
        em, fm = EngineMap.for_vehicle(veh), map_fuel(veh)
        loads = (load, load + extra_w) if np.isfinite(extra_w) else (load,)
        out = max(out, max(map_interpolation_w(fm, em.torque_grid_nm, w_idle, p / w_idle) for p in loads) / np.sqrt(3.0))
    return out
