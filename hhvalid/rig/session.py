"""One test session on the rig: warm-up + N back-to-back cycles, driven by the plant.

Timeline (logger time, s): ``lead_s`` idle, the warm-up cycle (index 0), then each cycle after a
``soak_s`` standstill, and ``tail_s`` idle at the end. The driver follows the demand with preview,
a per-cycle speed bias (≈0.3 % distance spread, as the paper's professional driver) and slow
random wander; the plant's true states come back with the cycle windows and per-cycle truth. With
``coast_down`` the test plan's dyno coast-down (:mod:`hhvalid.rig.coastdown`) follows the tail idle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hhvalid import units as u
from hhvalid.cycles import DriveCycle
from hhvalid.rig import coastdown, plant
from hhvalid.rig import truck as T

LEAD_S = 20.0
SOAK_S = 30.0
TAIL_S = 15.0
PREVIEW_S = 0.6
DISTANCE_SPREAD = 0.0022  # std of the per-cycle speed bias [-]; with the wander the distance CoV is ≈ 0.3 % (paper)
WANDER_KMH = 0.20         # std of the slow speed wander [km/h]
WANDER_TAU_S = 8.0


@dataclass(frozen=True, eq=False)
class SessionRun:
    """True states of a session on the plant step, and where its cycles are."""

    time_s: np.ndarray            # (n,) logger time from file start
    demand_m_per_s: np.ndarray    # (n,) demand shown to the driver (0 between cycles)
    states: np.ndarray            # (n, plant.N_OUT)
    windows: list[tuple[int, float, float]]   # (index, t_start_s, t_end_s); 0 = warm-up
    truck: T.Truck
    initial_pressure_pa: float
    #: the coast-down the plant drove (start, end [s], speed at start, at end [m/s]), None without one
    coast_down: tuple[float, float, float, float] | None = None


def timeline(cycle: DriveCycle, cycles: int, dt: float, warmup: bool = True) -> tuple[np.ndarray, np.ndarray, list]:
    """Time axis, demand speed and cycle windows for (warm-up +) ``cycles`` cycles."""
    dur = cycle.duration_s
    windows = []
    t0 = LEAD_S
    for k in range(0 if warmup else 1, cycles + 1):
        windows.append((k, t0, t0 + dur))
        t0 += dur + SOAK_S
    total = windows[-1][2] + TAIL_S
    n = int(round(total / dt)) + 1
    t = np.arange(n) * dt
    demand = np.zeros(n)
    for _, a, b in windows:
        sel = (t >= a) & (t <= b)
        demand[sel] = np.interp(t[sel] - a, cycle.time_s, cycle.speed_m_per_s)
    return t, demand, windows


def driver_target(t: np.ndarray, cycle: DriveCycle, windows: list, rng: np.random.Generator,
                  dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The speed the driver aims at (previewed demand × per-cycle bias + wander) and its feed-forward
    acceleration [m/s²]."""
    target = np.zeros_like(t)
    accel = np.zeros_like(t)
    # wander: Ornstein–Uhlenbeck, computed on a coarse 0.1 s grid then interpolated (cheap, smooth)
    tc = np.arange(0.0, t[-1] + 0.2, 0.1)
    a = np.exp(-0.1 / WANDER_TAU_S)
    noise = rng.standard_normal(tc.size) * np.sqrt(1 - a * a) * WANDER_KMH / u.KMH_PER_M_PER_S
    ou = np.empty(tc.size)
    ou[0] = 0.0
    for i in range(1, tc.size):
        ou[i] = a * ou[i - 1] + noise[i]
    wander = np.interp(t, tc, ou)
    cv = cycle.speed_m_per_s
    dvdt = np.gradient(cv, cycle.time_s)
    for _, t_a, t_b in windows:
        bias = 1.0 + DISTANCE_SPREAD * rng.standard_normal()
        sel = (t >= t_a) & (t <= t_b)
        tau = np.clip(t[sel] - t_a + PREVIEW_S, 0.0, cycle.duration_s)
        base = np.interp(tau, cycle.time_s, cv)
        target[sel] = np.where(base > 0.05, base * bias + wander[sel], base)
        accel[sel] = np.interp(tau, cycle.time_s, dvdt) * bias
    return np.maximum(target, 0.0), accel


def run_session(truck: T.Truck, cycle: DriveCycle, cycles: int, dt: float, rng: np.random.Generator,
                initial_pressure_pa: float | None = None, warmup: bool = True,
                coast_down: bool = False) -> SessionRun:
    """Drive (warm-up +) ``cycles`` cycles; the accumulator starts at rest at wall temperature.
    ``coast_down``: then the dyno coast-down in the tail (the cycles' time axis unchanged)."""
    t, demand, windows = timeline(cycle, cycles, dt, warmup)
    target, accel = driver_target(t, cycle, windows, rng, dt)
    p = truck.params
    coast = np.zeros(t.size)
    if coast_down:
        m_eff = p[T.P_MASS] + p[T.P_WHEEL_INERTIA] / p[T.P_R_WHEEL] ** 2  # neutral: no engine inertia
        cd = coastdown.tail(float(t[-1]), dt, coastdown.coast_time_s(m_eff, p[T.P_F0], p[T.P_F1], p[T.P_F2]))
        t = np.concatenate([t, cd.time_s])
        demand = np.concatenate([demand, np.zeros(cd.time_s.size)])
        target = np.concatenate([target, cd.target_m_per_s])
        accel = np.concatenate([accel, cd.accel_m_per_s2])
        coast = np.concatenate([coast, cd.coast_end_m_per_s])
    p0 = initial_pressure_pa if initial_pressure_pa is not None else p[T.P_P_MIN] + 2 * p[T.P_P_BAND]
    v_gas0, t_gas0 = T.initial_gas_state(truck, p0)
    em = truck.engine
    states = plant.run(p, truck.gear_ratios, em.speed_grid_rad_per_s, em.torque_grid_nm,
                       em.fuel_grid_kg_per_s, em.full_load_torque_nm, em.motoring_torque_nm,
                       truck.pm_kind, truck.pm_coeffs, dt, target, accel, v_gas0, t_gas0, coast)
    window = coastdown.coast_window(t, states[:, plant.O_V], coast) if coast_down else None
    return SessionRun(t, demand, states, windows, truck, p0, window)


def cycle_truth(run: SessionRun, fuel_density_kg_per_m3: float) -> list[dict[str, Any]]:
    """Per-cycle true fuel, logger fuel, distance, fuel economy and accumulator energies."""
    out = []
    s = run.states
    t = run.time_s
    for idx, a, b in run.windows:
        ia = int(np.searchsorted(t, a))
        ib = min(int(np.searchsorted(t, b)), t.size - 1)

        def d(col: int, ia: int = ia, ib: int = ib) -> float:
            return float(s[ib, col] - (s[ia - 1, col] if ia > 0 else 0.0))

        fuel = d(plant.O_FUEL_CUM)
        log = d(plant.O_LOGGER_FUEL_CUM)
        dist = d(plant.O_DIST)
        vol_l = (fuel - log) / fuel_density_kg_per_m3 * u.L_PER_M3
        down = s[ia:ib + 1, plant.O_DOWNSHIFT]
        out.append({
            "index": idx, "t_start_s": a, "t_end_s": b, "fuel_kg": fuel, "logger_fuel_kg": log,
            "distance_m": dist, "km_per_l": dist / u.M_PER_KM / vol_l if vol_l > 0 else float("nan"),
            "km_per_l_with_logger": dist / u.M_PER_KM / (fuel / fuel_density_kg_per_m3 * u.L_PER_M3),
            "acc_delivered_j": d(plant.O_E_DELIVERED), "acc_absorbed_j": d(plant.O_E_ABSORBED),
            "n_downshifts": int(down.sum()),
            "pressure_start_pa": float(s[ia, plant.O_P_HP]), "pressure_end_pa": float(s[ib, plant.O_P_HP]),
        })
    return out
