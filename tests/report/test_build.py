"""The report machinery on fixture stage results: pages, tables, JSON, failures, atomicity, weight."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hhvalid.report import build, render
from hhvalid.report.build import write_campaign_report
from hhvalid.report.figures import MAX_POINTS, decimate
from hhvalid.report.index_page import write_index
from hhvalid.report.stages import StageUnavailable, run_stage, stage_function
from tests.report.fixtures import MARKUP, results

PAGE_LIMIT_BYTES = 5_000_000  # design.md §7: a page < 5 MB excluding the shared plotly.js


def test_decimate_keeps_extremes_and_bounds_points() -> None:
    t = np.linspace(0.0, 100.0, 200_000)
    y = np.sin(t) + np.where(np.abs(t - 37.0) < 1e-3, 5.0, 0.0)  # one narrow spike must survive
    y[1000:1100] = np.nan
    xd, yd = decimate(t, y)
    assert xd.size <= MAX_POINTS
    assert np.max(yd) > 4.0  # the spike (the sine alone peaks at 1) survives 100:1 decimation
    assert np.min(yd) < -0.999  # and so do the troughs
    assert np.all(np.isfinite(yd)) and np.all(np.diff(xd) > 0)


def test_campaign_report_files_and_content(tmp_path: Path) -> None:
    summary = write_campaign_report(results(), tmp_path)
    out = tmp_path / "fixture-campaign"
    html = (out / "index.html").read_text(encoding="utf-8")
    for name in ("validation.json", "findings.json", "calibration.json", "report.json",
                 "session-base1.html", "session-hyb1.html"):
        assert (out / name).is_file(), name
    assert (tmp_path / render.PLOTLY_JS).stat().st_size > 1_000_000  # the real plotly.js, once
    assert 'src="../plotly.min.js"' in html and "cdn.plot.ly" not in html and "scattergl" not in html
    # markup from a file is shown as text, not executed (autoescape)
    assert MARKUP not in html and "&lt;script&gt;alert" in html
    assert MARKUP not in (out / "session-hyb1.html").read_text(encoding="utf-8")
    for title in ("Fuel measurement fit", "Validation: test vs model", "SAE J2951", "Accumulator cooling",
                  "Findings", "Measurement chain", "Calibration", "Operating points", "Energy flow", "Provenance"):
        assert title in html, title
    assert summary["problems"] == []
    # the verdict first, from the results: E ± u_val with the digits u_val allows (fixtures.validation_value)
    assert "and the hybrid&#39;s within +2.1 % ± 1.3 % (not resolved: |E| ≤ 2·u<sub>val</sub>)" in html
    assert "<td>hybrid fuel economy, test [km/l]</td><td class=\"n\">7.47</td>" in html
    assert 'id="fig-evidence-downshift_fuelling"' in html  # the epoch plot with its placebo band, in its card
    assert 'id="fig-cooling-windows"' in html and 'id="table-cooling_windows"' in html
    assert 'id="fig-validation-error"' in html and 'id="fig-validation-intervals"' in html
    assert (out / "appendix.html").is_file() and "parameter.ci" not in html
    assert json.loads((out / "validation.json").read_text())["configurations"]["hybrid"]["test_km_per_l"] == 7.47


def test_report_files_get_the_usual_permissions(tmp_path: Path) -> None:
    import os

    mask = os.umask(0o022)
    os.umask(mask)
    write_campaign_report(results(), tmp_path)
    for p in (tmp_path / "fixture-campaign" / "index.html", tmp_path / render.PLOTLY_JS):
        assert p.stat().st_mode & 0o777 == 0o666 & ~mask  # as open() would create it, not mkstemp's 0600


def test_tables_are_also_csv(tmp_path: Path) -> None:
    write_campaign_report(results(), tmp_path)
    path = tmp_path / "fixture-campaign" / "tables" / "index--fuel_economy.csv"
    rows = list(csv.reader(path.open()))
    assert rows[0][:4] == ["configuration", "cycles [count]", "test [km/l]", "model [km/l]"]
    assert [r[0] for r in rows[1:]] == ["baseline", "hybrid"]
    assert float(rows[2][2]) == 7.47  # the CSV keeps full precision; the page rounds


def test_pages_stay_light(tmp_path: Path) -> None:
    write_campaign_report(results(), tmp_path)
    for page in (tmp_path / "fixture-campaign").glob("*.html"):
        assert page.stat().st_size < PAGE_LIMIT_BYTES, page.name


def test_unavailable_and_failed_stages_show_their_reason(tmp_path: Path) -> None:
    summary = write_campaign_report(results(validation=False, discovery=False), tmp_path)
    html = (tmp_path / "fixture-campaign" / "index.html").read_text(encoding="utf-8")
    assert "hhvalid.validate.validate_campaign is not available yet" in html
    assert "ValueError: boom" in html
    assert html.count('data-status="unavailable"') >= 3  # validation, traces, cooling
    assert "Fuel measurement fit" in html and 'id="fuel" data-status="ok"' in html  # the rest is still there
    assert not (tmp_path / "fixture-campaign" / "validation.json").exists()
    assert any("validate" in p for p in summary["problems"])


def test_a_broken_section_costs_only_itself(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(res: object) -> None:
        raise KeyError("configurations")

    monkeypatch.setattr(build, "CAMPAIGN_SECTIONS", (broken, *build.CAMPAIGN_SECTIONS))
    write_campaign_report(results(), tmp_path)
    html = (tmp_path / "fixture-campaign" / "index.html").read_text(encoding="utf-8")
    assert 'id="broken" data-status="failed"' in html and "KeyError" in html
    assert 'id="summary" data-status="ok"' in html


def test_killed_run_leaves_previous_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_campaign_report(results(), tmp_path)
    index = tmp_path / "fixture-campaign" / "index.html"
    before = index.read_bytes()

    def killed(*args: object, **kwargs: object) -> str:
        raise KeyboardInterrupt

    monkeypatch.setattr(render, "render_page", killed)
    with pytest.raises(KeyboardInterrupt):
        write_campaign_report(results(validation=False), tmp_path)
    assert index.read_bytes() == before
    assert not list(index.parent.glob(".*.tmp"))  # no temp file left behind


def test_never_writes_under_raw_logs(tmp_path: Path) -> None:
    with pytest.raises(PermissionError, match="raw_logs"):
        write_campaign_report(results(), tmp_path / "raw_logs")
    assert not (tmp_path / "raw_logs").exists()


def test_cross_campaign_index(tmp_path: Path) -> None:
    a = write_campaign_report(results(), tmp_path)
    b = dict(a, campaign="later", headline=dict(a["headline"], test_date="2025-06-01", hybrid_error_pct=0.5))
    c = {"campaign": "broken", "index": None, "problems": ["campaign.toml: no campaign manifest"], "headline": {}}
    path = write_index([b, a, c], tmp_path)
    html = path.read_text(encoding="utf-8")
    assert 'href="fixture-campaign/index.html"' in html and "Model error over time" in html
    rows = list(csv.reader((tmp_path / "tables" / "index--campaigns.csv").open()))
    assert [r[0] for r in rows[1:]] == ["broken", "fixture-campaign", "later"]  # by test date
    assert "no campaign manifest" in html


def test_stage_lookup_and_guard() -> None:
    from hhvalid.report import stages

    stages.STAGES["nothing"] = ("hhvalid.does_not_exist", "f")
    try:
        with pytest.raises(StageUnavailable, match="not available yet"):
            stage_function("nothing")
        out = run_stage("nothing", lambda: stage_function("nothing"))
        assert out.status == "unavailable" and "does_not_exist" in (out.reason or "")
    finally:
        del stages.STAGES["nothing"]
    failed = run_stage("x", lambda: 1 / 0)
    assert failed.status == "failed" and failed.reason == "ZeroDivisionError: division by zero"


def test_fmt() -> None:
    assert render.fmt(float("nan")) == "–"
    assert render.fmt(1.234567) == "1.235"
    assert render.fmt((1.0, 2.5)) == "[1, 2.5]"
    assert render.fmt([0.123456, None, 3]) == "[0.1235, –, 3]"
    assert render.fmt(True) == "yes"


def test_results_are_not_mutated(tmp_path: Path) -> None:
    res = results()
    frame_before = res.prepared.value.cycles[1].frame.copy()
    write_campaign_report(res, tmp_path)
    assert res.prepared.value.cycles[1].frame.equals(frame_before)
    assert dataclasses.is_dataclass(res)


def test_sweep_section_where_run(tmp_path: Path) -> None:
    import pandas as pd

    from hhvalid.report.results import StageValue
    from hhvalid.report.stages import StageOutcome

    grid = [(p, v, d) for p in (150.0, 200.0, 250.0) for v in (20.0, 35.0) for d in (80.0, 96.0)]
    df = pd.DataFrame(grid, columns=["precharge_bar", "volume_l", "displacement_cc"])
    df["fuel_saving_pct"] = 20.0 - (df["precharge_bar"] - 200.0) ** 2 / 1000.0 + df["volume_l"] / 10.0
    df["error"] = ""
    value = StageValue(json={"source": "sweep.csv", "rows": df.to_dict(orient="records")}, raw=df)
    res = dataclasses.replace(results(), sweep=StageOutcome("sweep", "ok", value=value))
    write_campaign_report(res, tmp_path)
    html = (tmp_path / "fixture-campaign" / "index.html").read_text(encoding="utf-8")
    assert 'id="sweep" data-status="ok"' in html and 'id="fig-sweep"' in html
    rows = list(csv.reader((tmp_path / "fixture-campaign" / "tables" / "index--sweep.csv").open()))
    assert len(rows) == 1 + len(grid)
    write_campaign_report(results(), tmp_path / "b")
    assert 'id="sweep"' not in (tmp_path / "b" / "fixture-campaign" / "index.html").read_text()
