"""``hhvalid check``: can this campaign be reported? The data-quality summary a test engineer reads first.

:func:`check_campaign` validates the manifest, resolves every channel, reads every file (through the
cache) and returns a JSON-able dict: ``ok``, ``reasons[]``, ``warnings[]``, per-session flag counts,
clock offsets, CAN frame statistics, the fuel fit, the segmentation, the J2951 indices, the distance
repeatability and the quarantined cycles. ``ok`` is true when at least one baseline and one hybrid cycle
(or, in a one-configuration campaign, one cycle) can be validated with measured fuel.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hhvalid.align.cut import TRACE_TOLERANCE, distance_repeatability
from hhvalid.contracts import PreparedCampaign
from hhvalid.errors import HhvalidError
from hhvalid.fuel.stage import fuel_fit_summary, session_logger_power_w
from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S
from hhvalid.jsonutil import jsonable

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
    return jsonable({
        "schema_version": SCHEMA_VERSION, "campaign": prep.manifest.campaign, "campaign_dir": prep.campaign_dir,
        "ok": not reasons, "reasons": reasons, "warnings": warnings,
        "sessions": _session_block(prep, info["sessions"]), "cycles": cycles,
        "quarantined": [{"what": q.what, "reason": q.reason, "file": q.file} for q in prep.quarantine],
        "fuel_fit": fuel_fit_summary(prep.fuel_fit),
        "distance_repeatability": {conf: distance_repeatability(prep.usable_cycles(conf))  # type: ignore[arg-type]
                                   for conf in sorted(confs)} | {"all": distance_repeatability(list(prep.cycles))},
        "trace_tolerance": TRACE_TOLERANCE,
    })


def check_campaign(campaign_dir: str | Path, cache_dir: str | Path | None = None, *,
                   raster_s: float = 0.1) -> dict[str, Any]:
    """Validate and read everything; never raises for bad data (``ok`` false with the reasons instead)."""
    from hhvalid.pipeline import _details

    try:
        prep, info = _details(Path(campaign_dir), Path(cache_dir) if cache_dir is not None else None, raster_s,
                              None, DEFAULT_TIMEOUT_S)
    except HhvalidError as exc:
        return {"schema_version": SCHEMA_VERSION, "campaign_dir": str(campaign_dir), "ok": False,
                "reasons": [exc.one_line()], "warnings": [], "sessions": {}, "cycles": [], "quarantined": [],
                "fuel_fit": None}
    return summarise(prep, info)
