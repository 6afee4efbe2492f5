"""``synth_campaign``: drive the rig's truck through a test campaign and write exactly its files.

Per session an MF4 (Dewesoft-like channel groups), a CAN log (BLF, ASC, or bus logging inside the
MF4); once per campaign the DBC, the fuel sheet, the vehicle file (nominal values: what the test team
believes) and the manifest. The truth goes to a JSON file outside the campaign folder.
Same arguments and seed → byte-identical files: every time stamp comes from ``test_date``.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid import units as u
from hhvalid.cycles import DriveCycle, load_cycle
from hhvalid.errors import HhvalidError
from hhvalid.model.variants import apply_variant
from hhvalid.rig import canbus, coastdown, logger, records, session
from hhvalid.rig import effects as fx
from hhvalid.rig import plant as shared_plant
from hhvalid.rig import truck as T
from hhvalid.rig.independent.campaign import DEFAULT_VEHICLE, synth_independent
from hhvalid.vehicle import Vehicle, load_vehicle, save_vehicle

CAN_FORMATS = ("blf", "asc", "mf4")
LOGGER_STATED_W = 300.0          # the manifest's logger power [W] (Dewesoft SIRIUS + sensors, assumed)
LOGGER_SUPPLY_V = 27.6           # 24 V truck system with the alternator charging [V]
CAN_GAIN_SPREAD = 0.03           # always-present ECU fuel-rate gain error: uniform ±3 %
CAN_OFFSET_L_PER_H = 0.1         # always-present offset: uniform ±0.1 l/h
CAN_DELAY_S = (0.15, 0.35)       # ECU fuel-rate delay range [s]
CAN_FILTER_S = 0.2               # ECU fuel-rate smoothing (first-order) [s]
SESSION_SPACING_H = 3.0
PLANTS = ("shared", "independent")


def _check_args(rate_hz: float, can_format: str, sessions: tuple[str, ...], cycles: int, step_s: float) -> None:
    if can_format not in CAN_FORMATS:
        raise HhvalidError(f"unknown CAN format {can_format!r}", field="can_format",
                           hint=f"use one of {', '.join(CAN_FORMATS)}")
    if not 0 < rate_hz <= 5000:
        raise HhvalidError(f"logging rate {rate_hz} Hz outside 0 … 5000 Hz", field="rate_hz")
    if not 1e-3 <= step_s <= 1e-2:
        raise HhvalidError(f"plant step {step_s} s outside 1 … 10 ms", field="step_s",
                           hint="the shift and clutch transients need a step of 1-10 ms")
    bad = [s for s in sessions if s not in ("baseline", "hybrid")]
    if bad or not sessions:
        raise HhvalidError(f"unknown session configuration {bad[0] if bad else '(none)'!r}", field="sessions",
                           hint="sessions are 'baseline' and/or 'hybrid'")
    if not 1 <= cycles <= 20:
        raise HhvalidError(f"{cycles} cycles per session outside 1 … 20", field="cycles")


def _start_time(test_date: str, k: int) -> datetime:
    try:
        day = datetime.strptime(test_date, "%Y-%m-%d").replace(tzinfo=UTC)
    except ValueError:
        raise HhvalidError(f"test date {test_date!r} is not YYYY-MM-DD", field="test_date") from None
    return day + timedelta(hours=9.0 + SESSION_SPACING_H * k)


def _session_vehicle(nominal: Vehicle, configuration: str) -> Vehicle:

    return apply_variant(nominal, "hybrid-improved" if configuration == "hybrid" else "baseline")


def _ecu_fuel_l_per_h(t: np.ndarray, fuel_kg_per_s: np.ndarray, density: float, gain: float,
                      offset_l_per_h: float, delay_s: float, dt: float) -> np.ndarray:
    """The ECU's fuel-rate estimate: smoothed, delayed, with a gain and an offset [l/h]."""
    q = fuel_kg_per_s / density / u.L_PER_H
    a = dt / (CAN_FILTER_S + dt)
    filt = np.empty_like(q)
    acc = q[0]
    # first-order smoothing (the ECU integrates injection quantities over its task period)
    for i in range(q.size):
        acc += a * (q[i] - acc)
        filt[i] = acc
    delayed = np.interp(t - delay_s, t, filt, left=filt[0])
    return np.maximum(gain * delayed + offset_l_per_h, 0.0)


def _oil_temp_k(t: np.ndarray, wall_k: float) -> np.ndarray:
    # the hydraulic oil warms during the warm-up towards the accumulator wall temperature
    return wall_k - 12.0 * np.exp(-t / 900.0)


def _session_truths(run: session.SessionRun, configuration: str, logger_w: float, rng: np.random.Generator
                    ) -> dict[str, np.ndarray]:
    s = run.states
    n = s.shape[0]
    p = run.truck.params
    hybrid = configuration == "hybrid"
    q = s[:, shared_plant.O_Q_PM]
    volt = LOGGER_SUPPLY_V + 0.15 * np.sin(2 * np.pi * run.time_s / 37.0)
    return {
        "vehicle_speed_m_per_s": s[:, shared_plant.O_V],
        "demand_speed_m_per_s": run.demand_m_per_s,
        "hp_pressure_pa": s[:, shared_plant.O_P_HP],
        "lp_pressure_pa": p[T.P_P_LP] + 2.0e9 * np.abs(q) * 1e-3,   # line loss ∝ flow, ≈0.2 bar at 100 l/min
        "pm_shaft_speed_rad_per_s": s[:, shared_plant.O_W_PM],
        "pm_torque_nm": s[:, shared_plant.O_T_PM],
        "pm_displacement_fraction": s[:, shared_plant.O_X_PM],
        "pto_engaged": np.full(n, 1.0 if hybrid else 0.0),
        "logger_voltage_v": volt,
        "logger_current_a": logger_w / volt,
        "oil_temp_k": _oil_temp_k(run.time_s, p[T.P_T_WALL]),
    }


def _manifest(campaign: str, cycle: str, test_date: str, nominal: Vehicle, logger_w: float,
              sessions: list[dict[str, Any]], can_format: str) -> dict[str, Any]:
    channels: dict[str, Any] = {s.canonical: {"source": "logger", "name": s.name} for s in logger.SENSORS}
    for canon, (name, unit) in canbus.CAN_CHANNELS.items():
        channels[canon] = {"source": "can", "name": name, **({"unit": unit} if unit else {})}
    return {
        "schema_version": 1,
        "campaign": campaign,
        "description": "rolling-road campaign, JE05 midtown, baseline (PTO disengaged) and hybrid sessions",
        "test_date": test_date,
        "vehicle": "vehicle.toml",
        "cycle": cycle,
        "dbc": "j1939.dbc",
        "fuel_sheet": "fuel_sheet.csv",
        "dyno": {"f0_n": nominal.road_load.f0_n, "f1_n_per_m_per_s": nominal.road_load.f1_n_per_m_per_s,
                 "f2_n_per_m2_per_s2": nominal.road_load.f2_n_per_m2_per_s2,
                 "test_mass_kg": nominal.mass.test_mass_kg},
        "logger": {"nominal_power_w": logger_w, "alternator_efficiency": nominal.auxiliary.alternator_efficiency,
                   "belt_efficiency": nominal.auxiliary.belt_efficiency},
        "fuel": {"density_kg_per_m3": nominal.engine.fuel_density_kg_per_m3,
                 "lhv_j_per_kg": nominal.engine.lhv_j_per_kg},
        "uncertainty": {"mass_kg": 30.0, "road_load_pct": 2.0, "scale_resolution_g": 1.0,
                        "dispensed_g": records.FUEL_SHEET_ML * nominal.engine.fuel_density_kg_per_m3 * 1e-3},
        "csv": {"delimiter": ";", "decimal": ",", "header_rows": 1, "unit_row": 2, "time_column": "Time"},
        "channels": channels,
        "sessions": sessions,
    }


def _with_dyno(vehicle: Vehicle, dyno: dict[str, float] | None) -> Vehicle:
    names = {"f0_n": "road_load.f0_n", "f1_n_per_m_per_s": "road_load.f1_n_per_m_per_s",
             "f2_n_per_m2_per_s2": "road_load.f2_n_per_m2_per_s2", "test_mass_kg": "mass.test_mass_kg"}
    bad = [k for k in (dyno or {}) if k not in names]
    if bad:
        raise HhvalidError(f"unknown dyno setting {bad[0]!r}", field="dyno", hint=f"known: {', '.join(names)}")
    return vehicle.with_overrides({names[k]: float(v) for k, v in (dyno or {}).items()}) if dyno else vehicle


def _load_cycle(cycle: str | DriveCycle) -> DriveCycle:
    return cycle if isinstance(cycle, DriveCycle) else load_cycle(cycle)


def synth_campaign(out_dir: str | Path, seed: int = 0, effects: dict[str, dict] | None = None,
                   rate_hz: float = 100, can_format: str = "blf",
                   sessions: tuple[str, ...] | list[str] = ("baseline", "hybrid"), cycles: int = 2,
                   cycle: str = "je05-midtown", truth_path: str | Path | None = None, step_s: float = 0.005,
                   vehicle: str | None = None, test_date: str = "2026-06-01",
                   logger_stated_w: float = LOGGER_STATED_W, dyno: dict[str, float] | None = None,
                   warmup: bool = True, logger_format: str = "mf4", plant: str = "shared",
                   pto_position: str | None = None, clutch_switch: bool = True,
                   coast_down: bool = False, shift_resume: bool = False) -> Path:
    """Write a campaign folder made by the rig and its truth JSON; returns the campaign folder.

    ``effects``: ``{id: {param: value}}`` of :data:`hhvalid.rig.EFFECTS` (default: a clean truck).
    ``cycle``: a built-in cycle id or a ``time_s,speed_kmh`` CSV (copied into the campaign).
    ``dyno``: the campaign's dyno settings (``f0_n``, ``f1_n_per_m_per_s``, ``f2_n_per_m2_per_s2``,
    ``test_mass_kg``) instead of the vehicle file's; they go to the manifest and the vehicle file alike.
    ``logger_format``: "mf4" (Dewesoft MDF4 export) or "csv" (Dewesoft CSV export, one common rate).
    ``plant``: "shared" (this module's truck, built on the model's component physics; the default) or
    "independent" (:mod:`hhvalid.rig.independent`: another truck, its own physics, controller and J1939
    bus; default vehicle ``medium-lorry``). ``vehicle``: a vehicle id or file (default: the plant's truck).
    ``pto_position`` ("gearbox_input" | "gearbox_output", independent plant only) overrides the vehicle
    file's; ``clutch_switch`` False sends the independent truck's clutch switch as "not available".
    ``coast_down``: each session ends with the test plan's dyno coast-down (:mod:`hhvalid.rig.coastdown`:
    to 80 km/h, neutral, no brake, down to 10 km/h); its window goes to the truth as
    ``sessions.<id>.coast_down``. Off by default (the campaigns without it are unchanged).
    ``shift_resume`` (shared plant only): the truck's DDPM controller resumes its mode after a shift's
    neutral phase (:func:`hhvalid.rig.truck.build_truck`); off by default, as the campaigns were made.
    """
    if plant not in PLANTS:
        raise HhvalidError(f"unknown plant {plant!r}", field="plant", hint=f"use one of {', '.join(PLANTS)}")
    if plant != "shared" and shift_resume:
        raise HhvalidError("shift_resume is a setting of the shared plant's controller", field="shift_resume",
                           hint="the independent plant has its own controller; leave shift_resume off")
    if plant == "shared" and (pto_position is not None or not clutch_switch):
        raise HhvalidError("the shared plant has its PTO on the gearbox input and logs no clutch switch",
                           field="plant", hint="use plant='independent' for pto_position or clutch_switch")
    sessions = tuple(sessions)
    _check_args(rate_hz, can_format, sessions, cycles, step_s)
    if logger_format not in ("mf4", "csv") or (logger_format == "csv" and can_format == "mf4"):
        raise HhvalidError(f"logger format {logger_format!r} with CAN format {can_format!r} is not possible",
                           field="logger_format", hint="mf4, or csv with a blf/asc CAN log")
    out_dir = Path(out_dir)
    truth_path = Path(truth_path) if truth_path else out_dir.parent / (out_dir.name + ".truth.json")
    if truth_path.resolve().parent == out_dir.resolve() or out_dir.resolve() in truth_path.resolve().parents:
        raise HhvalidError("the truth file may not live inside the campaign folder", field="truth_path",
                           hint="the pipeline must never see it; put it beside the folder")
    if plant == "independent":

        vid = vehicle or DEFAULT_VEHICLE
        _start_time(test_date, 0)  # a clear error for a bad date before any plant runs
        return synth_independent(out_dir, seed=seed, effects=effects, rate_hz=rate_hz, can_format=can_format,
                                 sessions=sessions, cycles=cycles, cycle=cycle, truth_path=truth_path,
                                 step_s=step_s, vehicle=vid, nominal=_with_dyno(load_vehicle(vid), dyno),
                                 test_date=test_date, logger_stated_w=logger_stated_w, warmup=warmup,
                                 logger_format=logger_format, pto_position=pto_position,
                                 clutch_switch=clutch_switch, coast_down=coast_down)
    vehicle = vehicle or "paper-truck"
    eff = fx.make_effects(effects)
    nominal = _with_dyno(load_vehicle(vehicle), dyno)
    drive_cycle = _load_cycle(cycle)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest_cycle = cycle
    if str(cycle).endswith(".csv"):
        manifest_cycle = "cycle.csv"
        (out_dir / manifest_cycle).write_bytes(Path(cycle).read_bytes())
    ss = np.random.SeedSequence(seed)
    rng_meas = np.random.default_rng(ss.spawn(1)[0])
    # the measurement chain: always a real ECU's fuel-rate error; effects make it worse
    chain = records.measurement_chain(rng_meas, eff, logger_stated_w, gain_spread=CAN_GAIN_SPREAD,
                                      offset_l_per_h=CAN_OFFSET_L_PER_H, delay_range_s=CAN_DELAY_S)
    can_gain, can_offset, can_delay = chain.can_gain, chain.can_offset_l_per_h, chain.can_delay_s
    clock_offset, logger_true_w = chain.clock_offset_s, chain.logger_true_w
    dbc_bytes = canbus.DBC_TEXT.encode("ascii")
    (out_dir / "j1939.dbc").write_bytes(dbc_bytes)
    save_vehicle(nominal, out_dir / "vehicle.toml")
    density = nominal.engine.fuel_density_kg_per_m3
    counts: dict[str, int] = {}
    manifest_sessions: list[dict[str, Any]] = []
    sheet = ["session,cycle,start_s,end_s,dispensed_g"]
    truth_sessions: dict[str, Any] = {}
    vehicle_truth: dict[str, Any] = {}
    for k, conf in enumerate(sessions):
        counts[conf] = counts.get(conf, 0) + 1
        sid = f"{conf}-{counts[conf]}"
        rng = np.random.default_rng(ss.spawn(1)[0])
        veh_stated = _session_vehicle(nominal, conf)
        veh_true = fx.true_vehicle(veh_stated, eff)
        tr = T.build_truck(veh_true, conf, logger_power_w=logger_true_w,
                           controller_p_min_pa=veh_stated.accumulator.p_min_factor * veh_stated.accumulator.precharge_pa,
                           shift_resume=shift_resume)
        run = session.run_session(tr, drive_cycle, cycles, step_s, rng, warmup=warmup, coast_down=coast_down)
        truths = _session_truths(run, conf, logger_true_w, rng)
        start = _start_time(test_date, k)
        epoch = start.timestamp()
        s = run.states
        can_truth = canbus.CanTruth(
            engine_speed_rpm=s[:, shared_plant.O_W_ENG] / u.RPM,
            torque_pct=s[:, shared_plant.O_T_ENG] / veh_true.engine.reference_torque_nm * 100.0,
            fuel_rate_l_per_h=_ecu_fuel_l_per_h(run.time_s, s[:, shared_plant.O_FUEL], density, can_gain, can_offset,
                                                can_delay, step_s),
            gear=s[:, shared_plant.O_GEAR], speed_kmh=s[:, shared_plant.O_V] / u.KMH, brake=s[:, shared_plant.O_BRAKE])
        t_can, ids, data = canbus.build_frames(run.time_s, can_truth, tr.gear_ratios, clock_offset, rng)
        mf4 = out_dir / f"{sid}.{logger_format}"
        comment = (f"Rolling-road test, session {sid} ({conf}), cycle {drive_cycle.id}: "
                   f"{'warm-up + ' if warmup else ''}{cycles}{' + dyno coast-down' if coast_down else ''}")
        bus = canbus.mdf_bus_frames(t_can, ids, data) if can_format == "mf4" else None
        if logger_format == "csv":
            logger.write_csv(mf4, run.time_s, truths, rate_hz, rng)
        else:
            logger.write_mdf(mf4, start, run.time_s, truths, rate_hz, rng, comment=comment, can_frames=bus,
                             can_times_s=t_can if bus is not None else None,
                             dbc_bytes=dbc_bytes if bus is not None else None)
        entry: dict[str, Any] = {"id": sid, "configuration": conf, "logger_file": mf4.name, "cycles": cycles,
                                 "warmup": warmup}
        if can_format == "blf":
            canbus.write_blf(out_dir / f"{sid}.blf", epoch, t_can, ids, data)
            entry["can_file"] = f"{sid}.blf"
        elif can_format == "asc":
            canbus.write_asc(out_dir / f"{sid}.asc", epoch, t_can, ids, data)
            entry["can_file"] = f"{sid}.asc"
        manifest_sessions.append(entry)
        ctruth = session.cycle_truth(run, density)
        sheet.extend(records.fuel_sheet_rows(sid, ctruth, density, rng))
        truth_sessions[sid] = {"configuration": conf, "start_time_utc": start.isoformat(),
                               "initial_pressure_pa": run.initial_pressure_pa, "cycles": ctruth}
        if run.coast_down is not None:
            truth_sessions[sid]["coast_down"] = coastdown.truth_entry(run.coast_down)
        if conf == "hybrid" or not vehicle_truth:
            vehicle_truth = records.vehicle_truth(veh_true, logger_true_w)
    (out_dir / "fuel_sheet.csv").write_text("\n".join(sheet) + "\n", encoding="utf-8")
    import tomli_w

    man = _manifest(records.campaign_id(out_dir), manifest_cycle, test_date, nominal, logger_stated_w,
                    manifest_sessions, can_format)
    (out_dir / "campaign.toml").write_text(tomli_w.dumps(man), encoding="utf-8")
    rig: dict[str, Any] = {"step_s": step_s, "rate_hz": rate_hz, "can_format": can_format, "cycle": drive_cycle.id,
                           "cycles": cycles, "vehicle": vehicle, "test_date": test_date}
    if shift_resume:
        rig["shift_resume"] = True
    truth = {
        "seed": seed, "effects": fx.effect_params(eff), "vehicle_truth": vehicle_truth,
        "measurement": chain.truth(), "rig": rig, "sessions": truth_sessions,
    }
    truth_path.parent.mkdir(parents=True, exist_ok=True)
    truth_path.write_text(json.dumps(truth, indent=1, sort_keys=True, default=_json_default) + "\n",
                          encoding="utf-8")
    return out_dir


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(type(o).__name__)
