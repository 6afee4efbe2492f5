"""Nitrogen in the accumulator: the reference equation of state and a wall heat-transfer law.

Properties come from the Span et al. (2000) reference equation of state for nitrogen (J. Phys. Chem.
Ref. Data 29, 1361) as CoolProp implements it, tabulated once on a (temperature × density) grid so
the compiled plant loop can read them: pressure p(T, ρ), specific internal energy u(T, ρ) and the
isochoric heat capacity c_v(T, ρ). The gas is integrated in internal energy (first law for a closed
gas volume, m·du = −p·dV + Q̇·dt) and its temperature recovered from u by Newton steps on the table.

The wall heat transfer is not a single time constant: natural convection gives a coefficient that
grows with the temperature difference (Nu ∝ Ra^⅓, so h ∝ |ΔT|^⅓), and oil flowing in or out stirs the
gas (a forced term that grows with the flow). ``hA_ref`` is the conductance at a 10 K difference with
no flow; a vehicle file's ``accumulator.tau_s`` is turned into it as m·c_v/τ at the pre-charge state.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

FLUID = "Nitrogen"
T_GRID_K = (200.0, 460.0, 131)          # covers a cold soak to a hot charge
RHO_GRID_KG_PER_M3 = (20.0, 480.0, 231)  # below 50 bar to above 420 bar at 250 K
DT_REF_K = 10.0                          # ΔT at which hA equals hA_ref
FORCED_FLOW_REF_M3_PER_S = 1.5e-3        # 90 l/min: the flow at which stirring doubles hA
FORCED_GAIN = 1.0


@dataclass(frozen=True, eq=False)
class GasTable:
    """Regular (T, ρ) tables of the reference equation of state, SI."""

    t0_k: float
    dt_k: float
    rho0: float
    drho: float
    p_pa: np.ndarray       # (nT, nρ)
    u_j_per_kg: np.ndarray
    cv_j_per_kg_k: np.ndarray


@lru_cache(maxsize=1)
def gas_table() -> GasTable:
    """The tables, computed once per process through CoolProp (≈ 0.2 s)."""
    from CoolProp.CoolProp import PropsSI

    t = np.linspace(*T_GRID_K)
    rho = np.linspace(*RHO_GRID_KG_PER_M3)
    tt, rr = np.meshgrid(t, rho, indexing="ij")
    shape = tt.shape
    p = PropsSI("P", "T", tt.ravel(), "D", rr.ravel(), FLUID).reshape(shape)
    u = PropsSI("U", "T", tt.ravel(), "D", rr.ravel(), FLUID).reshape(shape)
    cv = PropsSI("CVMASS", "T", tt.ravel(), "D", rr.ravel(), FLUID).reshape(shape)
    return GasTable(float(t[0]), float(t[1] - t[0]), float(rho[0]), float(rho[1] - rho[0]),
                    np.ascontiguousarray(p), np.ascontiguousarray(u), np.ascontiguousarray(cv))


def density_kg_per_m3(pressure_pa: float, temp_k: float) -> float:
    """Density at (p, T) straight from the equation of state (set-up only, not in the loop)."""
    from CoolProp.CoolProp import PropsSI

    return float(PropsSI("D", "P", float(pressure_pa), "T", float(temp_k), FLUID))


@njit(cache=True)
def lookup(table: np.ndarray, t0: float, dt: float, r0: float, dr: float, temp_k: float, rho: float) -> float:
    """Bilinear value of a regular (T, ρ) table; clamped at the grid edges."""
    nt, nr = table.shape
    ft = min(max((temp_k - t0) / dt, 0.0), nt - 1.000001)
    fr = min(max((rho - r0) / dr, 0.0), nr - 1.000001)
    i = int(ft)
    j = int(fr)
    a = ft - i
    b = fr - j
    return ((1 - a) * (1 - b) * table[i, j] + a * (1 - b) * table[i + 1, j]
            + (1 - a) * b * table[i, j + 1] + a * b * table[i + 1, j + 1])


@njit(cache=True)
def temperature_from_u(u_tab: np.ndarray, cv_tab: np.ndarray, t0: float, dt: float, r0: float, dr: float,
                       u_target: float, rho: float, t_guess: float) -> float:
    """T with u(T, ρ) = u_target: Newton on the table (u rises monotonically with T at fixed ρ)."""
    t = t_guess
    for _ in range(3):
        f = lookup(u_tab, t0, dt, r0, dr, t, rho) - u_target
        cv = lookup(cv_tab, t0, dt, r0, dr, t, rho)
        t -= f / max(cv, 100.0)
    return t


@njit(cache=True)
def wall_conductance_w_per_k(ha_ref: float, t_gas_k: float, t_wall_k: float, q_m3_per_s: float) -> float:
    """hA [W/K]: natural convection (∝ |ΔT|^⅓, floored at 1 K) times a stirring term from the oil flow."""
    dtk = max(abs(t_wall_k - t_gas_k), 1.0)
    natural = (dtk / DT_REF_K) ** (1.0 / 3.0)
    forced = 1.0 + FORCED_GAIN * min(abs(q_m3_per_s) / FORCED_FLOW_REF_M3_PER_S, 2.0)
    return ha_ref * natural * forced
