"""CAN logs: BLF/ASC through python-can, decoded with a DBC through cantools, vectorised per message.

The DBC is loaded with ``frame_id_mask=0x03FFFF00`` and frames are matched with
``get_message_by_frame_id`` (which applies the mask, unlike ``decode_message``), so a J1939 parameter group
matches whatever source address sent it. Decoding runs once per distinct frame id: the frames of one id are
grouped and their little-endian signals unpacked with numpy from the DBC layout (big-endian or float
signals fall back to cantools once per distinct payload). J1939 "error" and "not available" raw values
(top byte 0xFE/0xFF, or the two highest codes of a short field) are returned as NaN with a mask, never
as 8191.875 rpm.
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
    """Data frames of one log, in logged order; error and remote frames are only counted."""

    t_abs_s: np.ndarray        # POSIX seconds
    ids: np.ndarray            # uint32 arbitration ids (29-bit or 11-bit)
    extended: np.ndarray       # bool
    data: np.ndarray           # (n, 8) uint8, zero-padded
    dlc: np.ndarray            # uint8
    n_error_frames: int = 0
    n_remote_frames: int = 0
    source: str = ""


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


def read_can_log(path: Path) -> CanFrames:
    """Read a BLF or ASC log with python-can (ASC with absolute timestamps from its header date)."""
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
        ts, ids, ext, dlc, rows = [], [], [], [], []
        n_err = n_rtr = 0
        for msg in reader:
            if msg.is_error_frame:
                n_err += 1
                continue
            if msg.is_remote_frame:
                n_rtr += 1
                continue
            ts.append(msg.timestamp)
            ids.append(msg.arbitration_id)
            ext.append(msg.is_extended_id)
            dlc.append(msg.dlc)
            rows.append(bytes(msg.data[:8]).ljust(8, b"\0"))
    except IngestError:
        raise
    except Exception as exc:
        raise IngestError(f"cannot read the CAN log ({type(exc).__name__}: {str(exc)[:120]}); it is truncated "
                          "or corrupt", file=path, field="can_file", hint="copy the log off the rig again") from None
    data = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(-1, 8) if rows else np.zeros((0, 8), np.uint8)
    if not ts:
        raise IngestError("the CAN log holds no data frames", file=path, field="can_file",
                          hint=f"{n_err} error frames; check the bus connection and bit rate")
    return CanFrames(np.asarray(ts, float), np.asarray(ids, np.uint32), np.asarray(ext, bool), data.copy(),
                     np.asarray(dlc, np.uint8), n_err, n_rtr, str(path))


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
    """Little-endian (Intel) raw field of every payload in ``data`` (n, 8)."""
    word = np.ascontiguousarray(data).view("<u8").ravel()
    return (word >> np.uint64(start)) & np.uint64((1 << length) - 1) if length < 64 else word


def j1939_invalid(raw: np.ndarray, length: int) -> np.ndarray:
    """J1939-71 error / not-available codes: top byte 0xFE/0xFF (≥ 8 bits) or the two top codes (< 8 bits)."""
    if length >= 8:
        top = raw >> np.uint64(length - 8)
        return top >= 0xFE
    return raw >= np.uint64((1 << length) - 2) if length >= 2 else np.zeros(raw.size, bool)


def _decode_signal(msg, sig, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if sig.byte_order == "little_endian" and not sig.is_float and sig.length <= 64:
        raw = _bits(data, sig.start, sig.length)
        na = j1939_invalid(raw, sig.length) if msg.protocol == "j1939" and not sig.is_signed else \
            np.zeros(raw.size, bool)
        if sig.is_signed:
            rawi = raw.astype(np.int64)
            rawi = np.where(rawi >= (1 << (sig.length - 1)), rawi - (1 << sig.length), rawi)
            phys = rawi.astype(float) * sig.scale + sig.offset
        else:
            phys = raw.astype(float) * sig.scale + sig.offset
        phys[na] = np.nan
        return phys, na
    # rare layouts: cantools once per distinct payload
    uniq, inv = np.unique(data, axis=0, return_inverse=True)
    vals = np.array([float(msg.decode(bytes(r), decode_choices=False, scaling=True, allow_truncated=True)
                           .get(sig.name, np.nan)) for r in uniq])
    return vals[inv.ravel()], np.zeros(data.shape[0], bool)


def decode(frames: CanFrames, db, wanted: dict[str, str], *, can_file: str, dbc_file: str,
           optional: frozenset[str] = frozenset(), missing: dict[str, str] | None = None
           ) -> tuple[dict[str, DecodedSignal], DecodeReport]:
    """Decode the ``wanted`` signals (canonical → ``Message.Signal``) from ``frames``.

    A signal in ``optional`` whose message never appears in the log goes to ``missing`` instead of raising.
    """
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
                          {m: int(np.isin(ids, np.asarray(v, np.uint32)).sum()) for m, v in by_msg.items()})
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
        vals, na = _decode_signal(msg, sig, frames.data[sel])
        out[canonical] = DecodedSignal(full, frames.t_abs_s[sel], vals, str(sig.unit or ""), na)
    return out, report
