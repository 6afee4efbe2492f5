"""``reports/index.html``: every campaign, with a comparison across them (fuel economy, improvement,
model error over time)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from hhvalid import __version__
from hhvalid.report import figures
from hhvalid.report.names import mechanism_name
from hhvalid.report.render import Block, FigureBlock, Page, Section, table, write_page, write_plotly_js
from hhvalid.report.tables import Column, designed_table, key

COLUMNS = (Column("test date", kind="text", get=key("test_date")),
           Column("baseline, test", "km/l", get=key("baseline_test_km_per_l"), sig=4),
           Column("hybrid, test", "km/l", get=key("hybrid_test_km_per_l"), sig=4),
           Column("improvement, test", "%", get=key("improvement_test_pct")),
           Column("improvement, model", "%", get=key("improvement_model_pct")),
           Column("baseline model error", "%", get=key("baseline_error_pct"), sig=2),
           Column("hybrid model error", "%", get=key("hybrid_error_pct"), sig=2),
           Column("findings", kind="text", get=lambda h: ", ".join(
               mechanism_name(m.strip()) for m in str(h.get("findings") or "").split(",") if m.strip()) or None))


def index_page(summaries: list[dict[str, Any]]) -> Page:
    ordered = sorted(summaries, key=lambda s: (str(s.get("headline", {}).get("test_date") or ""), s["campaign"]))
    recs = [{**s.get("headline", {}), "campaign": s["campaign"],
             "status": "ok" if not s.get("problems") else f"{len(s['problems'])} section(s) not available"}
            for s in ordered]
    cols = (Column("campaign", kind="text", get=key("campaign"), verbatim=True), *COLUMNS,
            Column("status", kind="text", get=key("status")))
    blocks: list[Block] = [designed_table("campaigns", "Campaigns", cols, recs)]
    x = [f"{s['campaign']} ({s.get('headline', {}).get('test_date') or 'no date'})" for s in ordered]
    hl = [s.get("headline", {}) for s in ordered]
    if any(h.get("baseline_test_km_per_l") is not None or h.get("hybrid_test_km_per_l") is not None for h in hl):
        blocks.append(FigureBlock("economy", figures.timeline(
            x, {"baseline (test)": [h.get("baseline_test_km_per_l") for h in hl],
                "hybrid (test)": [h.get("hybrid_test_km_per_l") for h in hl]}, "Fuel economy by campaign", "fuel economy [km/l]")))
        blocks.append(FigureBlock("improvement", figures.timeline(
            x, {"test": [h.get("improvement_test_pct") for h in hl],
                "model": [h.get("improvement_model_pct") for h in hl]}, "Hybrid improvement by campaign", "improvement [%]")))
        blocks.append(FigureBlock("model-error", figures.timeline(
            x, {"baseline, model error": [h.get("baseline_error_pct") for h in hl],
                "hybrid, model error": [h.get("hybrid_error_pct") for h in hl]}, "Model error over time (E = S − D)", "model error [%]")))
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
