"""Ingest: raw logger and CAN files → canonical signals in SI on an explicit raster, with quality flags.

Per session use :func:`hhvalid.ingest.session.ingest_session` (what ``prepare_campaign`` does). For one
file, :func:`read_logger` and :func:`read_can` run the same worker-process path and cache.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from hhvalid.ingest.cache import cached_read
from hhvalid.ingest.worker import DEFAULT_TIMEOUT_S

#: Dewesoft CSV export defaults (hhvalid.manifest.CsvFormat)
CSV_DEFAULTS = {"delimiter": ";", "decimal": ",", "header_rows": 1, "unit_row": 2, "time_column": "Time"}


def _refs(channels: dict[str, str | tuple[str, str | None]]) -> dict[str, dict[str, Any]]:
    out = {}
    for k, v in channels.items():
        name, unit = (v, None) if isinstance(v, str) else v
        out[k] = {"name": name, "unit": unit, "scale": 1.0}
    return out


def read_logger(path: str | Path, channels: dict[str, str | tuple[str, str | None]], *, cache_dir: str | Path,
                raster_s: float = 0.1, csv: dict[str, Any] | None = None, reference_torque_nm: float | None = None,
                optional: tuple[str, ...] = (), timeout_s: float = DEFAULT_TIMEOUT_S
                ) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any]]:
    """(frame, flags, meta) of one logger file; ``channels`` maps canonical → name or (name, unit)."""
    job = {"kind": "logger", "path": str(Path(path).resolve()), "field": "logger_file", "refs": _refs(channels),
           "raster_s": raster_s, "csv": {**CSV_DEFAULTS, **(csv or {})}, "reference_torque_nm": reference_torque_nm,
           "optional": list(optional)}
    meta, entry, _ = cached_read(job, Path(cache_dir), timeout_s)
    table = pd.read_parquet(entry / "logger.parquet").set_index("time_s")
    flags = [c for c in table.columns if ":" in c]
    return table.drop(columns=flags), table[flags], meta


def read_can(path: str | Path, dbc: str | Path, channels: dict[str, str | tuple[str, str | None]], *,
             cache_dir: str | Path, reference_torque_nm: float | None = None, optional: tuple[str, ...] = (),
             timeout_s: float = DEFAULT_TIMEOUT_S) -> tuple[pd.DataFrame, dict[str, Any]]:
    """(long table ``signal, t_abs_s, value, not_available``, meta) of one CAN log (BLF, ASC or MF4)."""
    job = {"kind": "can", "path": str(Path(path).resolve()), "field": "can_file", "refs": _refs(channels),
           "dbc": str(Path(dbc).resolve()), "reference_torque_nm": reference_torque_nm, "optional": list(optional)}
    meta, entry, _ = cached_read(job, Path(cache_dir), timeout_s)
    return pd.read_parquet(entry / "can.parquet"), meta
