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
from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.stats.comparison import is_resolved, validation_u
from hhvalid.validate import cooling as cool
from hhvalid.validate.cycle import CycleValidation, validate_cycle
from hhvalid.validate.energy import precharge_check
from hhvalid.validate.simulation import cycle_vehicle
from hhvalid.validate.uncertainty import cov_pct, improvement_pct, improvement_u_pct, km_per_l
from hhvalid.vehicle import Vehicle

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ValidationResult:
    """The validation of one campaign against one variant; ``to_json()`` is ``validation.json``."""

    campaign: str
    variant: str
    data: dict[str, Any]
    traces: dict[str, pd.DataFrame] = field(default_factory=dict)
    cycles: tuple[CycleValidation, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"schema_version": SCHEMA_VERSION, "campaign": self.campaign, "variant": self.variant, **self.data}


def _mean_u(recs: list[dict[str, Any]], key: str) -> float:
    return float(np.mean([r[key] for r in recs]))


def _configuration(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate per-cycle rows of one configuration (module docstring)."""
    n = len(recs)
    fe_t = float(np.mean([r["test_km_per_l"] for r in recs]))
    fe_m = float(np.mean([r["model_km_per_l"] for r in recs]))
    u_d = math.sqrt(sum(r["u_D_pct"] ** 2 for r in recs)) / n
    u_in, u_num = _mean_u(recs, "u_input_pct"), _mean_u(recs, "u_num_pct")
    u_val = validation_u(u_num, u_in, u_d)
    err = 100.0 * (fe_m / fe_t - 1.0)
    out: dict[str, Any] = {
        "n_cycles": n, "test_km_per_l": fe_t, "model_km_per_l": fe_m, "error_pct": err, "u_val_pct": u_val,
        "u_D_pct": u_d, "u_input_pct": u_in, "u_num_pct": u_num, "resolved": is_resolved(err, u_val),
        "repeatability_cov_pct": cov_pct([r["test_km_per_l"] for r in recs]),
        "distance_cov_pct": cov_pct([r["distance_m"] for r in recs]),
        "cycles": recs}
    if all("corrected" in r for r in recs):
        ct = float(np.mean([r["corrected"]["test_km_per_l"] for r in recs]))
        cm = float(np.mean([r["corrected"]["model_km_per_l"] for r in recs]))
        out["corrected"] = {"test_km_per_l": ct, "model_km_per_l": cm, "error_pct": 100.0 * (cm / ct - 1.0),
                            "note": "corrected to zero net change in stored energy (SAE J2711 style)"}
    return out


def _scatter_pct(recs: list[dict[str, Any]]) -> float:
    """Standard error of the mean test km/l from the cycle-to-cycle scatter [% of the mean]."""
    v = np.array([r["test_km_per_l"] for r in recs])
    return float(100.0 * v.std(ddof=1) / math.sqrt(v.size) / v.mean()) if v.size > 1 else 0.0


def _improvement(base: dict[str, Any], hyb: dict[str, Any], key: str = "") -> dict[str, Any]:
    b = base if not key else base.get(key, base)
    h = hyb if not key else hyb[key]
    t_pct = improvement_pct(h["test_km_per_l"], b["test_km_per_l"])
    m_pct = improvement_pct(h["model_km_per_l"], b["model_km_per_l"])
    return {"test_pct": t_pct, "model_pct": m_pct, "error_points": m_pct - t_pct,
            "error_rel_pct": 100.0 * (m_pct - t_pct) / t_pct if t_pct != 0 else float("nan")}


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


def _improvement_u(base: dict[str, Any], hyb: dict[str, Any], sens: dict[str, float]) -> dict[str, Any]:
    """u_val of the improvement [points]: u_D propagated from both means (independent); u_input and
    u_num from the perturbed runs, where mass, road load and step change both configurations at once
    (their correlation largely cancels in the ratio), falling back to quadrature when not run."""
    fb, fh = base["test_km_per_l"], hyb["test_km_per_l"]

    def prop(part: str) -> float:
        return improvement_u_pct(fh, fh * hyb[part] / 100, fb, fb * base[part] / 100)

    u = {"u_D_pct": prop("u_D_pct")}
    if sens:
        u["u_input_pct"] = math.hypot(sens["mass"], sens["road_load"])
        u["u_num_pct"] = abs(sens["half_step"])
    else:
        u["u_input_pct"], u["u_num_pct"] = prop("u_input_pct"), prop("u_num_pct")
    u_val = validation_u(u["u_num_pct"], u["u_input_pct"], u["u_D_pct"])
    sc_b, sc_h = _scatter_pct(base["cycles"]), _scatter_pct(hyb["cycles"])
    u_test = improvement_u_pct(fh, fh * math.hypot(hyb["u_D_pct"], sc_h) / 100,
                               fb, fb * math.hypot(base["u_D_pct"], sc_b) / 100)
    return {**u, "u_val_pct": u_val, "u_test_pct": u_test}


def _accumulator(recs: list[dict[str, Any]]) -> dict[str, Any] | None:
    acc = [r["accumulator"] for r in recs if "accumulator" in r]
    if not acc:
        return None
    n = len(acc)
    t_d = float(np.mean([a["test_delivered_j"] for a in acc]))
    m_d = float(np.mean([a["model_delivered_j"] for a in acc]))
    t_a = float(np.mean([a["test_absorbed_j"] for a in acc]))
    m_a = float(np.mean([a["model_absorbed_j"] for a in acc]))
    u_d = math.sqrt(sum(a["u_D_j"] ** 2 for a in acc)) / n
    u_in = float(np.mean([a["u_input_j"] for a in acc]))
    u_num = float(np.mean([a["u_num_j"] for a in acc]))
    u_val = validation_u(u_num, u_in, u_d)
    err = 100.0 * (m_d / t_d - 1.0) if t_d > 0 else float("nan")
    return {"test_mj": t_d / u.MJ, "model_mj": m_d / u.MJ, "error_pct": err,
            "u_val_pct": 100.0 * u_val / t_d if t_d > 0 else float("nan"),
            "resolved": is_resolved(m_d - t_d, u_val), "method": acc[0]["method"],
            "note": "energy delivered by the accumulator (motoring), mean per hybrid cycle",
            "absorbed": {"test_mj": t_a / u.MJ, "model_mj": m_a / u.MJ,
                         "error_pct": 100.0 * (m_a / t_a - 1.0) if t_a > 0 else float("nan")},
            "closure": {"test_pct": float(np.nanmean([a["test_closure_pct"] for a in acc])),
                        "model_pct": float(np.nanmean([a["model_closure_pct"] for a in acc])),
                        "note": "(absorbed − delivered − Δstored)/absorbed: heat loss, leakage, flow error"}}


def _session_thermal(prep: PreparedCampaign, veh: Vehicle) -> tuple[list[cool.CoolingFit], dict, list[dict]]:
    """Per hybrid session: τ fit, gas-temperature reconstruction (fitted τ) and the pre-charge check."""
    fits, checks = [], []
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
            checks.append({"session": sd.session_id, **chk.to_json()})
        if fit is not None:
            fits.append(fit)
    return fits, temps, checks


def _cooling(prep: PreparedCampaign, veh: Vehicle, fits: list[cool.CoolingFit], checks: list[dict],
             cvs: list[CycleValidation]) -> dict[str, Any]:
    """The ``cooling`` block: pooled and per-session τ, sag test vs fit vs model, plot arrays."""
    sessions, windows = [], []
    frames = {sd.session_id: sd.frame for sd in prep.sessions}
    for fit in fits:
        sj = fit.to_json()
        mine = [c for c in cvs if c.cycle.session_id == fit.session_id]
        for w, wj in zip(fit.windows, sj["windows"]):
            wj.update(_model_sag(w, mine, frames[fit.session_id]))
            windows.append({k: wj[k] for k in ("session", "t_start_s", "time_s", "test_pa", "model_pa")})
            for k in ("time_s", "test_pa", "model_pa", "session"):
                wj.pop(k, None)
        sessions.append(sj)
    tau, ci = cool.pooled_tau(fits)
    return {"tau_s": tau, "tau_ci_s": list(ci), "model_tau_s": veh.accumulator.tau_s,
            "method": "one τ per session across its standstill-after-charge windows, P∞ from the gas law at "
                      "wall temperature; pooled inverse-variance in log τ",
            "sessions": sessions, "windows": windows, "precharge": checks}


def _model_sag(w: cool.CoolingWindow, cvs: list[CycleValidation], session_frame: pd.DataFrame) -> dict[str, Any]:
    """Model sag over the same window (cycle time = session time − cycle start) and arrays for the plot."""
    out: dict[str, Any] = {"session": w.session_id}
    t_s = session_frame.index.to_numpy(float)
    m = (t_s >= w.t_start_s) & (t_s <= w.t_end_s)
    grid = np.arange(w.t_start_s, w.t_end_s + 1e-9, 1.0)
    out["time_s"] = (grid - w.t_start_s).tolist()
    out["test_pa"] = np.interp(grid, t_s[m], session_frame["hp_pressure_pa"].to_numpy(float)[m]).tolist()
    out["model_pa"] = None
    for c in cvs:
        if c.cycle.t_start_logger_s <= w.t_start_s and w.t_end_s <= c.cycle.t_end_logger_s:
            ser = c.sim.series
            if ser is None:
                raise ValueError("the model sag needs the run's time series (simulate with_series=True)")
            tc = grid - c.cycle.t_start_logger_s
            pm = np.interp(tc, ser.index.to_numpy(float), ser["hp_pressure_pa"].to_numpy(float))
            out["model_pa"] = pm.tolist()
            out["sag_model_bar"] = float(pm[0] - pm[-1]) / u.BAR
    return out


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
    checks: list[dict] = []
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
              cooling: dict[str, Any] | None) -> ValidationResult:
    confs: dict[str, Any] = {}
    for cfg in ("baseline", "hybrid"):
        recs = [c.record for c in cvs if c.cycle.configuration == cfg]
        if recs:
            confs[cfg] = _configuration(recs)
    data: dict[str, Any] = {"vehicle": next(iter(vehs.values())).vehicle.id, "calibration_level": 0,
                            "configurations": confs,
                            "fuel_fit": _fuel_fit(prep)}
    if "baseline" in confs and "hybrid" in confs:
        imp = _improvement(confs["baseline"], confs["hybrid"])
        sens = _sensitivity_improvement(cvs, prep.manifest.fuel.density_kg_per_m3)
        imp.update(_improvement_u(confs["baseline"], confs["hybrid"], sens))
        imp["test_ci_pct"] = [imp["test_pct"] - 2 * imp["u_test_pct"], imp["test_pct"] + 2 * imp["u_test_pct"]]
        imp["resolved"] = is_resolved(imp["error_points"], imp["u_val_pct"])
        if "corrected" in confs["hybrid"]:
            imp["corrected"] = _improvement(confs["baseline"], confs["hybrid"], "corrected")
        data["improvement"] = imp
    if "hybrid" in confs:
        acc = _accumulator(confs["hybrid"]["cycles"])
        if acc is not None:
            data["accumulator_energy"] = acc
    if cooling is not None:
        data["cooling"] = cooling
    data["repeatability"] = {cfg: {"fe_cov_pct": c["repeatability_cov_pct"], "distance_cov_pct": c["distance_cov_pct"]}
                             for cfg, c in confs.items()}
    return ValidationResult(campaign=prep.manifest.campaign, variant=variant, data=data,
                            traces={c.cycle.key: c.trace for c in cvs}, cycles=tuple(cvs))


def _fuel_fit(prep: PreparedCampaign) -> dict[str, Any] | None:
    f = prep.fuel_fit
    if f is None:
        return None
    return {"a": f.a, "a_se": f.a_se, "b_kg_per_s": f.b_kg_per_s, "b_kept": f.b_kept, "b_test": f.b_test,
            "n": f.n, "residual_se_kg": f.residual_se_kg}
