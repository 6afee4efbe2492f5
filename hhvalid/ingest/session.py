"""Ingest one session: logger file + CAN log → one :class:`SessionData` on the raster, CAN clock aligned."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.contracts import ClockOffset, FileInfo, SessionData
from hhvalid.errors import IngestError
from hhvalid.ingest import flags as fl
from hhvalid.ingest import raw as rawmod
from hhvalid.ingest.cache import cached_read
from hhvalid.ingest.clock import estimate_clock_offset
from hhvalid.ingest.decode import MDF_SUFFIXES
from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S
from hhvalid.manifest import Manifest, Session, resolve_can_files, resolve_path
from hhvalid.signals import REQUIRED, REQUIRED_HYBRID

#: below this peak-to-next-peak ratio the cross-correlation is ambiguous and the offset is not applied
MIN_PEAK_RATIO = 1.2
#: (logger signal, CAN signal) pairs usable for the clock offset, best first
CLOCK_PAIRS = (("vehicle_speed_m_per_s", "wheel_speed_can_m_per_s"),)


def optional_signals(manifest: Manifest, s: Session) -> list[str]:
    """Mapped signals a session may lack (noted, not fatal): all but those its configuration requires."""
    req = set(REQUIRED) | (set(REQUIRED_HYBRID) if s.configuration == "hybrid" else set())
    return sorted(k for k in manifest.channels if k not in req)


def _refs(manifest: Manifest, source: str) -> dict[str, dict[str, Any]]:
    return {k: {"name": r.name, "unit": r.unit, "scale": r.scale}
            for k, r in sorted(manifest.channels.items()) if r.source == source}


def _epoch(iso: str | None) -> float | None:
    if not iso:
        return None
    try:
        return datetime.fromisoformat(iso).timestamp()
    except ValueError:
        return None


def _file_info(meta: dict[str, Any]) -> FileInfo:
    f = meta["file"]
    return FileInfo(path=f["path"], size=int(f["size"]), mtime_ns=int(f["mtime_ns"]), sha256=f["sha256"])


def _logger_job(campaign_dir: Path, manifest: Manifest, i: int, s: Session, raster_s: float,
                ref_torque: float | None) -> dict[str, Any]:
    path = resolve_path(campaign_dir, s.logger_file, f"sessions.{i}.logger_file")
    if not path.is_file():
        raise IngestError("logger file not found", file=path, field=f"sessions.{i}.logger_file",
                          hint="check the file name in the manifest")
    return {"kind": "logger", "path": str(path), "field": f"sessions.{i}.logger_file",
            "refs": _refs(manifest, "logger"), "raster_s": raster_s, "csv": manifest.csv.model_dump(),
            "optional": optional_signals(manifest, s),
            "reference_torque_nm": ref_torque}


def _can_job(campaign_dir: Path, manifest: Manifest, i: int, s: Session, ref_torque: float | None
             ) -> dict[str, Any] | None:
    refs = _refs(manifest, "can")
    if not refs:
        return None
    parts: list[Path] = []
    if s.can_file:
        parts = resolve_can_files(campaign_dir, s, i)
        path, field = parts[0], f"sessions.{i}.can_file"
    else:
        path, field = resolve_path(campaign_dir, s.logger_file, f"sessions.{i}.logger_file"), f"sessions.{i}.logger_file"
        if path.suffix.lower() not in MDF_SUFFIXES:
            raise IngestError("CAN channels are mapped but the session has no CAN log", file=campaign_dir /
                              "campaign.toml", field=f"sessions.{i}.can_file",
                              hint="give can_file, or log CAN frames inside the MF4")
    for p in parts or [path]:
        if not p.is_file():
            raise IngestError("CAN log not found", file=p, field=field, hint="check the file name in the manifest")
    assert manifest.dbc is not None  # the manifest validator requires it when CAN is mapped
    dbc = resolve_path(campaign_dir, manifest.dbc, "dbc")
    if not dbc.is_file():
        raise IngestError("DBC file not found", file=dbc, field="dbc")
    return {"kind": "can", "path": str(path), "field": field, "refs": refs, "dbc": str(dbc),
            "optional": optional_signals(manifest, s),
            "reference_torque_nm": ref_torque, "bus": s.can_bus, "bus_field": f"sessions.{i}.can_bus",
            # a split log: every part, with its size and mtime so that the cache key sees a changed part
            **({"parts": [{"path": str(p), "size": p.stat().st_size, "mtime_ns": p.stat().st_mtime_ns}
                          for p in parts]} if len(parts) > 1 else {})}


def _align_can(frame: pd.DataFrame, can: pd.DataFrame, t_shift_s: float) -> ClockOffset | None:
    """Estimate the CAN clock offset from the first usable signal pair."""
    for log_sig, can_sig in CLOCK_PAIRS:
        if log_sig in frame and (can["signal"] == can_sig).any():
            c = can[can["signal"] == can_sig]
            return estimate_clock_offset(frame.index.to_numpy(), frame[log_sig].to_numpy(),
                                         c["t_abs_s"].to_numpy() - t_shift_s, c["value"].to_numpy(),
                                         method=f"xcorr {log_sig} vs {can_sig}")
    return None


def ingest_session(campaign_dir: Path, manifest: Manifest, index: int, *, cache_root: Path,
                   raster_s: float = 0.1, reference_torque_nm: float | None = None,
                   timeout_s: float = DEFAULT_TIMEOUT_S) -> tuple[SessionData, dict[str, Any]]:
    """Read, decode, flag and align one session. Returns the session and a summary for ``hhvalid check``."""
    s = manifest.sessions[index]
    ljob = _logger_job(campaign_dir, manifest, index, s, raster_s, reference_torque_nm)
    cjob = _can_job(campaign_dir, manifest, index, s, reference_torque_nm)
    lmeta, lentry, lcached = cached_read(ljob, cache_root, timeout_s)
    table = pd.read_parquet(lentry / "logger.parquet").set_index("time_s")
    sig_cols = [c for c in table.columns if ":" not in c]
    frame, flags = table[sig_cols].copy(), table[[c for c in table.columns if ":" in c]].copy()
    files = [_file_info(lmeta)]
    units = dict(lmeta["units"])
    notes: list[str] = [f"not logged: {m}" for m in lmeta.get("missing", {}).values()]
    for k, n_raw in sorted(lmeta.get("n_raw", {}).items()):
        if k in frame and n_raw and lmeta["raw_counts"].get(k, {}).get("not_available", 0) >= n_raw:
            notes.append(_absent(frame, flags, k))
    info: dict[str, Any] = {"logger": {"file": lmeta["file"]["path"], "from_cache": lcached,
                                       "raw_counts": lmeta["raw_counts"], "rate_hz": lmeta["nominal_rate_hz"]}}
    offset: ClockOffset | None = None
    if cjob is not None:
        cmeta, centry, ccached = cached_read(cjob, cache_root, timeout_s)
        if cjob["path"] != ljob["path"]:
            files.append(_file_info(cmeta))
        files.extend(FileInfo(path=p["path"], size=int(p["size"]), mtime_ns=int(p["mtime_ns"]), sha256=p["sha256"])
                     for p in cmeta.get("parts", []) if "sha256" in p)
        notes.extend(f"CAN log parts: {g['what']} of {abs(g['gap_s']):.1f} s between {g['after']} and {g['before']}"
                     for g in cmeta.get("part_gaps", []))
        notes.extend(cmeta["frames"].get("notes", []))
        can = pd.read_parquet(centry / "can.parquet")
        units.update(cmeta["units"])
        notes.extend(f"not on the bus: {m}" for m in cmeta.get("missing", {}).values())
        fr = cmeta["frames"]
        info["can"] = {"file": cmeta["file"]["path"], "from_cache": ccached, "frames": fr,
                       "not_available": cmeta["not_available"]}
        if fr["error"] or fr["unknown"]:
            notes.append(f"CAN: {fr['error']} error frames and {fr['unknown']} frames of ids not in the DBC "
                         f"({', '.join(fr['unknown_ids'][:5])}) were skipped")
        start = _epoch(lmeta.get("start_time_utc"))
        t_shift = start if start is not None else float(cmeta["t0_abs_s"] or 0.0)
        if start is None:
            notes.append("logger start time unknown: CAN time taken from its first frame before the offset fit")
        offset = _align_can(frame, can, t_shift)
        if offset is None:
            notes.append("CAN clock offset not estimated (needs vehicle_speed_m_per_s and wheel_speed_can_m_per_s "
                         "overlapping ≥ 60 s): CAN time used as logged")
        if offset is not None and not (offset.peak_ratio >= MIN_PEAK_RATIO and np.isfinite(offset.u_s)):
            offset = ClockOffset(offset.offset_s, offset.u_s, offset.method, offset.peak_ratio, applied=False)
            notes.append("CAN clock offset ambiguous (weak correlation peak); not applied")
        shift = t_shift - (offset.offset_s if offset is not None and offset.applied else 0.0)
        notes.extend(_add_can(frame, flags, can, shift, raster_s))
    sd = SessionData(campaign_id=manifest.campaign, session_id=s.id, configuration=s.configuration,
                     raster_s=raster_s, frame=frame, flags=flags.astype(bool), files=tuple(files),
                     clock_offset=offset, units=units, start_time_utc=lmeta.get("start_time_utc"),
                     notes=tuple(notes))
    info["flags"] = {c: int(flags[c].sum()) for c in flags.columns if flags[c].any()}
    return sd, info


def _absent(frame: pd.DataFrame, flags: pd.DataFrame, signal: str) -> str:
    """Leave out a signal no sample of which was available (in place on the caller's new frames): its
    column goes, a ``<signal>:never_available`` flag over the whole session says why; returns the note."""
    del frame[signal]
    if f"{signal}:not_available" in flags:
        del flags[f"{signal}:not_available"]
    flags[f"{signal}:never_available"] = np.ones(len(frame), dtype=bool)
    return f"{signal}: {fl.REASON_TEXT['never_available']}; left out of the signals (absent, not 0)"


def _add_can(frame: pd.DataFrame, flags: pd.DataFrame, can: pd.DataFrame, shift_s: float, raster_s: float
             ) -> list[str]:
    """Resample each CAN signal onto the logger raster (in place on the new frames built by the caller);
    a signal never available is left out. Returns the notes."""
    t_grid = frame.index.to_numpy()
    notes: list[str] = []
    for sig, part in can.groupby("signal", sort=True, observed=True):
        na = part["not_available"].to_numpy(bool)
        if fl.never_available(na):
            frame[str(sig)] = np.nan
            notes.append(_absent(frame, flags, str(sig)))
            continue
        ch = rawmod.RawChannel(str(sig), part["t_abs_s"].to_numpy() - shift_s, part["value"].to_numpy(),
                               str(sig), "")
        if na.any():
            ch.masks["not_available"] = na
        rawmod.raw_masks(ch, raster_s, check_stale=False)
        vals, masks = rawmod.resample(ch, t_grid, raster_s)
        frame[str(sig)] = vals
        for reason, m in masks.items():
            if m.any():
                flags[f"{sig}:{reason}"] = m
    rawmod.clear_timebases()
    return notes
