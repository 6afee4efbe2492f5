"""The fuel sheet: fuel dispensed per cycle, from weighing (g) or a burette (ml).

CSV columns (header row, ``#`` lines are comments)::

    session,cycle,start_s,end_s,dispensed_g          # start/end in logger time [s since file start]
    session,cycle,start_time,end_time,dispensed_ml   # or ISO clock times; volume in ml

``cycle`` 0 is the warm-up. The unit is part of the column name (``dispensed_g`` or ``dispensed_ml``).
Volumes are converted with the manifest's fuel density, corrected to the fuel temperature
(``fuel_temp_c`` or ``fuel_temp_k`` column) where the manifest gives a temperature coefficient.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from hhvalid import units as u
from hhvalid.errors import FuelSheetError
from hhvalid.manifest import Manifest


@dataclass(frozen=True)
class FuelEntry:
    session: str
    cycle: int
    start_s: float          # logger time [s]
    end_s: float
    dispensed_kg: float


@dataclass(frozen=True)
class FuelSheet:
    entries: dict[tuple[str, int], FuelEntry]
    problems: tuple[tuple[str, str], ...]   # (session or cycle key, reason) — rows that cannot be used
    unit: str

    def times(self, session: str) -> dict[int, tuple[float, float]]:
        return {k[1]: (e.start_s, e.end_s) for k, e in self.entries.items() if k[0] == session}


def _density(manifest: Manifest, temp_k: float | None) -> float:
    f = manifest.fuel
    if temp_k is None or f.density_temp_coeff_kg_per_m3_per_k is None:
        return f.density_kg_per_m3
    return f.density_kg_per_m3 + f.density_temp_coeff_kg_per_m3_per_k * (temp_k - f.reference_temp_k)


def _clock_to_logger(text: str, start_utc: str | None, path: Path, field: str) -> float:
    if start_utc is None:
        raise FuelSheetError("clock times need the logger file's start time, which the file does not carry",
                             file=path, field=field, hint="give start_s/end_s in logger time instead")
    try:
        t = datetime.fromisoformat(text.strip())
        t0 = datetime.fromisoformat(start_utc)
    except ValueError:
        raise FuelSheetError(f"{text!r} is not an ISO clock time", file=path, field=field,
                             hint="write e.g. 2026-03-12T09:41:05+00:00") from None
    if t.tzinfo is None:
        t = t.replace(tzinfo=t0.tzinfo)
    return (t - t0).total_seconds()


def _float(row: dict[str, str], col: str, path: Path, line: int) -> float:
    try:
        x = float(row[col])
    except (TypeError, ValueError):
        raise FuelSheetError(f"line {line}: {col} {row.get(col)!r} is not a number", file=path, field=col) from None
    if not math.isfinite(x):   # float() accepts "nan" and "inf": a blank weighing written as NaN is no number
        raise FuelSheetError(f"line {line}: {col} {row.get(col)!r} is not a finite number", file=path, field=col)
    return x


def _cycle_of(row: dict[str, str], path: Path, line: int) -> int:
    x = _float(row, "cycle", path, line)
    if x != int(x) or x < 0:
        raise FuelSheetError(f"line {line}: cycle {row.get('cycle')!r} is not a cycle number (0, 1, 2, ...)",
                             file=path, field="cycle")
    return int(x)


def _fuel_temp_k(row: dict[str, str], path: Path, line: int) -> float | None:
    if row.get("fuel_temp_k"):
        return _float(row, "fuel_temp_k", path, line)
    if row.get("fuel_temp_c"):
        return float(u.to_si(_float(row, "fuel_temp_c", path, line), "degC", u.TEMPERATURE))
    return None


def read_fuel_sheet(path: Path, manifest: Manifest, starts_utc: dict[str, str | None] | None = None,
                    *, strict: bool = False) -> FuelSheet:
    """Read and check the fuel sheet. Unusable rows go to ``problems`` (or raise when ``strict``)."""
    if not path.is_file():
        raise FuelSheetError("fuel sheet not found", file=path, field="fuel_sheet")
    text = path.read_text(encoding="utf-8-sig")
    rows = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise FuelSheetError("the fuel sheet is empty", file=path, field="fuel_sheet")
    reader = csv.DictReader(rows)
    cols = [c.strip() for c in (reader.fieldnames or [])]
    reader.fieldnames = cols
    disp = [c for c in cols if c.startswith("dispensed")]
    if len(disp) != 1 or disp[0] not in ("dispensed_g", "dispensed_ml"):
        raise FuelSheetError(f"dispensed column {', '.join(disp) or 'missing'}: the unit must be g or ml",
                             file=path, field=disp[0] if disp else "dispensed_g",
                             hint="name the column dispensed_g (weighed) or dispensed_ml (burette)")
    dcol = disp[0]
    clock = "start_time" in cols
    need = ["session", "cycle"] + (["start_time", "end_time"] if clock else ["start_s", "end_s"])
    for c in need:
        if c not in cols:
            raise FuelSheetError(f"column {c!r} missing", file=path, field=c,
                                 hint="columns: session,cycle,start_s,end_s,dispensed_g (or _ml)")
    known = {s.id: s for s in manifest.sessions}
    entries: dict[tuple[str, int], FuelEntry] = {}
    problems: list[tuple[str, str]] = []

    def problem(what: str, reason: str, field: str) -> None:
        if strict:
            raise FuelSheetError(reason, file=path, field=field)
        problems.append((what, reason))

    # a bad cell quarantines its row (its cycle) with the line and the reason; the rest of the sheet is used
    for line, row in enumerate(reader, start=2):
        sid = (row.get("session") or "").strip()
        if sid not in known:
            problem(sid, f"line {line}: unknown session {sid!r} (manifest has {', '.join(known)})", "session")
            continue
        try:
            cyc = _cycle_of(row, path, line)
        except FuelSheetError as exc:
            problem(f"{sid} line {line}", exc.message, "cycle")
            continue
        try:
            if clock:
                start = _clock_to_logger(row["start_time"], (starts_utc or {}).get(sid), path, "start_time")
                end = _clock_to_logger(row["end_time"], (starts_utc or {}).get(sid), path, "end_time")
            else:
                start, end = _float(row, "start_s", path, line), _float(row, "end_s", path, line)
            amount = _float(row, dcol, path, line)
            temp = _fuel_temp_k(row, path, line) if dcol == "dispensed_ml" else None
        except FuelSheetError as exc:
            reason = exc.message if exc.message.startswith("line ") else f"line {line}: {exc.message}"
            problem(f"{sid}#{cyc}", reason, exc.field or dcol)
            continue
        if amount <= 0 or end <= start:
            problem(f"{sid}#{cyc}", f"line {line}: {'dispensed amount ' + repr(amount) + ' is not positive' if amount <= 0 else 'end before start'}",
                    dcol if amount <= 0 else "end_s")
            continue
        if dcol == "dispensed_g":
            kg = float(u.to_si(amount, "g", u.MASS))
        else:
            kg = float(u.to_si(amount, "ml", u.VOLUME)) * _density(manifest, temp)
        if (sid, cyc) in entries:
            problem(f"{sid}#{cyc}", f"line {line}: cycle {cyc} of {sid} appears twice", "cycle")
            continue
        entries[(sid, cyc)] = FuelEntry(sid, cyc, start, end, kg)
    for s in manifest.sessions:
        for k in range(0 if s.warmup else 1, s.cycles + 1):
            if (s.id, k) not in entries and not any(w == f"{s.id}#{k}" for w, _ in problems):
                problem(f"{s.id}#{k}", f"no fuel-sheet row for cycle {k} of session {s.id}", "cycle")
    return FuelSheet(entries, tuple(problems), dcol.split("_")[1])
