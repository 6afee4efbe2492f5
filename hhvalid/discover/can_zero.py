"""The CAN fuel rate's zero and gain for a reading at one operating point (idle), from the logs.

Over a cycle the dispensed-fuel fit absorbs the CAN rate's offset (its b term), but a load read from the
rate at one operating point carries it whole, and a campaign of a few equally long cycles cannot separate
offset from gain in its dispensed fuel (the two-parameter fit's b is nearly collinear with a). The zero is
read where the true rate is known to be zero instead: in settled overrun fuel cut (logged engine torque
below zero, engine above idle, clutched and moving) the ECU reports its offset, to one J1939 bit, or 0 when
the offset is negative (the rate is never sent below zero). That reading bounds the offset (both sides when
a non-zero bit is read, above only when 0 is read); the dispensed-fuel fit's two-parameter likelihood
(Student t on n − 2 dof around b̂) restricted to that bound gives the offset's centre and standard
uncertainty (:func:`can_offset`). The gain is then re-fitted to the dispensed fuel with that offset removed
(:func:`gain_without_offset`; a real ECU's fuel-rate error is mostly a gain). Without logged torque (no
fuel cut can be told) the fit's own offset term is used: its standard error when b is kept, else
√(b̂² + se²).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage, stats

#: [s] guard after each stop or start and around each fuel cut: the CAN fuel rate's delay and 100 ms hold
SETTLE_S = 1.0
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


def cut_reading(cycles: Sequence[Any], vehicle_for: Callable[[Any], Any], density_kg_per_m3: float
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
