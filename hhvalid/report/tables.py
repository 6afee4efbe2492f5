"""Designed tables: each declares its columns (label with unit, accessor, scale, format).

A stage's result is SI and machine-keyed (``hp_pressure_rmse_pa``); a reader wants "pressure RMS error
[bar]" with as many digits as the uncertainty allows. :class:`Column` says how one column is read from a
record, scaled to its engineering unit and formatted; :func:`designed_table` turns records into a
:class:`~hhvalid.report.render.TableBlock` whose HTML cells are formatted text and whose CSV keeps the
scaled numbers at full precision. Rounding follows the GUM convention: the uncertainty to two significant
digits, the value to the same decimal place.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeGuard

from hhvalid.report.names import humanize
from hhvalid.report.render import TableBlock

Getter = Callable[[Mapping[str, Any]], Any]
Kind = Literal["number", "interval", "text", "count", "yes/no"]


def finite(x: Any) -> TypeGuard[float]:
    """A real, finite number (not a bool, not None, not NaN)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(float(x))


def as_mapping(x: Any) -> Mapping[str, Any]:
    """``x`` when it is a mapping, else an empty one (a result shaped otherwise reads as 'absent')."""
    return x if isinstance(x, Mapping) else {}


def decimals_for(u: float, sig: int = 2) -> int:
    """Decimal places that show ``u`` to ``sig`` significant digits (never negative)."""
    if not finite(u) or u <= 0.0:
        return -1
    return max(0, sig - 1 - math.floor(math.log10(abs(u))))


def fmt_num(x: Any, u: Any = None, sig: int = 3) -> str:
    """``x`` rounded to the decimal place of its uncertainty ``u``, else to ``sig`` significant digits."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if not finite(x):
        return "–" if not isinstance(x, str) else x
    x = float(x)
    d = decimals_for(float(u)) if finite(u) else -1
    if d < 0:
        if x == 0.0:
            return "0"
        mag = math.floor(math.log10(abs(x)))
        d = max(0, sig - 1 - mag)
        if mag >= 6 or mag <= -5:  # outside engineering ranges a unit change, not digits, is the fix
            return f"{x:.{sig - 1}e}"
    d = min(d, 8)
    return f"{x:.{d}f}"


def three_sig_u(*values: Any) -> float | None:
    """The uncertainty whose two-digit rounding shows the largest of ``values`` to three significant digits."""
    big = max((abs(float(v)) for v in values if finite(v)), default=0.0)
    return 10.0 ** (math.floor(math.log10(big)) - 1) if big > 0 else None


def fmt_interval(lo: Any, hi: Any, sig: int = 3) -> str:
    if not (finite(lo) and finite(hi)):
        return "–"
    width = abs(float(hi) - float(lo))
    if width <= 0:
        return f"{fmt_num(lo, None, sig)} to {fmt_num(hi, None, sig)}"
    # a 95 % interval spans ~4 standard uncertainties; its ends are known to one digit of that
    d = decimals_for(width / 4.0, sig=1)
    return f"{float(lo):.{d}f} to {float(hi):.{d}f}"


def fmt_pm(x: Any, u: Any, sig: int = 3) -> str:
    """``x ± u`` with the digits set by ``u``."""
    if not finite(x):
        return "–"
    if not finite(u):
        return fmt_num(x, None, sig)
    return f"{fmt_num(x, u)} ± {fmt_num(u, u)}"


@dataclass(frozen=True)
class Column:
    """One column: ``label`` and ``unit`` for the header, ``get`` reads the SI value from a record,
    ``scale`` multiplies it into ``unit``, ``u`` reads its (SI) standard uncertainty to set the digits."""

    label: str
    unit: str = ""
    get: Getter | None = None
    scale: float = 1.0
    kind: Kind = "number"
    u: Getter | None = None
    sig: int = 3
    verbatim: bool = False  # text shown as it is (paths, hashes); other text has machine keys put in words

    @property
    def header(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label

    def value(self, rec: Mapping[str, Any]) -> Any:
        v = self.get(rec) if self.get is not None else rec.get(self.label)
        if self.kind == "interval":
            if isinstance(v, list | tuple) and len(v) == 2 and all(finite(x) for x in v):
                return (float(v[0]) * self.scale, float(v[1]) * self.scale)
            return None
        if finite(v) and self.kind == "number":
            return float(v) * self.scale
        return v

    def cell(self, rec: Mapping[str, Any]) -> str:
        v = self.value(rec)
        if self.kind == "interval":
            return "–" if v is None else fmt_interval(v[0], v[1], self.sig)
        if self.kind == "count":
            return "–" if v is None else str(int(v)) if finite(v) else str(v)
        if self.kind == "yes/no":
            return "–" if v is None else ("yes" if v else "no")
        if self.kind == "text":
            return "–" if v is None or v == "" else str(v) if self.verbatim else humanize(str(v))
        u = self.u(rec) if self.u is not None else None
        return fmt_num(v, float(u) * abs(self.scale) if finite(u) else None, self.sig)

    def csv_value(self, rec: Mapping[str, Any]) -> Any:
        v = self.value(rec)
        if self.kind == "interval":
            return None if v is None else f"{v[0]:.6g} to {v[1]:.6g}"
        return v


def key(*path: str | int) -> Getter:
    """Accessor of a nested key; None where any step is missing."""
    def get(rec: Mapping[str, Any]) -> Any:
        cur: Any = rec
        for p in path:
            if isinstance(cur, Mapping):
                cur = cur.get(p)  # type: ignore[call-overload]
            elif isinstance(cur, list | tuple) and isinstance(p, int) and -len(cur) <= p < len(cur):
                cur = cur[p]
            else:
                return None
        return cur
    return get


def pct_of(value_path: Getter, pct_path: Getter) -> Getter:
    """An uncertainty given in percent of a value, as an absolute uncertainty of that value."""
    def get(rec: Mapping[str, Any]) -> Any:
        v, p = value_path(rec), pct_path(rec)
        return abs(float(v)) * float(p) / 100.0 if finite(v) and finite(p) else None
    return get


def designed_table(id: str, title: str, columns: Sequence[Column], records: Sequence[Mapping[str, Any]],
                   note: str = "", fold: bool = False) -> TableBlock:
    """A table of ``records`` through ``columns``: formatted cells in HTML, scaled values in the CSV."""
    cells = tuple(tuple(c.cell(r) for c in columns) for r in records)
    numeric = tuple(c.kind in ("number", "interval", "count") for c in columns)
    return TableBlock(id, title, tuple(c.header for c in columns),
                      tuple(tuple(c.csv_value(r) for c in columns) for r in records), note,
                      display=cells, numeric=numeric, fold=fold)


def quantity_table(id: str, title: str, rows: Sequence[tuple[str, str, Any, Any]], note: str = "",
                   value_header: str = "value") -> TableBlock:
    """A two-column table of named quantities: (name, unit, value in that unit, its uncertainty or None)."""
    records = [{"name": f"{n} [{u}]" if u else n, "value": v, "u": uu} for n, u, v, uu in rows]
    cols = (Column("quantity", kind="text", get=key("name")),
            Column(value_header, get=key("value"), u=key("u")))
    t = designed_table(id, title, cols, records, note)
    # text values (a method, a name) stay text, counts stay whole; the row's name carries the unit
    disp = tuple((r["name"], r["value"] if isinstance(r["value"], str) else
                  str(r["value"]) if isinstance(r["value"], int) and not isinstance(r["value"], bool) else c[1])
                 for r, c in zip(records, t.display or (), strict=True))
    return TableBlock(t.id, t.title, t.columns, t.rows, t.note, display=disp, numeric=(False, True),
                      row_units=True)
