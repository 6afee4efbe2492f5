"""Idle load identified from settled standstill fuel, apart from the closed-loop model.

At a settled standstill with the engine on and the DDPM idle, the engine carries only its idle loads
(auxiliaries, the logger through the alternator, any unknown extra). The parameter is the load at
standstill only: the model's core adds it while the truck stands (model/steps/demand.py), not while it
rolls. The same engine at the same idle speed, declutched and governed while the truck rolls (the test
plan's dyno coast-down, a declutched roll to a stop), carries the stated loads without it. That settled
**rolling idle** is the reference: its fuel against the map at the logged speed and the stated rolling load,

    δ = ṁ_logged,roll − ṁ_map(ω_roll, P_roll/ω_roll),

holds the CAN rate's offset and the map's level error at idle, both of which are the same at standstill.
The extra load is the map's inverse at the logged standstill speed from the stated standstill load:

    ṁ_map(ω, (P_stated + ΔP)/ω) = ṁ_logged,stand − δ.

Only samples ≥ ``SETTLE_S`` from any change count (the CAN fuel rate lags the engine by its reporting
delay and hold). Each standstill window gives one ΔP; the interval is the Student t over windows (a
window's samples are one correlated run, so windows are the clusters) combined in quadrature with the
terms every window shares (docs/methods.md §3.3):

* the reference's own standard error (Student t over the rolling-idle windows, as a standard uncertainty);
* the CAN rate's resolution: the standstill and the rolling readings are each quantised once to one J1939
  bit. Their rounding errors are not independent (on a clean truck both are the same rate, rounded
  alike, until a small difference carries one across a bit boundary), but their difference is bounded by
  one bit whatever the correlation: rectangular over ±1 bit, u = bit/√3;
* the CAN rate's gain, through the estimate's sensitivity to it (the gain re-fitted to the dispensed fuel
  at the CAN zero ± its uncertainty, :mod:`hhvalid.discover.can_zero`);
* **the map's marginal fuel per watt.** The map is read linearly in torque between its nodes; a real
  engine between two nodes is not linear, and near the fuel-cut corner it bends most. Within a segment of
  length h the derivative of a function with |f″| ≤ M is within M·h/2 of the chord, so the chord's slope
  carries a relative rectangular bound M·h/(2·s) (:func:`hhvalid.discover.idle_map.map_slope_rel_bound`, f″ from the second divided
  differences at the bracketing nodes), in quadrature with the Willans slope's ±4 % (0.40–0.46,
  docs/physics.md §4.1). The level error of the map cancels against the reference at the same speed.

Without a settled rolling idle (fewer than two reference windows) the zero is read at overrun fuel cut
within the dispensed-fuel fit's likelihood (:func:`hhvalid.discover.can_zero.can_offset`) and the map's
level is taken as stated: that route adds the zero's uncertainty, the map's reading between its nodes
(:func:`hhvalid.discover.idle_map.map_interpolation_w`: ½·(T − T_a)·(T_b − T)·max|f″|, rectangular) and the logger's alternator load
(known U·I, its alternator efficiency to 10 %, docs/physics.md §0) instead of the reference's terms.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid import units
from hhvalid.allowance import discovery_allowance
from hhvalid.discover import can_zero as cz
from hhvalid.discover.can_zero import CAN_RESOLUTION_L_PER_H, SETTLE_S
from hhvalid.discover.idle_map import (
    FuelMap,
    inverse_load_w,
    map_fuel,
    map_level_u_w,
    marginal_u_rel,
    slope_kg_per_j,
)
from hhvalid.drivesignals import STANDSTILL_M_PER_S
from hhvalid.validate.coastdown import driveline_open, session_spans
from hhvalid.validate.uncertainty import LOGGER_SHARE_REL_U

__all__ = ["CAN_RESOLUTION_L_PER_H", "CI_METHOD", "PARAMETER", "SETTLE_S", "FuelMap", "IdleId", "IdleWindow",
           "combine", "identify_campaign", "identify_idle", "map_fuel", "rolling_idle", "settled_standstill",
           "stated_idle_load_w"]

#: a window needs this much settled time [s] to give a mean: longer than the CAN fuel rate's own
#: smoothing (~1 s on the J1939 LFE1 broadcast), so one window's mean is more than one update
MIN_WINDOW_S = 2.0
#: the DDPM idles below this displacement fraction / |torque| (the discovery traces' motoring threshold)
PM_IDLE_FRACTION = 0.05
PM_IDLE_TORQUE_NM = 10.0
#: engine on above this share of the stated idle speed (as the discovery traces' ``engine_on``)
ENGINE_ON_SHARE = 0.5
#: rolling idle: the engine within this share of the stated idle speed (governed, not pulled or revved)
IDLE_BAND_SHARE = 0.03
#: rolling idle: the truck faster than this [m/s], clearly moving (the fuel-cut rule's own threshold)
ROLLING_MIN_SPEED_M_PER_S = cz.CUT_MIN_SPEED_M_PER_S
#: u(e)/e of the map's marginal efficiency: 0.03/√3/0.43 ≈ 4 % (docs/physics.md §4.1)
MARGINAL_U_REL = 0.04

#: a run of samples to read: (key, frame, its stated vehicle, samples allowed, the cycle's logger power)
Source = tuple[str, Any, Any, np.ndarray | None, float | None]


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
    u_map_w: float = 0.0
    u_logger_w: float = 0.0
    can_offset_kg_per_s: float = 0.0
    zero_method: str = ""
    u_reference_w: float = 0.0
    u_resolution_w: float = 0.0
    marginal_u_rel: float = MARGINAL_U_REL
    n_reference_windows: int = 0
    method: str = ""

    @property
    def usable(self) -> bool:
        return bool(np.isfinite(self.extra_power_w) and np.all(np.isfinite(self.ci_w)))

    def to_json(self) -> dict[str, Any]:
        return {"extra_power_w": self.extra_power_w, "ci_w": list(self.ci_w), "n_windows": len(self.windows),
                "settled_s": float(sum(w.duration_s for w in self.windows)),
                "u_can_zero_w": self.u_can_zero_w, "u_map_w": self.u_map_w, "u_logger_w": self.u_logger_w,
                "u_reference_w": self.u_reference_w, "u_resolution_w": self.u_resolution_w,
                "marginal_u_rel": self.marginal_u_rel, "n_reference_windows": self.n_reference_windows,
                "can_offset_kg_per_s": self.can_offset_kg_per_s, "zero_method": self.zero_method,
                "note": self.note, "method": self.method or CI_METHOD}


def _settled(ok: np.ndarray, time_s: np.ndarray, settle_s: float) -> np.ndarray:
    dt = float(np.median(np.diff(time_s))) if time_s.size > 1 else 1.0
    guard = int(round(settle_s / dt))
    if guard > 0:
        ok = ndimage.binary_erosion(ok, np.ones(2 * guard + 1, bool), border_value=0)
    return np.asarray(ok, bool)


def settled_standstill(time_s: np.ndarray, speed_m_per_s: np.ndarray, engine_speed_rad_per_s: np.ndarray,
                       idle_speed_rad_per_s: float, pm_idle: np.ndarray | None = None,
                       settle_s: float = SETTLE_S) -> np.ndarray:
    """Samples standing, engine on, DDPM idle and ≥ ``settle_s`` from any other sample (bool mask)."""
    v = np.asarray(speed_m_per_s, float)
    w = np.asarray(engine_speed_rad_per_s, float)
    ok = np.isfinite(v) & (v < STANDSTILL_M_PER_S) & np.isfinite(w) & (w > ENGINE_ON_SHARE * idle_speed_rad_per_s)
    if pm_idle is not None:
        ok &= np.asarray(pm_idle, bool)
    return _settled(ok, np.asarray(time_s, float), settle_s)


def rolling_idle(time_s: np.ndarray, speed_m_per_s: np.ndarray, engine_speed_rad_per_s: np.ndarray,
                 idle_speed_rad_per_s: float, open_: np.ndarray, pm_idle: np.ndarray | None = None,
                 settle_s: float = SETTLE_S) -> np.ndarray:
    """Samples of settled rolling idle (bool mask): the truck moving, the driveline open by its logged
    state, the engine governed at idle (within ``IDLE_BAND_SHARE``), the DDPM idle, ≥ ``settle_s`` from
    any other sample."""
    v = np.asarray(speed_m_per_s, float)
    w = np.asarray(engine_speed_rad_per_s, float)
    ok = (np.isfinite(v) & (v > ROLLING_MIN_SPEED_M_PER_S) & np.isfinite(w)
          & (np.abs(w / idle_speed_rad_per_s - 1.0) < IDLE_BAND_SHARE) & np.asarray(open_, bool))
    if pm_idle is not None:
        ok &= np.asarray(pm_idle, bool)
    return _settled(ok, np.asarray(time_s, float), settle_s)


def pm_is_idle(pm_torque_nm: Any = None, pm_displacement_fraction: Any = None) -> np.ndarray | None:
    """DDPM idle from the logged torque, else the displacement fraction; None without either."""
    if pm_torque_nm is not None:
        x = np.asarray(pm_torque_nm, float)
        return np.isfinite(x) & (np.abs(x) < PM_IDLE_TORQUE_NM)
    if pm_displacement_fraction is not None:
        x = np.asarray(pm_displacement_fraction, float)
        return np.isfinite(x) & (np.abs(x) < PM_IDLE_FRACTION)
    return None


def _runs(time_s: np.ndarray, mask: np.ndarray, min_window_s: float = MIN_WINDOW_S) -> list[np.ndarray]:
    dt = float(np.median(np.diff(time_s))) if time_s.size > 1 else 1.0
    lab, n = ndimage.label(np.asarray(mask, bool))
    idx = (np.flatnonzero(lab == i) for i in range(1, n + 1))
    return [i for i in idx if i.size * dt >= min_window_s]


def combine(windows: Sequence[IdleWindow], u_can_zero_w: float = 0.0, level: float = 0.95,
            u_resolution_w: float = 0.0, u_map_w: float = 0.0, u_logger_w: float = 0.0,
            u_reference_w: float = 0.0, marginal_u_rel: float = MARGINAL_U_REL) -> IdleId:
    """Mean over windows (weighted by settled time) with its interval (module docstring); the shared
    standard uncertainties in quadrature with the between-window t."""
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
    u_shared = float(np.sqrt(u_can_zero_w**2 + u_resolution_w**2 + u_map_w**2 + u_logger_w**2 + u_reference_w**2
                             + (marginal_u_rel * mean) ** 2))
    half = float(np.hypot(half_t, q * u_shared))
    return IdleId(mean, (mean - half, mean + half), list(windows), u_can_zero_w, f"{n} settled standstill windows",
                  u_map_w=u_map_w, u_logger_w=u_logger_w, u_reference_w=u_reference_w,
                  u_resolution_w=u_resolution_w, marginal_u_rel=marginal_u_rel)


def logger_load_w(vehicle: Any, logger_power_w: float | None = None) -> float:
    """The logger's load on the engine [W]: its electrical power (the cycle's measured one when known)
    through alternator and belt."""
    aux = vehicle.auxiliary
    p_log = aux.logger_power_w if logger_power_w is None else logger_power_w
    return float(p_log / (aux.alternator_efficiency * aux.belt_efficiency))


def stated_idle_load_w(vehicle: Any, logger_power_w: float | None = None, standing: bool = True) -> float:
    """The engine's stated load at idle [W]: auxiliaries, the logger through alternator and belt (the
    cycle's measured logger power when known) and, standing, the stated idle extra (as the model's core)."""
    return float(vehicle.auxiliary.power_w + logger_load_w(vehicle, logger_power_w)
                 + (vehicle.engine.idle_extra_power_w if standing else 0.0))


def _sources(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], spans: Sequence[Any] = ()) -> list[Source]:
    """The cycles, then the sessions' samples outside them (``spans``, the dyno coast-down) with the logger
    power of their session's first cycle."""
    out: list[Source] = [(c.key, c.frame, vehicle_for(c), None, getattr(c, "logger_power_w", None)) for c in cycles]
    log = {getattr(c, "session_id", None): getattr(c, "logger_power_w", None) for c in reversed(list(cycles))}
    out += [(sp.key, sp.frame, sp.vehicle, np.asarray(sp.outside, bool), log.get(sp.key)) for sp in spans]
    return out


def _pm_idle(f: Any) -> np.ndarray | None:
    return pm_is_idle(f["pm_torque_nm"].to_numpy(float) if "pm_torque_nm" in f else None,
                      f["pm_displacement_fraction"].to_numpy(float) if "pm_displacement_fraction" in f else None)


def reference(sources: Sequence[Source], rate_of: Callable[[Any], np.ndarray | None]
              ) -> tuple[float, float, int]:
    """δ [kg/s] of the settled rolling idle (module docstring): its duration-weighted mean over windows,
    its standard uncertainty (cluster-robust, Student t over windows carried into a standard one) and the
    number of windows; NaN with fewer than two."""
    vals, wts = [], []
    for _key, f, veh, keep, p_log in sources:
        rate = rate_of(f)
        need = ("engine_speed_rad_per_s", "vehicle_speed_m_per_s")
        if rate is None or any(k not in f for k in need):
            continue
        open_ = driveline_open(f, veh)
        if open_ is None:
            continue
        t = f.index.to_numpy(float)
        w = f["engine_speed_rad_per_s"].to_numpy(float)
        idle = float(veh.engine.idle_speed_rad_per_s)
        mask = rolling_idle(t, f["vehicle_speed_m_per_s"].to_numpy(float), w, idle, open_, _pm_idle(f))
        mask &= np.isfinite(rate) & (keep if keep is not None else True)
        fm, load = map_fuel(veh), stated_idle_load_w(veh, p_log, standing=False)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        for idx in _runs(t, mask):
            wm = float(np.mean(w[idx]))
            vals.append(float(np.mean(rate[idx])) - fm(wm, load / wm))
            wts.append(idx.size * dt)
    n = len(vals)
    if n < 2:
        return float("nan"), float("nan"), n
    x, wt = np.array(vals), np.array(wts)
    mean = float(np.sum(wt * x) / np.sum(wt))
    se = float(np.sqrt(n / (n - 1) * np.sum((wt * (x - mean)) ** 2) / np.sum(wt) ** 2))
    return mean, se * float(stats.t.ppf(0.975, n - 1) / stats.norm.ppf(0.975)), n


def standstill_windows(sources: Sequence[Source], rate_of: Callable[[Any], np.ndarray | None], delta: float = 0.0
                       ) -> tuple[list[IdleWindow], list[tuple[Any, float, float, float]]]:
    """Settled standstill windows of the cycles among ``sources`` (those with no ``keep``), their rate
    less ``delta`` read through the map; and per source with any: (its vehicle, median idle speed, stated
    standstill load, the logger's share of it)."""
    windows: list[IdleWindow] = []
    points: list[tuple[Any, float, float, float]] = []
    for key, f, veh, keep, p_log in sources:
        rate = rate_of(f)
        if keep is not None or rate is None or "engine_speed_rad_per_s" not in f or "vehicle_speed_m_per_s" not in f:
            continue
        t = f.index.to_numpy(float)
        w = f["engine_speed_rad_per_s"].to_numpy(float)
        mask = settled_standstill(t, f["vehicle_speed_m_per_s"].to_numpy(float), w,
                                  float(veh.engine.idle_speed_rad_per_s), _pm_idle(f)) & np.isfinite(rate)
        if not mask.any():
            continue
        load, fm = stated_idle_load_w(veh, p_log), map_fuel(veh)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
        for idx in _runs(t, mask):
            wm = float(np.mean(w[idx]))
            windows.append(IdleWindow(f"{key}@{t[idx[0]]:.1f}s", float(idx.size * dt), wm,
                                      inverse_load_w(fm, wm, float(np.mean(rate[idx])) - delta, load)))
        points.append((veh, float(np.nanmedian(w[mask])), load, logger_load_w(veh, p_log)))
    return windows, points


def _mean_w(windows: Sequence[IdleWindow]) -> float:
    wt = np.array([w.duration_s for w in windows])
    return float(np.sum(wt * np.array([w.extra_power_w for w in windows])) / np.sum(wt)) if windows else float("nan")


def _u_resolution_w(points: Sequence[tuple[Any, float, float, float]], bit_kg_per_s: float, readings: int) -> float:
    """u [W] of the rate's rounding: one reading rectangular over ±½ bit (bit/√12); the difference of two
    bounded by ±1 bit (bit/√3, module docstring)."""
    half_bits = 0.5 if readings == 1 else 1.0
    out = 0.0
    for veh, w_idle, load, _log in points:
        slope = slope_kg_per_j(map_fuel(veh), w_idle, load)
        if slope > 0:
            out = max(out, half_bits * bit_kg_per_s / np.sqrt(3.0) / slope)
    return float(out)


def _logger_u_w(points: Sequence[tuple[Any, float, float, float]]) -> float:
    """The logger's load at the crank to 10 %, its alternator efficiency's (``LOGGER_SHARE_REL_U``)."""
    return max((LOGGER_SHARE_REL_U * log for *_rest, log in points), default=0.0)


def _route(sources: Sequence[Source], rate_of: Callable[[Any], np.ndarray | None], bit_kg_per_s: float,
           use_reference: bool = True) -> tuple[IdleId, float]:
    """The estimate by the rolling-idle reference when there is one, else with the map's level as stated
    and the rate's zero as given (the caller's); returns it and its δ [kg/s] (NaN: no reference)."""
    delta, u_delta, n_ref = reference(sources, rate_of) if use_reference else (float("nan"), float("nan"), 0)
    if np.isfinite(delta):
        windows, points = standstill_windows(sources, rate_of, delta)
        mean = _mean_w(windows)
        slopes = [slope_kg_per_j(map_fuel(v), w, load) for v, w, load, _ in points]
        u_ref = u_delta / min(slopes) if slopes and min(slopes) > 0 else float("nan")
        res = combine(windows, u_reference_w=u_ref, u_resolution_w=_u_resolution_w(points, bit_kg_per_s, 2),
                      marginal_u_rel=marginal_u_rel(points, mean, MARGINAL_U_REL))
        return dataclasses.replace(res, n_reference_windows=n_ref, method=CI_METHOD), delta
    windows, points = standstill_windows(sources, rate_of)
    mean = _mean_w(windows)
    res = combine(windows, u_resolution_w=_u_resolution_w(points, bit_kg_per_s, 1), u_map_w=map_level_u_w(points, mean),
                  u_logger_w=_logger_u_w(points))
    return dataclasses.replace(res, method=CI_METHOD_FUEL_CUT), float("nan")


def identify_idle(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], fuel_fit: Any = None,
                  density_kg_per_m3: float | None = None, u_dispensed_kg: float | None = None,
                  spans: Sequence[Any] = (), reference: bool = True) -> IdleId:
    """The extra idle load over ``cycles`` (:class:`hhvalid.contracts.CycleData`) from their logs.

    ``vehicle_for(cycle)`` is the stated vehicle of a cycle (its map, idle speed and loads); the logger's
    load through the alternator is part of the stated load (the cycle's measured logger power).
    ``spans``: the sessions' samples outside the cycles (:class:`hhvalid.validate.coastdown.SessionSpan`),
    where the dyno coast-down gives the rolling-idle reference. With ``fuel_fit`` and
    ``density_kg_per_m3`` and the raw CAN rate logged, the rate is re-calibrated (its gain re-fitted at
    the zero read at fuel cut, :mod:`hhvalid.discover.can_zero`); without them the calibrated
    ``fuel_rate_kg_per_s`` is read as it is, which only a synthetic input can justify.
    ``u_dispensed_kg``: the stated per-cycle standard uncertainty of the dispensed fuel; ``reference``
    false: the fuel-cut route even where a rolling idle is logged (its own allowance's measurement).
    """
    sources = _sources(cycles, vehicle_for, spans)
    raw = (fuel_fit is not None and density_kg_per_m3 is not None and bool(cycles)
           and all("can_fuel_rate_m3_per_s" in c.frame for c in cycles))
    if fuel_fit is not None and not raw:
        return IdleId(float("nan"), (float("nan"), float("nan")), [], float("nan"),
                      "the CAN fuel rate is not logged raw: its zero cannot be read")
    if not raw:
        res, _ = _route(sources, lambda f: f["fuel_rate_kg_per_s"].to_numpy(float) if "fuel_rate_kg_per_s" in f
                        else None, 0.0, reference)
        return res
    rho = float(density_kg_per_m3)  # type: ignore[arg-type]
    q_bit = rho * CAN_RESOLUTION_L_PER_H * units.L_PER_H
    reading, cut_s = cz.cut_reading(cycles, vehicle_for, rho)
    zero = cz.can_offset(fuel_fit, reading, q_bit, u_dispensed_kg)
    if not zero.known:
        return IdleId(float("nan"), (float("nan"), float("nan")), [], float("nan"),
                      f"the CAN fuel rate's zero is not known from this campaign: {zero.method}")

    def at(offset: float) -> tuple[IdleId, float, float]:
        gain = cz.gain_without_offset(fuel_fit, offset)

        def rate(f: Any) -> np.ndarray | None:
            if "can_fuel_rate_m3_per_s" not in f:
                return None
            return gain * (rho * f["can_fuel_rate_m3_per_s"].to_numpy(float) - offset)
        res, delta = _route(sources, rate, gain * q_bit, reference)
        return res, delta, gain

    res, delta, gain = at(zero.mean_kg_per_s)
    # the zero's uncertainty through the estimate's own sensitivity to it (gain re-fitted at each zero);
    # with the rolling-idle reference the offset itself cancels and only the gain's change is left
    hi_w = at(zero.mean_kg_per_s + zero.sd_kg_per_s)[0].extra_power_w
    lo_w = at(zero.mean_kg_per_s - zero.sd_kg_per_s)[0].extra_power_w
    u_zero = 0.5 * abs(hi_w - lo_w) if np.isfinite(hi_w) and np.isfinite(lo_w) else float("nan")
    out = combine(res.windows, u_zero, u_resolution_w=res.u_resolution_w, u_map_w=res.u_map_w,
                  u_logger_w=res.u_logger_w, u_reference_w=res.u_reference_w, marginal_u_rel=res.marginal_u_rel)
    ref = (f"rolling-idle reference δ = {delta:.3g} kg/s over {res.n_reference_windows} windows; "
           if np.isfinite(delta) else "no settled rolling idle: the map's level as stated; ")
    return dataclasses.replace(out, can_offset_kg_per_s=zero.mean_kg_per_s, n_reference_windows=res.n_reference_windows,
                               method=res.method, zero_method=f"{ref}{zero.method}; {cut_s:.0f} s of settled fuel "
                               f"cut; gain {gain:.4f}")


#: the parameter this module identifies and how its interval is formed (findings.json ci_method)
PARAMETER = "engine.idle_extra_power_w"
CI_METHOD = ("settled standstill fuel against settled rolling idle (the dyno coast-down: same engine speed, "
             "the stated loads without the standstill extra), the difference through the engine map's inverse at "
             "the logged idle speed; Student t over standstill windows ⊕ the reference's t ⊕ two CAN readings' "
             "resolution ⊕ CAN gain ⊕ the map's marginal fuel (Willans slope, chord bound between nodes) (idle_id)")
#: the fuel-cut route: its own model-form allowance under ``<parameter>@fuel_cut`` in the allowance file
#: (the spelling of hhvalid.discover.acceptance.route_key), measured by model_form on clean campaigns
FUEL_CUT_ROUTE = "fuel_cut"
#: [W] until measured under its own key: this route's largest clean |estimate − stated| over the 14 clean
#: campaigns (seeds 0–6, both plants; bench/bench_model_form.py --part discovery), when it was the only route
#: (hhvalid/data/model_form_allowance.toml at commit 84a3979)
FUEL_CUT_ALLOWANCE_FALLBACK_W = 296.43057090688694
CI_METHOD_FUEL_CUT = ("settled standstill fuel (CAN rate with its zero read at fuel cut, gain re-fitted to the "
                      "dispensed fuel) − the engine map at the logged idle speed, / the map's marginal fuel per "
                      "watt; Student t over standstill windows ⊕ CAN zero ⊕ CAN resolution ⊕ marginal efficiency "
                      "⊕ the map's reading between its nodes ⊕ the logger's alternator load (idle_id)")


def identify_campaign(model: Any, cycles: Sequence[Any], reference: bool = True
                      ) -> tuple[float, tuple[float, float], IdleId]:
    """(idle extra power [W], its 95 % interval, the identification) over a discovery model's ``cycles``
    and their sessions' samples outside every cycle: the stated idle extra plus what the logs show above it
    (``reference``: as :func:`identify_idle`)."""
    unc = model.prep.manifest.uncertainty
    # per cycle: the stated dispensing uncertainty and the scale's resolution (two weighings, rectangular)
    u_d_kg = float(np.hypot(unc.dispensed_g, unc.scale_resolution_g * np.sqrt(2.0 / 12.0))) * units.G

    def vehicle_for(c: Any) -> Any:
        return model.vehicle_for(c, {})
    spans = session_spans(model.prep, cycles, vehicle_for, getattr(model, "ignored_sessions", {}))
    res = identify_idle(cycles, vehicle_for, model.prep.fuel_fit, float(model.prep.manifest.fuel.density_kg_per_m3),
                        u_d_kg, spans=spans, reference=reference)
    stated = float(model.value(PARAMETER, {}))
    return stated + res.extra_power_w, (stated + res.ci_w[0], stated + res.ci_w[1]), res


def fuel_cut_allowance_w() -> tuple[float, str]:
    """The fuel-cut route's own model-form allowance [W] and its source (the file's measured key, else
    :data:`FUEL_CUT_ALLOWANCE_FALLBACK_W`): its clean deviations are the map's level and the CAN zero, which
    the rolling-idle route cancels, so the general allowance (measured on that route) does not hold for it."""
    f = discovery_allowance()
    key = f"{PARAMETER}@{FUEL_CUT_ROUTE}"
    if key in f:
        return f[key], f"hhvalid/data/model_form_allowance.toml [discovery.parameters] ({FUEL_CUT_ROUTE})"
    return FUEL_CUT_ALLOWANCE_FALLBACK_W, "the route's clean campaigns of both rig plants (idle_id)"
