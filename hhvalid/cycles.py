"""Drive cycles: speed-time traces the model follows and the rig's driver is asked to follow.

Built-ins (``hhvalid/data/cycles/cycles.toml``, sources and licences in ``SOURCES.md`` beside it):

* ``wltc-3b-no-xh`` — WLTC class 3b without the extra-high phase (UN GTR No. 15), 1477 s, 15.012 km;
* ``je05`` — a **stand-in** for the Japanese JE05 cycle, built from its published statistics
  (1829 s, mean 26.94 km/h, max 88 km/h); no public trace of the official cycle exists;
* ``je05-midtown`` — the stand-in's urban part, 644–1409 s, re-based to t = 0 (765 s).

Any CSV with a header ``time_s,speed_kmh`` (lines starting with ``#`` are comments) is accepted
wherever a cycle id is: a user with the official JE05 table points to that file. Files are
validated on load (monotonic time, numbers, no NaN, 0 … 150 km/h) and a :class:`CycleError` names
the file, the row and what to do.
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from hhvalid import units
from hhvalid.errors import CycleError

MAX_SPEED_KMH = 150.0
COLUMNS = ("time_s", "speed_kmh")


@dataclass(frozen=True, eq=False)
class DriveCycle:
    """A speed trace: ``time_s`` [s] strictly increasing from 0, ``speed_m_per_s`` [m/s] ≥ 0.

    ``stand_in`` is True for a trace that only imitates an official cycle (the JE05 stand-in):
    results over it must say so. ``source`` says where the numbers come from.
    """

    id: str
    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    description: str = ""
    stand_in: bool = False
    source: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        """Distance [m] by the trapezoidal rule (the linear interpolation between samples)."""
        return float(np.trapezoid(self.speed_m_per_s, self.time_s))

    @property
    def mean_speed_m_per_s(self) -> float:
        """Mean speed over the whole duration, stops included [m/s]."""
        return self.distance_m / self.duration_s

    @property
    def max_speed_m_per_s(self) -> float:
        return float(np.max(self.speed_m_per_s))

    def stats(self) -> dict[str, Any]:
        """JSON-able summary (SI)."""
        return {"id": self.id, "duration_s": self.duration_s, "distance_m": self.distance_m,
                "mean_speed_m_per_s": self.mean_speed_m_per_s,
                "max_speed_m_per_s": self.max_speed_m_per_s, "stand_in": self.stand_in,
                "description": self.description, "source": self.source}


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def make_cycle(id: str, time_s: np.ndarray, speed_m_per_s: np.ndarray, *, description: str = "",
               stand_in: bool = False, source: str = "") -> DriveCycle:
    """A validated :class:`DriveCycle` from arrays in SI (time re-based to start at 0)."""
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_m_per_s, dtype=float)
    where = f"cycle {id!r}"
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise CycleError("time and speed must be 1-D arrays of the same length (≥ 2 samples)", file=where)
    _check_values(t, v / units.KMH, where, first_row=0)
    return DriveCycle(id, _frozen(t - t[0]), _frozen(v), description, stand_in, source)


def _check_values(t: np.ndarray, v_kmh: np.ndarray, where: str, first_row: int,
                  lines: list[int] | None = None) -> None:
    def at(i: int) -> str:
        return f"row {first_row + i}" + (f" (line {lines[i]})" if lines else "")

    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise CycleError(f"{at(bad[0])}: time is not a finite number", file=where, field="time_s",
                         hint="remove empty or NaN rows")
    bad = np.flatnonzero(~np.isfinite(v_kmh))
    if bad.size:
        raise CycleError(f"{at(bad[0])}: speed is not a finite number", file=where, field="speed_kmh",
                         hint="fill or remove the NaN row")
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise CycleError(f"{at(i)}: time {t[i]:g} s does not increase (previous {t[i - 1]:g} s)",
                         file=where, field="time_s", hint="sort the rows by time and drop duplicates")
    bad = np.flatnonzero((v_kmh < 0.0) | (v_kmh > MAX_SPEED_KMH))
    if bad.size:
        i = int(bad[0])
        raise CycleError(f"{at(i)}: speed {v_kmh[i]:g} km/h outside 0 … {MAX_SPEED_KMH:g} km/h",
                         file=where, field="speed_kmh",
                         hint="the column must be km/h (convert m/s × 3.6); negative speeds are not allowed")


def read_cycle_csv(path: str | Path, *, id: str | None = None, description: str = "",
                   stand_in: bool = False, source: str = "") -> DriveCycle:
    """Read and validate a ``time_s,speed_kmh`` CSV (``#`` comment lines allowed)."""
    path = Path(path)
    if not path.is_file():
        raise CycleError("cycle file not found", file=path,
                         hint=f"give a built-in id ({', '.join(builtin_cycle_ids())}) or a CSV path")
    rows: list[tuple[int, list[str]]] = []
    with path.open(newline="", encoding="utf-8-sig") as f:
        for lineno, row in enumerate(csv.reader(f), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            rows.append((lineno, [c.strip() for c in row]))
    if not rows:
        raise CycleError("empty file", file=path, hint="expected a header 'time_s,speed_kmh' and rows")
    header = [h.lower() for h in rows[0][1]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise CycleError(f"missing column(s) {', '.join(missing)}; found {', '.join(rows[0][1])}",
                         file=path, field=missing[0], hint="the header must be 'time_s,speed_kmh'")
    it, iv = header.index("time_s"), header.index("speed_kmh")
    body = rows[1:]
    if len(body) < 2:
        raise CycleError("fewer than 2 data rows", file=path, hint="a cycle needs at least two samples")
    t = np.empty(len(body))
    v = np.empty(len(body))
    for k, (lineno, cells) in enumerate(body):
        for col, j, out in (("time_s", it, t), ("speed_kmh", iv, v)):
            cell = cells[j] if j < len(cells) else ""
            try:
                out[k] = float(cell) if cell != "" else math.nan
            except ValueError:
                raise CycleError(f"row {k + 1} (line {lineno}): {col} {cell!r} is not a number",
                                 file=path, field=col, hint="use '.' as decimal point, no units in cells") from None
    _check_values(t, v, str(path), first_row=1, lines=[ln for ln, _ in body])
    speed = units.to_si(v, "km/h", units.SPEED, where=f"{path}:speed_kmh")
    return DriveCycle(id or path.stem, _frozen(t - t[0]), _frozen(speed), description, stand_in,
                      source or str(path))


def _registry() -> dict[str, dict[str, Any]]:
    text = (resources.files("hhvalid") / "data" / "cycles" / "cycles.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def builtin_cycle_ids() -> list[str]:
    """Ids of the built-in cycles (``wltc-3b-no-xh``, ``je05``, ``je05-midtown``)."""
    return sorted(_registry())


def _load_builtin(cid: str, reg: dict[str, dict[str, Any]]) -> DriveCycle:
    entry = reg[cid]
    meta = {"description": entry.get("description", ""), "stand_in": bool(entry.get("stand_in", False)),
            "source": entry.get("source", "")}
    if "parent" in entry:
        t0, t1 = (float(x) for x in entry["window_s"])
        return replace(window(_load_builtin(entry["parent"], reg), t0, t1), id=cid, **meta)
    path = resources.files("hhvalid") / "data" / "cycles" / entry["file"]
    return read_cycle_csv(Path(str(path)), id=cid, **meta)


def load_cycle(id_or_csv: str | Path) -> DriveCycle:
    """A built-in cycle by id, or any ``time_s,speed_kmh`` CSV file (validated)."""
    s = str(id_or_csv)
    reg = _registry()
    if s in reg:
        return _load_builtin(s, reg)
    if s.lower().endswith(".csv") or Path(s).is_file():
        return read_cycle_csv(s)
    raise CycleError(f"unknown cycle {s!r}", field="cycle",
                     hint=f"built-in: {', '.join(sorted(reg))}; or a CSV file with 'time_s,speed_kmh'")


def window(cycle: DriveCycle, t0_s: float, t1_s: float) -> DriveCycle:
    """The part ``t0_s`` … ``t1_s`` of ``cycle``, re-based to t = 0 (ends interpolated if off-sample)."""
    t, v = cycle.time_s, cycle.speed_m_per_s
    if not (t[0] <= t0_s < t1_s <= t[-1]):
        raise CycleError(f"window {t0_s:g} … {t1_s:g} s outside the cycle's 0 … {t[-1]:g} s or empty",
                         file=f"cycle {cycle.id!r}", hint="choose 0 ≤ t0 < t1 ≤ duration")
    inside = (t > t0_s) & (t < t1_s)
    tw = np.concatenate([[t0_s], t[inside], [t1_s]])
    vw = np.interp(tw, t, v)
    return DriveCycle(f"{cycle.id}[{t0_s:g}:{t1_s:g}]", _frozen(tw - t0_s), _frozen(vw),
                      cycle.description, cycle.stand_in, cycle.source)


def resample(cycle: DriveCycle, step_s: float) -> DriveCycle:
    """The cycle on a uniform raster of ``step_s`` [s] (linear interpolation; the end kept)."""
    if not step_s > 0:
        raise CycleError(f"step {step_s!r} s must be > 0", file=f"cycle {cycle.id!r}")
    n = int(math.floor(cycle.duration_s / step_s + 1e-9))
    t = np.arange(n + 1) * step_s
    if cycle.duration_s - t[-1] > 1e-9:
        t = np.append(t, cycle.duration_s)
    return replace(cycle, time_s=_frozen(t), speed_m_per_s=_frozen(np.interp(t, cycle.time_s,
                                                                              cycle.speed_m_per_s)))
