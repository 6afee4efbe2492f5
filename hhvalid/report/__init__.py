"""HTML reports: jinja2 templates (autoescaped) and plotly figures, offline, written atomically.

``build_campaign_report(campaign_dir)`` writes ``reports/<campaign>/index.html``, a page per session and
the JSON results; ``build_all_reports(raw_logs)`` does every campaign and ``reports/index.html``.
The names are imported on first use, so ``import hhvalid.report.stages`` (the command line) or the
unchanged-report check (:mod:`hhvalid.report.fastpath`) do not load pandas and plotly.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["build_all_reports", "build_campaign_report", "collect", "write_campaign_report"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("hhvalid.report.build"), name)
    raise AttributeError(f"module 'hhvalid.report' has no attribute {name!r}")
