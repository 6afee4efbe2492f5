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

import numpy as np

from hhvalid.errors import ChannelError, IngestError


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


def read_mdf_can_frames(path: Path):  # -> hhvalid.ingest.can.CanFrames
    """Raw CAN frames stored in an MF4 as ASAM bus logging (``CAN_DataFrame`` structure channels)."""
    from hhvalid.ingest.can import CanFrames

    mdf = open_mdf(path)
    try:
        groups = [i for i, g in enumerate(mdf.groups)
                  if any(c.name == "CAN_DataFrame.ID" for c in g.channels)]
        n_err = sum(mdf.groups[i].channel_group.cycles_nr for i, g in enumerate(mdf.groups)
                    if any(c.name == "CAN_ErrorFrame" for c in g.channels))
        if not groups:
            raise IngestError("no CAN bus logging (CAN_DataFrame) in the file", file=path, field="can_file",
                              hint="give the CAN log as a separate BLF/ASC file (sessions.can_file)")
        ts, ids, ext, data, dlc = [], [], [], [], []
        for g in groups:
            sel = mdf.select([("CAN_DataFrame.ID", g, None), ("CAN_DataFrame.IDE", g, None),
                              ("CAN_DataFrame.DataBytes", g, None), ("CAN_DataFrame.DLC", g, None)])
            ts.append(np.asarray(sel[0].timestamps, dtype=float))
            ids.append(np.asarray(sel[0].samples, dtype=np.uint32) & 0x1FFFFFFF)
            ext.append(np.asarray(sel[1].samples, dtype=bool))
            raw = np.asarray(sel[2].samples, dtype=np.uint8).reshape(len(sel[2].samples), -1)
            pad = np.zeros((raw.shape[0], 8), dtype=np.uint8)
            pad[:, : min(8, raw.shape[1])] = raw[:, :8]
            data.append(pad)
            dlc.append(np.asarray(sel[3].samples, dtype=np.uint8))
        start = mdf.header.start_time.timestamp()
        t = np.concatenate(ts) + start
        # one group keeps the logged order (non-monotonic time is flagged later, not hidden by a sort)
        order = np.argsort(t, kind="stable") if len(groups) > 1 else np.arange(t.size)
        return CanFrames(t_abs_s=t[order], ids=np.concatenate(ids)[order], extended=np.concatenate(ext)[order],
                         data=np.concatenate(data)[order], dlc=np.concatenate(dlc)[order],
                         n_error_frames=int(n_err), n_remote_frames=0, source=str(path))
    finally:
        mdf.close()
