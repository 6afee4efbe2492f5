"""The model's commands as plain functions returning JSON-able dicts (the CLI calls these).

* :func:`simulate_command` — ``hhvalid simulate``: one charge-sustaining predictive run;
* :func:`paper_command` — ``hhvalid paper``: :func:`hhvalid.model.paper.paper_table`;
* :func:`sweep_command` — ``hhvalid sweep``: Figure 7 as a table (and ``sweep.csv``;
  the figure is drawn by :mod:`hhvalid.report.sweep_page`).

Results are in the units users read (km/l, l, km, MJ), each key naming its unit.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hhvalid import units
from hhvalid.errors import HhvalidError
from hhvalid.jsonutil import jsonable
from hhvalid.model import simulate_charge_sustaining
from hhvalid.model.paper import paper_table
from hhvalid.model.simulate import TraceMiss
from hhvalid.model.sweep import STEP_S, run_sweep, sim_inputs, variant_vehicle
from hhvalid.paths import assert_not_under_raw, atomic_write_bytes, atomic_write_text

SCHEMA_VERSION = 1


def _checked_out_path(path: Path, suffixes: tuple[str, ...], field: str) -> Path:
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise HhvalidError(f"unsupported file type {path.suffix or '(none)'!r}", file=path, field=field,
                           hint=f"use one of {', '.join(suffixes)}")
    try:
        assert_not_under_raw(path)
    except PermissionError:
        raise HhvalidError("refusing to write under raw_logs/", file=path, field=field,
                           hint="write results elsewhere, e.g. reports/") from None
    return path


def write_series(series: pd.DataFrame, path: Path) -> Path:
    """Write a model time series as Parquet or CSV (by suffix), atomically."""
    path = _checked_out_path(path, (".parquet", ".csv"), "out")
    frame = series.reset_index() if series.index.name else series
    if path.suffix.lower() == ".csv":
        atomic_write_text(path, frame.to_csv(index=False))
    else:
        atomic_write_bytes(path, frame.to_parquet(index=False))
    return path


def _trace_miss(tm: TraceMiss) -> dict[str, Any]:
    return {"n_samples": tm.n_samples, "duration_s": tm.duration_s, "max_shortfall_n": tm.max_shortfall_n,
            "times_s": list(tm.times_s)}


def simulate_command(cycle: str, vehicle: str, variant: str, stop_start: bool = False,
                     out: Path | None = None, step_s: float = STEP_S) -> dict[str, Any]:
    """One predictive run (charge-sustaining for hybrids) of ``variant`` over ``cycle``.

    Returns fuel economy [km/l], fuel [l], distance [km], accumulator energy delivered and
    absorbed [MJ], the trace misses (where the powertrain could not deliver the demand) and how
    charge sustenance was reached. ``out`` (``.parquet`` or ``.csv``) receives the time series.
    """

    cyc, t, v = sim_inputs(cycle, step_s)
    veh = variant_vehicle(vehicle, variant, stop_start)
    if out is not None:
        out = _checked_out_path(Path(out), (".parquet", ".csv"), "out")
    res = simulate_charge_sustaining(veh, t, v, with_series=out is not None)
    s = res.summary
    result = {
        "schema_version": SCHEMA_VERSION,
        "cycle": {"id": cyc.id, "stand_in": cyc.stand_in, "description": cyc.description,
                  "duration_s": cyc.duration_s},
        "vehicle": veh.vehicle.id, "variant": variant, "stop_start": stop_start, "step_s": step_s,
        "km_per_l": float(s.km_per_l),
        "fuel_l": float(s.fuel_l),
        "fuel_kg": float(s.fuel_kg),
        "distance_km": float(units.from_si(s.distance_m, "km", units.LENGTH)),
        "acc_delivered_mj": float(units.from_si(s.acc_delivered_j, "mj", units.ENERGY)),
        "acc_absorbed_mj": float(units.from_si(s.acc_absorbed_j, "mj", units.ENERGY)),
        "n_downshifts": s.n_downshifts,
        "trace_miss": _trace_miss(s.trace_miss),
        "charge_sustaining": jsonable(s.charge_sustaining.to_json() if s.charge_sustaining else {}),
        "out": None,
    }
    if out is not None and res.series is not None:
        result["out"] = str(write_series(res.series, out))
    return result


def paper_command(progress: Callable[[str], None] | None = None, explain: bool = False,
                  cycle: str | Path | None = None) -> dict[str, Any]:
    """The paper's modelled numbers beside the model's (see :mod:`hhvalid.model.paper`); ``explain`` adds
    the decomposition of every predictive row; ``cycle`` (a JE05 CSV) replaces the JE05 stand-in."""
    return jsonable(paper_table(progress=progress, explain=explain, je05=None if cycle is None else str(cycle)))


def _best_by_displacement(ok: pd.DataFrame) -> list[dict[str, float]]:
    """Figure 7's reading: the best configuration of each displacement, in displacement order."""
    out = []
    for cc, g in ok.groupby("displacement_cc", sort=True):
        b = g.loc[g["fuel_saving_pct"].idxmax()]
        out.append({"displacement_cc": float(cc), "precharge_bar": float(b["precharge_bar"]),
                    "volume_l": float(b["volume_l"]), "fuel_saving_pct": float(b["fuel_saving_pct"]),
                    "economy_gain_pct": float(b["economy_gain_pct"])})
    return out


def sweep_command(cycle: str, precharge: str, volume: str, displacement: str, scheduler: str | None = None,
                  out_dir: Path | None = None, vehicle: str = "paper-truck",
                  variant: str = "hybrid-initial") -> dict[str, Any]:
    """Figure 7: fuel saving vs pre-charge, volume and displacement (charge-sustaining).

    ``precharge``, ``volume``, ``displacement`` use the range grammar (``150:300:10`` includes both
    ends; ``60,80,96`` is a list). With ``out_dir``, ``sweep.csv`` is written there.
    """
    df = run_sweep(cycle, precharge, volume, displacement, vehicle=vehicle, variant=variant,
                   scheduler=scheduler)
    ok = df[df["error"].eq("")]
    best = ok.loc[ok["fuel_saving_pct"].idxmax()] if len(ok) else None
    result: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "cycle": df.attrs["cycle"], "stand_in": df.attrs["stand_in"], "vehicle": df.attrs["vehicle"],
        "variant": variant, "n_configurations": int(len(df)), "n_failed": int(len(df) - len(ok)),
        "baseline_km_per_l": float(df.attrs["baseline_km_per_l"]),
        "best": None if best is None else {k: float(best[k]) for k in
                                           ("precharge_bar", "volume_l", "displacement_cc",
                                            "fuel_saving_pct", "economy_gain_pct", "km_per_l")},
        "best_by_displacement": _best_by_displacement(ok),
        "rows": jsonable(df.replace({np.nan: None}).to_dict(orient="records")),
        "files": {},
    }
    if out_dir is not None:
        out_dir = Path(out_dir)
        csv_path = _checked_out_path(out_dir / "sweep.csv", (".csv",), "out_dir")
        atomic_write_text(csv_path, df.to_csv(index=False))
        result["files"] = {"csv": str(csv_path)}
    return result
