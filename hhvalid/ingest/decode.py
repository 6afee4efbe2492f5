"""What the worker does with one file: read, map, convert to SI, flag, resample, write Parquet.

A *logger job* reads the mapped logger channels and writes them on the raster (``logger.parquet``:
``time_s``, one column per canonical signal, one boolean column per ``"<signal>:<reason>"`` flag that
occurs). A *CAN job* decodes the mapped CAN signals and writes them on their own timebase in long form
(``can.parquet``: ``signal``, ``t_abs_s``, ``value``, ``not_available``), because the CAN clock offset is
only known once both files are read. Both write ``meta.json`` (units, start time, counts, provenance).
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hhvalid.errors import IngestError
from hhvalid.ingest import can as canmod
from hhvalid.ingest import dewesoft
from hhvalid.ingest import raw as rawmod
from hhvalid.ingest.mdf import SourceSamples, read_mdf_can_frames, read_mdf_channels
from hhvalid.paths import atomic_write_text

MDF_SUFFIXES = (".mf4", ".mdf", ".dat")
DEWESOFT_SUFFIXES = (".dxd", ".d7d")


def sha256_of(path: Path, out: dict[str, str]) -> None:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    out["sha256"] = h.hexdigest()


def _hash_in_background(path: Path) -> tuple[threading.Thread, dict[str, str]]:
    """hashlib releases the GIL on large blocks, so the hash overlaps the read on a second core."""
    box: dict[str, str] = {}
    th = threading.Thread(target=sha256_of, args=(path, box), daemon=True)
    th.start()
    return th, box


def _write_parquet(df: pd.DataFrame, path: Path) -> None:
    """Write beside the target, then rename: a concurrent run never reads a half-written file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def run_job(job: dict[str, Any]) -> dict[str, Any]:
    t0 = time.perf_counter()
    path = Path(job["path"])
    th, box = _hash_in_background(path)
    meta = _run_logger(job, path) if job["kind"] == "logger" else _run_can(job, path)
    t1 = time.perf_counter()
    th.join()
    meta.setdefault("timing_s", {}).update(decode=t1 - t0, sha256_wait=time.perf_counter() - t1)
    st = path.stat()
    meta["file"] = {"path": str(path), "size": st.st_size, "mtime_ns": st.st_mtime_ns,
                    "sha256": box.get("sha256", "")}
    # peak resident memory of the reading process (Linux reports KiB), for the ingest benchmark
    meta["worker_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = Path(job["out_dir"])
    atomic_write_text(out / "meta.json", json.dumps(meta))
    return meta


def _read_logger(job: dict[str, Any], path: Path, names: dict[str, str], missing: dict[str, str]
                 ) -> tuple[dict[str, SourceSamples], str | None]:

    suffix = path.suffix.lower()
    opt = frozenset(job.get("optional", ()))
    if suffix in MDF_SUFFIXES:
        return read_mdf_channels(path, names, opt, missing)
    if suffix in DEWESOFT_SUFFIXES:
        return dewesoft.read_dewesoft_native(path, names, opt, missing)
    if suffix == ".csv":
        c = job["csv"]
        return dewesoft.read_dewesoft_csv(path, names, delimiter=c["delimiter"], decimal=c["decimal"],
                                          header_rows=c["header_rows"], unit_row=c["unit_row"],
                                          time_column=c["time_column"], optional=opt, missing=missing)

    raise IngestError(f"unsupported logger file type {suffix!r}", file=path, field="logger_file",
                      hint="use .mf4, .dxd/.d7d or a Dewesoft .csv export")


def to_raw_channel(signal: str, s: SourceSamples, ref: dict[str, Any], *, file: str,
                   reference_torque_nm: float | None) -> rawmod.RawChannel:
    """Map a source channel to a canonical signal: unit resolved and checked, J1939/MDF invalid samples masked."""
    unit = rawmod.resolve_unit(signal, s.unit, ref.get("unit"), file=file, source_name=s.name)
    factor, offset = rawmod.si_conversion(signal, unit, file=file, source_name=s.name,
                                          reference_torque_nm=reference_torque_nm)
    scale = float(ref.get("scale", 1.0))
    vals = s.values if s.values.dtype.kind == "f" else s.values.astype(float)
    ch = rawmod.RawChannel(signal, s.t_s, vals, s.name, unit, factor=factor * scale, offset=offset)
    rawmod.check_plausible(ch, file=file)
    if s.invalid is not None and s.invalid.any():
        ch.masks["not_available"] = s.invalid
        ch.values = np.where(s.invalid, np.nan, vals)
    return ch


def _run_logger(job: dict[str, Any], path: Path) -> dict[str, Any]:
    refs: dict[str, dict[str, Any]] = job["refs"]
    missing: dict[str, str] = {}
    t0 = time.perf_counter()
    samples, start = _read_logger(job, path, {k: r["name"] for k, r in refs.items()}, missing)
    t_read = time.perf_counter() - t0
    raster_s = float(job["raster_s"])
    chans = {k: to_raw_channel(k, s, refs[k], file=str(path), reference_torque_nm=job.get("reference_torque_nm"))
             for k, s in samples.items()}
    t_end = max((float(c.t_s[-1]) if rawmod.timebase(c.t_s).increasing else float(np.nanmax(c.t_s))
                 for c in chans.values() if c.t_s.size), default=0.0)
    t_grid = rawmod.grid(t_end, raster_s)
    cols: dict[str, np.ndarray] = {"time_s": t_grid}
    counts: dict[str, dict[str, int]] = {}

    def one(k: str) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, int]]:
        ch = chans[k]
        check_stale = k != "demand_speed_m_per_s"
        if rawmod.timebase(ch.t_s).increasing and "not_available" not in ch.masks:
            return rawmod.resample_fast(ch, t_grid, raster_s, check_stale=check_stale)
        rawmod.raw_masks(ch, raster_s, check_stale=check_stale)
        vals, masks = rawmod.resample(ch, t_grid, raster_s)
        return vals, masks, {r: int(m.sum()) for r, m in ch.masks.items() if m.any()}

    with ThreadPoolExecutor(max_workers=int(os.environ.get("HHVALID_FLAG_THREADS", "2"))) as pool:
        results = dict(zip(chans, pool.map(one, list(chans))))
    for k, (vals, masks, counts[k]) in results.items():
        cols[k] = vals
        for reason, m in masks.items():
            if m.any():
                cols[f"{k}:{reason}"] = m
    out = Path(job["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    t1 = time.perf_counter()
    _write_parquet(pd.DataFrame(cols), out / "logger.parquet")
    timing = {"read": t_read, "flags_resample": t1 - t0 - t_read, "write": time.perf_counter() - t1}
    rates = {k: (1.0 / d if np.isfinite(d := rawmod.timebase(c.t_s).step_s) and d > 0 else None)
             for k, c in chans.items()}
    rawmod.clear_timebases()
    return {"kind": "logger", "start_time_utc": start, "raster_s": raster_s, "missing": missing, "timing_s": timing,
            "units": {k: c.unit for k, c in chans.items()},
            "sources": {k: c.source_name for k, c in chans.items()},
            "raw_counts": counts, "n_raw": {k: int(c.t_s.size) for k, c in chans.items()},
            "nominal_rate_hz": rates}


#: a silence longer than this at the boundary of two parts of a split log is flagged as lost frames: J1939
#: broadcasts EEC1 every 10-50 ms and the slowest mapped messages (CCVS1, LFE1, ETC2) every 100 ms, and a
#: logger that starts a new file (CANedge: one per period) loses no frame when it does
PART_GAP_S = 1.0


def read_can_frames(path: Path) -> canmod.CanFrames:
    """The frames of one CAN log: BLF/ASC through python-can, MF4 bus logging through asammdf."""
    return read_mdf_can_frames(path) if path.suffix.lower() in MDF_SUFFIXES else canmod.read_can_log(path)


def join_parts(paths: list[Path]) -> tuple[canmod.CanFrames, list[dict[str, Any]], list[dict[str, Any]]]:
    """Read the parts of a split log, join them in time order (by first frame) and list the gaps.

    Returns the joined frames, one entry per part (file, first/last frame time, frames) and the part
    boundaries with more than ``PART_GAP_S`` of silence or with overlapping time (``gap_s`` < 0).
    """
    read = [(p, read_can_frames(p)) for p in paths]
    read.sort(key=lambda pf: float(pf[1].t_abs_s.min()) if pf[1].t_abs_s.size else np.inf)
    parts: list[dict[str, Any]] = [{"path": str(p), "first_abs_s": float(f.t_abs_s.min()),
                                    "last_abs_s": float(f.t_abs_s.max()), "frames": int(f.ids.size)} for p, f in read]
    gaps = []
    for (p0, f0), (p1, f1) in zip(read, read[1:]):
        gap = float(f1.t_abs_s.min()) - float(f0.t_abs_s.max())
        if gap > PART_GAP_S or gap < 0:
            gaps.append({"after": p0.name, "before": p1.name, "gap_s": gap, "what": "overlap" if gap < 0 else "gap"})
    return canmod.concat_frames([f for _, f in read]), parts, gaps


def _run_can(job: dict[str, Any], path: Path) -> dict[str, Any]:
    refs: dict[str, dict[str, Any]] = job["refs"]
    dbc = Path(job["dbc"])
    db = canmod.load_dbc(dbc)
    paths = [Path(p["path"]) for p in job.get("parts", ())] or [path]
    frames, parts, gaps = join_parts(paths)
    for p in parts if len(parts) > 1 else ():
        if p["path"] == str(path):
            continue   # run_job hashes the job's own file
        box: dict[str, str] = {}
        sha256_of(Path(p["path"]), box)
        st = Path(p["path"]).stat()
        p.update(size=st.st_size, mtime_ns=st.st_mtime_ns, sha256=box["sha256"])
    missing: dict[str, str] = {}
    decoded, report = canmod.decode(frames, db, {k: r["name"] for k, r in refs.items()},
                                    can_file=", ".join(str(p) for p in paths), dbc_file=str(dbc),
                                    optional=frozenset(job.get("optional", ())), missing=missing,
                                    bus=job.get("bus"), bus_field=job.get("bus_field"))
    tables = []
    units = {}
    for k, d in decoded.items():
        s = SourceSamples(d.name, d.t_abs_s, d.values, d.unit)
        ch = to_raw_channel(k, s, refs[k], file=str(path), reference_torque_nm=job.get("reference_torque_nm"))
        units[k] = ch.unit
        tables.append(pd.DataFrame({"signal": k, "t_abs_s": d.t_abs_s, "value": ch.values * ch.factor + ch.offset,
                                   "not_available": d.not_available}))
    out = Path(job["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    df = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(
        {"signal": [], "t_abs_s": [], "value": [], "not_available": []})
    _write_parquet(df, out / "can.parquet")
    return {"kind": "can", "units": units, "missing": missing, "sources": {k: d.name for k, d in decoded.items()},
            "t0_abs_s": float(frames.t_abs_s.min()) if frames.t_abs_s.size else None,
            "frames": {"n": report.n_frames, "error": report.n_error_frames, "remote": report.n_remote_frames,
                       "unknown": report.n_unknown_frames, "unknown_ids": report.unknown_ids,
                       "matched": report.matched, "bus": report.bus,
                       "buses": {str(b): v for b, v in report.buses.items()}, "notes": frames.notes},
            "parts": parts if len(parts) > 1 else [], "part_gaps": gaps,
            "not_available": {k: int(d.not_available.sum()) for k, d in decoded.items()}}
