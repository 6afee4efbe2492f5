"""Idle load identified from settled standstill fuel, apart from the closed-loop model.

At a settled standstill with the engine on and the DDPM idle, the engine carries only its idle loads
(auxiliaries, the logger through the alternator, any unknown extra). The engine map states the fuel
for the stated loads at the *logged* idle speed; what the fuel rate shows above it, divided by the
map's marginal fuel per watt at that point, is the extra load:

    ΔP = (ṁ_logged − ṁ_map(ω, P_stated/ω)) / (∂ṁ_map/∂P)

Only samples ≥ ``SETTLE_S`` after the vehicle stopped count (the CAN fuel rate lags the engine by its
reporting delay and hold). Each standstill window gives one mean; the interval is the Student t over
windows (a window's samples are one correlated run, so windows are the clusters) combined in
quadrature with the terms that every window shares (docs/methods.md §3.3):

* **the CAN fuel rate's zero.** A load read from the rate at one operating point carries the rate's
  offset whole, and a campaign of a few equally long cycles cannot separate offset from gain in its
  dispensed fuel (the two-parameter fit's b is nearly collinear with a). The zero is read where the
  true rate is known to be zero instead: in settled overrun fuel cut (logged engine torque below zero,
  engine above idle, clutched and moving) the ECU reports its offset, to one J1939 bit, or 0 when the
  offset is negative (the rate is never sent below zero). That reading bounds the offset (both sides
  when a non-zero bit is read, above only when 0 is read); the dispensed-fuel fit's two-parameter
  likelihood (Student t on n − 2 dof around b̂) restricted to that bound gives the offset's centre and
  standard uncertainty
  (:func:`can_offset`). The fuel rate is then ``a′·(ρ·q_CAN − ρ·o)`` with the gain ``a′`` re-fitted to
  the dispensed fuel with the offset removed (a real ECU's fuel-rate error is mostly a gain), and the
  zero's uncertainty enters through the estimate's sensitivity to it. Without logged torque (no fuel
  cut can be told) the fit's own offset term is used as before: its standard error when b is kept, else
  √(b̂² + se²).
* the CAN rate's resolution (one J1939 bit, rectangular);
* the map's marginal efficiency (±4 %, the Willans slope's rectangular 0.40–0.46 range,
  docs/physics.md §4.1);
* the logger's load through the alternator: a known term (the logged U·I), its alternator efficiency
  to 10 % (validate's logger share, docs/physics.md §0);
* **the map's reading between its nodes.** The map is interpolated linearly in torque between its
  grid nodes; the fuel of a real engine between two nodes is not linear. The classic bound of linear
  interpolation, |f − L| ≤ ½·(T − T_a)·(T_b − T)·max|f″|, with f″ from the second divided differences at
  the bracketing nodes, is taken as a rectangular half-width (:func:`map_interpolation_w`). It is zero
  on a map whose neighbouring segments are collinear and largest near a kink (the fuel-cut corner).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, stats

from hhvalid import units
from hhvalid.drivesignals import STANDSTILL_M_PER_S
from hhvalid.model.engine import EngineMap, fuel_rate_scalar
from hhvalid.validate.uncertainty import LOGGER_SHARE_REL_U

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
#: fuel cut: engine above this share of idle (overrun, not the idle governor's own dips)
CUT_ENGINE_SHARE = 1.1
#: fuel cut: the truck moving faster than this [m/s] (the clutch closed on an overrunning driveline)
CUT_MIN_SPEED_M_PER_S = 1.0
#: fuel cut needs this much settled time [s] over the campaign to read the rate's zero (ten J1939 updates)
MIN_CUT_S = 1.0

FuelMap = Callable[[float, float], float]
#: one cycle's settled idle: (its vehicle, median idle speed [rad/s], stated load [W], logger's share [W])
Point = tuple[Any, float, float, float]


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

    @property
    def usable(self) -> bool:
        return bool(np.isfinite(self.extra_power_w) and np.all(np.isfinite(self.ci_w)))

    def to_json(self) -> dict[str, Any]:
        return {"extra_power_w": self.extra_power_w, "ci_w": list(self.ci_w), "n_windows": len(self.windows),
                "settled_s": float(sum(w.duration_s for w in self.windows)),
                "u_can_zero_w": self.u_can_zero_w, "u_map_w": self.u_map_w,
                "u_logger_w": self.u_logger_w,
                "can_offset_kg_per_s": self.can_offset_kg_per_s, "zero_method": self.zero_method,
                "note": self.note, "method": CI_METHOD}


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
            u_resolution_w: float = 0.0, u_map_w: float = 0.0, u_logger_w: float = 0.0) -> IdleId:
    """Mean over windows (weighted by settled time) with its interval (module docstring); the shared
    terms (CAN zero, CAN resolution, marginal efficiency, map reading, the logger's alternator load) in
    quadrature with the between-window t."""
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
    u_shared = float(np.sqrt(u_can_zero_w**2 + u_resolution_w**2 + u_map_w**2 + u_logger_w**2
                             + (MARGINAL_U_REL * mean) ** 2))
    half = float(np.hypot(half_t, q * u_shared))
    return IdleId(mean, (mean - half, mean + half), list(windows), u_can_zero_w,
                  f"{n} settled standstill windows", u_map_w=u_map_w, u_logger_w=u_logger_w)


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


def logger_load_w(vehicle: Any, logger_power_w: float | None = None) -> float:
    """The logger's load on the engine [W]: its electrical power (the cycle's measured one when known)
    through alternator and belt."""
    aux = vehicle.auxiliary
    p_log = aux.logger_power_w if logger_power_w is None else logger_power_w
    return float(p_log / (aux.alternator_efficiency * aux.belt_efficiency))


def stated_idle_load_w(vehicle: Any, logger_power_w: float | None = None) -> float:
    """The engine's stated load at idle [W]: auxiliaries, the logger through alternator and belt (the
    cycle's measured logger power when known) and the stated idle extra (as the model's core)."""
    return float(vehicle.auxiliary.power_w + logger_load_w(vehicle, logger_power_w)
                 + vehicle.engine.idle_extra_power_w)


def fuel_cut(time_s: np.ndarray, speed_m_per_s: np.ndarray, engine_speed_rad_per_s: np.ndarray,
             engine_torque_nm: np.ndarray, idle_speed_rad_per_s: float, settle_s: float = SETTLE_S) -> np.ndarray:
    """Samples of settled overrun fuel cut from the logs (bool mask): logged engine torque below zero
    (an ECU sends a negative actual torque only while it injects nothing), the engine above idle and the
    truck moving, ≥ ``settle_s`` from any other sample (the CAN rate's delay and hold)."""
    t = np.asarray(time_s, float)
    v = np.asarray(speed_m_per_s, float)
    w = np.asarray(engine_speed_rad_per_s, float)
    tq = np.asarray(engine_torque_nm, float)
    ok = (np.isfinite(v) & (v > CUT_MIN_SPEED_M_PER_S) & np.isfinite(w) & (w > CUT_ENGINE_SHARE * idle_speed_rad_per_s)
          & np.isfinite(tq) & (tq < 0.0))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    guard = int(round(settle_s / dt))
    if guard > 0:
        ok = ndimage.binary_erosion(ok, np.ones(2 * guard + 1, bool), border_value=0)
    return np.asarray(ok, bool)


@dataclass(frozen=True)
class CanZero:
    """The CAN fuel rate's offset on the density-scaled CAN rate [kg/s]: mean, standard deviation, how."""

    mean_kg_per_s: float
    sd_kg_per_s: float
    method: str

    @property
    def known(self) -> bool:
        return bool(np.isfinite(self.mean_kg_per_s) and np.isfinite(self.sd_kg_per_s))


def stated_offset_se(fuel_fit: Any, u_dispensed_kg: float) -> float:
    """Standard error of the two-parameter fit's b [kg/s] from the stated per-cycle uncertainty of the
    dispensed fuel (type B): u_D·√[(XᵀX)⁻¹]_bb with X = [CAN integral, duration]. With few cycles the
    residuals' own scatter (n − 2 dof) can understate it by chance."""
    pts = fuel_fit.points
    x = np.column_stack([pts["can_integral_kg"].to_numpy(float), pts["duration_s"].to_numpy(float)])
    if x.shape[0] < 2:
        return float("nan")
    try:
        inv = np.linalg.inv(x.T @ x)
    except np.linalg.LinAlgError:
        return float("nan")
    return float(u_dispensed_kg * np.sqrt(max(inv[1, 1], 0.0)))


def can_offset(fuel_fit: Any, cut_reading_kg_per_s: float | None, resolution_kg_per_s: float,
               u_dispensed_kg: float | None = None) -> CanZero:
    """The CAN rate's offset from the fuel-cut reading and the dispensed-fuel fit (module docstring).

    ``cut_reading_kg_per_s``: the density-scaled CAN rate read in settled fuel cut (None: no fuel cut
    logged). A reading of at least half a bit bounds the offset to that bit (± half a bit); a zero
    reading bounds it above by half a bit only. Inside the bound the fit's two-parameter likelihood
    (b̂, se; the rate's offset is −b/a) gives a truncated Student t; without that likelihood (fewer than
    three cycles) a read bit is taken as rectangular and a zero reading leaves the offset unknown.
    ``u_dispensed_kg``: the stated per-cycle standard uncertainty of the dispensed fuel; where it gives
    b a larger standard error than the residuals do (:func:`stated_offset_se`) that one is used, known
    (normal) rather than estimated on n − 2 dof.
    """
    half = 0.5 * resolution_kg_per_s
    a = float(getattr(fuel_fit, "a", 1.0) or 1.0) if fuel_fit is not None else 1.0
    b, se = ((float(fuel_fit.b_free_kg_per_s), float(fuel_fit.b_free_se)) if fuel_fit is not None
             else (float("nan"), float("nan")))
    have_fit = bool(np.isfinite(b) and np.isfinite(se) and se > 0)
    if cut_reading_kg_per_s is None or not np.isfinite(cut_reading_kg_per_s):
        if fuel_fit is None or not have_fit:
            return CanZero(float("nan"), float("nan"), "no fuel cut logged and no two-parameter fuel fit")
        # no zero reading: the fit's offset term as the fuel stage keeps it (b, or 0 when not kept)
        mean = -float(fuel_fit.b_kg_per_s) / a
        sd = (se if fuel_fit.b_kept else float(np.hypot(b, se))) / a
        return CanZero(mean, sd, "the fuel fit's offset term (no fuel cut logged)")
    z = float(cut_reading_kg_per_s)
    lo, hi = (z - half, z + half) if z >= half else (-np.inf, half)
    what = (f"fuel-cut reading {z:.3g} kg/s (one bit)" if z >= half else
            "fuel-cut reading 0 (offset ≤ half a bit)")
    if not have_fit:
        if not np.isfinite(lo):
            return CanZero(float("nan"), float("nan"), f"{what}; no two-parameter fuel fit for its lower side")
        return CanZero(z, resolution_kg_per_s / np.sqrt(12.0), f"{what}, rectangular")
    mu, sd = -b / a, se / a
    dof = max(int(fuel_fit.n) - 2, 1)
    se_b = stated_offset_se(fuel_fit, u_dispensed_kg) / a if u_dispensed_kg is not None else float("nan")
    if np.isfinite(se_b) and se_b > sd:  # the stated dispensing uncertainty is known, not estimated
        sd, dof = se_b, 10**6
    # the fit's t likelihood (its dof are few: n − 2) restricted to the bound; the centre is its median
    # and u its central 95 % interval over 2 × 1.96 (a t with 2 dof has no variance to take)
    d = stats.t(dof, loc=mu, scale=sd)
    f_lo, f_hi = float(d.cdf(lo)), float(d.cdf(hi))
    if not f_hi - f_lo > 1e-9:  # the fit's offset lies far outside the read bit: the reading decides
        if not np.isfinite(lo):
            return CanZero(float("nan"), float("nan"), f"{what}; the fuel fit's offset contradicts it")
        return CanZero(z, resolution_kg_per_s / np.sqrt(12.0), f"{what}, rectangular (fit outside the bit)")
    q = [float(d.ppf(f_lo + p * (f_hi - f_lo))) for p in (0.025, 0.5, 0.975)]
    return CanZero(q[1], (q[2] - q[0]) / (2 * 1.96),
                   f"{what} ∩ the dispensed-fuel fit's offset t_{dof}(−b̂/a, se/a): median, 95 % range / 3.92")


def gain_without_offset(fuel_fit: Any, offset_kg_per_s: float) -> float:
    """The CAN rate's gain re-fitted to the dispensed fuel once ``offset_kg_per_s`` is removed: the ratio
    Σ dispensed / Σ (CAN integral − offset × duration) over the fit's cycles (a through-origin fit on
    cycle totals of near-equal size)."""
    pts = fuel_fit.points
    den = float(np.sum(pts["can_integral_kg"].to_numpy(float) - offset_kg_per_s * pts["duration_s"].to_numpy(float)))
    return float(np.sum(pts["dispensed_kg"].to_numpy(float)) / den) if den > 0 else float("nan")


def map_interpolation_w(fuel_map: FuelMap, torque_grid_nm: np.ndarray, speed_rad_per_s: float,
                        torque_nm: float) -> float:
    """Half-width [W] of the map's linear reading between the torque nodes that bracket ``torque_nm``:
    ½·(T − T_a)·(T_b − T)·max|f″| with f″ the second divided differences at T_a and T_b, over the map's
    marginal fuel per watt on that segment (module docstring). 0 at a node or without neighbours."""
    tg = np.asarray(torque_grid_nm, float)
    j = int(np.searchsorted(tg, torque_nm, side="right"))
    if j < 2 or j > tg.size - 2:
        return 0.0
    t = tg[j - 2:j + 2]  # T_{a−1}, T_a, T_b, T_{b+1}
    f = np.array([fuel_map(speed_rad_per_s, float(x)) for x in t])
    s = np.diff(f) / np.diff(t)
    if not s[1] > 0:
        return 0.0
    f2 = np.abs(np.diff(s)) / (0.5 * (t[2:] - t[:-2]))
    bound_kg_per_s = 0.5 * (torque_nm - t[1]) * (t[2] - torque_nm) * float(np.max(f2))
    return float(bound_kg_per_s / (s[1] / speed_rad_per_s))


def _cut_reading(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], density_kg_per_m3: float
                 ) -> tuple[float | None, float]:
    """The density-scaled CAN rate in settled fuel cut over ``cycles`` [kg/s] (median; None when less
    than ``MIN_CUT_S`` is logged) and the settled fuel-cut time [s]."""
    vals, total = [], 0.0
    for c in cycles:
        f = c.frame
        need = ("can_fuel_rate_m3_per_s", "engine_torque_nm", "engine_speed_rad_per_s", "vehicle_speed_m_per_s")
        if any(k not in f for k in need):
            continue
        t = f.index.to_numpy(float)
        m = fuel_cut(t, f["vehicle_speed_m_per_s"].to_numpy(float), f["engine_speed_rad_per_s"].to_numpy(float),
                     f["engine_torque_nm"].to_numpy(float), float(vehicle_for(c).engine.idle_speed_rad_per_s))
        q = f["can_fuel_rate_m3_per_s"].to_numpy(float)[m]
        q = q[np.isfinite(q)]
        if q.size:
            vals.append(q)
            total += q.size * (float(np.median(np.diff(t))) if t.size > 1 else 0.0)
    if not vals or total < MIN_CUT_S:
        return None, total
    return float(np.median(np.concatenate(vals))) * density_kg_per_m3, total


def _windows(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], rate_of: Callable[[Any], np.ndarray | None]
             ) -> tuple[list[IdleWindow], list[Point]]:
    """Settled standstill windows of ``cycles`` with the fuel rate ``rate_of(cycle)`` [kg/s], and per cycle
    with any (its vehicle, the median settled idle speed, the stated load, the logger's share of it)."""
    windows: list[IdleWindow] = []
    points: list[Point] = []
    for c in cycles:
        f = c.frame
        rate = rate_of(c)
        if rate is None or "engine_speed_rad_per_s" not in f or "vehicle_speed_m_per_s" not in f:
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
        load = stated_idle_load_w(veh, getattr(c, "logger_power_w", None))
        extra = np.full(t.size, np.nan)
        extra[mask] = extra_power_w(rate[mask], w[mask], load, map_fuel(veh))
        windows.extend(windows_of(c.key, t, mask, extra, w))
        points.append((veh, float(np.nanmedian(w[mask])), load, logger_load_w(veh, getattr(c, "logger_power_w", None))))
    return windows, points


def _mean_w(windows: Sequence[IdleWindow]) -> float:
    wt = np.array([w.duration_s for w in windows])
    return float(np.sum(wt * np.array([w.extra_power_w for w in windows])) / np.sum(wt)) if windows else float("nan")


def _slope_kg_per_j(fm: FuelMap, w_idle: float, load_w: float) -> float:
    t0 = load_w / w_idle
    return (fm(w_idle, t0 + DTORQUE_NM) - fm(w_idle, t0)) / (DTORQUE_NM * w_idle)


def identify_idle(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], fuel_fit: Any = None,
                  density_kg_per_m3: float | None = None, u_dispensed_kg: float | None = None) -> IdleId:
    """The extra idle load over ``cycles`` (:class:`hhvalid.contracts.CycleData`) from their logs.

    ``vehicle_for(cycle)`` is the stated vehicle of a cycle (its map, idle speed and loads); the logger's
    load through the alternator is part of the stated load (the cycle's measured logger power). With
    ``fuel_fit`` and ``density_kg_per_m3`` and the raw CAN rate logged, the rate is re-calibrated with
    its zero read at fuel cut (module docstring) and the zero's, the resolution's and the map reading's
    uncertainties enter; without them the calibrated ``fuel_rate_kg_per_s`` is read as it is (zero
    exact), which only a synthetic input can justify. ``u_dispensed_kg``: the stated per-cycle standard
    uncertainty of the dispensed fuel (:func:`can_offset`).
    """
    raw = (fuel_fit is not None and density_kg_per_m3 is not None and bool(cycles)
           and all("can_fuel_rate_m3_per_s" in c.frame for c in cycles))
    if fuel_fit is not None and not raw:
        return IdleId(float("nan"), (float("nan"), float("nan")), [], float("nan"),
                      "the CAN fuel rate is not logged raw: its zero cannot be read")
    if not raw:
        windows, points = _windows(cycles, vehicle_for, lambda c: (c.frame["fuel_rate_kg_per_s"].to_numpy(float)
                                                                  if "fuel_rate_kg_per_s" in c.frame else None))
        return combine(windows, 0.0, u_map_w=_map_u_w(points, _mean_w(windows)), u_logger_w=_logger_u_w(points))
    rho = float(density_kg_per_m3)  # type: ignore[arg-type]
    q_bit = rho * CAN_RESOLUTION_L_PER_H * units.L_PER_H
    reading, cut_s = _cut_reading(cycles, vehicle_for, rho)
    zero = can_offset(fuel_fit, reading, q_bit, u_dispensed_kg)
    if not zero.known:
        return IdleId(float("nan"), (float("nan"), float("nan")), [], float("nan"),
                      f"the CAN fuel rate's zero is not known from this campaign: {zero.method}")

    def at(offset: float) -> tuple[list[IdleWindow], list[Point], float]:
        gain = gain_without_offset(fuel_fit, offset)
        ws, pts = _windows(cycles, vehicle_for, lambda c: gain * (rho * c.frame["can_fuel_rate_m3_per_s"]
                                                                  .to_numpy(float) - offset))
        return ws, pts, gain

    windows, points, gain = at(zero.mean_kg_per_s)
    # the zero's uncertainty through the estimate's own sensitivity to it (gain re-fitted at each zero)
    hi_w, lo_w = _mean_w(at(zero.mean_kg_per_s + zero.sd_kg_per_s)[0]), _mean_w(at(zero.mean_kg_per_s - zero.sd_kg_per_s)[0])
    u_zero = 0.5 * abs(hi_w - lo_w) if np.isfinite(hi_w) and np.isfinite(lo_w) else float("nan")
    u_res = 0.0
    for veh, w_idle, load, _log in points:
        slope = _slope_kg_per_j(map_fuel(veh), w_idle, load)
        if slope > 0:
            u_res = max(u_res, gain * q_bit / np.sqrt(12.0) / slope)
    res = combine(windows, u_zero, u_resolution_w=u_res, u_map_w=_map_u_w(points, _mean_w(windows)),
                  u_logger_w=_logger_u_w(points))
    return dataclasses.replace(res, can_offset_kg_per_s=zero.mean_kg_per_s,
                               zero_method=f"{zero.method}; {cut_s:.0f} s of settled fuel cut; gain {gain:.4f}")


def _map_u_w(points: Sequence[Point], extra_w: float) -> float:
    """Standard uncertainty [W] of the map's reading at the settled idle points: the largest rectangular
    half-width of :func:`map_interpolation_w` at the stated load and at the load the fuel shows (the
    fuel was measured there), /√3."""
    out = 0.0
    for veh, w_idle, load, _log in points:
        em, fm = EngineMap.for_vehicle(veh), map_fuel(veh)
        loads = (load, load + extra_w) if np.isfinite(extra_w) else (load,)
        b = max(map_interpolation_w(fm, em.torque_grid_nm, w_idle, p / w_idle) for p in loads)
        out = max(out, b / np.sqrt(3.0))
    return out


def _logger_u_w(points: Sequence[Point]) -> float:
    """Standard uncertainty [W] of the logger's load at the crank: 10 % of it, the alternator efficiency's
    (validate's ``LOGGER_SHARE_REL_U``, docs/physics.md §0)."""
    return max((LOGGER_SHARE_REL_U * log for *_rest, log in points), default=0.0)


#: the parameter this module identifies and how its interval is formed (findings.json ci_method)
PARAMETER = "engine.idle_extra_power_w"
CI_METHOD = ("settled standstill fuel (CAN rate with its zero read at fuel cut, gain re-fitted to the dispensed "
             "fuel) − the engine map at the logged idle speed, / the map's marginal fuel per watt; Student t "
             "over standstill windows ⊕ CAN zero ⊕ CAN resolution ⊕ marginal efficiency ⊕ the map's reading "
             "between its nodes ⊕ the logger's alternator load (idle_id)")


def identify_campaign(model: Any, cycles: Sequence[Any]) -> tuple[float, tuple[float, float], IdleId]:
    """(idle extra power [W], its 95 % interval, the identification) over a discovery model's ``cycles``:
    the stated idle extra plus what the logs show above it."""
    unc = model.prep.manifest.uncertainty
    # per cycle: the stated dispensing uncertainty and the scale's resolution (two weighings, rectangular)
    u_d_kg = float(np.hypot(unc.dispensed_g, unc.scale_resolution_g * np.sqrt(2.0 / 12.0))) * units.G
    res = identify_idle(cycles, lambda c: model.vehicle_for(c, {}), model.prep.fuel_fit,
                        float(model.prep.manifest.fuel.density_kg_per_m3), u_d_kg)
    stated = float(model.value(PARAMETER, {}))
    return stated + res.extra_power_w, (stated + res.ci_w[0], stated + res.ci_w[1]), res
