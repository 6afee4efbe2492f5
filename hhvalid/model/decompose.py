"""Where a simulated run's fuel and energy go: pure functions over a run's series.

The paper's predictive rows (``hhvalid paper --explain``) are read through this decomposition:

* fuel by phase, per interval of the trace (the series' left-rectangle rule, so the phases sum to the
  run's fuel): ``standstill`` (v ≤ the core's standstill speed), ``shift`` (inside an AMT shift
  window while moving), ``braking`` (the wheels demand negative force: overrun, regeneration, friction
  brakes), ``launch`` (positive demand from a standstill until the truck first stops accelerating,
  a ≤ ``LAUNCH_END_ACCEL_M_PER_S2``, or the demand first turns negative) and ``cruise`` (every other
  positive-demand interval);
* engine-off time (at standstill and while moving) and the distance driven with the engine off;
* accumulator energy in (regeneration) and out (motoring) at the DDPM port, Δp·Q, with the leakage
  loss and the work into the gas, so that in − out = leakage + Δp·dV work; the gas's p·dV work less the
  stored-energy change is the thermal term (heat to the wall, and over a run that does not end in its
  start state, the difference between the hot gas and the isothermal stored-energy measure);
* friction-braked energy left, split by why the DDPM did not take it: below the regeneration speed,
  inside a shift window, accumulator full (at p_max), or beyond the DDPM's torque or power;
* the accumulator pressure at the end of each stop (what the next launch starts from) and where each
  braking to a stop begins (p_min there: the controller emptied the store before the stop).

Inputs are a :class:`hhvalid.model.simulate.SimResult` series (interval values stamped at the start of
their interval, state columns at the samples) and the vehicle it ran; nothing is re-simulated.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from hhvalid.model import accumulator, ddpm, roadload
from hhvalid.model.core import STANDSTILL_M_PER_S
from hhvalid.model.simulate import SimSummary
from hhvalid.vehicle import Vehicle

PHASES = ("standstill", "launch", "cruise", "braking", "shift")
# a launch ends when the truck stops accelerating: 0.1 m/s² is below every JE05/WLTC launch ramp and
# above the ±0.05 m/s² ripple of a resampled cruise
LAUNCH_END_ACCEL_M_PER_S2 = 0.1
# "accumulator full": within the controller's regeneration cut-off of p_max (the core stops regenerating
# once a step would end above p_max, so a full accumulator sits within a step's rise of it)
FULL_MARGIN_PA = 2.0e5


def wheel_demand_n(vehicle: Vehicle, time_s: np.ndarray, speed_m_per_s: np.ndarray) -> np.ndarray:
    """Static wheel force demand per interval [N] (road load + base equivalent mass × a), as simulate
    computes it on a level road (the series holds no grade; the paper's runs are level)."""
    dt = np.diff(time_s)
    v_mid = 0.5 * (speed_m_per_s[:-1] + speed_m_per_s[1:])
    accel = np.diff(speed_m_per_s) / dt
    f0, f1, f2 = roadload.coefficients(vehicle)
    return (roadload.road_load_force_n(v_mid, f0, f1, f2, 0.0, vehicle.mass.test_mass_kg)
            + float(roadload.equivalent_mass_kg(vehicle, 0.0)) * accel)


def phase_labels(vehicle: Vehicle, series: pd.DataFrame) -> np.ndarray:
    """Phase index (into :data:`PHASES`) of each interval of ``series`` (length n − 1)."""
    t = series.index.to_numpy(float)
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[:-1] + v[1:])
    accel = np.diff(v) / dt
    f = wheel_demand_n(vehicle, t, v)
    shifting = series["shifting"].to_numpy(bool)[:-1]
    moving = v_mid > STANDSTILL_M_PER_S
    out = np.full(dt.shape, PHASES.index("cruise"), dtype=np.int8)
    in_launch = False
    for k in range(dt.size):
        if not moving[k]:
            in_launch = True  # the next moving interval starts a launch
            out[k] = PHASES.index("standstill")
            continue
        # a shift's torque gap is no end of the launch; braking or a levelling-off is
        if f[k] < 0.0 or (accel[k] <= LAUNCH_END_ACCEL_M_PER_S2 and not shifting[k]):
            in_launch = False
        if shifting[k]:
            out[k] = PHASES.index("shift")
        elif f[k] < 0.0:
            out[k] = PHASES.index("braking")
        elif in_launch:
            out[k] = PHASES.index("launch")
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the True runs of ``mask``."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def fuel_by_phase_kg(vehicle: Vehicle, series: pd.DataFrame) -> dict[str, float]:
    """Fuel [kg] burnt in each phase; the values sum to the run's fuel (before any charge correction)."""
    dt = np.diff(series.index.to_numpy(float))
    fuel = series["fuel_rate_kg_per_s"].to_numpy(float)[:-1] * dt
    lab = phase_labels(vehicle, series)
    return {name: float(fuel[lab == i].sum()) for i, name in enumerate(PHASES)}


def engine_off(series: pd.DataFrame) -> dict[str, float]:
    """Engine-off time at standstill and while moving [s], and the distance driven engine-off [m]."""
    t = series.index.to_numpy(float)
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[:-1] + v[1:])
    off = ~series["engine_on"].to_numpy(bool)[:-1]
    moving = v_mid > STANDSTILL_M_PER_S
    return {"off_standstill_s": float(dt[off & ~moving].sum()), "off_moving_s": float(dt[off & moving].sum()),
            "off_distance_m": float((v_mid * dt)[off & moving].sum()),
            "standstill_s": float(dt[~moving].sum()), "duration_s": float(dt.sum()),
            "distance_m": float((v_mid * dt).sum())}


def port_energies_j(vehicle: Vehicle, series: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Per interval of a run's series, the port energy [J] into the accumulator (regenerating) and out of
    it (motoring): Δp·Q as the core counts it, at the pressure of the interval's start."""
    t = series.index.to_numpy(float)
    p = series["hp_pressure_pa"].to_numpy(float)
    mode = series["mode"].to_numpy(int)[:-1]
    q = series["pm_flow_m3_per_s"].to_numpy(float)[:-1]
    e = np.maximum(p[:-1] - vehicle.ddpm.lp_pressure_pa, 0.0) * q * np.diff(t)
    return np.where(mode == 1, e, 0.0), np.where(mode == 2, e, 0.0)


def accumulator_energy(vehicle: Vehicle, series: pd.DataFrame) -> dict[str, float]:
    """Port energy in/out [J] (Δp·Q as the core counts it), leakage loss, p·dV work into the gas, stored
    change and the thermal loss; ``closure_j`` = in − out − leakage − (port work into the gas), float noise."""
    pm = vehicle.ddpm
    t = series.index.to_numpy(float)
    dt = np.diff(t)
    p = series["hp_pressure_pa"].to_numpy(float)
    temp = series["gas_temp_k"].to_numpy(float)
    mode = series["mode"].to_numpy(int)[:-1]
    dp = np.maximum(p[:-1] - pm.lp_pressure_pa, 0.0)   # the core uses the pressure at the interval start
    e_in, e_out = (float(np.sum(e)) for e in port_energies_j(vehicle, series))
    coeffs = ddpm.coefficients_for(vehicle)
    delay = pm.isolation_valve_close_delay_s
    if delay is None:
        leaks = (mode != 0) | ddpm.leaks_when_idle(vehicle)
    else:  # the core's valve: open while stroking and until the close delay after the last stroke ended
        stroked = series["pm_displacement_fraction"].to_numpy(float)[:-1] != 0.0
        ends = np.where(stroked, t[1:], -np.inf)
        last_end = np.maximum.accumulate(np.r_[-np.inf, ends[:-1]])
        leaks = (mode != 0) | (t[:-1] - last_end < delay)
    q_leak = np.array([ddpm.leakage_flow_m3_per_s(x, coeffs, pm.leakage_scale) for x in dp]) * leaks
    e_leak = float(np.sum(dp * q_leak * dt))
    v_gas = np.asarray(accumulator.gas_volume_m3(vehicle, p, temp), float)
    # oil volume into the gas side per interval, from the state (independent of the core's counters)
    dv_oil = v_gas[:-1] - v_gas[1:]
    port_work = float(np.sum(dp * dv_oil))
    gas_work = float(np.sum(0.5 * (p[:-1] + p[1:]) * dv_oil))   # trapezoid p·dV on the gas
    e0 = float(accumulator.stored_energy_j(vehicle, p[0], temp[0]))
    e1 = float(accumulator.stored_energy_j(vehicle, p[-1], temp[-1]))
    return {"in_j": e_in, "out_j": e_out, "leakage_j": e_leak, "port_work_into_gas_j": port_work,
            "gas_work_j": gas_work, "stored_change_j": e1 - e0,
            "thermal_loss_j": gas_work - (e1 - e0),
            "closure_j": e_in - e_out - e_leak - port_work}


def friction_braking(vehicle: Vehicle, series: pd.DataFrame) -> dict[str, float]:
    """Friction-braked energy [J] left, by reason: slow (below the regeneration speed, incl. the clutch
    open near standstill), shift window, accumulator full, and the rest (DDPM torque/power limit)."""
    t = series.index.to_numpy(float)
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[:-1] + v[1:])
    e = series["friction_brake_force_n"].to_numpy(float)[:-1] * v_mid * dt
    p = series["hp_pressure_pa"].to_numpy(float)[:-1]
    _, p_max = accumulator.pressure_limits_pa(vehicle)
    slow = v_mid <= vehicle.controller.regen_min_speed_m_per_s
    shift = series["shifting"].to_numpy(bool)[:-1] & ~slow
    full = (p >= p_max - FULL_MARGIN_PA) & ~slow & ~shift
    rest = ~(slow | shift | full)
    return {"total_j": float(e.sum()), "slow_j": float(e[slow].sum()), "shift_j": float(e[shift].sum()),
            "full_j": float(e[full].sum()), "torque_limit_j": float(e[rest].sum())}


def stop_end_pressures_pa(series: pd.DataFrame) -> list[float]:
    """Accumulator pressure [Pa] at the end of each stop (the sample where the truck moves off)."""
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    p = series["hp_pressure_pa"].to_numpy(float)
    v_mid = 0.5 * (v[:-1] + v[1:])
    return [float(p[b]) for a, b in _runs(v_mid <= STANDSTILL_M_PER_S) if b < v_mid.size and a > 0]


def _brakings_to_stop(vehicle: Vehicle, series: pd.DataFrame) -> list[tuple[int, int]]:
    """[start, end) interval ranges of each braking that ends in a stop (the demand negative throughout)."""
    t = series.index.to_numpy(float)
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    v_mid = 0.5 * (v[:-1] + v[1:])
    f = wheel_demand_n(vehicle, t, v)
    out = []
    for a, _ in _runs(v_mid <= STANDSTILL_M_PER_S):
        k = a - 1
        if k < 0 or f[k] >= 0.0:
            continue
        while k > 0 and f[k - 1] < 0.0 and v_mid[k - 1] > STANDSTILL_M_PER_S:
            k -= 1
        out.append((k, a))
    return out


def braking_start_pressures_pa(vehicle: Vehicle, series: pd.DataFrame) -> list[float]:
    """Accumulator pressure [Pa] where each braking to a stop begins (the last time the demand turned
    negative before the stop): p_min there means the controller emptied the store before the stop."""
    p = series["hp_pressure_pa"].to_numpy(float)
    return [float(p[a]) for a, _ in _brakings_to_stop(vehicle, series)]


def braking_energies_j(vehicle: Vehicle, series: pd.DataFrame) -> list[dict[str, float]]:
    """Per braking to a stop: the braking energy the wheels ask for (−∫F·v, road load already deducted),
    what the accumulator took at the port, and what the friction brakes took [J]."""
    t = series.index.to_numpy(float)
    v = series["vehicle_speed_m_per_s"].to_numpy(float)
    dt = np.diff(t)
    v_mid = 0.5 * (v[:-1] + v[1:])
    f = wheel_demand_n(vehicle, t, v)
    absorbed, _ = port_energies_j(vehicle, series)
    fb = series["friction_brake_force_n"].to_numpy(float)[:-1] * v_mid * dt
    return [{"wheel_j": float(-np.sum((f * v_mid * dt)[a:b])), "absorbed_j": float(absorbed[a:b].sum()),
             "friction_j": float(fb[a:b].sum())} for a, b in _brakings_to_stop(vehicle, series)]


def decompose(vehicle: Vehicle, series: pd.DataFrame, summary: SimSummary | None = None) -> dict[str, Any]:
    """Everything above for one run (SI); with ``summary``, the fuel closure against the run's total."""
    fuel = fuel_by_phase_kg(vehicle, series)
    out: dict[str, Any] = {"fuel_by_phase_kg": fuel, "fuel_kg": float(sum(fuel.values())),
                           "engine_off": engine_off(series), "friction_braking": friction_braking(vehicle, series)}
    if vehicle.ddpm.enabled:
        out["accumulator"] = accumulator_energy(vehicle, series)
        out["stop_end_pressure_pa"] = stop_end_pressures_pa(series)
        out["braking_start_pressure_pa"] = braking_start_pressures_pa(vehicle, series)
        out["brakings_to_stop"] = braking_energies_j(vehicle, series)
    if summary is not None:
        cs = summary.charge_sustaining
        out["charge_correction_kg"] = float(cs.fuel_correction_kg) if cs is not None else 0.0
        out["fuel_closure_kg"] = out["fuel_kg"] + out["charge_correction_kg"] - float(summary.fuel_kg)
        out["n_restarts"] = summary.n_restarts
    return out
