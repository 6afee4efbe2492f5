"""``hhvalid export``: the aligned cycles as Parquet and CSV, for people who continue in their own tools.

One file pair per cycle (``<session>_cycle<k>.parquet`` / ``.csv``): ``time_s`` re-based to the cycle
start, the canonical signals in SI (column names carry their unit, hhvalid.signals), and the quality
flags as boolean columns ``flag:<signal>:<reason>`` (marks, nothing removed). ``cycles.csv`` lists every
cycle with its status, fuel and J2951 indices; ``export.json`` describes the export.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from hhvalid import __version__
from hhvalid.contracts import CycleData, PreparedCampaign
from hhvalid.paths import assert_not_under_raw, atomic_write_bytes, atomic_write_text
from hhvalid.report import stages

SCHEMA_VERSION = 1
FLAG_PREFIX = "flag:"


def cycle_table(cycle: CycleData) -> pd.DataFrame:
    """A cycle's signals and flags side by side on its own time base (a new frame)."""
    frame = cycle.frame.copy()
    frame.index = pd.Index(frame.index.to_numpy(dtype=float), name="time_s")
    if cycle.flags is not None and len(cycle.flags.columns):
        flags = cycle.flags.reindex(frame.index, fill_value=False).astype(bool)
        flags.columns = [f"{FLAG_PREFIX}{c}" for c in flags.columns]
        frame = pd.concat([frame, flags], axis=1)
    return frame.reset_index()


def cycle_index(prep: PreparedCampaign) -> pd.DataFrame:
    rows = []
    for c in prep.cycles:
        rows.append({"key": c.key, "session": c.session_id, "configuration": c.configuration, "cycle": c.index,
                     "warmup": c.index == 0, "usable": c.usable, "quarantined": c.quarantined or "",
                     "excluded": c.excluded or "", "t_start_logger_s": c.t_start_logger_s,
                     "t_end_logger_s": c.t_end_logger_s, "lag_s": c.lag_s, "dispensed_fuel_kg": c.dispensed_fuel_kg,
                     "logger_fuel_kg": c.logger_fuel_kg, "measured_fuel_kg": c.measured_fuel_kg,
                     "logger_power_w": c.logger_power_w, "file": file_stem(c),
                     **{f"j2951_{k}": v for k, v in c.j2951.items()}})
    return pd.DataFrame(rows)


def file_stem(cycle: CycleData) -> str:
    return f"{cycle.session_id}_cycle{cycle.index}"


def _parquet_bytes(df: pd.DataFrame, meta: dict[str, str]) -> bytes:
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           **{f"hhvalid.{k}".encode(): v.encode() for k, v in meta.items()}})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def export_prepared(prep: PreparedCampaign, out_dir: Path) -> dict[str, Any]:
    """Write every cycle of ``prep`` to ``out_dir``; returns the summary also written as export.json."""
    out_dir = Path(out_dir)
    assert_not_under_raw(out_dir)
    campaign = Path(prep.campaign_dir).name
    files: list[str] = []
    for c in prep.cycles:
        df = cycle_table(c)
        meta = {"campaign": campaign, "session": c.session_id, "cycle": str(c.index),
                "configuration": c.configuration, "schema_version": str(SCHEMA_VERSION), "version": __version__,
                "quarantined": c.quarantined or "", "excluded": c.excluded or ""}
        stem = file_stem(c)
        atomic_write_bytes(out_dir / f"{stem}.parquet", _parquet_bytes(df, meta))
        atomic_write_text(out_dir / f"{stem}.csv", df.to_csv(index=False, float_format="%.9g"))
        files += [f"{stem}.parquet", f"{stem}.csv"]
    atomic_write_text(out_dir / "cycles.csv", cycle_index(prep).to_csv(index=False, float_format="%.9g"))
    summary = {"schema_version": SCHEMA_VERSION, "campaign": campaign, "out_dir": str(out_dir),
               "n_cycles": len(prep.cycles), "n_usable": sum(c.usable for c in prep.cycles),
               "files": ["cycles.csv", *files],
               "columns": "time_s [s] from the cycle start; canonical signals in SI (unit in the name); "
                          f"{FLAG_PREFIX}<signal>:<reason> boolean quality flags"}
    atomic_write_text(out_dir / "export.json", json.dumps(summary, indent=2))
    return summary


def export_campaign(campaign_dir: str | Path, out_dir: str | Path) -> dict[str, Any]:
    """``hhvalid export CAMPAIGN --out DIR``: ingest → align → fuel (cached), then :func:`export_prepared`."""

    out_dir = Path(out_dir)
    assert_not_under_raw(out_dir)  # refuse before any work is done
    prep = stages.stage_function("prepare")(Path(campaign_dir))
    return export_prepared(prep, out_dir)
