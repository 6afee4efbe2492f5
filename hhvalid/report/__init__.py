"""HTML reports: jinja2 templates (autoescaped) and plotly figures, offline, written atomically.

``build_campaign_report(campaign_dir)`` writes ``reports/<campaign>/index.html``, a page per session and
the JSON results; ``build_all_reports(raw_logs)`` does every campaign and ``reports/index.html``.
"""

from hhvalid.report.build import build_all_reports, build_campaign_report, collect, write_campaign_report

__all__ = ["build_all_reports", "build_campaign_report", "collect", "write_campaign_report"]
