"""Validation of one measured cycle: fuel economy and accumulator energy, test vs model, with V&V 20 parts.

Per cycle the model runs four times on the measured speed: nominal; test mass + u(mass); road load
× (1 + u(road load)) (F0, F1, F2 together: a dyno's coefficients come from one coast-down and move
together); and on half the time step (numerical uncertainty by step halving, ``u_num = |S(Δt) − S(Δt/2)|``).
``u_input`` adds the mass and road-load sensitivities in quadrature (GUM 5.1.2).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.drivesignals import shift_events
from hhvalid.errors import HhvalidError
from hhvalid.model.accumulator import stored_energy_j
from hhvalid.model.simulate import SimResult, SimSummary
from hhvalid.stats.comparison import VV20
from hhvalid.validate.energy import (
    FLOW_ENERGY_REL_U,
    AccumulatorEnergy,
    accumulator_energy,
    closure_pct,
    corrected_fuel_kg,
    model_energy,
)
from hhvalid.validate.records import CycleAccumulator, CycleCorrected, CycleRecord
from hhvalid.validate.simulation import cumulative_fuel_kg, simulate_cycle
from hhvalid.validate.uncertainty import fuel_measurement_u_kg, km_per_l
from hhvalid.vehicle import Vehicle

TRACE_STEP_S = 0.5  # traces kept for the report (the report decimates further)


@dataclass(frozen=True)
class CycleValidation:
    cycle: CycleData
    record: CycleRecord              # its to_json() is the row of validation.json configurations.<c>.cycles[]
    trace: pd.DataFrame              # test vs model traces for the report
    sim: SimResult                   # the nominal run
    sensitivity: dict[str, SimSummary]  # name → summary of the perturbed runs


def _distance_m(cycle: CycleData) -> float:
    t = cycle.frame.index.to_numpy(float)
    v = np.clip(cycle.frame["vehicle_speed_m_per_s"].interpolate(limit_direction="both").to_numpy(float), 0, None)
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)))


def sensitivity_vehicles(prep: PreparedCampaign, veh: Vehicle) -> dict[str, Vehicle]:
    """The perturbed vehicles of the input-uncertainty runs (module docstring)."""
    unc = prep.manifest.uncertainty
    k = 1.0 + unc.road_load_pct / 100.0
    rl = veh.road_load
    return {"mass": veh.with_overrides({"mass.test_mass_kg": veh.mass.test_mass_kg + unc.mass_kg}),
            "road_load": veh.with_overrides({"road_load.f0_n": rl.f0_n * k,
                                             "road_load.f1_n_per_m_per_s": rl.f1_n_per_m_per_s * k,
                                             "road_load.f2_n_per_m2_per_s2": rl.f2_n_per_m2_per_s2 * k})}


def _stored_test_j(veh: Vehicle, cycle: CycleData, gas_temp: tuple[float, float] | None) -> tuple[float, float]:
    """Stored energy at the cycle start and end from the measured pressure [J] (gas T reconstructed)."""

    p = cycle.frame["hp_pressure_pa"].interpolate(limit_direction="both").to_numpy(float)
    n = max(1, int(round(1.0 / max(float(np.median(np.diff(cycle.frame.index.to_numpy(float)))), 1e-3))))
    p0, p1 = float(np.median(p[:n])), float(np.median(p[-n:]))
    t0, t1 = gas_temp if gas_temp is not None else (None, None)
    return float(stored_energy_j(veh, p0, t0)), float(stored_energy_j(veh, p1, t1))


def validate_cycle(prep: PreparedCampaign, cycle: CycleData, veh: Vehicle, *, sensitivity: bool = True,
                   gas_temp_k: tuple[float, float] | None = None) -> CycleValidation:
    """Test vs model for one cycle. ``gas_temp_k``: reconstructed gas temperature at start and end [K]."""
    if cycle.measured_fuel_kg is None or not cycle.measured_fuel_kg > 0:
        raise HhvalidError(f"cycle {cycle.key} has no measured fuel", field="fuel_sheet",
                           hint="check the fuel sheet row of this cycle")
    rho = prep.manifest.fuel.density_kg_per_m3
    sim = simulate_cycle(veh, cycle)
    s = sim.summary
    dist = _distance_m(cycle)
    d_kg = float(cycle.measured_fuel_kg)
    fe_t = float(km_per_l(dist, d_kg, rho))
    fe_m = float(km_per_l(s.distance_m, s.fuel_kg, rho))
    u_d_kg = fuel_measurement_u_kg(prep, cycle)
    sens: dict[str, SimSummary] = {}
    u_in_fe = u_num_fe = 0.0
    if sensitivity:
        for name, v in sensitivity_vehicles(prep, veh).items():
            sens[name] = simulate_cycle(v, cycle).summary
        raster = float(np.median(np.diff(cycle.frame.index.to_numpy(float))))
        sens["half_step"] = simulate_cycle(veh, cycle, raster_s=raster / 2).summary
        fe_of = {k: float(km_per_l(v.distance_m, v.fuel_kg, rho)) for k, v in sens.items()}
        u_in_fe = math.hypot(fe_of["mass"] - fe_m, fe_of["road_load"] - fe_m)
        u_num_fe = abs(fe_of["half_step"] - fe_m)
    fe = VV20(s=fe_m, d=fe_t, u_num=100.0 * u_num_fe / fe_t, u_input=100.0 * u_in_fe / fe_t,
              u_d=100.0 * u_d_kg / d_kg, relative=True)
    rec = CycleRecord(key=cycle.key, session=cycle.session_id, cycle=cycle.index, distance_m=dist, test_fuel_kg=d_kg,
                      model_fuel_kg=s.fuel_kg, fuel_economy=fe, model_downshifts=s.n_downshifts,
                      trace_miss_s=s.trace_miss.duration_s, j2951=dict(cycle.j2951),
                      test_downshifts=_test_downshifts(cycle) if "gear" in cycle.frame.columns else None)
    if cycle.configuration == "hybrid" and veh.ddpm.enabled:
        corrected, acc = _hybrid_part(prep, cycle, veh, sim, sens, gas_temp_k, d_kg, dist, rho)
        rec = dataclasses.replace(rec, corrected=corrected, accumulator=acc)
    return CycleValidation(cycle, rec, _trace(cycle, sim), sim, sens)


def _test_downshifts(cycle: CycleData) -> int:
    """Logged downshifts: an AMT's current gear reads 0 through every shift, so the engaged gear after is
    compared with the one before (3 → 0 → 2 is one, 2 → 0 → 3 none); a stop is not a shift."""
    fr = cycle.frame
    speed = fr["vehicle_speed_m_per_s"].to_numpy(float) if "vehicle_speed_m_per_s" in fr.columns else None
    return shift_events(fr.index.to_numpy(float), fr["gear"].to_numpy(float), speed).n_downshifts


def _hybrid_part(prep: PreparedCampaign, cycle: CycleData, veh: Vehicle, sim: SimResult,
                 sens: dict[str, SimSummary], gas_temp_k: tuple[float, float] | None, d_kg: float, dist: float,
                 rho: float) -> tuple[CycleCorrected, CycleAccumulator | None]:
    s = sim.summary
    e_t0, e_t1 = _stored_test_j(veh, cycle, gas_temp_k)
    e_m0, e_m1 = float(s.stored_energy_start_j), float(s.stored_energy_end_j)
    d_corr = corrected_fuel_kg(d_kg, e_t0, e_t1, veh)
    s_corr = corrected_fuel_kg(s.fuel_kg, e_m0, e_m1, veh)
    fe_tc, fe_mc = float(km_per_l(dist, d_corr, rho)), float(km_per_l(s.distance_m, s_corr, rho))
    corrected = CycleCorrected(test_km_per_l=fe_tc, model_km_per_l=fe_mc, test_stored_change_j=e_t1 - e_t0,
                               model_stored_change_j=e_m1 - e_m0, test_fuel_kg=d_corr, model_fuel_kg=s_corr)
    try:
        torque = prep.manifest.channels.get("pm_torque_nm")
        basis = torque.basis if torque is not None and torque.basis is not None else "shaft"
        e_test: AccumulatorEnergy | None = accumulator_energy(cycle.frame, veh, basis)
    except HhvalidError:
        e_test = None
    if e_test is None:
        return corrected, None
    # the model read on the test's basis: shaft energy against shaft energy where only torque is logged
    e_model = model_energy(s, e_test.method)
    u_in = u_num = 0.0
    if sens:
        u_in = math.hypot(model_energy(sens["mass"], e_test.method).delivered_j - e_model.delivered_j,
                          model_energy(sens["road_load"], e_test.method).delivered_j - e_model.delivered_j)
        u_num = abs(model_energy(sens["half_step"], e_test.method).delivered_j - e_model.delivered_j)
    delivered = VV20(s=e_model.delivered_j, d=e_test.delivered_j, u_num=u_num, u_input=u_in,
                     u_d=FLOW_ENERGY_REL_U * e_test.delivered_j)
    return corrected, CycleAccumulator(
        method=e_test.method, delivered=delivered, test_absorbed_j=e_test.absorbed_j,
        model_absorbed_j=e_model.absorbed_j, test_closure_pct=closure_pct(e_test, e_t0, e_t1),
        model_closure_pct=closure_pct(e_model, e_m0, e_m1))


def _trace(cycle: CycleData, sim: SimResult) -> pd.DataFrame:
    """Test vs model on a TRACE_STEP_S grid: cumulative fuel [kg], HP pressure [Pa], gear, speed [m/s]."""
    ser = sim.series
    if ser is None:
        raise ValueError("the test vs model trace needs the run's time series (simulate with_series=True)")
    t_m = ser.index.to_numpy(float)
    t_t = cycle.frame.index.to_numpy(float)
    t_t = t_t - t_t[0]
    grid = np.arange(0.0, min(t_m[-1], t_t[-1]) + 1e-9, TRACE_STEP_S)
    out = {"time_s": grid}

    def samp(t: np.ndarray, y: np.ndarray, held: bool = False) -> np.ndarray:
        ok = np.isfinite(y)
        if ok.sum() < 2:
            return np.full(grid.size, np.nan)
        if held:
            idx = np.clip(np.searchsorted(t[ok], grid, side="right") - 1, 0, ok.sum() - 1)
            return y[ok][idx]
        return np.interp(grid, t[ok], y[ok])

    if "fuel_rate_kg_per_s" in cycle.frame.columns:
        cum = cumulative_fuel_kg(cycle.frame)
        if cycle.measured_fuel_kg and cum[-1] > 0:
            cum = cum * (cycle.measured_fuel_kg / cum[-1])  # shape from calibrated CAN, total = D
        out["test_fuel_kg"] = samp(t_t, cum)
    out["model_fuel_kg"] = samp(t_m, cumulative_fuel_kg(ser, rule="left"))
    out["test_speed_m_per_s"] = samp(t_t, cycle.frame["vehicle_speed_m_per_s"].to_numpy(float))
    if "hp_pressure_pa" in cycle.frame.columns:
        out["test_hp_pressure_pa"] = samp(t_t, cycle.frame["hp_pressure_pa"].to_numpy(float))
    if cycle.configuration == "hybrid":
        out["model_hp_pressure_pa"] = samp(t_m, ser["hp_pressure_pa"].to_numpy(float))
    if "gear" in cycle.frame.columns:
        out["test_gear"] = samp(t_t, cycle.frame["gear"].to_numpy(float), held=True)
    out["model_gear"] = samp(t_m, ser["gear"].to_numpy(float), held=True)
    return pd.DataFrame(out)
