"""``hhvalid check``: can this campaign be reported? The data-quality summary a test engineer reads first.

:func:`check_campaign` validates the manifest, resolves every channel, reads every file (through the
cache) and returns a JSON-able dict: ``ok``, ``reasons[]``, ``warnings[]``, per-session flag counts,
clock offsets, CAN frame statistics, the fuel fit, the segmentation, the J2951 indices, the distance
repeatability and the quarantined cycles. ``ok`` is true when at least one baseline and one hybrid cycle
(or, in a one-configuration campaign, one cycle) can be validated with measured fuel and no hybrid
session's logs show the PTO elsewhere than the vehicle file states (:func:`pto_position_checks`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hhvalid.align.cut import TRACE_TOLERANCE, distance_repeatability
from hhvalid.contracts import PreparedCampaign
from hhvalid.drivesignals import output_speed_rad_per_s, pto_position_from_speeds
from hhvalid.errors import HhvalidError, VehicleError
from hhvalid.fuel.stage import fuel_fit_summary, session_logger_power_w
from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S
from hhvalid.jsonutil import jsonable
from hhvalid.manifest import load_manifest
from hhvalid.model.engine import EngineMap
from hhvalid.pipeline import campaign_cycle, campaign_vehicle, prepare_with_details

SCHEMA_VERSION = 1


def _session_block(prep: PreparedCampaign, info: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    by_id = {s.session_id: s for s in prep.sessions}
    for sid, inf in info.items():
        s = by_id.get(sid)
        if s is None:
            out[sid] = {"read": False, "error": inf.get("error")}
            continue
        co = s.clock_offset
        out[sid] = {
            "read": True, "configuration": s.configuration, "duration_s": float(s.frame.index[-1]),
            "raster_s": s.raster_s, "signals": list(s.frame.columns), "units": s.units,
            "files": [{"path": f.path, "size": f.size, "sha256": f.sha256} for f in s.files],
            "flags": inf.get("flags", {}), "raw_flag_counts": inf.get("logger", {}).get("raw_counts", {}),
            "rate_hz": inf.get("logger", {}).get("rate_hz", {}), "can": inf.get("can"),
            "clock_offset": None if co is None else {"offset_s": co.offset_s, "u_s": co.u_s, "method": co.method,
                                                      "peak_ratio": co.peak_ratio, "applied": co.applied},
            "logger_power_w": session_logger_power_w(s), "notes": list(s.notes),
            "segmentation": inf.get("segmentation"),
        }
    return out


def _duplicate_files(prep: PreparedCampaign) -> list[str]:
    """Warnings for files that two sessions share byte for byte: a repeated test never logs the same
    bytes, so one of them was most likely copied under a second name (and would count twice)."""
    by_hash: dict[str, list[tuple[str, str]]] = {}
    for s in prep.sessions:
        for f in s.files:
            by_hash.setdefault(f.sha256, []).append((s.session_id, Path(f.path).name))
    out = []
    for sha, uses in by_hash.items():
        sessions = sorted({sid for sid, _ in uses})
        if len(sessions) > 1:
            names = ", ".join(sorted({name for _, name in uses}))
            out.append(f"sessions {' and '.join(sessions)} hold identical files ({names}, SHA-256 {sha[:12]}…): "
                       "a repeated test never logs the same bytes; check that one file was not copied twice")
    return out


#: what the PTO position is read from (the output speed follows from the roller through the final drive)
PTO_SIGNALS = ("pm_shaft_speed_rad_per_s", "engine_speed_rad_per_s", "vehicle_speed_m_per_s")


def pto_position_checks(prep: PreparedCampaign) -> tuple[dict[str, Any], list[str]]:
    """The PTO position each hybrid session's logs show against the vehicle file's ``ddpm.pto_position``.

    A PTO on the gearbox input turns with the engine, one on the output with the propshaft
    (:func:`hhvalid.drivesignals.pto_position_from_speeds`). Returns ``({session: {logged, stated,
    reason, evidence}}, problems)``; a problem names the session, the evidence and the fix.
    """
    veh = prep.vehicle
    stated, dl = veh.ddpm.pto_position, veh.driveline
    out: dict[str, Any] = {}
    problems: list[str] = []
    for s in prep.sessions:
        if s.configuration != "hybrid":
            continue
        fr = s.frame
        missing = [c for c in PTO_SIGNALS if c not in fr.columns]
        if missing:
            out[s.session_id] = {"logged": None, "stated": stated, "reason": f"not logged: {', '.join(missing)}",
                                 "evidence": {}}
            continue
        w_out = output_speed_rad_per_s(fr["vehicle_speed_m_per_s"].to_numpy(float), dl.final_drive_ratio,
                                       dl.wheel_radius_m)
        res = pto_position_from_speeds(fr["pm_shaft_speed_rad_per_s"].to_numpy(float),
                                       fr["engine_speed_rad_per_s"].to_numpy(float), w_out)
        out[s.session_id] = {"logged": res.position, "stated": stated, "reason": res.reason,
                             "evidence": res.evidence}
        if res.position is not None and res.position != stated:
            ev = res.evidence
            problems.append(
                f"{s.session_id}: the logs show the PTO on the {res.position.replace('_', ' ')}, the vehicle file "
                f"states ddpm.pto_position = {stated!r} (PM shaft speed / engine speed {ev['gearbox_input']['ratio']:.3f} "
                f"± {ev['gearbox_input']['residual']:.1%}, / gearbox output speed {ev['gearbox_output']['ratio']:.3f} "
                f"± {ev['gearbox_output']['residual']:.1%}, median deviation over {ev['n_samples']} samples): "
                f"set ddpm.pto_position = {res.position!r} in the vehicle file")
    return out, problems


def summarise(prep: PreparedCampaign, info: dict[str, Any]) -> dict[str, Any]:
    """The check dict of a prepared campaign (see module docstring)."""
    cycles = [{"key": c.key, "session": c.session_id, "configuration": c.configuration, "index": c.index,
               "t_start_logger_s": c.t_start_logger_s, "t_end_logger_s": c.t_end_logger_s, "lag_s": c.lag_s,
               "j2951": c.j2951, "usable": c.usable, "quarantined": c.quarantined, "excluded": c.excluded,
               "dispensed_fuel_kg": c.dispensed_fuel_kg, "logger_fuel_kg": c.logger_fuel_kg,
               "measured_fuel_kg": c.measured_fuel_kg, "logger_power_w": c.logger_power_w} for c in prep.cycles]
    confs = {s.configuration for s in prep.manifest.sessions}
    reasons: list[str] = []
    warnings = [f"{q.what}: {q.reason}" for q in prep.quarantine]
    for conf in sorted(confs):
        ok_cycles = [c for c in prep.usable_cycles(conf) if c.measured_fuel_kg is not None]  # type: ignore[arg-type]
        if not ok_cycles:
            reasons.append(f"no usable {conf} cycle with measured fuel")
    if prep.fuel_fit is None:
        warnings.append("no CAN fuel fit: the CAN fuel rate is not mapped or no usable cycle has it")
    for s in prep.sessions:
        warnings.extend(f"{s.session_id}: {n}" for n in s.notes)
    warnings.extend(_duplicate_files(prep))
    pto, pto_problems = pto_position_checks(prep)
    reasons.extend(pto_problems)
    return jsonable({
        "schema_version": SCHEMA_VERSION, "campaign": prep.manifest.campaign, "campaign_dir": prep.campaign_dir,
        "ok": not reasons, "reasons": reasons, "warnings": warnings,
        "sessions": _session_block(prep, info["sessions"]), "cycles": cycles,
        "quarantined": [{"what": q.what, "reason": q.reason, "file": q.file} for q in prep.quarantine],
        "fuel_fit": fuel_fit_summary(prep.fuel_fit),
        "distance_repeatability": {conf: distance_repeatability(prep.usable_cycles(conf))  # type: ignore[arg-type]
                                   for conf in sorted(confs)} | {"all": distance_repeatability(list(prep.cycles))},
        "trace_tolerance": TRACE_TOLERANCE, "pto_position": pto,
    })


def check_inputs(campaign_dir: Path) -> dict[str, Any]:
    """What the report needs besides the logs: the vehicle file, its engine map and the drive cycle.

    Returns ``{"vehicle": {...}, "engine_map": {...}, "cycle": {...}, "reasons": [...]}``; each entry says
    ``ok`` and, when not, the one-line error naming the file (a missing or unreadable engine map only
    fails at validate otherwise).
    """

    out: dict[str, Any] = {"reasons": []}
    try:
        manifest = load_manifest(campaign_dir)
    except HhvalidError as exc:
        out["reasons"].append(exc.one_line())
        return out
    vehicle = _check_one(out, "vehicle", lambda: _load_vehicle(manifest, campaign_dir))
    if vehicle is not None:
        _check_one(out, "engine_map", lambda: _load_engine_map(vehicle))
    _check_one(out, "cycle", lambda: _load_cycle(manifest, campaign_dir))
    return out


def _check_one(out: dict[str, Any], what: str, load: Any) -> Any:
    """Run one loader; record ``{ok, source}`` or ``{ok: False, error}`` and the reason (never raises)."""
    try:
        obj, source = load()
    except HhvalidError as exc:
        out[what] = {"ok": False, "error": exc.one_line()}
        out["reasons"].append(exc.one_line())
        return None
    except Exception as exc:  # a loader's own bug or an unforeseen format: still a reason, never a crash
        msg = f"{what}: cannot be loaded ({type(exc).__name__}: {str(exc)[:160]})"
        out[what] = {"ok": False, "error": msg}
        out["reasons"].append(msg)
        return None
    out[what] = {"ok": True, "source": source}
    return obj


def _load_vehicle(manifest: Any, campaign_dir: Path) -> tuple[Any, str]:

    return campaign_vehicle(manifest, campaign_dir), manifest.vehicle


def _load_engine_map(vehicle: Any) -> tuple[Any, str]:

    where = str(vehicle.map_path())
    try:
        emap = EngineMap.for_vehicle(vehicle)
    except HhvalidError as exc:
        if exc.file:
            raise
        raise VehicleError(exc.message, file=where, field=exc.field or "engine.map_file", hint=exc.hint) from None
    except Exception as exc:
        raise VehicleError(f"engine map cannot be read ({type(exc).__name__}: {str(exc)[:120]})", file=where,
                           field="engine.map_file", hint="give a fuel map CSV (see README, Vehicle file)") from None
    return emap, getattr(emap, "source", where)


def _load_cycle(manifest: Any, campaign_dir: Path) -> tuple[Any, str]:

    cyc = campaign_cycle(manifest, campaign_dir)
    return cyc, str(getattr(cyc, "id", manifest.cycle))


def bus_checks(info: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """Per session and bus: data frames, matched DBC messages, unknown identifiers, error and remote
    frames; the bus decoded; warnings for error frames on it and for split-log gaps."""
    out: dict[str, Any] = {}
    warnings: list[str] = []
    for sid, inf in info.items():
        fr = (inf.get("can") or {}).get("frames")
        if not fr:
            continue
        buses = fr.get("buses", {})
        out[sid] = {"decoded_bus": fr.get("bus"), "buses": {b: {k: v.get(k) for k in (
            "frames", "matched", "messages", "unknown", "n_unknown_ids", "unknown_ids", "error", "remote")}
            for b, v in buses.items()}}
        chosen = buses.get(str(fr.get("bus")), {})
        if chosen.get("error"):
            warnings.append(f"{sid}: {chosen['error']} error frames on CAN bus {fr.get('bus')} (wiring, termination "
                            "or bit rate)")
    return out, warnings


def check_campaign(campaign_dir: str | Path, cache_dir: str | Path | None = None, *,
                   raster_s: float = 0.1) -> dict[str, Any]:
    """Validate and read everything; never raises for bad data (``ok`` false with the reasons instead)."""
    inputs = check_inputs(Path(campaign_dir))
    try:
        prep, info = prepare_with_details(Path(campaign_dir), Path(cache_dir) if cache_dir is not None else None,
                                          raster_s, None, DEFAULT_TIMEOUT_S)
    except HhvalidError as exc:
        reasons = list(dict.fromkeys(inputs["reasons"] + [exc.one_line()]))
        return {"schema_version": SCHEMA_VERSION, "campaign_dir": str(campaign_dir), "ok": False,
                "reasons": reasons, "warnings": [], "sessions": {}, "cycles": [], "quarantined": [],
                "fuel_fit": None, "inputs": _inputs_block(inputs), "can_buses": {}}
    out = summarise(prep, info)
    buses, bus_warnings = bus_checks(info["sessions"])
    out["reasons"] = list(dict.fromkeys(inputs["reasons"] + out["reasons"]))
    out["ok"] = not out["reasons"]
    out["warnings"] = out["warnings"] + bus_warnings
    out["inputs"] = _inputs_block(inputs)
    out["can_buses"] = jsonable(buses)
    return out


def _inputs_block(inputs: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in inputs.items() if k != "reasons"}
