"""Test fixtures for the report machinery: a small prepared campaign and stage results built here.

These are *fixtures*, shaped like the stage contracts (hhvalid/contracts.py, docs/architecture.md), so the
report can be tested without running the pipeline. The numbers are plausible, not results.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hhvalid.contracts import (
    ClockOffset,
    CycleData,
    FileInfo,
    FuelFit,
    PreparedCampaign,
    Quarantine,
    SessionData,
)
from hhvalid.discover.acceptance import judge_interval
from hhvalid.discover.records import (
    Finding,
    FindingEvidence,
    FindingGain,
    Gain,
    LocoFold,
    LocoSummary,
    MeasurementEntry,
    MetricChange,
    ParameterEstimate,
    Rejected,
    Unexplained,
)
from hhvalid.discover.result import DiscoveryResult
from hhvalid.manifest import Manifest
from hhvalid.report.results import CampaignResults, StageValue
from hhvalid.report.stages import StageOutcome
from hhvalid.units import BAR, KMH, RPM
from hhvalid.vehicle import load_vehicle

MARKUP = "<script>alert('x')</script>"  # a channel name or note from a file may contain markup


def manifest() -> Manifest:
    return Manifest.model_validate({
        "schema_version": 1, "campaign": "fixture-campaign", "description": f"fixture {MARKUP}",
        "test_date": "2025-03-12", "fuel_sheet": "fuel_sheet.csv", "dbc": "j1939.dbc",
        "dyno": {"f0_n": 900.0, "f1_n_per_m_per_s": 0.0, "f2_n_per_m2_per_s2": 2.2, "test_mass_kg": 6000.0},
        "logger": {"nominal_power_w": 60.0},
        "channels": {"vehicle_speed_m_per_s": {"source": "logger", "name": "RollerSpeed", "unit": "km/h"}},
        "sessions": [{"id": "base1", "configuration": "baseline", "logger_file": "base1.mf4", "cycles": 2},
                     {"id": "hyb1", "configuration": "hybrid", "logger_file": "hyb1.mf4", "cycles": 2}],
    })


def cycle_frame(duration_s: float = 120.0, raster_s: float = 0.1, hybrid: bool = False, seed: int = 0
                ) -> pd.DataFrame:
    """Two accelerate-cruise-brake humps; engine, fuel and (hybrid) DDPM channels consistent with them."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, raster_s)
    demand = np.clip(40.0 * KMH * np.sin(np.pi * (t % 60.0) / 60.0) ** 0.5, 0.0, None)
    measured = demand + rng.normal(0.0, 0.05, t.size)
    accel = np.gradient(measured, t)
    engine_speed = np.where(measured > 0.5, 900.0 + 1200.0 * (measured / measured.max()), 700.0) * RPM
    torque = np.clip(6000.0 * accel * 0.4 + 80.0, -50.0, 500.0)
    frame = pd.DataFrame({
        "demand_speed_m_per_s": demand, "vehicle_speed_m_per_s": measured,
        "wheel_speed_can_m_per_s": measured + rng.normal(0.0, 0.02, t.size),
        "engine_speed_rad_per_s": engine_speed, "engine_torque_nm": torque,
        "fuel_rate_kg_per_s": np.clip(1e-4 + 6e-8 * torque * engine_speed, 1e-4, None),
        "gear": np.clip(np.ceil(measured / (8.0 * KMH)), 0, 5).astype(float),
    }, index=pd.Index(t, name="time_s"))
    if hybrid:
        pm_torque = np.where(accel < -0.1, -200.0, np.where(accel > 0.1, 150.0, 0.0))
        frame["pm_torque_nm"] = pm_torque
        frame["pm_shaft_speed_rad_per_s"] = engine_speed * 1.2
        frame["pm_displacement_fraction"] = pm_torque / 250.0
        frame["hp_pressure_pa"] = 250.0 * BAR - np.cumsum(pm_torque) * raster_s * 0.02 * BAR
    return frame


def flags_for(frame: pd.DataFrame) -> pd.DataFrame:
    flags = pd.DataFrame(False, index=frame.index, columns=["vehicle_speed_m_per_s:gap", "gear:stale"])
    flags.iloc[100:110, 0] = True
    return flags


def prepared_campaign() -> PreparedCampaign:
    sessions, cycles = [], []
    for sid, conf in (("base1", "baseline"), ("hyb1", "hybrid")):
        hyb = conf == "hybrid"
        parts = [cycle_frame(hybrid=hyb, seed=k + (10 if hyb else 0)) for k in range(3)]
        frame = pd.concat([p.set_axis(p.index + 120.0 * k) for k, p in enumerate(parts)])
        sessions.append(SessionData(
            campaign_id="fixture-campaign", session_id=sid, configuration=conf, raster_s=0.1,  # type: ignore[arg-type]
            frame=frame, flags=flags_for(frame),
            files=(FileInfo(f"{sid}.mf4", 1234, 0, "ab" * 32),),
            clock_offset=ClockOffset(0.12, 0.01, "xcorr wheel speed"), notes=(f"channel {MARKUP}",)))
        for k, p in enumerate(parts):
            cycles.append(CycleData(
                session_id=sid, configuration=conf, index=k, t_start_logger_s=120.0 * k,  # type: ignore[arg-type]
                t_end_logger_s=120.0 * (k + 1), frame=p, flags=flags_for(p),
                j2951={"ER": 0.5 + k, "DR": 0.3, "EER": 0.2, "ASCR": 1.1, "IWR": 0.4, "RMSSE": 0.2},
                lag_s=0.3, quarantined="speed outside tolerance" if (hyb and k == 2) else None,
                dispensed_fuel_kg=0.3 + 0.01 * k, logger_fuel_kg=0.002, measured_fuel_kg=0.298 + 0.01 * k,
                logger_power_w=60.0))
    usable = [c for c in cycles if c.index > 0]
    x = np.array([c.measured_fuel_kg for c in usable]) / 1.03
    pts = pd.DataFrame({"key": [c.key for c in usable], "can_integral_kg": x, "duration_s": 120.0,
                        "dispensed_kg": [c.dispensed_fuel_kg for c in usable]})
    pts["fitted_kg"] = 1.03 * pts["can_integral_kg"]
    pts["residual_kg"] = pts["dispensed_kg"] - pts["fitted_kg"]
    fit = FuelFit(a=1.03, a_se=0.01, b_kg_per_s=0.0, b_se=0.0, b_kept=False, b_test="F-test p=0.41", n=len(pts),
                  dof=len(pts) - 1, residual_se_kg=0.002, points=pts, a_ci=(1.01, 1.05))
    veh = load_vehicle("paper-truck")
    return PreparedCampaign(campaign_dir="/nonexistent/fixture-campaign", manifest=manifest(), vehicle=veh,
                            sessions=tuple(sessions), cycles=tuple(cycles), fuel_fit=fit,
                            quarantine=(Quarantine("hyb1#2", "speed outside tolerance"),))


def validation_value(prep: PreparedCampaign) -> StageValue:
    traces = {}
    for c in prep.usable_cycles():
        t = np.asarray(c.frame.index, float)
        cum = np.cumsum(c.frame["fuel_rate_kg_per_s"].to_numpy()) * 0.1
        f = pd.DataFrame({"time_s": t, "test_fuel_kg": cum, "model_fuel_kg": cum * 1.02})
        if "hp_pressure_pa" in c.frame.columns:
            f["test_hp_pressure_pa"] = c.frame["hp_pressure_pa"].to_numpy()
            f["model_hp_pressure_pa"] = c.frame["hp_pressure_pa"].to_numpy() * 0.98
        traces[c.key] = f
    j = {"schema_version": 1, "variant": "hybrid-improved",
         "configurations": {
             "baseline": {"test_km_per_l": 6.05, "model_km_per_l": 6.15, "error_pct": 1.6, "u_val_pct": 1.1,
                          "cycles": [{"key": "base1#1", "test_km_per_l": 6.04, "model_km_per_l": 6.15}]},
             "hybrid": {"test_km_per_l": 7.47, "model_km_per_l": 7.63, "error_pct": 2.1, "u_val_pct": 1.3,
                        "cycles": [{"key": "hyb1#1", "test_km_per_l": 7.47, "model_km_per_l": 7.63}]}},
         "improvement": {"test_pct": 23.5, "model_pct": 24.1, "error_rel_pct": 2.6, "error_points": 0.6,
                         "u_val_pct": 1.7},
         "accumulator_energy": {"test_mj": 1.30, "model_mj": 1.43, "error_pct": 10.0, "u_val_pct": 4.0},
         "cooling": {"tau_s": 480.0, "tau_ci_s": [400.0, 560.0],
                     "sessions": [{"session": "hyb1", "tau_s": 480.0, "tau_ci_s": [400.0, 560.0], "n_windows": 2,
                                   "windows": [{"t_start_s": 50.0, "t_end_s": 60.0, "p_start_bar": 300.0,
                                                "sag_test_bar": 2.0, "sag_fit_bar": 1.9}]}],
                     "windows": [{"session": "hyb1", "t_start_s": 50.0, "time_s": [50.0, 55.0, 60.0],
                                  "test_pa": [3.0e7, 2.9e7, 2.8e7], "model_pa": None}]}}
    return StageValue(json=j, traces=traces)


def findings_value() -> StageValue:
    """A findings.json (schema 3) made from the records, with markup in a condition and a LOCO fold figure."""
    lag = np.linspace(-2.0, 4.0, 25)
    fold = LocoFold("base1#2", 3.1e-4, 1.2e-4, 1.0 - 1.2 / 3.1, {"engine.downshift_fuel_g": 0.8}, {})
    finding = Finding(
        "downshift_fuelling", "event", "the ECU adds fuel during downshifts",
        FindingEvidence("sea_mean", 5.2, 1e-4, 1e-3, 2e-4, "after gear decrements", 40),
        (ParameterEstimate("engine.downshift_fuel_g", 0.8, 0.0, (0.6, 1.0), ci_method="fuel balance",
                           interval=judge_interval("engine.downshift_fuel_g", (0.6, 1.0), 0.0)),),
        FindingGain("fuel rmse", "fuel", 3.1e-4, 1.2e-4, 3.3e-4, "extended model without → with this mechanism",
                    ("base1#2",), LocoSummary(0.6, 1.0, "cycle", (fold,))))
    rejected = Rejected("idle_fuel_offset", "no held-out gain", 0.5, 0.6, 0.5, 0.6,
                        {"engine.idle_extra_power_w": 40.0}, {"engine.idle_extra_power_w": (-60.0, 140.0)},
                        "idle", {"engine.idle_extra_power_w": 0.0})
    unexplained = Unexplained("fuel_rate_kg_per_s", f"braking {MARKUP}", "braking", 2e-5, (1e-5, 3e-5), 5e-6,
                              1e-4, 2.0, 0.1, f"unexplained residual, concentrated in braking {MARKUP}")
    res = DiscoveryResult(
        campaign="fixture-campaign", from_variant="hybrid-initial", findings=(finding,),
        measurement=(MeasurementEntry("can_time_offset", 0.12, 0.0, (0.1, 0.14), True, "s",
                                      note="applied by ingest before every other stage"),),
        rejected=(rejected,), unexplained=(unexplained,),
        gain=Gain(("base1#2",), {"fuel_rate_rmse_kg_per_s": MetricChange(3e-4, 2e-4)}), overrides={},
        evidence={"downshift_fuelling": {"kind": "sea", "lags_s": lag.tolist(),
                                         "mean_kg_per_s": (1e-3 * np.exp(-lag**2)).tolist(),
                                         "placebo_lo_kg_per_s": (-1e-4 + 0 * lag).tolist(),
                                         "placebo_hi_kg_per_s": (1e-4 + 0 * lag).tolist(), "n_placebo": 999},
                  "idle_fuel_offset": {"kind": "regression", "beta": [0.1], "se": [0.2], "t": 0.5,
                                       "t_placebo_q": [-1.9, 0.0, 1.9]}},
        calibration_cycles=["base1#1", "hyb1#1"], held_out_cycles=["base1#2"])
    return StageValue(json=res.to_json(), raw=res)


def calibration_value() -> StageValue:
    j = {"schema_version": 1, "level": 1, "variant": "hybrid-improved",
         "parameters": [{"name": "road_load.f0_scale", "value": 1.02, "ci": [0.99, 1.05], "lo": 0.5, "hi": 1.5}],
         "split": {"calibration": ["base1#1", "hyb1#1"], "validation": ["base1#2"]}}
    return StageValue(json=j)


def results(*, validation: bool = True, discovery: bool = True) -> CampaignResults:
    prep = prepared_campaign()
    ok = StageOutcome
    return CampaignResults(
        campaign_id="fixture-campaign", campaign_dir=prep.campaign_dir,
        check=ok("check", "ok", value={"ok": True, "reasons": []}),
        prepared=ok("prepare", "ok", value=prep, seconds=1.0),
        validation=ok("validate", "ok", value=validation_value(prep)) if validation else
        ok("validate", "unavailable", reason="hhvalid.validate.validate_campaign is not available yet"),
        calibration=ok("calibrate", "ok", value=calibration_value()),
        discovery=ok("discover", "ok", value=findings_value()) if discovery else
        ok("discover", "failed", reason="ValueError: boom"),
        provenance={"hhvalid_version": "0.1.0", "generated_utc": "2025-03-12T00:00:00+00:00",
                    "files": [{"path": "base1.mf4", "size": 1234, "sha256": "ab" * 32}]},
    )
