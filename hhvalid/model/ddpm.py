"""Pump/motor losses: Digital Displacement (docs/physics.md §3.2) and swashplate (docs/physics.md §3.3).

Kinematics (docs/physics.md §3.1): with displacement fraction x ∈ [0, 1], displacement D [m³/rev], shaft
speed ω [rad/s] and Δp = p_HP − p_LP [Pa],

    Q_ideal = x·D·ω/(2π)      T_ideal = x·D·Δp/(2π)
    pump : T_shaft = T_ideal + P_loss/ω        motor: T_shaft = T_ideal − P_loss/ω

:func:`loss_power_w` is the mechanical (shaft) loss. Both models are affine in x, which lets the core
loop solve for the x that gives a requested shaft torque without iteration. Leakage from the
high-pressure side is a flow (:func:`leakage_flow_m3_per_s`), not a power: it drains the accumulator
whenever the PTO is engaged and the HP side is pressurised, even at x = 0 (the DDPM's poppet valves are
its only isolation), which is why a leaky unit shows pressure decay at standstill beyond cooling.
A swashplate unit is isolated by a valve while idle, so its leakage flows only while it strokes.

Isolation valve (vehicle data, ``ddpm.isolation_valve_close_delay_s``, docs/physics.md §3.4): some
installations put a valve between the accumulator and the unit that closes once the unit has not stroked
for the close delay and opens on the next stroke. With it, leakage flows only while the valve is open
(:func:`isolation_valve_open`); unset, the rule above holds unchanged (:func:`leaks_when_idle`).

Coefficient vector (``coefficients_for``), one layout for both kinds, indices in ``COEFF_INDEX``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hhvalid.errors import VehicleError

DIGITAL_DISPLACEMENT = 0
SWASHPLATE = 1
KIND_CODES = {"digital_displacement": DIGITAL_DISPLACEMENT, "swashplate": SWASHPLATE}

# Digital Displacement defaults for an 80 cc/rev unit, chosen so that (docs/physics.md §3.2 anchors):
# η ≈ 97 % at x = 1, 300 bar, 1500 rpm; ≈ 94-97 % over most of the map at x = 1; ≈ 88 % at x = 0.2.
#   P_idle   = k1·ω + k2·ω²                (idling cylinders: friction, churning, LP-valve flow)
#   P_active = k4·Δp·ω + k5·ω³ + k6·Δp^n6 + k7·Δp²·ω   (per unit x)
# Terms scale with D/D_ref (friction areas and flows grow with the machine).
DD_REF_DISPLACEMENT_M3 = 80.0e-6
DD_DEFAULTS = {
    "k1": 1.5, "k2": 0.012, "k4": 1.5e-7, "k5": 6.0e-5, "k6": 1.0e-5, "n6": 1.0, "k7": 0.0,
    # laminar valve/piston leakage from the HP side, Q = k_leak·Δp^n_leak: 0.02 l/min at 300 bar (assumed)
    "k_leak": 1.1e-14, "n_leak": 1.0,
}
# Swashplate: Wilson / McCandlish-Dorey constants for a 107 cc/rev unit, Pourmovahed, Beachley &
# Fronczak 1992b (ASME JDSMC 114) as quoted in docs/physics.md §3.3; oil μ = 32e-6·870 Pa·s, β = 1.7e9 Pa.
SWASH_DEFAULTS = {"cv": 23.5e3, "cf": 53.7e-3, "ch": 53.6, "cs": 4.26e-9, "mu": 32.0e-6 * 870.0,
                  "rho": 870.0, "beta": 1.7e9}

COEFF_NAMES = ("k1", "k2", "k4", "k5", "k6", "n6", "k7", "k_leak", "n_leak", "leak_when_idle",
               "cv", "cf", "ch", "cs", "mu", "rho", "beta", "displacement_m3_per_rev")
COEFF_INDEX = {n: i for i, n in enumerate(COEFF_NAMES)}
#: where the compiled loops read "does the unit leak while idle" (a module constant: numba freezes it)
C_LEAK_WHEN_IDLE = COEFF_INDEX["leak_when_idle"]


def coefficients_for(vehicle) -> np.ndarray:
    """The coefficient vector of the vehicle's pump/motor (defaults, scaled, then the file's overrides)."""
    d = vehicle.ddpm
    disp = d.displacement_m3_per_rev
    c = dict.fromkeys(COEFF_NAMES, 0.0)
    scale = disp / DD_REF_DISPLACEMENT_M3
    for k, val in DD_DEFAULTS.items():
        c[k] = val * (scale if k not in ("n6", "n_leak") else 1.0)
    c.update(SWASH_DEFAULTS)
    if d.kind == "swashplate":
        # x-independent leakage of the swashplate (docs/physics.md §3.3, Q = d·Cs·Δp/μ), only while stroking
        c["k_leak"] = disp / (2.0 * math.pi) * SWASH_DEFAULTS["cs"] / SWASH_DEFAULTS["mu"]
        c["n_leak"] = 1.0
        c["leak_when_idle"] = 0.0
    else:
        c["leak_when_idle"] = 1.0
    unknown = set(d.loss_coefficients) - set(COEFF_NAMES)
    if unknown:
        raise VehicleError(f"unknown loss coefficient(s) {', '.join(sorted(unknown))}",
                           field="ddpm.loss_coefficients", hint=f"known: {', '.join(COEFF_NAMES)}")
    c.update(d.loss_coefficients)
    c["displacement_m3_per_rev"] = disp
    return np.array([c[n] for n in COEFF_NAMES], dtype=np.float64)


def leaks_when_idle(vehicle) -> bool:
    """Does the unit leak while it does not stroke, without an isolation valve (its kind's rule)."""
    return bool(coefficients_for(vehicle)[C_LEAK_WHEN_IDLE] > 0.5)


def isolation_valve_open(time_s: np.ndarray, stroking: np.ndarray, close_delay_s: float) -> np.ndarray:
    """Where an isolation valve with ``close_delay_s`` is open: while the unit strokes and until it has
    not stroked for the close delay (closed before the first stroke: the valve starts shut).

    ``time_s`` are the samples' times, ``stroking`` whether the unit strokes at each."""
    t = np.asarray(time_s, float)
    on = np.asarray(stroking, bool)
    if t.shape != on.shape:
        raise ValueError(f"time_s has {t.size} samples, stroking {on.size}")
    idx = np.where(on, np.arange(t.size), -1)
    last = np.maximum.accumulate(idx) if t.size else idx
    since = np.where(last >= 0, t - t[np.maximum(last, 0)], np.inf)
    return since <= close_delay_s


@njit(cache=True)
def loss_power_w(kind_code: int, x_abs: float, speed_rad_per_s: float, dp_pa: float,
                 displacement_m3_per_rev: float, coeffs_array: np.ndarray, loss_scale: float) -> float:
    """Shaft loss power [W] at displacement fraction x_abs (0..1), speed, pressure difference.

    Digital Displacement: P_idle(ω) + x·P_active(ω, Δp) (losses fall with x, docs/physics.md §3.2).
    Swashplate: (d·Cv·μ·ω + d·Cf·Δp + x·Ch·ρ·ω²·d^(5/3)/2)·ω + x·(d·ω·Δp/β)·Δp (docs/physics.md §3.3;
    the compressibility flow is charged here, the x-independent leakage is a flow).
    """
    w = abs(speed_rad_per_s)
    dp = dp_pa if dp_pa > 0.0 else 0.0
    x = x_abs if x_abs > 0.0 else 0.0
    c = coeffs_array
    if kind_code == DIGITAL_DISPLACEMENT:
        p_idle = c[0] * w + c[1] * w * w
        leak_term = c[4] * (dp if c[5] == 1.0 else dp ** c[5])
        p_active = c[2] * dp * w + c[3] * w * w * w + leak_term + c[6] * dp * dp * w
        if w <= 0.0:
            p_active = 0.0
        return loss_scale * (p_idle + x * p_active)
    d = displacement_m3_per_rev / (2.0 * math.pi)
    t_loss = d * c[10] * c[14] * w + d * c[11] * dp + x * c[12] * c[15] * w * w * d ** (5.0 / 3.0) / 2.0
    q_comp = x * d * w * dp / c[16]
    return loss_scale * (t_loss * w + q_comp * dp)


@njit(cache=True)
def leakage_flow_m3_per_s(dp_pa: float, coeffs_array: np.ndarray, leakage_scale: float) -> float:
    """Leakage out of the HP side [m³/s], Q = k_leak·Δp^n_leak (0 when Δp ≤ 0)."""
    if dp_pa <= 0.0:
        return 0.0
    n = coeffs_array[8]
    return leakage_scale * coeffs_array[7] * (dp_pa if n == 1.0 else dp_pa ** n)


def efficiency(kind: str, mode: str, x: float, speed_rad_per_s: float, dp_pa: float, coeffs: np.ndarray,
               loss_scale: float = 1.0, leakage_scale: float = 1.0) -> float:
    """Overall efficiency at steady state, leakage included.

    pump: (Q_ideal − Q_leak)·Δp / (T_shaft·ω);  motor: T_shaft·ω / ((Q_ideal + Q_leak)·Δp).
    """
    disp = float(coeffs[COEFF_INDEX["displacement_m3_per_rev"]])
    p_ideal = x * disp * speed_rad_per_s / (2.0 * math.pi) * dp_pa
    loss = loss_power_w(KIND_CODES[kind], x, speed_rad_per_s, dp_pa, disp, coeffs, loss_scale)
    p_leak = leakage_flow_m3_per_s(dp_pa, coeffs, leakage_scale) * dp_pa
    if mode == "pump":
        return max(p_ideal - p_leak, 0.0) / (p_ideal + loss)
    return max(p_ideal - loss, 0.0) / (p_ideal + p_leak)
