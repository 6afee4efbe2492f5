"""CAN logs: BLF/ASC through python-can, decoded with a DBC through cantools, vectorised per message.

The DBC is loaded with ``frame_id_mask=0x03FFFF00`` and frames are matched with
``get_message_by_frame_id`` (which applies the mask, unlike ``decode_message``), so a J1939 parameter group
matches whatever source address sent it. Decoding runs once per distinct frame id: the frames of one id are
grouped and their little-endian signals unpacked with numpy from the DBC layout (big-endian or float
signals fall back to cantools once per distinct payload). J1939 "error" and "not available" raw values
(top byte 0xFE/0xFF, or the two highest codes of a short field) are returned as NaN with a mask, never
as 8191.875 rpm.

Frames keep their bus (MF4 ``BusChannel``, the BLF/ASC channel) and their whole payload (CAN FD: up to 64
bytes, decoded where the DBC's message is longer than 8 bytes; a signal beyond a frame's data length is
not available in that frame). A session decodes one bus: the one the manifest names (``can_bus``) or the
only one that carries the DBC's messages (:func:`choose_bus`); :func:`bus_summary` counts every bus.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid.errors import ChannelError, IngestError

J1939_MASK = 0x03FFFF00


@dataclass
class CanFrames:
    """Data frames of one log, in logged order; error and remote frames are only counted (per bus).

    ``bus`` is the bus number as the file writes it: ``CAN_DataFrame.BusChannel`` in an MF4, the channel
    column of a BLF/ASC log (CAN 1 = 1; python-can numbers those from 0). ``data`` holds every payload
    zero-padded to the widest frame (8 bytes, or up to 64 for CAN FD); ``length`` is each frame's number
    of data bytes (DataLength), ``dlc`` its DLC code.
    """

    t_abs_s: np.ndarray        # POSIX seconds
    ids: np.ndarray            # uint32 arbitration ids (29-bit or 11-bit)
    extended: np.ndarray       # bool
    data: np.ndarray           # (n, width ≥ 8) uint8, zero-padded
    dlc: np.ndarray            # uint8
    n_error_frames: int = 0
    n_remote_frames: int = 0
    source: str = ""
    bus: np.ndarray | None = None          # int16 per frame; None = one bus (1)
    length: np.ndarray | None = None       # uint8 data bytes per frame; None = min(dlc, 8)
    error_by_bus: dict[int, int] = field(default_factory=dict)
    remote_by_bus: dict[int, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.ids.size
        if self.bus is None:
            self.bus = np.ones(n, np.int16)
        if self.length is None:
            self.length = np.minimum(self.dlc, 8).astype(np.uint8)
        if not self.error_by_bus and self.n_error_frames:
            self.error_by_bus = {1: self.n_error_frames}
        if not self.remote_by_bus and self.n_remote_frames:
            self.remote_by_bus = {1: self.n_remote_frames}
        self.n_error_frames = int(sum(self.error_by_bus.values()))
        self.n_remote_frames = int(sum(self.remote_by_bus.values()))

    def buses(self) -> list[int]:
        """Every bus with a data, error or remote frame."""
        assert self.bus is not None
        return sorted(set(np.unique(self.bus).tolist()) | set(self.error_by_bus) | set(self.remote_by_bus))

    def on_bus(self, bus: int) -> CanFrames:
        """The frames of one bus (a new object; the arrays are shared when every frame is on that bus)."""
        assert self.bus is not None and self.length is not None
        sel = self.bus == bus
        if sel.all():
            sel = slice(None)  # type: ignore[assignment]
        return CanFrames(self.t_abs_s[sel], self.ids[sel], self.extended[sel], self.data[sel], self.dlc[sel],
                         source=self.source, bus=self.bus[sel], length=self.length[sel],
                         error_by_bus={bus: self.error_by_bus.get(bus, 0)} if self.error_by_bus.get(bus) else {},
                         remote_by_bus={bus: self.remote_by_bus.get(bus, 0)} if self.remote_by_bus.get(bus) else {},
                         notes=list(self.notes))


def pad_payloads(rows: list[bytes], width: int | None = None) -> np.ndarray:
    """(n, width) uint8 of byte strings, zero-padded; width at least 8 (a classic CAN payload)."""
    w = max(8, width or 0, max((len(r) for r in rows), default=0))
    if not rows:
        return np.zeros((0, w), np.uint8)
    return np.frombuffer(b"".join(r.ljust(w, b"\0") for r in rows), dtype=np.uint8).reshape(-1, w).copy()


def concat_frames(parts: list[CanFrames]) -> CanFrames:
    """Join logs (parts of one recording, already in time order) into one; payloads widened to the widest."""
    if len(parts) == 1:
        return parts[0]
    w = max(p.data.shape[1] for p in parts)
    data = np.concatenate([np.pad(p.data, ((0, 0), (0, w - p.data.shape[1]))) for p in parts])
    err: dict[int, int] = {}
    rtr: dict[int, int] = {}
    for p in parts:
        for b, k in p.error_by_bus.items():
            err[b] = err.get(b, 0) + k
        for b, k in p.remote_by_bus.items():
            rtr[b] = rtr.get(b, 0) + k
    cat = np.concatenate
    return CanFrames(cat([p.t_abs_s for p in parts]), cat([p.ids for p in parts]), cat([p.extended for p in parts]),
                     data, cat([p.dlc for p in parts]), source=", ".join(p.source for p in parts),
                     bus=cat([p.bus for p in parts]), length=cat([p.length for p in parts]),  # type: ignore[misc]
                     error_by_bus=err, remote_by_bus=rtr,
                     notes=[n for p in parts for n in p.notes])


@dataclass
class DecodedSignal:
    name: str                  # "Message.Signal"
    t_abs_s: np.ndarray
    values: np.ndarray         # physical, in the DBC unit; NaN where not available/error
    unit: str
    not_available: np.ndarray  # bool mask (J1939 error / not-available codes)


@dataclass
class DecodeReport:
    n_frames: int
    n_error_frames: int
    n_remote_frames: int
    n_unknown_frames: int
    unknown_ids: list[str] = field(default_factory=list)
    matched: dict[str, int] = field(default_factory=dict)
    bus: int | None = None
    buses: dict[int, dict[str, Any]] = field(default_factory=dict)   # bus_summary of every bus in the log


def file_bus(channel: Any) -> int:
    """The bus number a BLF/ASC file writes (CAN 1 = 1) from python-can's 0-based ``Message.channel``."""
    if isinstance(channel, (int, np.integer)):
        return int(channel) + 1
    digits = "".join(ch for ch in str(channel or "") if ch.isdigit())
    return int(digits) + 1 if digits else 1


def read_can_log(path: Path) -> CanFrames:
    """Read a BLF or ASC log with python-can (ASC with absolute timestamps from its header date).

    Frames keep their bus (``Message.channel``); CAN FD payloads are kept whole (up to 64 bytes).
    """
    import can

    if path.stat().st_size == 0:
        raise IngestError("the CAN log is empty (0 bytes)", file=path, field="can_file",
                          hint="copy the log off the rig again")
    suffix = path.suffix.lower()
    try:
        reader: Any
        if suffix == ".asc":
            reader = can.ASCReader(str(path), relative_timestamp=False)
        elif suffix == ".blf":
            reader = can.BLFReader(str(path))
        else:
            raise IngestError(f"unsupported CAN log format {suffix!r}", file=path, field="can_file",
                              hint="use .blf, .asc or CAN frames inside the .mf4")
        ts, ids, ext, dlc, bus, rows = [], [], [], [], [], []
        err: dict[int, int] = {}
        rtr: dict[int, int] = {}
        for msg in reader:
            ch = msg.channel
            b = ch + 1 if type(ch) is int else file_bus(ch)   # the common case without a call per frame
            if msg.is_error_frame:
                err[b] = err.get(b, 0) + 1
                continue
            if msg.is_remote_frame:
                rtr[b] = rtr.get(b, 0) + 1
                continue
            ts.append(msg.timestamp)
            ids.append(msg.arbitration_id)
            ext.append(msg.is_extended_id)
            dlc.append(msg.dlc)
            bus.append(b)
            rows.append(bytes(msg.data))
    except IngestError:
        raise
    except Exception as exc:
        raise IngestError(f"cannot read the CAN log ({type(exc).__name__}: {str(exc)[:120]}); it is truncated "
                          "or corrupt", file=path, field="can_file", hint="copy the log off the rig again") from None
    if not ts:
        raise IngestError("the CAN log holds no data frames", file=path, field="can_file",
                          hint=f"{sum(err.values())} error frames; check the bus connection and bit rate")
    return CanFrames(np.asarray(ts, float), np.asarray(ids, np.uint32), np.asarray(ext, bool), pad_payloads(rows),
                     np.asarray(dlc, np.uint8), source=str(path), bus=np.asarray(bus, np.int16),
                     length=np.fromiter((len(r) for r in rows), np.uint8, len(rows)),
                     error_by_bus=err, remote_by_bus=rtr)


def load_dbc(path: Path):  # -> cantools.database.can.Database
    import cantools

    if path.stat().st_size == 0:
        raise IngestError("the DBC file is empty", file=path, field="dbc")
    try:
        return cantools.database.load_file(str(path), frame_id_mask=J1939_MASK, strict=False)
    except Exception as exc:
        raise IngestError(f"cannot parse the DBC ({type(exc).__name__}: {str(exc)[:120]})", file=path,
                          field="dbc", hint="give a valid DBC file") from None


def _bits(data: np.ndarray, start: int, length: int) -> np.ndarray:
    """Little-endian (Intel) raw field of every payload in ``data`` (n, width), for fields that fit in the
    64-bit word starting at the field's first byte (any field of ≤ 57 bits, wherever it starts)."""
    byte0, shift = divmod(start, 8)
    win = data[:, byte0:byte0 + 8]
    if win.shape[1] < 8:
        win = np.pad(win, ((0, 0), (0, 8 - win.shape[1])))
    word = np.ascontiguousarray(win).view("<u8").ravel()
    if length >= 64:
        return word
    return (word >> np.uint64(shift)) & np.uint64((1 << length) - 1)


def j1939_invalid(raw: np.ndarray, length: int) -> np.ndarray:
    """J1939-71 error / not-available codes: top byte 0xFE/0xFF (≥ 8 bits) or the two top codes (< 8 bits)."""
    if length >= 8:
        top = raw >> np.uint64(length - 8)
        return top >= 0xFE
    return raw >= np.uint64((1 << length) - 2) if length >= 2 else np.zeros(raw.size, bool)


def _decode_signal(msg, sig, data: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Physical values and the not-available mask; a signal that lies beyond a frame's data bytes (a short
    DataLength) is not available in that frame, never read from the zero padding."""
    if sig.byte_order == "little_endian" and not sig.is_float and sig.start % 8 + sig.length <= 64:
        raw = _bits(data, sig.start, sig.length)
        na = j1939_invalid(raw, sig.length) if msg.protocol == "j1939" and not sig.is_signed else \
            np.zeros(raw.size, bool)
        na = na | (length.astype(np.int64) * 8 < sig.start + sig.length)
        if sig.is_signed:
            rawi = raw.astype(np.int64)
            rawi = np.where(rawi >= (1 << (sig.length - 1)), rawi - (1 << sig.length), rawi)
            phys = rawi.astype(float) * sig.scale + sig.offset
        else:
            phys = raw.astype(float) * sig.scale + sig.offset
        phys[na] = np.nan
        return phys, na
    # rare layouts: cantools once per distinct (payload, length), each payload cut to its data bytes
    w = min(int(msg.length), data.shape[1])
    key = np.concatenate([data[:, :w], length[:, None].astype(np.uint8)], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    vals = np.array([float(msg.decode(bytes(r[:min(w, int(r[-1]))]), decode_choices=False, scaling=True,
                                      allow_truncated=True).get(sig.name, np.nan)) for r in uniq])
    out = vals[inv.ravel()]
    return out, np.isnan(out)


def bus_summary(frames: CanFrames, db) -> dict[int, dict[str, Any]]:
    """Per bus: data frames, frames of DBC messages (per message), frames and ids the DBC does not know,
    error and remote frames. What ``check`` shows and what picks the session's bus."""
    assert frames.bus is not None
    # one sort of (bus, id) pairs; everything else runs over the distinct pairs
    key = (frames.bus.astype(np.int64) << 32) | frames.ids.astype(np.int64)
    uk, cnt = np.unique(key, return_counts=True)
    names: dict[int, str | None] = {}
    out: dict[int, dict[str, Any]] = {b: {"frames": 0, "matched": 0, "messages": {}, "unknown": 0, "unknown_ids": [],
                                          "n_unknown_ids": 0, "error": int(frames.error_by_bus.get(b, 0)),
                                          "remote": int(frames.remote_by_bus.get(b, 0))} for b in frames.buses()}
    for k, n in zip(uk.tolist(), cnt.tolist()):
        b, fid = k >> 32, k & 0xFFFFFFFF
        if fid not in names:
            try:
                names[fid] = db.get_message_by_frame_id(fid).name
            except KeyError:
                names[fid] = None
        v = out[b]
        v["frames"] += n
        name = names[fid]
        if name is None:
            v["unknown"] += n
            v["n_unknown_ids"] += 1
            if len(v["unknown_ids"]) < 20:
                v["unknown_ids"].append(f"0x{fid:X}")
        else:
            v["matched"] += n
            v["messages"][name] = v["messages"].get(name, 0) + n
    return out


def choose_bus(summary: dict[int, dict[str, Any]], bus: int | None, *, can_file: str, field: str | None) -> int:
    """The session's bus: the one named (``can_bus``), else the only one carrying the DBC's messages."""
    listing = ", ".join(f"bus {b} ({v['matched']} of {v['frames']} frames matched)" for b, v in summary.items())
    if bus is not None:
        if bus not in summary:
            raise IngestError(f"can_bus = {bus}, but the log has no frames on that bus ({listing})",
                              file=can_file, field=field, hint="set can_bus to one of the buses listed")
        return bus
    if len(summary) == 1:
        return next(iter(summary))
    carriers = [b for b, v in summary.items() if v["matched"]]
    if len(carriers) == 1:
        return carriers[0]
    if not carriers:   # nothing matches: the busiest bus, so the "DBC matches none" error names its ids
        return max(summary, key=lambda b: summary[b]["frames"])
    raise IngestError(f"the DBC's messages are on several buses: {listing}", file=can_file, field=field,
                      hint=f"name this session's bus in the manifest, e.g. can_bus = {carriers[0]}")


def decode(frames: CanFrames, db, wanted: dict[str, str], *, can_file: str, dbc_file: str,
           optional: frozenset[str] = frozenset(), missing: dict[str, str] | None = None,
           bus: int | None = None, bus_field: str | None = None
           ) -> tuple[dict[str, DecodedSignal], DecodeReport]:
    """Decode the ``wanted`` signals (canonical → ``Message.Signal``) from the frames of one bus.

    The bus is ``bus`` or, when None, the only bus that carries the DBC's messages (:func:`choose_bus`).
    A signal in ``optional`` whose message never appears in the log goes to ``missing`` instead of raising.
    """
    buses = bus_summary(frames, db)
    chosen = choose_bus(buses, bus, can_file=can_file, field=bus_field)
    frames = frames.on_bus(chosen)
    ids = frames.ids
    uniq = np.unique(ids)
    by_msg: dict[str, list[int]] = {}
    unknown: list[int] = []
    for fid in uniq.tolist():
        try:
            by_msg.setdefault(db.get_message_by_frame_id(int(fid)).name, []).append(int(fid))
        except KeyError:
            unknown.append(int(fid))
    n_unknown = int(np.isin(ids, np.asarray(unknown, np.uint32)).sum()) if unknown else 0
    report = DecodeReport(int(ids.size), frames.n_error_frames, frames.n_remote_frames, n_unknown,
                          [f"0x{i:X}" for i in unknown[:20]],
                          {m: int(np.isin(ids, np.asarray(v, np.uint32)).sum()) for m, v in by_msg.items()},
                          bus=chosen, buses=buses)
    if not by_msg:
        raise IngestError(f"the DBC matches none of the {len(uniq)} frame ids in {Path(can_file).name} "
                          f"(e.g. {', '.join(report.unknown_ids[:5])})", file=dbc_file, field="dbc",
                          hint="give the DBC of this vehicle's bus")
    names = {f"{m.name}.{s.name}": (m, s) for m in db.messages for s in m.signals}
    out: dict[str, DecodedSignal] = {}
    for canonical, full in wanted.items():
        if full not in names:
            close = difflib.get_close_matches(full, list(names), n=3, cutoff=0.5)
            raise ChannelError(f"{full!r} is not a signal of the DBC", file=dbc_file, field=f"channels.{canonical}.name",
                               hint=f"did you mean {', '.join(repr(c) for c in close)}?" if close else
                               "write it as 'Message.Signal' from the DBC")
        msg, sig = names[full]
        if msg.name not in by_msg:
            err = ChannelError(f"no {msg.name} frames (for {full!r}) in the CAN log", file=can_file,
                               field=f"channels.{canonical}.name",
                               hint=f"the log has {', '.join(sorted(by_msg))}; check the bus or the channel map")
            if canonical not in optional:
                raise err
            if missing is not None:
                missing[canonical] = err.one_line()
            continue
        sel = np.isin(ids, np.asarray(by_msg[msg.name], np.uint32))
        assert frames.length is not None
        vals, na = _decode_signal(msg, sig, frames.data[sel], frames.length[sel])
        out[canonical] = DecodedSignal(full, frames.t_abs_s[sel], vals, str(sig.unit or ""), na)
    return out, report
