"""Nitrogen in the accumulator: Benedict–Webb–Rubin equation of state and real-gas cv.

Constants: Cooper & Goldfrank (1967) molar BWR constants for N2 converted exactly to the SI mass basis
(M = 28.0134 g/mol), as tabulated in docs/physics.md §1.2; ideal-gas cp0 fit of Younglove (1982) (coefficients
as in pychemqt ``lib/mEoS/N2.py``, dict ``CP1``). Real-gas cv: cv0 + ∫ T (∂²P/∂T²)_v dv done
analytically (docs/physics.md §1.4). The ``*_scalar`` functions are numba-compiled, usable inside compiled
loops; ``pressure_pa``, ``dpdt_v``, ``cv`` and ``specific_volume`` broadcast them over numpy arrays.

Units: specific volume v [m³/kg], temperature T [K], pressure [Pa], cv [J/(kg·K)].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

M_KG_PER_MOL = 0.0280134
R_J_PER_KG_K = 8.314462618 / M_KG_PER_MOL  # 296.80

A0 = 153.973
B0 = 1.63493e-3
C0 = 7.60386e5
A_ = 6.86761e-2
B_ = 2.52506e-6
C_ = 2.52610e3
ALPHA = 1.32620e-8
GAMMA = 9.55718e-6

_N = (-735.2104011573, 34.22399804120, -0.5576482845676, 3.50404228308756,
      -1.733901850810e-5, 1.746508497665e-8, -3.568920335443e-12, 1.00538722808834, 3353.4061)
N1, N2, N3, N4, N5, N6, N7, N8, N9 = _N


@njit(cache=True)
def pressure_pa_scalar(v: float, t: float) -> float:
    r = R_J_PER_KG_K
    e = math.exp(-GAMMA / (v * v))
    return (r * t / v + (B0 * r * t - A0 - C0 / (t * t)) / (v * v) + (B_ * r * t - A_) / v**3
            + A_ * ALPHA / v**6 + C_ / (v**3 * t * t) * (1.0 + GAMMA / (v * v)) * e)


@njit(cache=True)
def dpdt_v_scalar(v: float, t: float) -> float:
    """(∂P/∂T) at constant v [Pa/K]."""
    r = R_J_PER_KG_K
    e = math.exp(-GAMMA / (v * v))
    return (r / v + (B0 * r + 2.0 * C0 / t**3) / (v * v) + B_ * r / v**3
            - 2.0 * C_ / (v**3 * t**3) * (1.0 + GAMMA / (v * v)) * e)


@njit(cache=True)
def cv0_scalar(t: float) -> float:
    u = N9 / t
    eu = math.exp(u)
    cp0_r = N4 + N1 / t**3 + N2 / t**2 + N3 / t + N5 * t + N6 * t * t + N7 * t**3 + N8 * u * u * eu / (eu - 1.0) ** 2
    return R_J_PER_KG_K * (cp0_r - 1.0)


@njit(cache=True)
def cv_scalar(v: float, t: float) -> float:
    """Real-gas cv that goes with the BWR equation [J/(kg·K)]."""
    uu = GAMMA / (v * v)
    return cv0_scalar(t) + 6.0 * C0 / (v * t**3) - 3.0 * C_ / (GAMMA * t**3) * (2.0 - (2.0 + uu) * math.exp(-uu))


@njit(cache=True)
def specific_volume_scalar(p: float, t: float) -> float:
    """v [m³/kg] with P(v, T) = p, by safeguarded Newton/bisection on v ∈ [1e-3, 0.5]."""
    lo, hi = 1.0e-3, 0.5
    v = R_J_PER_KG_K * t / p  # ideal-gas start
    if v < lo or v > hi:
        v = 0.5 * (lo + hi)
    for _ in range(100):
        f = pressure_pa_scalar(v, t) - p
        if f > 0.0:
            lo = v  # pressure too high → more volume
        else:
            hi = v
        h = v * 1e-6
        dfdv = (pressure_pa_scalar(v + h, t) - pressure_pa_scalar(v - h, t)) / (2.0 * h)
        v_new = v - f / dfdv if dfdv < 0.0 else 0.5 * (lo + hi)
        if v_new <= lo or v_new >= hi:
            v_new = 0.5 * (lo + hi)
        if abs(v_new - v) < 1e-13 * v:
            return v_new
        v = v_new
    return v


@njit(cache=True)
def _apply(kind: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        if kind == 0:
            out[i] = pressure_pa_scalar(a[i], b[i])
        elif kind == 1:
            out[i] = dpdt_v_scalar(a[i], b[i])
        elif kind == 2:
            out[i] = cv_scalar(a[i], b[i])
        else:
            out[i] = specific_volume_scalar(a[i], b[i])
    return out


def _broadcast(kind: int, a, b):
    # compiled lazily on first use (and loaded from the numba cache), so importing the module stays cheap
    aa, bb = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    out = _apply(kind, np.ascontiguousarray(aa).ravel(), np.ascontiguousarray(bb).ravel()).reshape(aa.shape)
    return float(out) if out.ndim == 0 else out


def pressure_pa(v, t):
    """P(v, T) [Pa], broadcasting over arrays (a float for scalar input)."""
    return _broadcast(0, v, t)


def dpdt_v(v, t):
    return _broadcast(1, v, t)


def cv(v, t):
    return _broadcast(2, v, t)


def specific_volume(p, t):
    return _broadcast(3, p, t)


def density_kg_per_m3(pressure_pa_: float | np.ndarray, temp_k: float | np.ndarray) -> np.ndarray:
    return 1.0 / specific_volume(np.asarray(pressure_pa_, float), np.asarray(temp_k, float))
