"""A session on the independent truck: timeline, the driver's target and the run of the loop.

Timeline (logger time, s): ``LEAD_S`` idle, the warm-up cycle (index 0), each further cycle after a
``SOAK_S`` standstill, ``TAIL_S`` idle at the end. This driver previews the demand by ``PREVIEW_S``,
drives each cycle with its own speed bias and a slow wander (a second-order random process). With
``coast_down`` the test plan's dyno coast-down (:mod:`hhvalid.rig.coastdown`) follows the tail idle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hhvalid.cycles import DriveCycle
from hhvalid.rig import coastdown
from hhvalid.rig.independent import engine as E
from hhvalid.rig.independent import hydraulics as H
from hhvalid.rig.independent import loop as L
from hhvalid.rig.independent import nitrogen as N
from hhvalid.rig.independent import params as P
from hhvalid.vehicle import Vehicle

LEAD_S = 25.0
SOAK_S = 40.0
TAIL_S = 20.0
PREVIEW_S = 0.9
SPEED_BIAS_STD = 0.002     # per-cycle speed bias [-]
WANDER_KMH = 0.25
WANDER_TAU_S = 6.0
START_PRESSURE_FACTOR = 1.25  # the accumulator starts at 1.25 × p_min (charged in the prep drive)


@dataclass(frozen=True, eq=False)
class Run:
    time_s: np.ndarray
    demand_m_per_s: np.ndarray
    states: np.ndarray                       # (n, loop.N_OUT)
    windows: list[tuple[int, float, float]]  # (index, t_start_s, t_end_s); 0 = warm-up
    params: np.ndarray
    gear_ratios: np.ndarray
    initial_pressure_pa: float
    #: the coast-down driven (start, end [s], speed at start, at end [m/s]), None without one
    coast_down: tuple[float, float, float, float] | None = None


def timeline(cycle: DriveCycle, cycles: int, dt: float, warmup: bool) -> tuple[np.ndarray, np.ndarray, list]:
    windows = []
    t0 = LEAD_S
    for k in range(0 if warmup else 1, cycles + 1):
        windows.append((k, t0, t0 + cycle.duration_s))
        t0 += cycle.duration_s + SOAK_S
    t = np.arange(int(round((windows[-1][2] + TAIL_S) / dt)) + 1) * dt
    demand = np.zeros(t.size)
    for _, a, b in windows:
        sel = (t >= a) & (t <= b)
        demand[sel] = np.interp(t[sel] - a, cycle.time_s, cycle.speed_m_per_s)
    return t, demand, windows


def target(t: np.ndarray, cycle: DriveCycle, windows: list, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(target speed, feed-forward acceleration) the driver aims at."""
    tc = np.arange(0.0, t[-1] + 0.2, 0.1)
    a = np.exp(-0.1 / WANDER_TAU_S)
    x = np.zeros(tc.size)
    y = np.zeros(tc.size)
    e = rng.standard_normal(tc.size) * np.sqrt(1 - a * a)
    for i in range(1, tc.size):  # two first-order stages in series: a smoother wander than one
        x[i] = a * x[i - 1] + e[i]
        y[i] = a * y[i - 1] + (1 - a) * x[i]
    y *= WANDER_KMH / 3.6 / max(float(np.std(y)), 1e-9)
    wander = np.interp(t, tc, y)
    dvdt = np.gradient(cycle.speed_m_per_s, cycle.time_s)
    tgt = np.zeros(t.size)
    acc = np.zeros(t.size)
    for _, t_a, t_b in windows:
        bias = 1.0 + SPEED_BIAS_STD * rng.standard_normal()
        sel = (t >= t_a) & (t <= t_b)
        tau = np.clip(t[sel] - t_a + PREVIEW_S, 0.0, cycle.duration_s)
        base = np.interp(tau, cycle.time_s, cycle.speed_m_per_s)
        tgt[sel] = np.where(base > 0.05, base * bias + wander[sel], base)
        acc[sel] = np.interp(tau, cycle.time_s, dvdt) * bias
    return np.maximum(tgt, 0.0), acc


def initial_gas(params: np.ndarray, pressure_pa: float) -> tuple[float, float]:
    """(gas volume, temperature) at ``pressure_pa`` and wall temperature (empty volume below pre-charge)."""
    t = float(params[P.P_T_WALL])
    rho = N.density_kg_per_m3(pressure_pa, t)
    vol = float(params[P.P_GAS_MASS]) / rho
    return min(vol, float(params[P.P_V0])), t


def run(vehicle: Vehicle, params: np.ndarray, cycle: DriveCycle, cycles: int, dt: float,
        rng: np.random.Generator, warmup: bool = True, coast_down: bool = False) -> Run:
    t, demand, windows = timeline(cycle, cycles, dt, warmup)
    tgt, acc = target(t, cycle, windows, rng)
    coast = np.zeros(t.size)
    if coast_down:  # after the tail idle, so the cycles keep their places
        m_eff = float(params[P.P_MASS] + params[P.P_WHEEL_J] / params[P.P_R_WHEEL] ** 2)
        cd = coastdown.tail(float(t[-1]), dt, coastdown.coast_time_s(
            m_eff, float(params[P.P_F0]), float(params[P.P_F1]), float(params[P.P_F2])))
        t = np.concatenate([t, cd.time_s])
        demand = np.concatenate([demand, np.zeros(cd.time_s.size)])
        tgt = np.concatenate([tgt, cd.target_m_per_s])
        acc = np.concatenate([acc, cd.accel_m_per_s2])
        coast = np.concatenate([coast, cd.coast_end_m_per_s])
    et = E.engine_tables(vehicle)
    gt = N.gas_table()
    p0 = START_PRESSURE_FACTOR * float(params[P.P_P_MIN])
    v0, t0 = initial_gas(params, p0)
    ratios = np.asarray(vehicle.driveline.gear_ratios, float)
    states = L.run(params, ratios, et.fuel_kg_per_s, et.w0, et.dw, et.t0, et.dtq, et.full_nm, et.motoring_nm,
                   gt.p_pa, gt.u_j_per_kg, gt.cv_j_per_kg_k, gt.t0_k, gt.dt_k, gt.rho0, gt.drho, dt, tgt, acc,
                   v0, t0, coast)
    window = coastdown.coast_window(t, states[:, L.O_V], coast) if coast_down else None
    return Run(t, demand, states, windows, params, ratios, p0, window)


def cycle_truth(r: Run, fuel_density_kg_per_m3: float) -> list[dict[str, Any]]:
    """Per-cycle true fuel, logger fuel, distance, fuel economy, accumulator energies, downshifts."""
    out = []
    s = r.states
    for idx, a, b in r.windows:
        ia = int(np.searchsorted(r.time_s, a))
        ib = min(int(np.searchsorted(r.time_s, b)), r.time_s.size - 1)

        def d(col: int, ia: int = ia, ib: int = ib) -> float:
            return float(s[ib, col] - (s[ia - 1, col] if ia > 0 else 0.0))

        fuel = d(L.O_FUEL_CUM)
        log = d(L.O_LOGGER_FUEL_CUM)
        dist = d(L.O_DIST)
        vol_l = (fuel - log) / fuel_density_kg_per_m3 * 1e3
        out.append({
            "index": idx, "t_start_s": a, "t_end_s": b, "fuel_kg": fuel, "logger_fuel_kg": log,
            "distance_m": dist, "km_per_l": dist / 1e3 / vol_l if vol_l > 0 else float("nan"),
            "km_per_l_with_logger": dist / 1e3 / (fuel / fuel_density_kg_per_m3 * 1e3),
            "acc_delivered_j": d(L.O_E_DELIVERED), "acc_absorbed_j": d(L.O_E_ABSORBED),
            "n_downshifts": int(s[ia:ib + 1, L.O_DOWNSHIFT].sum()),
            "pressure_start_pa": float(s[ia, L.O_P_HP]), "pressure_end_pa": float(s[ib, L.O_P_HP]),
            "fan_on_fraction": float(s[ia:ib + 1, L.O_FAN].mean()),
            **_leak_truth(r, ia, ib),
        })
    return out


def _leak_truth(r: Run, ia: int, ib: int) -> dict[str, float]:
    """The oil that leaked through the unit in samples ``ia..ib`` [m³] (its own law, valve open), the time
    the valve was open [s] and ∫Δp dt over that time [Pa·s]: the leaked volume over ∫Δp dt is the linear
    leakage coefficient [m³/(s·Pa)] that loses the same oil while the valve is open (docs/methods.md)."""
    s = r.states[ia:ib + 1]
    t = r.time_s
    dt = np.r_[np.diff(t), t[-1] - t[-2]][ia:ib + 1]  # each sample's step (the loop's fixed step)
    dp = s[:, L.O_P_HP] - float(r.params[P.P_P_LP])
    opened = (s[:, L.O_VALVE] > 0.5) & (dp > 0.0)
    scale = float(r.params[P.P_LEAK_SCALE])
    q = np.array([H.leakage_m3_per_s(float(a), float(w), scale)
                  for a, w in zip(dp[opened], s[opened, L.O_W_PM])])
    leak_m3, dp_s = float(np.sum(q * dt[opened])), float(np.sum(dp[opened] * dt[opened]))
    # the same while the valve is open and the unit idles (no displacement command): where a leak is
    # seen apart from the flow the unit pumps, before the valve closes
    idle = (s[opened, L.O_X_CMD] == 0.0)
    # how far the law is from a linear one here: the 10/90 % time quantiles of q/Δp over the cycle's mean
    rel = q / dp[opened] / (leak_m3 / dp_s) if q.size and leak_m3 > 0.0 else np.ones(1)
    return {"leak_m3": leak_m3, "leak_open_s": float(np.sum(dt[opened])), "leak_open_dp_pa_s": dp_s,
            "leak_idle_m3": float(np.sum((q * dt[opened])[idle])),
            "leak_idle_dp_pa_s": float(np.sum((dp[opened] * dt[opened])[idle])),
            "leak_linear_ratio_p10": float(np.quantile(rel, 0.1)), "leak_linear_ratio_p90": float(np.quantile(rel, 0.9))}
