"""Accumulator energy from the logs, the stored-energy correction, closure and the pre-charge check.

Test energy (docs/design.md §2): hydraulic power at the DDPM ports ``P = (p_HP − p_LP)·Q`` with the
*commanded* flow ``Q = x·D·ω/2π`` (x displacement fraction, + motoring; D displacement per rev; ω DDPM
shaft speed). ``delivered`` integrates P > 0 (motoring: energy taken from the accumulator),
``absorbed`` integrates −P for P < 0 (regeneration). The commanded flow ignores leakage (a DD machine
loses a few per cent volumetrically), which the uncertainty states. Where only the DDPM shaft torque is
logged, the shaft energy ∫T·ω is used instead and the result says so (``method``): it contains the
DDPM losses, so it is smaller than the hydraulic energy when motoring and larger when pumping. The model
is then read at its shaft too (:func:`model_energy`): the two bases differ by the DDPM's efficiency,
about 7 % of the delivered energy over JE05 midtown, which would otherwise read as a model error. A
torque the manifest marks ``basis = "ideal"`` (the controller's estimate x·D·Δp/2π, no losses) gives the
hydraulic energy, and the model is read hydraulically.

Stored-energy correction (SAE J2711 style): a cycle that ends with less stored energy than it began
with borrowed that energy; its fuel is charged with the fuel the engine would have burnt to put it back,
``Δm = −ΔE_stored / (e·η_PTO·η_pump·LHV)`` (e the engine's marginal efficiency, ``engine.willans_slope``;
η_pump = PUMP_EFFICIENCY). Test and model are both corrected with their own ΔE_stored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hhvalid import units as u
from hhvalid.errors import HhvalidError
from hhvalid.model import gas
from hhvalid.model.simulate import SimSummary
from hhvalid.validate.uncertainty import t_interval
from hhvalid.vehicle import Vehicle

#: DDPM pumping efficiency for the stored-energy correction: "> 90 % over most of the map" (docs/physics.md §3.2)
PUMP_EFFICIENCY = 0.90
#: relative standard uncertainty of the commanded-flow energy (DD volumetric losses of a few per cent,
#: docs/physics.md §3.2 "apparent displacement shrinks with pressure ... 2–5 %")
FLOW_ENERGY_REL_U = 0.03
#: regen events shorter than this or adding less oil are not used for the pre-charge check
MIN_EVENT_S = 2.0
MIN_EVENT_OIL_M3 = 1.0e-3


HYDRAULIC = "hydraulic ∫Δp·Q"
SHAFT = "shaft ∫T·ω (only torque logged)"
IDEAL_TORQUE = "hydraulic ∫T·ω (only the controller's lossless torque estimate logged)"


@dataclass(frozen=True)
class AccumulatorEnergy:
    delivered_j: float
    absorbed_j: float
    method: str   # HYDRAULIC, SHAFT or IDEAL_TORQUE

    @property
    def net_out_j(self) -> float:
        return self.delivered_j - self.absorbed_j


def _trapz_pos_neg(t: np.ndarray, power: np.ndarray) -> tuple[float, float]:
    p = np.nan_to_num(power)
    dt = np.diff(t)
    mid = 0.5 * (p[1:] + p[:-1])
    pos = np.where(mid > 0, mid, 0.0)
    neg = np.where(mid < 0, -mid, 0.0)
    return float(np.sum(pos * dt)), float(np.sum(neg * dt))


def hydraulic_power_w(frame: pd.DataFrame, vehicle: Vehicle) -> pd.Series | None:
    """(p_HP − p_LP)·x·D·ω/2π [W] (+ = motoring), or None when a needed signal is not logged."""
    need = ("hp_pressure_pa", "pm_displacement_fraction", "pm_shaft_speed_rad_per_s")
    if not all(c in frame.columns for c in need):
        return None
    lp = frame["lp_pressure_pa"] if "lp_pressure_pa" in frame.columns else vehicle.ddpm.lp_pressure_pa
    dp = frame["hp_pressure_pa"] - lp
    q = frame["pm_displacement_fraction"] * vehicle.ddpm.displacement_m3_per_rev \
        * frame["pm_shaft_speed_rad_per_s"] / (2.0 * math.pi)
    return dp * q


def accumulator_energy(frame: pd.DataFrame, vehicle: Vehicle, torque_basis: str = "shaft") -> AccumulatorEnergy:
    """Energy delivered (motoring) and absorbed (regeneration) over a frame [J] (module docstring);
    ``torque_basis``: what a logged ``pm_torque_nm`` is (the manifest channel's ``basis``)."""
    t = frame.index.to_numpy(dtype=float)
    power = hydraulic_power_w(frame, vehicle)
    if power is not None:
        d, a = _trapz_pos_neg(t, power.to_numpy(float))
        return AccumulatorEnergy(d, a, HYDRAULIC)
    if "pm_torque_nm" in frame.columns and "pm_shaft_speed_rad_per_s" in frame.columns:
        d, a = _trapz_pos_neg(t, (frame["pm_torque_nm"] * frame["pm_shaft_speed_rad_per_s"]).to_numpy(float))
        return AccumulatorEnergy(d, a, IDEAL_TORQUE if torque_basis == "ideal" else SHAFT)
    raise HhvalidError("accumulator energy needs HP pressure, DDPM displacement and shaft speed "
                       "(or DDPM torque and shaft speed)", field="pm_displacement_fraction",
                       hint="map these signals in the manifest")


def model_energy(summary: SimSummary, method: str) -> AccumulatorEnergy:
    """The model's delivered and absorbed energy on the basis ``method`` the test's was measured on."""
    if method == SHAFT:
        return AccumulatorEnergy(summary.pm_shaft_delivered_j, summary.pm_shaft_absorbed_j, method)
    return AccumulatorEnergy(summary.acc_delivered_j, summary.acc_absorbed_j, method)


def fuel_equivalent_kg(delta_stored_j: float, vehicle: Vehicle) -> float:
    """Fuel [kg] the engine would burn to store ``delta_stored_j`` through PTO and pump."""
    chain = vehicle.engine.willans_slope * vehicle.ddpm.pto_efficiency * PUMP_EFFICIENCY
    return delta_stored_j / (chain * vehicle.engine.lhv_j_per_kg)


def corrected_fuel_kg(fuel_kg: float, stored_start_j: float, stored_end_j: float, vehicle: Vehicle) -> float:
    """Fuel corrected to zero net change in stored energy (SAE J2711 style) [kg]."""
    return fuel_kg + fuel_equivalent_kg(stored_start_j - stored_end_j, vehicle)


def closure_pct(energy: AccumulatorEnergy, stored_start_j: float, stored_end_j: float) -> float:
    """Share of the absorbed energy not accounted for by delivery and the change in storage [%].

    ``(absorbed − delivered − ΔE_stored)/absorbed``: heat lost by the gas, leakage and flow errors.
    """
    if energy.absorbed_j <= 0:
        return float("nan")
    return 100.0 * (energy.absorbed_j - energy.delivered_j - (stored_end_j - stored_start_j)) / energy.absorbed_j


@dataclass(frozen=True)
class PrechargeCheck:
    precharge_pa: float            # estimate (median over events)
    ci_pa: tuple[float, float]
    stated_pa: float
    n_events: int
    per_event_pa: tuple[float, ...]

    def to_json(self) -> dict:
        return {"estimate_bar": self.precharge_pa / u.BAR, "ci_bar": [c / u.BAR for c in self.ci_pa],
                "stated_bar": self.stated_pa / u.BAR, "n_events": self.n_events,
                "differs": bool(not (self.ci_pa[0] <= self.stated_pa <= self.ci_pa[1])),
                "per_event_bar": [p / u.BAR for p in self.per_event_pa]}


def precharge_check(frame: pd.DataFrame, gas_temp_k: np.ndarray, vehicle: Vehicle) -> PrechargeCheck | None:
    """Pre-charge from the p–V of charging (regeneration) events.

    For each event, the oil added ``ΔV = ∫|x|·D·ω/2π dt`` and the gas specific volumes before and after,
    ``v = v(p, T)`` (T reconstructed by :func:`hhvalid.validate.cooling.gas_temperature_k`), give the gas
    mass ``m = ΔV/(v_a − v_b)``; the pre-charge follows as ``P(V0,eff/m, T_precharge)``. Commanded flow
    ignores pump leakage, so a leaky pump reads as a *higher* gas mass, i.e. a higher pre-charge.
    """
    need = ("hp_pressure_pa", "pm_displacement_fraction", "pm_shaft_speed_rad_per_s")
    if not all(c in frame.columns for c in need):
        return None
    acc = vehicle.accumulator
    t = frame.index.to_numpy(float)
    p = frame["hp_pressure_pa"].to_numpy(float)
    x = np.nan_to_num(frame["pm_displacement_fraction"].to_numpy(float))
    q = np.clip(-x, 0.0, None) * vehicle.ddpm.displacement_m3_per_rev \
        * np.nan_to_num(frame["pm_shaft_speed_rad_per_s"].to_numpy(float)) / (2.0 * math.pi)
    pumping = x < -0.02
    edges = np.flatnonzero(np.diff(np.r_[0, pumping.astype(np.int8), 0]))
    v0_eff = acc.volume_m3 * (1.0 - acc.foam_solid_fraction)
    est = []
    for a, b in zip(edges[::2], edges[1::2]):
        a0, b1 = max(a - 1, 0), min(b, t.size - 1)
        if t[b1] - t[a0] < MIN_EVENT_S:
            continue
        dv_oil = float(np.sum(0.5 * (q[a0 + 1:b1 + 1] + q[a0:b1]) * np.diff(t[a0:b1 + 1])))
        if dv_oil < MIN_EVENT_OIL_M3 or not (np.isfinite(p[a0]) and np.isfinite(p[b1])):
            continue
        va = float(gas.specific_volume_scalar(p[a0], gas_temp_k[a0]))
        vb = float(gas.specific_volume_scalar(p[b1], gas_temp_k[b1]))
        if va <= vb:
            continue
        mass = dv_oil / (va - vb)
        est.append(float(gas.pressure_pa_scalar(v0_eff / mass, acc.precharge_temp_k)))
    if len(est) < 2:
        return None
    arr = np.array(est)

    lo, hi = t_interval(list(arr))
    return PrechargeCheck(float(np.median(arr)), (lo, hi), acc.precharge_pa, len(est), tuple(est))
