"""Dewesoft files: native .dxd/.d7d through dwdatareader, and Dewesoft's CSV export.

dwdatareader's library segfaults on truncated files, so :func:`read_dewesoft_native` must only ever run
inside the worker process (hhvalid.ingest.worker), which turns a crash into a "corrupt file" error.
The library cannot read Dewesoft's decoded CAN channels; CAN comes from a separate log.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np
import pandas as pd

from hhvalid.errors import ChannelError, IngestError
from hhvalid.ingest.mdf import SourceSamples


def _not_found(message: str, name: str, available: list[str], listing: str, path: Path, canonical: str,
               optional: frozenset[str], missing: dict[str, str] | None) -> None:
    """A mapped channel is absent: raise, or for an ``optional`` one note it in ``missing``."""
    close = difflib.get_close_matches(name, available, n=3, cutoff=0.5)
    err = ChannelError(message, file=path, field=f"channels.{canonical}.name",
                       hint=f"did you mean {', '.join(repr(c) for c in close)}?" if close else
                       f"{listing} {', '.join(available[:12])}")
    if canonical not in optional:
        raise err
    if missing is not None:
        missing[canonical] = err.one_line()

def read_dewesoft_native(path: Path, names: dict[str, str], optional: frozenset[str] = frozenset(),
                         missing: dict[str, str] | None = None) -> tuple[dict[str, SourceSamples], str | None]:
    """Read the mapped channels (canonical → Dewesoft channel name) of a .dxd/.d7d file."""
    import dwdatareader as dw

    if path.stat().st_size == 0:
        raise IngestError("the file is empty (0 bytes)", file=path, field="logger_file",
                          hint="copy the log off the rig again")
    try:
        f = dw.DWFile(str(path))
    except Exception as exc:
        raise IngestError(f"cannot open as a Dewesoft file ({type(exc).__name__}: {str(exc)[:100]})", file=path,
                          field="logger_file", hint="the file is corrupt or not a .dxd/.d7d") from None
    try:
        chans = dict(f.items())
        out: dict[str, SourceSamples] = {}
        for canonical, name in names.items():
            if name not in chans:
                _not_found(f"channel {name!r} not found in the file", name, list(chans), "the file has", path,
                           canonical, optional, missing)
                continue
            ch = chans[name]
            if str(ch.channel_index).startswith("CAN"):
                raise ChannelError(f"{name!r} is a Dewesoft-decoded CAN channel, which cannot be read", file=path,
                                   field=f"channels.{canonical}.name",
                                   hint="log the CAN bus separately (BLF/ASC) and map it with source = \"can\"")
            try:
                s = ch.series()
            except Exception as exc:
                raise IngestError(f"cannot read channel {name!r} ({exc})", file=path,
                                  field=f"channels.{canonical}.name") from None
            t = np.asarray(s.index, dtype=float)
            rate = float(getattr(ch, "sample_rate", 0.0) or 0.0)
            if rate > 0 and t.size > 1 and np.allclose(np.diff(t), 1.0 / rate, rtol=1e-3):
                # synchronous channel: rebuild time from the sample number (the float index drifts)
                t = t[0] + np.arange(t.size) / rate
            out[canonical] = SourceSamples(name, t, np.asarray(s.values, dtype=float), str(ch.unit or ""))
        start = None
        try:
            start = pd.Timestamp(f.info.start_store_time).tz_convert("UTC").isoformat()
        except Exception:
            start = None
        return out, start
    finally:
        f.close()


def read_dewesoft_csv(path: Path, names: dict[str, str], *, delimiter: str, decimal: str, header_rows: int,
                      unit_row: int | None, time_column: str, optional: frozenset[str] = frozenset(),
                      missing: dict[str, str] | None = None) -> tuple[dict[str, SourceSamples], str | None]:
    """Read a Dewesoft CSV export: names in row 1, units in row ``unit_row`` (1-based) where given; data
    start after ``max(header_rows, unit_row)`` rows, so the manifest default (1, 2) means names, units, data."""
    if path.stat().st_size == 0:
        raise IngestError("the file is empty (0 bytes)", file=path, field="logger_file",
                          hint="export the CSV again")
    skip = max(header_rows, unit_row or 0)
    try:
        head = pd.read_csv(path, sep=delimiter, header=None, nrows=skip, dtype=str, engine="c")
        body = pd.read_csv(path, sep=delimiter, decimal=decimal, header=None, skiprows=skip, engine="c")
    except Exception as exc:
        raise IngestError(f"cannot parse as CSV ({type(exc).__name__}: {str(exc)[:100]})", file=path,
                          field="csv", hint="check [csv] delimiter, decimal and header_rows in the manifest") from None
    cols = [str(c).strip() for c in head.iloc[0].tolist()]
    unit_of = {}
    if unit_row is not None and 1 <= unit_row <= skip:
        unit_of = dict(zip(cols, [("" if pd.isna(x) else str(x).strip()) for x in head.iloc[unit_row - 1]]))
    if body.shape[1] != len(cols):
        raise IngestError(f"{len(cols)} header columns but {body.shape[1]} data columns", file=path, field="csv",
                          hint="check [csv] delimiter and header_rows")
    body.columns = cols
    if time_column not in cols:
        raise ChannelError(f"time column {time_column!r} not found", file=path, field="csv.time_column",
                           hint=f"columns: {', '.join(cols[:10])}")
    t = pd.to_numeric(body[time_column], errors="coerce").to_numpy(float)
    out: dict[str, SourceSamples] = {}
    for canonical, name in names.items():
        if name not in cols:
            _not_found(f"column {name!r} not found in the CSV", name, cols, "columns:", path, canonical, optional,
                       missing)
            continue
        v = pd.to_numeric(body[name], errors="coerce").to_numpy(float)
        out[canonical] = SourceSamples(name, t, v, unit_of.get(name, ""))
    return out, None
