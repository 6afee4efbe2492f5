"""Sections, blocks and pages: what the report says, rendered with jinja2 (autoescaped) + plotly offline.

A page is a list of :class:`Section`; a section holds blocks (:class:`Text`, :class:`KeyValues`,
:class:`TableBlock`, :class:`FigureBlock`) or, when its stage is unavailable or failed, only the
one-line reason. Every file is written atomically; plotly.js is written once at the reports root.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import jinja2
import plotly.graph_objects as go
from markupsafe import Markup, escape
from plotly.offline import get_plotlyjs

from hhvalid.paths import assert_not_under_raw, atomic_write_bytes, atomic_write_text

PLOTLY_JS = "plotly.min.js"
SectionStatus = Literal["ok", "unavailable", "failed", "skipped", "empty"]


@dataclass(frozen=True)
class Text:
    text: str
    kind: Literal["p", "note", "warning"] = "p"


@dataclass(frozen=True)
class KeyValues:
    items: tuple[tuple[str, Any], ...]
    title: str = ""


@dataclass(frozen=True)
class TableBlock:
    """A table shown in HTML and written as ``tables/<id>.csv`` beside the page."""

    id: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    note: str = ""
    #: formatted cells for the page (designed tables); None: ``rows`` formatted generically
    display: tuple[tuple[str, ...], ...] | None = None
    numeric: tuple[bool, ...] = ()  # right-aligned columns of a designed table
    fold: bool = False  # shown folded under its figure (``<details>``); long tables fold anyway
    row_units: bool = False  # a quantity table: the unit is in each row's name, not the header


#: a formatted cell that shows a number (right-aligned): "7.502", "-0.07 ± 0.87", "591 to 605", "1.5e-05"
NUMERIC_TEXT = re.compile(r"^[-+]?\d+(\.\d+)?(e[-+]?\d+)?(\s*(to|±|→)\s*[-+]?\d+(\.\d+)?(e[-+]?\d+)?)?$")

#: tables longer than this fold under a <details> summary, so the figure above stays in view
FOLD_ROWS = 12


@dataclass(frozen=True)
class FigureBlock:
    id: str
    figure: go.Figure
    caption: str = ""


@dataclass(frozen=True)
class Card:
    """One finding: its title, the story in sentences, its numbers and its evidence plot."""

    title: str
    sentences: tuple[str, ...]
    facts: TableBlock | None = None
    figure: FigureBlock | None = None


@dataclass(frozen=True)
class Cards:
    cards: tuple[Card, ...]


@dataclass(frozen=True)
class Bullets:
    title: str
    items: tuple[str, ...]


Block = Text | KeyValues | TableBlock | FigureBlock | Cards | Bullets


@dataclass(frozen=True)
class Section:
    id: str
    title: str
    status: SectionStatus = "ok"
    reason: str | None = None
    blocks: tuple[Block, ...] = ()
    verdict: str = ""  # the section's one-line conclusion, shown first

    @staticmethod
    def not_available(id: str, title: str, status: SectionStatus, reason: str | None) -> Section:
        return Section(id, title, status=status, reason=reason or "no reason given")


@dataclass(frozen=True)
class Page:
    title: str
    subtitle: str
    sections: tuple[Section, ...]
    links: tuple[tuple[str, str], ...] = ()   # (label, href) shown in the header
    footer: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def table(id: str, title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]], note: str = ""
          ) -> TableBlock:
    return TableBlock(id, title, tuple(columns), tuple(tuple(r) for r in rows), note)


# -- formatting -------------------------------------------------------------------------------------
def fmt(value: Any, digits: int = 4) -> str:
    """Numbers to ``digits`` significant figures; NaN/None as an en dash; the rest as text."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        return f"{value:.{digits}g}"
    if isinstance(value, list | tuple) and all(isinstance(v, int | float | None) for v in value):
        shown = ", ".join(fmt(v, digits) for v in value[:8])
        return f"[{shown}{', …' if len(value) > 8 else ''}]"
    return str(value)


#: ASME V&V 20's symbols, shown with their subscripts (u_val reads as u with subscript val)
SYMBOLS = ("u_val", "u_D", "u_input", "u_num")
_SYMBOL = re.compile(r"\bu_(val|D|input|num)\b")


def symbols(text: Any) -> Markup:
    """``text`` escaped, with the V&V 20 uncertainty symbols given their subscripts."""
    return Markup(_SYMBOL.sub(lambda m: f"u<sub>{m.group(1)}</sub>", str(escape(str(text)))))


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _env() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("hhvalid.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True, lstrip_blocks=True,
    )
    env.filters["fmt"] = fmt
    env.filters["sym"] = symbols
    env.tests["num"] = is_number
    env.tests["text_block"] = lambda b: isinstance(b, Text)
    env.tests["kv_block"] = lambda b: isinstance(b, KeyValues)
    env.tests["table_block"] = lambda b: isinstance(b, TableBlock)
    env.tests["figure_block"] = lambda b: isinstance(b, FigureBlock)
    env.tests["cards_block"] = lambda b: isinstance(b, Cards)
    env.tests["bullets_block"] = lambda b: isinstance(b, Bullets)
    env.globals["FOLD_ROWS"] = FOLD_ROWS
    env.tests["numeric_text"] = lambda s: bool(NUMERIC_TEXT.match(str(s)))
    return env


_ENV: jinja2.Environment | None = None


def env() -> jinja2.Environment:
    global _ENV
    if _ENV is None:
        _ENV = _env()
    return _ENV


# -- writing ----------------------------------------------------------------------------------------
def write_plotly_js(reports_root: Path) -> Path:
    """plotly.js once at the reports root (no CDN: reports open offline); rewritten only if it changed."""
    path = reports_root / PLOTLY_JS
    js = get_plotlyjs().encode("utf-8")
    if path.is_file() and path.stat().st_size == len(js) and path.read_bytes() == js:
        return path
    atomic_write_bytes(path, js)
    return path


def figure_div(block: FigureBlock) -> Markup:
    """The figure as a div plus its newPlot script (plotly.js comes from the shared file)."""
    html = block.figure.to_html(full_html=False, include_plotlyjs=False, div_id=f"fig-{block.id}",
                                config={"responsive": True, "displaylogo": False})
    return Markup(html)  # plotly's own output: JSON-escaped by plotly, not user text


def table_csv(block: TableBlock) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(block.columns)
    for row in block.rows:
        w.writerow(["" if v is None else (v if not isinstance(v, float) or math.isfinite(v) else "")
                    for v in row])
    return buf.getvalue()


def render_page(page: Page, plotly_src: str, csv_prefix: str, template: str = "page.html.j2") -> str:
    return env().get_template(template).render(page=page, plotly_src=plotly_src, figure_div=figure_div,
                                               csv_prefix=csv_prefix)


def _page_blocks(page: Page) -> Iterator[Any]:
    """Every block of the page in reading order, a card's facts table and figure included."""
    for section in page.sections:
        for block in section.blocks:
            if isinstance(block, Cards):
                for c in block.cards:
                    yield from (b for b in (c.facts, c.figure) if b is not None)
            else:
                yield block


def page_tables(page: Page) -> list[TableBlock]:
    return [b for b in _page_blocks(page) if isinstance(b, TableBlock)]


def page_figures(page: Page) -> list[FigureBlock]:
    return [b for b in _page_blocks(page) if isinstance(b, FigureBlock)]


def write_page(page: Page, path: Path, reports_root: Path) -> list[Path]:
    """Render ``page`` to ``path`` and its tables to ``tables/*.csv``; returns every file written."""
    assert_not_under_raw(path)
    written: list[Path] = []
    prefix = path.stem
    for block in page_tables(page):
        p = path.parent / "tables" / f"{prefix}--{block.id}.csv"
        atomic_write_text(p, table_csv(block))
        written.append(p)
    rel = Path(*([".."] * len(path.parent.relative_to(reports_root).parts))) / PLOTLY_JS
    atomic_write_text(path, render_page(page, rel.as_posix(), prefix))
    written.append(path)
    return written


def flatten_record(d: dict[str, Any], prefix: str = "", depth: int = 2) -> dict[str, Any]:
    """Nested dict → one level of dotted keys (lists of scalars kept; deeper structure summarised)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and depth > 0:
            out.update(flatten_record(v, f"{key}.", depth - 1))
        elif isinstance(v, list | tuple) and not all(isinstance(x, int | float | str | bool | None) for x in v):
            out[key] = f"[{len(v)} items]"
        elif isinstance(v, list | tuple) and len(v) > 6:
            out[key] = f"[{len(v)} values]"
        else:
            out[key] = v
    return out


def records_table(id: str, title: str, records: Sequence[dict[str, Any]], note: str = "",
                  first: Sequence[str] = ()) -> TableBlock:
    """A table from a stage's list of dicts; columns are the union of keys, ``first`` ones leading."""
    flat = [flatten_record(r) for r in records]
    cols: list[str] = [c for c in first if any(c in r for r in flat)]
    for r in flat:
        cols.extend(c for c in r if c not in cols)
    return table(id, title, cols, [[r.get(c) for c in cols] for r in flat], note)


def scalars(d: dict[str, Any], skip: Sequence[str] = ()) -> tuple[tuple[str, Any], ...]:
    """The scalar (and flattened) entries of a result dict, for a key/value block."""
    flat = flatten_record({k: v for k, v in d.items() if k not in skip})
    return tuple((k, v) for k, v in flat.items() if not (isinstance(v, str) and v.startswith("[") and "items]" in v))
