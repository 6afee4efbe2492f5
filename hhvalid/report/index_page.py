"""``reports/index.html``: every campaign, with a comparison across them (fuel economy, improvement,
model error over time)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from hhvalid import __version__
from hhvalid.report import figures
from hhvalid.report.render import Block, FigureBlock, Page, Section, table, write_page, write_plotly_js

COLUMNS = (("test_date", "test date"), ("baseline_test_km_per_l", "baseline test [km/l]"),
           ("hybrid_test_km_per_l", "hybrid test [km/l]"), ("improvement_test_pct", "improvement test [%]"),
           ("improvement_model_pct", "improvement model [%]"), ("baseline_error_pct", "baseline model error [%]"),
           ("hybrid_error_pct", "hybrid model error [%]"), ("findings", "findings"))


def index_page(summaries: list[dict[str, Any]]) -> Page:
    ordered = sorted(summaries, key=lambda s: (str(s.get("headline", {}).get("test_date") or ""), s["campaign"]))
    rows = []
    for s in ordered:
        h = s.get("headline", {})
        status = "ok" if not s.get("problems") else f"{len(s['problems'])} section(s) not available"
        rows.append((s["campaign"], *(h.get(k) for k, _ in COLUMNS), status))
    blocks: list[Block] = [table("campaigns", "Campaigns", ("campaign", *(label for _, label in COLUMNS), "status"),
                                 rows)]
    x = [f"{s['campaign']} ({s.get('headline', {}).get('test_date') or 'no date'})" for s in ordered]
    hl = [s.get("headline", {}) for s in ordered]
    if any(h.get("baseline_test_km_per_l") is not None or h.get("hybrid_test_km_per_l") is not None for h in hl):
        blocks.append(FigureBlock("economy", figures.timeline(
            x, {"baseline (test)": [h.get("baseline_test_km_per_l") for h in hl],
                "hybrid (test)": [h.get("hybrid_test_km_per_l") for h in hl]}, "Fuel economy by campaign", "km/l")))
        blocks.append(FigureBlock("improvement", figures.timeline(
            x, {"test": [h.get("improvement_test_pct") for h in hl],
                "model": [h.get("improvement_model_pct") for h in hl]}, "Hybrid improvement by campaign", "%")))
        blocks.append(FigureBlock("model-error", figures.timeline(
            x, {"baseline": [h.get("baseline_error_pct") for h in hl],
                "hybrid": [h.get("hybrid_error_pct") for h in hl]}, "Model error over time (E = S − D)", "%")))
    problems = [(s["campaign"], p) for s in ordered for p in s.get("problems", [])]
    sections = [Section("campaigns", "Campaigns compared", blocks=tuple(blocks))]
    if problems:
        sections.append(Section("problems", "Not available", blocks=(
            table("problems", "Stages that gave nothing, with the reason", ("campaign", "reason"), problems),)))
    links = tuple((s["campaign"], f"{s['campaign']}/index.html") for s in ordered if s.get("index"))
    now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    return Page(title="hhvalid: all campaigns", subtitle=f"{len(ordered)} campaign(s)", sections=tuple(sections),
                links=links, footer=f"hhvalid {__version__} · {now}")


def write_index(summaries: list[dict[str, Any]], root: Path) -> Path:
    page = index_page(summaries)
    write_plotly_js(root)
    path = root / "index.html"
    write_page(page, path, root)
    return path
