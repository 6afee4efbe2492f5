"""Where the fuel's energy went over a measured cycle, for the report's Sankey diagram.

Pure functions over a cycle's canonical frame (SI). The balance at the wheel is

    P_tr = (m_eff · dv/dt + F0 + F1·v + F2·v²) · v

split into its positive part (energy delivered to the wheels) and its negative part (braking demand).
Over a cycle, ∫P_tr⁺ − ∫P_tr⁻ = ΔKE + road-load work, so the wheel energy divides exactly into road load
(+ the small change in kinetic energy) and braking. Engine work is ∫max(T·ω, 0) from CAN; the
accumulator's share is the DDPM shaft energy ∫T·ω where torque is logged, else the hydraulic energy
∫Δp·Q from pressure, shaft speed and displacement fraction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from hhvalid.roadload import road_load_force_n


@dataclass(frozen=True)
class EnergyFlow:
    """Energies over one cycle [J]."""

    fuel_j: float
    engine_work_j: float
    accumulator_delivered_j: float
    accumulator_absorbed_j: float
    wheel_positive_j: float
    braking_j: float
    accumulator_basis: str  # "shaft ∫T·ω", "hydraulic ∫Δp·Q" or "not logged"

    def __add__(self, other: EnergyFlow) -> EnergyFlow:
        values = {f: getattr(self, f) + getattr(other, f) for f in _NUMERIC}
        return EnergyFlow(**values, accumulator_basis=self.accumulator_basis)

    def scaled(self, k: float) -> EnergyFlow:
        values = {f: getattr(self, f) * k for f in _NUMERIC}
        return EnergyFlow(**values, accumulator_basis=self.accumulator_basis)


_NUMERIC = ("fuel_j", "engine_work_j", "accumulator_delivered_j", "accumulator_absorbed_j",
            "wheel_positive_j", "braking_j")

NODES = ("fuel", "engine losses", "engine shaft", "accumulator → driveline", "driveline losses & auxiliaries",
         "wheels", "road load (+ΔKE)", "braking", "accumulator ← regeneration", "friction brakes")


def _integral(y: np.ndarray, t: np.ndarray) -> float:
    y = np.nan_to_num(np.asarray(y, float))
    return float(np.trapezoid(y, t)) if t.size > 1 else 0.0


def tractive_power_w(time_s: np.ndarray, speed_m_per_s: np.ndarray, mass_eff_kg: float, f0_n: float,
                     f1_n_per_m_per_s: float, f2_n_per_m2_per_s2: float) -> np.ndarray:
    """Power at the wheels needed to follow the measured speed [W] (positive = driving)."""
    v = np.nan_to_num(np.asarray(speed_m_per_s, float))
    accel = np.gradient(v, time_s) if v.size > 1 else np.zeros_like(v)
    force = mass_eff_kg * accel + road_load_force_n(v, f0_n, f1_n_per_m_per_s, f2_n_per_m2_per_s2)
    return force * v  # type: ignore[no-any-return]


def cycle_energy_flow(frame: pd.DataFrame, *, mass_eff_kg: float, f0_n: float, f1_n_per_m_per_s: float,
                      f2_n_per_m2_per_s2: float, fuel_kg: float, lhv_j_per_kg: float,
                      ddpm_displacement_m3_per_rev: float | None = None) -> EnergyFlow:
    """The energy flows of one measured cycle (frame indexed by time_s, canonical SI columns)."""
    t = np.asarray(frame.index, float)
    p_tr = tractive_power_w(t, frame["vehicle_speed_m_per_s"].to_numpy(), mass_eff_kg, f0_n,
                            f1_n_per_m_per_s, f2_n_per_m2_per_s2)
    engine = 0.0
    if {"engine_torque_nm", "engine_speed_rad_per_s"} <= set(frame.columns):
        engine = _integral(np.maximum(frame["engine_torque_nm"] * frame["engine_speed_rad_per_s"], 0.0), t)
    delivered = absorbed = 0.0
    basis = "not logged"
    if {"pm_torque_nm", "pm_shaft_speed_rad_per_s"} <= set(frame.columns):
        p_pm = (frame["pm_torque_nm"] * frame["pm_shaft_speed_rad_per_s"]).to_numpy()
        delivered, absorbed = _integral(np.maximum(p_pm, 0.0), t), _integral(np.maximum(-p_pm, 0.0), t)
        basis = "shaft ∫T·ω"
    elif ddpm_displacement_m3_per_rev and {"hp_pressure_pa", "pm_shaft_speed_rad_per_s",
                                           "pm_displacement_fraction"} <= set(frame.columns):
        lp = frame["lp_pressure_pa"] if "lp_pressure_pa" in frame.columns else 0.0
        q_m3_per_s = (frame["pm_displacement_fraction"] * ddpm_displacement_m3_per_rev
                      * frame["pm_shaft_speed_rad_per_s"] / (2.0 * np.pi))
        p_h = ((frame["hp_pressure_pa"] - lp) * q_m3_per_s).to_numpy()
        delivered, absorbed = _integral(np.maximum(p_h, 0.0), t), _integral(np.maximum(-p_h, 0.0), t)
        basis = "hydraulic ∫Δp·Q"
    return EnergyFlow(fuel_j=fuel_kg * lhv_j_per_kg, engine_work_j=engine, accumulator_delivered_j=delivered,
                      accumulator_absorbed_j=absorbed, wheel_positive_j=_integral(np.maximum(p_tr, 0.0), t),
                      braking_j=_integral(np.maximum(-p_tr, 0.0), t), accumulator_basis=basis)


def sankey_links(flow: EnergyFlow) -> list[tuple[int, int, float]]:
    """Links (source, target, J) between :data:`NODES`; each split is clipped so no link is negative."""
    e = flow
    acc_to_wheels = min(e.accumulator_delivered_j, e.wheel_positive_j)
    engine_to_wheels = max(e.wheel_positive_j - acc_to_wheels, 0.0)
    regen = min(e.accumulator_absorbed_j, e.braking_j)
    links = [
        (0, 2, e.engine_work_j),
        (0, 1, max(e.fuel_j - e.engine_work_j, 0.0)),
        (2, 5, min(engine_to_wheels, e.engine_work_j)),
        (2, 4, max(e.engine_work_j - engine_to_wheels, 0.0)),
        (3, 5, acc_to_wheels),
        (5, 6, max(e.wheel_positive_j - e.braking_j, 0.0)),
        (5, 7, e.braking_j),
        (7, 8, regen),
        (7, 9, max(e.braking_j - regen, 0.0)),
    ]
    return [(s, d, v) for s, d, v in links if v > 0.0]
