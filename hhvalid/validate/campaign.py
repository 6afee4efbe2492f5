"""``validate_campaign``: the paper's validation tables from a prepared campaign, with V&V 20 uncertainty.

Aggregation over cycles. A configuration's fuel economy is the mean of its cycles' km/l (the paper's
"averaged over the three back-to-back cycles"). For the mean, ``u_D`` is random per cycle
(``√Σu²/n``), while ``u_input`` and ``u_num`` are systematic (the same inputs and solver for every
cycle), so their per-cycle values are averaged, not reduced by √n. The hybrid improvement is
``FE_h/FE_b − 1`` of the means, for test and model alike. Its u_D propagates both configurations' u_D
(GUM first order, independent); its u_input and u_num come from the perturbed runs applied to *both*
configurations at once (a mass or road-load error moves both, and largely cancels in the ratio). Its
test CI adds the cycle-to-cycle scatter of each configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from hhvalid import units as u
from hhvalid.contracts import CycleData, FuelFit, PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.stats.comparison import VV20
from hhvalid.validate import cooling as cool
from hhvalid.validate.cycle import CycleValidation, validate_cycle
from hhvalid.validate.energy import precharge_check
from hhvalid.validate.records import (
    AccumulatorValidation,
    ConfigurationValidation,
    CoolingValidation,
    CorrectedEconomy,
    CycleRecord,
    ImprovementPair,
    ImprovementValidation,
    ModelSag,
    SessionPrecharge,
)
from hhvalid.validate.simulation import cycle_vehicle
from hhvalid.validate.uncertainty import cov_pct, improvement_pct, improvement_u_pct, km_per_l
from hhvalid.vehicle import Vehicle

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ValidationResult:
    """The validation of one campaign against one variant; ``to_json()`` is ``validation.json``.

    A block that is not available (no hybrid, or no baseline, configuration; no accumulator signal; no
    cooling window) is None. ``traces`` and ``cycles`` are for the report and are not written.
    """

    campaign: str
    variant: str
    vehicle: str
    configurations: dict[str, ConfigurationValidation]
    fuel_fit: FuelFit | None
    improvement: ImprovementValidation | None = None
    accumulator_energy: AccumulatorValidation | None = None
    cooling: CoolingValidation | None = None
    calibration_level: int = 0    # the vehicle's parameters as given
    traces: dict[str, pd.DataFrame] = field(default_factory=dict)
    cycles: tuple[CycleValidation, ...] = ()

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"schema_version": SCHEMA_VERSION, "campaign": self.campaign, "variant": self.variant,
                               "vehicle": self.vehicle, "calibration_level": self.calibration_level,
                               "configurations": {k: c.to_json() for k, c in self.configurations.items()},
                               "fuel_fit": _fuel_fit_json(self.fuel_fit)}
        for name in ("improvement", "accumulator_energy", "cooling"):
            block = getattr(self, name)
            if block is not None:
                out[name] = block.to_json()
        out["repeatability"] = {cfg: {"fe_cov_pct": c.repeatability_cov_pct, "distance_cov_pct": c.distance_cov_pct}
                                for cfg, c in self.configurations.items()}
        return out


def _fuel_fit_json(f: FuelFit | None) -> dict[str, Any] | None:
    if f is None:
        return None
    return {"a": f.a, "a_se": f.a_se, "b_kg_per_s": f.b_kg_per_s, "b_kept": f.b_kept, "b_test": f.b_test,
            "n": f.n, "residual_se_kg": f.residual_se_kg}


def _configuration(recs: list[CycleRecord]) -> ConfigurationValidation:
    """Aggregate per-cycle rows of one configuration (module docstring)."""
    n = len(recs)
    fe_t = float(np.mean([r.test_km_per_l for r in recs]))
    fe_m = float(np.mean([r.model_km_per_l for r in recs]))
    u_d = math.sqrt(sum(r.fuel_economy.u_d ** 2 for r in recs)) / n
    u_in = float(np.mean([r.fuel_economy.u_input for r in recs]))
    u_num = float(np.mean([r.fuel_economy.u_num for r in recs]))
    corr = [r.corrected for r in recs if r.corrected is not None]
    corrected = None
    if len(corr) == n:
        corrected = CorrectedEconomy(test_km_per_l=float(np.mean([c.test_km_per_l for c in corr])),
                                     model_km_per_l=float(np.mean([c.model_km_per_l for c in corr])))
    return ConfigurationValidation(
        cycles=tuple(recs), fuel_economy=VV20(s=fe_m, d=fe_t, u_num=u_num, u_input=u_in, u_d=u_d, relative=True),
        repeatability_cov_pct=cov_pct([r.test_km_per_l for r in recs]),
        distance_cov_pct=cov_pct([r.distance_m for r in recs]), corrected=corrected)


def _scatter_pct(recs: tuple[CycleRecord, ...]) -> float:
    """Standard error of the mean test km/l from the cycle-to-cycle scatter [% of the mean]."""
    v = np.array([r.test_km_per_l for r in recs])
    return float(100.0 * v.std(ddof=1) / math.sqrt(v.size) / v.mean()) if v.size > 1 else 0.0


def _improvement(base: CorrectedEconomy, hyb: CorrectedEconomy) -> ImprovementPair:
    return ImprovementPair(test_pct=improvement_pct(hyb.test_km_per_l, base.test_km_per_l),
                           model_pct=improvement_pct(hyb.model_km_per_l, base.model_km_per_l))


def _economy(c: ConfigurationValidation) -> CorrectedEconomy:
    return CorrectedEconomy(test_km_per_l=c.fuel_economy.d, model_km_per_l=c.fuel_economy.s)


def _sensitivity_improvement(cvs: list[CycleValidation], rho: float) -> dict[str, float]:
    """Model improvement [points] change under each perturbed run, both configurations perturbed alike."""

    def mean_fe(cfg: str, run: str | None) -> float:
        vals = []
        for c in cvs:
            if c.cycle.configuration != cfg:
                continue
            s = c.sim.summary if run is None else c.sensitivity[run]
            vals.append(float(km_per_l(s.distance_m, s.fuel_kg, rho)))
        return float(np.mean(vals))

    if not all(c.sensitivity for c in cvs):
        return {}
    nominal = improvement_pct(mean_fe("hybrid", None), mean_fe("baseline", None))
    return {run: improvement_pct(mean_fe("hybrid", run), mean_fe("baseline", run)) - nominal
            for run in ("mass", "road_load", "half_step")}


def _improvement_validation(base: ConfigurationValidation, hyb: ConfigurationValidation,
                            sens: dict[str, float]) -> ImprovementValidation:
    """u_val of the improvement [points]: u_D propagated from both means (independent); u_input and
    u_num from the perturbed runs, where mass, road load and step change both configurations at once
    (their correlation largely cancels in the ratio), falling back to quadrature when not run."""
    fb, fh = base.fuel_economy.d, hyb.fuel_economy.d
    b, h = base.fuel_economy, hyb.fuel_economy

    def prop(u_h: float, u_b: float) -> float:
        return improvement_u_pct(fh, fh * u_h / 100, fb, fb * u_b / 100)

    u_d = prop(h.u_d, b.u_d)
    if sens:
        u_in, u_num = math.hypot(sens["mass"], sens["road_load"]), abs(sens["half_step"])
    else:
        u_in, u_num = prop(h.u_input, b.u_input), prop(h.u_num, b.u_num)
    sc_b, sc_h = _scatter_pct(base.cycles), _scatter_pct(hyb.cycles)
    u_test = improvement_u_pct(fh, fh * math.hypot(h.u_d, sc_h) / 100, fb, fb * math.hypot(b.u_d, sc_b) / 100)
    pair = _improvement(_economy(base), _economy(hyb))
    corrected = None
    if hyb.corrected is not None:
        corrected = _improvement(base.corrected or _economy(base), hyb.corrected)
    return ImprovementValidation(
        comparison=VV20(s=pair.model_pct, d=pair.test_pct, u_num=u_num, u_input=u_in, u_d=u_d),
        u_test_pct=u_test, corrected=corrected)


def _accumulator(recs: tuple[CycleRecord, ...]) -> AccumulatorValidation | None:
    acc = [r.accumulator for r in recs if r.accumulator is not None]
    if not acc:
        return None
    n = len(acc)
    delivered = VV20(s=float(np.mean([a.delivered.s for a in acc])), d=float(np.mean([a.delivered.d for a in acc])),
                     u_num=float(np.mean([a.delivered.u_num for a in acc])),
                     u_input=float(np.mean([a.delivered.u_input for a in acc])),
                     u_d=math.sqrt(sum(a.delivered.u_d ** 2 for a in acc)) / n)
    return AccumulatorValidation(
        method=acc[0].method, delivered=delivered,
        test_absorbed_j=float(np.mean([a.test_absorbed_j for a in acc])),
        model_absorbed_j=float(np.mean([a.model_absorbed_j for a in acc])),
        test_closure_pct=float(np.nanmean([a.test_closure_pct for a in acc])),
        model_closure_pct=float(np.nanmean([a.model_closure_pct for a in acc])))


def _session_thermal(prep: PreparedCampaign, veh: Vehicle
                     ) -> tuple[list[cool.CoolingFit], dict, list[SessionPrecharge]]:
    """Per hybrid session: τ fit, gas-temperature reconstruction (fitted τ) and the pre-charge check."""
    fits: list[cool.CoolingFit] = []
    checks: list[SessionPrecharge] = []
    temps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    acc = veh.accumulator
    for sd in prep.sessions:
        if sd.configuration != "hybrid" or "hp_pressure_pa" not in sd.frame.columns:
            continue
        if not np.isfinite(sd.frame["hp_pressure_pa"].to_numpy(float)).any():
            continue  # nothing to fit; the cycles of this session carry the problem as flags
        fit = cool.fit_session_tau(sd.session_id, sd.frame, veh)
        t = sd.frame.index.to_numpy(float)
        tau = fit.tau_s if fit is not None else acc.tau_s
        temp = cool.gas_temperature_k(t, sd.frame["hp_pressure_pa"].to_numpy(float), tau, acc.wall_temp_k,
                                      acc.precharge_pa, acc.precharge_temp_k,
                                      tau_pressure_exponent=acc.tau_pressure_exponent)
        temps[sd.session_id] = (t, temp)
        chk = precharge_check(sd.frame, temp, veh)
        if chk is not None:
            checks.append(SessionPrecharge(sd.session_id, chk))
        if fit is not None:
            fits.append(fit)
    return fits, temps, checks


def _cooling(prep: PreparedCampaign, veh: Vehicle, fits: list[cool.CoolingFit], checks: list[SessionPrecharge],
             cvs: list[CycleValidation]) -> CoolingValidation:
    """The ``cooling`` block: pooled and per-session τ, sag test vs fit vs model, plot arrays."""
    frames = {sd.session_id: sd.frame for sd in prep.sessions}
    sags = []
    for fit in fits:
        mine = [c for c in cvs if c.cycle.session_id == fit.session_id]
        sags.append(tuple(_model_sag(w, mine, frames[fit.session_id]) for w in fit.windows))
    tau, ci = cool.pooled_tau(fits)
    return CoolingValidation(tau_s=tau, tau_ci_s=(ci[0], ci[1]), model_tau_s=veh.accumulator.tau_s,
                             method="one τ per session across its standstill-after-charge windows, P∞ from the "
                                    "gas law at wall temperature; pooled inverse-variance in log τ",
                             fits=tuple(fits), sags=tuple(sags), precharge=tuple(checks))


def _model_sag(w: cool.CoolingWindow, cvs: list[CycleValidation], session_frame: pd.DataFrame) -> ModelSag:
    """Model sag over the same window (cycle time = session time − cycle start) and arrays for the plot."""
    t_s = session_frame.index.to_numpy(float)
    m = (t_s >= w.t_start_s) & (t_s <= w.t_end_s)
    grid = np.arange(w.t_start_s, w.t_end_s + 1e-9, 1.0)
    test_pa = np.interp(grid, t_s[m], session_frame["hp_pressure_pa"].to_numpy(float)[m])
    model_pa, sag_bar = None, None
    for c in cvs:  # the last cycle covering the window
        if c.cycle.t_start_logger_s <= w.t_start_s and w.t_end_s <= c.cycle.t_end_logger_s:
            ser = c.sim.series
            if ser is None:
                raise ValueError("the model sag needs the run's time series (simulate with_series=True)")
            tc = grid - c.cycle.t_start_logger_s
            model_pa = np.interp(tc, ser.index.to_numpy(float), ser["hp_pressure_pa"].to_numpy(float))
            sag_bar = float(model_pa[0] - model_pa[-1]) / u.BAR
    return ModelSag(session_id=w.session_id, t_start_s=w.t_start_s, time_s=tuple((grid - w.t_start_s).tolist()),
                    test_pa=tuple(test_pa.tolist()), model_pa=None if model_pa is None else tuple(model_pa.tolist()),
                    sag_model_bar=sag_bar)


def _gas_temp_at(temps: dict[str, tuple[np.ndarray, np.ndarray]], c: CycleData) -> tuple[float, float] | None:
    if c.session_id not in temps:
        return None
    t, temp = temps[c.session_id]
    return float(np.interp(c.t_start_logger_s, t, temp)), float(np.interp(c.t_end_logger_s, t, temp))


def validate_campaign(prep: PreparedCampaign, variant: str = "hybrid-improved", vehicle: Vehicle | None = None,
                      *, sensitivity: bool = True, cycles: list[CycleData] | None = None,
                      progress: Callable[[str, int, int], None] | None = None) -> ValidationResult:
    """Validate every usable cycle of ``prep`` against ``variant`` (baseline cycles against ``baseline``)."""
    use = cycles if cycles is not None else prep.usable_cycles()
    use = [c for c in use if c.measured_fuel_kg is not None]
    if not use:
        raise HhvalidError("no usable cycle with measured fuel to validate", file=prep.campaign_dir,
                           hint="see the quarantine list of `hhvalid check`")
    vehs: dict[str, Vehicle] = {cfg: cycle_vehicle(prep, cfg, variant, vehicle)
                                for cfg in {c.configuration for c in use}}
    fits: list[cool.CoolingFit] = []
    temps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    checks: list[SessionPrecharge] = []
    if "hybrid" in vehs:
        fits, temps, checks = _session_thermal(prep, vehs["hybrid"])
    cvs: list[CycleValidation] = []
    order = sorted(use, key=lambda c: (c.configuration, c.session_id, c.index))  # baseline first
    for i, c in enumerate(order):
        if progress:
            progress(f"cycle {c.key}", i, len(order))
        cvs.append(validate_cycle(prep, c, vehs[c.configuration], sensitivity=sensitivity,
                                  gas_temp_k=_gas_temp_at(temps, c)))
    cooling = _cooling(prep, vehs["hybrid"], fits, checks, cvs) if "hybrid" in vehs else None
    return _assemble(prep, variant, vehs, cvs, cooling)


def _assemble(prep: PreparedCampaign, variant: str, vehs: dict[str, Vehicle], cvs: list[CycleValidation],
              cooling: CoolingValidation | None) -> ValidationResult:
    confs: dict[str, ConfigurationValidation] = {}
    for cfg in ("baseline", "hybrid"):
        recs = [c.record for c in cvs if c.cycle.configuration == cfg]
        if recs:
            confs[cfg] = _configuration(recs)
    improvement = None
    if "baseline" in confs and "hybrid" in confs:
        sens = _sensitivity_improvement(cvs, prep.manifest.fuel.density_kg_per_m3)
        improvement = _improvement_validation(confs["baseline"], confs["hybrid"], sens)
    acc = _accumulator(confs["hybrid"].cycles) if "hybrid" in confs else None
    return ValidationResult(campaign=prep.manifest.campaign, variant=variant,
                            vehicle=next(iter(vehs.values())).vehicle.id, configurations=confs,
                            fuel_fit=prep.fuel_fit, improvement=improvement, accumulator_energy=acc, cooling=cooling,
                            traces={c.cycle.key: c.trace for c in cvs}, cycles=tuple(cvs))
