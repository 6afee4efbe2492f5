"""MDF4 reader (asammdf): only the mapped channels, each on its own timebase, via ``select()``.

``select()`` of the mapped channels is asammdf's fast path (``to_dataframe(channels=...)`` filters into a
temporary file and is several times slower, and ``to_dataframe()`` builds the union of all timestamps).
Untrusted files are opened in a worker process (hhvalid.ingest.worker); this module only reads.
"""

from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid.errors import ChannelError, IngestError
from hhvalid.ingest.can import CanFrames, concat_frames, pad_payloads


@dataclass
class SourceSamples:
    """One channel as found in the file, before unit conversion."""

    name: str
    t_s: np.ndarray
    values: np.ndarray
    unit: str
    invalid: np.ndarray | None = None


def open_mdf(path: Path):  # -> asammdf.MDF
    """Open an MDF file; any failure is a clear "corrupt or not MDF" error naming the file."""
    from asammdf import MDF

    if path.stat().st_size == 0:
        raise IngestError("the file is empty (0 bytes)", file=path, field="logger_file",
                          hint="copy the log off the rig again")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return MDF(str(path))
    except Exception as exc:  # asammdf raises ValueError, MdfException, struct.error, IsalError, ...
        raise IngestError(f"cannot open as MDF4 ({type(exc).__name__}: {str(exc)[:120]}); the file is truncated, "
                          "corrupt or not an MDF file", file=path, field="logger_file",
                          hint="copy the log off the rig again or export it from Dewesoft as MDF4") from None


def _locate(mdf, name: str, path: Path, field: str) -> tuple[int, int]:
    db = mdf.channels_db
    if name not in db:
        names = [n for n in db if not n.startswith("CAN_") and n not in ("time", "t", "Timestamp")]
        close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
        raise ChannelError(f"channel {name!r} not found in the file", file=path, field=field,
                           hint=f"did you mean {', '.join(repr(c) for c in close)}?" if close else
                           f"the file has {', '.join(sorted(names)[:12])}")
    occ = db[name]
    # several occurrences: take the one with the most samples (the acquisition, not a summary group)
    best = max(occ, key=lambda gi: mdf.groups[gi[0]].channel_group.cycles_nr)
    return best


def read_mdf_channels(path: Path, names: dict[str, str], optional: frozenset[str] = frozenset(),
                      missing: dict[str, str] | None = None) -> tuple[dict[str, SourceSamples], str | None]:
    """Read ``names`` (canonical → source channel name) with one ``select()``.

    Returns the samples per canonical signal and the file's start time (ISO, UTC) or None. A channel in
    ``optional`` that is not in the file is reported in ``missing`` instead of raising.
    """
    mdf = open_mdf(path)
    try:
        keys, where = [], []
        for k in names:
            try:
                where.append(_locate(mdf, names[k], path, f"channels.{k}.name"))
                keys.append(k)
            except ChannelError as exc:
                if k not in optional:
                    raise
                if missing is not None:
                    missing[k] = exc.one_line()
        try:
            sigs = mdf.select([(names[k], g, i) for k, (g, i) in zip(keys, where)], copy_master=False)
        except Exception as exc:
            raise IngestError(f"cannot read channel data ({type(exc).__name__}: {str(exc)[:120]}); the file is "
                              "corrupt", file=path, field="logger_file", hint="copy the log off the rig again") from None
        out: dict[str, SourceSamples] = {}
        shared: dict[int, np.ndarray] = {}   # one time array per channel group (see raw.timebase)
        for k, s, (g, _) in zip(keys, sigs, where):
            vals = np.asarray(s.samples)
            if vals.dtype.kind not in "fiub":
                raise ChannelError(f"channel {names[k]!r} is not numeric ({vals.dtype})", file=path,
                                   field=f"channels.{k}.name", hint="map a numeric channel")
            inv = None
            if getattr(s, "invalidation_bits", None) is not None:
                inv = np.asarray(s.invalidation_bits, dtype=bool)
            t = shared.get(g)
            if t is None or t.size != len(s.timestamps):
                t = shared[g] = np.asarray(s.timestamps, dtype=float)
            out[k] = SourceSamples(names[k], t, vals, str(s.unit or ""), inv)
        start = _start_iso(mdf)
        return out, start
    finally:
        mdf.close()


def _start_iso(mdf) -> str | None:
    try:
        st = mdf.header.start_time
        return st.astimezone(__import__("datetime").timezone.utc).isoformat()
    except Exception:
        return None


#: CAN FD data length per DLC code 9..15 (ISO 11898-1:2015); codes 0..8 are the length itself
FD_LENGTH = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64], np.uint8)
CAN_KINDS = ("CAN_DataFrame", "CAN_RemoteFrame", "CAN_ErrorFrame")


def _group_kind(group: Any) -> str | None:  # an asammdf channel group
    """``CAN_DataFrame``/``CAN_RemoteFrame``/``CAN_ErrorFrame``, ``LIN``/``other bus`` or None (not bus logging)."""
    from asammdf import Source

    names = {c.name for c in group.channels}
    for kind in CAN_KINDS:
        if kind in names or f"{kind}.ID" in names or f"{kind}.BusChannel" in names:
            return kind
    src = group.channel_group.acq_source
    if any(n.startswith("LIN_") for n in names) or (src is not None and src.bus_type == Source.BUS_TYPE_LIN):
        return "LIN"
    if any(n.split(".")[0].split("_")[0] in ("FLX", "ETH", "MOST", "K") and "_" in n for n in names):
        return "other bus"
    return None


def _members(mdf: Any, g: int, kind: str, wanted: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The members of one bus-logging structure that the group has, with one ``select()``; key "t" = time."""
    have = {c.name for c in mdf.groups[g].channels}
    names = [f"{kind}.{m}" for m in wanted if f"{kind}.{m}" in have]
    if not names:   # a structure without members asammdf can select: the structure channel itself
        sig = mdf.get(kind, g)
        return {"t": np.asarray(sig.timestamps, float)} | {n.split(".", 1)[1]: np.asarray(sig.samples[n])
                                                          for n in (sig.samples.dtype.names or ()) if "." in n}
    sigs = mdf.select([(n, g, None) for n in names], raw=True, copy_master=False)
    out = {"t": np.asarray(sigs[0].timestamps, dtype=float)}
    out.update({n.split(".", 1)[1]: s.samples for n, s in zip(names, sigs)})
    return out


def _payloads(raw: np.ndarray, n: int) -> np.ndarray:
    """DataBytes as an (n, width) uint8 array: fixed-size arrays as stored, variable-length records padded."""

    if raw.dtype.kind == "O" or raw.dtype.kind == "S":
        return pad_payloads([bytes(r) for r in raw])
    out = np.asarray(raw, dtype=np.uint8)
    return out.reshape(n, -1) if out.ndim != 2 else out


def _data_frames(mdf: Any, g: int, kind: str, path: Path) -> dict[str, np.ndarray]:
    m = _members(mdf, g, kind, ("BusChannel", "ID", "IDE", "DLC", "DataLength", "DataBytes", "EDL"))
    n = m["t"].size
    if "ID" not in m or "DataBytes" not in m:
        raise IngestError(f"channel group {g} ({kind}) has no ID or DataBytes member", file=path,
                          field="can_file", hint="the file is not ASAM MDF4 bus logging")
    data = _payloads(m["DataBytes"], n)
    dlc = np.asarray(m.get("DLC", np.full(n, min(8, data.shape[1]))), np.uint8)
    if "DataLength" in m:
        length = np.asarray(m["DataLength"], np.uint8)
    else:   # no DataLength member: the DLC code gives it (FD codes above 8 where EDL is set)
        fd = np.asarray(m.get("EDL", np.zeros(n)), bool)
        length = np.where(fd, FD_LENGTH[np.minimum(dlc, 15)], np.minimum(dlc, 8)).astype(np.uint8)
    length = np.minimum(length, data.shape[1]).astype(np.uint8)
    if data.shape[1] > 8 or (length < data.shape[1]).any():
        data = np.where(np.arange(data.shape[1])[None, :] < length[:, None], data, 0).astype(np.uint8)
    raw_id = np.asarray(m["ID"], np.uint32)
    ids = raw_id & np.uint32(0x1FFFFFFF)
    # no IDE member: bit 31 of the ID marks a 29-bit identifier (ASAM MDF4 bus logging), as does any id > 11 bits
    ext = m["IDE"] if "IDE" in m else ((raw_id >> np.uint32(31)) == 1) | (ids > 0x7FF)
    return {"t": m["t"], "ids": ids, "ext": np.asarray(ext, bool), "data": data,
            "dlc": dlc, "length": length, "bus": np.asarray(m.get("BusChannel", np.ones(n)), np.int16)}


def _count_per_bus(mdf: Any, g: int, kind: str) -> dict[int, int]:
    if f"{kind}.BusChannel" not in {c.name for c in mdf.groups[g].channels}:   # one bus: nothing to read
        return {1: int(mdf.groups[g].channel_group.cycles_nr)}
    m = _members(mdf, g, kind, ("BusChannel",))
    n = m["t"].size
    buses, counts = np.unique(np.asarray(m.get("BusChannel", np.ones(n)), np.int16), return_counts=True)
    return {int(b): int(k) for b, k in zip(buses.tolist(), counts.tolist())}


def read_mdf_can_frames(path: Path):  # -> hhvalid.ingest.can.CanFrames
    """Raw CAN frames of an MF4 with ASAM bus logging, as loggers write it (CANedge, python-can, Vector).

    Every ``CAN_DataFrame`` group with records is read (classic and FD, payloads up to 64 bytes kept,
    ``BusChannel`` kept per frame); ``CAN_RemoteFrame`` and ``CAN_ErrorFrame`` groups are counted per bus;
    empty groups are skipped; LIN and other buses are left out with a note. Frames of several groups are
    merged in time order (stably, as python-can's ``MF4Reader`` does); one group keeps the logged order.
    """

    mdf = open_mdf(path)
    try:
        parts: list[dict[str, np.ndarray]] = []
        err: dict[int, int] = {}
        rtr: dict[int, int] = {}
        ignored: dict[str, int] = {}
        notes: list[str] = []
        n_data_groups = 0
        for g, group in enumerate(mdf.groups):
            kind = _group_kind(group)
            if kind is None:
                continue
            n_records = int(group.channel_group.cycles_nr)
            if kind in ("LIN", "other bus"):
                ignored[kind] = ignored.get(kind, 0) + n_records
                continue
            if kind == "CAN_DataFrame":
                n_data_groups += 1
            if n_records == 0:
                continue
            try:
                if kind == "CAN_DataFrame":
                    parts.append(_data_frames(mdf, g, kind, path))
                else:
                    target = err if kind == "CAN_ErrorFrame" else rtr
                    for b, k in _count_per_bus(mdf, g, kind).items():
                        target[b] = target.get(b, 0) + k
            except IngestError:
                raise
            except Exception as exc:
                raise IngestError(f"cannot read channel group {g} ({kind}: {type(exc).__name__}: {str(exc)[:100]}); "
                                  "the file is corrupt", file=path, field="can_file",
                                  hint="copy the log off the rig again") from None
        for kind, k in ignored.items():
            if k:
                notes.append(f"{kind} bus logging ignored ({k} frames in {Path(path).name}): only CAN is decoded")
        if not n_data_groups:
            raise IngestError("no CAN bus logging (CAN_DataFrame) in the file", file=path, field="can_file",
                              hint="give the CAN log as a separate BLF/ASC file (sessions.can_file)")
        if not parts:
            raise IngestError("the file's CAN_DataFrame groups hold no frames", file=path, field="can_file",
                              hint=f"{sum(err.values())} error frames; check the bus connection and bit rate")
        start = mdf.header.start_time.timestamp()
        frames = concat_frames([CanFrames(p["t"] + start, p["ids"], p["ext"], p["data"], p["dlc"], source=str(path),
                                          bus=p["bus"], length=p["length"]) for p in parts])
        if len(parts) > 1:
            order = np.argsort(frames.t_abs_s, kind="stable")
            assert frames.bus is not None and frames.length is not None
            frames = CanFrames(frames.t_abs_s[order], frames.ids[order], frames.extended[order], frames.data[order],
                               frames.dlc[order], source=str(path), bus=frames.bus[order], length=frames.length[order])
        frames.error_by_bus, frames.remote_by_bus, frames.notes = err, rtr, notes
        frames.n_error_frames, frames.n_remote_frames = sum(err.values()), sum(rtr.values())
        return frames
    finally:
        mdf.close()
