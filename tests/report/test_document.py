"""The sample report read as an engineering document, in Chromium (required in CI: HHVALID_REQUIRE_BROWSER=1).

What a reader sees is checked in the rendered page, not in the HTML source: no header or label that is a
machine key, every number with its unit in its column or row name, every plot axis titled (numeric axes
with their unit), the verdict naming the causes found and their held-out gains, nothing wider than a
1280 px window; and ``hhvalid report --pdf`` printing it with the figures. The raw-data appendix is the
one page where machine keys are expected, and it is not opened here.
HHVALID_SCREENSHOT_DIR=DIR saves a screenshot per section there (the closing note reads them).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hhvalid.report.names import metric_label
from tests.report.report_source import SAMPLE, SAMPLE_TRUTH, sample_available, sample_report
from tests.report.test_browser import ARGS, CHROMIUM, _browser_or_skip

pytestmark = pytest.mark.browser

#: a raw key: dotted (``parameter.ci``), snake_case, or ending in a unit suffix such as ``_pct``/``_pa``
RAW_KEY = re.compile(r"\b[a-z][a-z0-9]*(?:[._][a-z0-9]+)+\b|_pct\b|_pa\b|_kg_per_s\b")
#: a cell that shows a number (possibly an interval "a to b" or "x ± u"); counts, values, intervals
NUMBER = re.compile(r"^[-+]?\d+(\.\d+)?(e[-+]?\d+)?(\s*(to|±|→)\s*[-+]?\d+(\.\d+)?(e[-+]?\d+)?)?$")
UNIT = re.compile(r"\[[^\]]+\]")
WIDTH = 1280

LABELS_JS = """() => {
  const out = [];
  const inAppendix = el => el.closest('[id^="raw-"]') !== null;
  for (const el of document.querySelectorAll('h1, h2, h3, th, summary, nav a, table.quantities td:first-child,'
                                             + ' table.kv td:first-child, .caption, main p, ul.compact li'))
    if (!inAppendix(el)) out.push(el.textContent.trim());
  for (const d of document.querySelectorAll('.js-plotly-plot')) {
    const L = d._fullLayout;
    if (L.title && L.title.text) out.push(L.title.text);
    for (const k of Object.keys(L)) if (/^[xy]axis\\d*$/.test(k) && L[k].title) out.push(L[k].title.text || '');
    for (const t of d._fullData) if (t.showlegend !== false && t.name) out.push(t.name);
  }
  return out;
}"""

NUMBERS_JS = """() => {
  const out = [];
  for (const table of document.querySelectorAll('table.data')) {
    const heads = Array.from(table.querySelectorAll('thead th')).map(th => th.textContent.trim());
    const byRow = table.classList.contains('quantities');
    for (const tr of table.querySelectorAll('tbody tr')) {
      const cells = Array.from(tr.children);
      cells.forEach((td, i) => out.push({table: table.id, text: td.textContent.trim(), column: heads[i] || '',
                                         row: byRow ? cells[0].textContent.trim() : ''}));
    }
  }
  return out;
}"""

AXES_JS = """() => Array.from(document.querySelectorAll('.js-plotly-plot')).map(d => {
  const L = d._fullLayout;
  // an axis that shows values (visible, with tick labels) must say what they are
  const axes = Object.keys(L).filter(k => /^[xy]axis\\d*$/.test(k) && L[k].visible !== false
                                          && L[k].showticklabels !== false)
    .map(k => ({id: d.id + ':' + k, title: (L[k].title && L[k].title.text) || '', type: L[k].type}));
  return {id: d.id, cartesian: (L._subplots.cartesian || []).length, axes: axes};
})"""


def _open(browser, path: Path, height: int = 1000):  # noqa: ANN001, ANN202 - playwright objects
    page = browser.new_page(viewport={"width": WIDTH, "height": height})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri(), wait_until="load", timeout=120_000)
    page.wait_for_function("() => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                           ".every(d => d.querySelector('.main-svg'))", timeout=60_000)
    return page, errors


def _read_ppm(path: Path) -> np.ndarray:
    """A binary PPM (P6, 8 bit) as an (h, w, 3) array: what pdftoppm writes by default."""
    data = path.read_bytes()
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    assert fields[0] == b"P6" and fields[3] == b"255", fields
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(data[pos + 1:pos + 1 + w * h * 3], np.uint8).reshape(h, w, 3)


def _three_digits(before: float, after: float) -> tuple[str, str]:
    """The documented rounding of a before → after pair: three significant digits of the larger."""
    big = max(abs(before), abs(after))
    d = max(0, 2 - math.floor(math.log10(big))) if big > 0 else 0
    return f"{before:.{d}f}", f"{after:.{d}f}"


@pytest.fixture(scope="module")
def sample_root() -> Path:
    if not sample_available():
        pytest.skip("the sample campaign is not in this checkout")
    return sample_report()


def _check_page(page, name: str) -> None:  # noqa: ANN001
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= WIDTH, f"{name}: the page is {width} px wide in a {WIDTH} px window"
    raw = [t for t in page.evaluate(LABELS_JS) if RAW_KEY.search(t)]
    assert raw == [], f"{name}: labels that are raw keys: {raw[:10]}"
    cells = page.evaluate(NUMBERS_JS)
    assert cells, f"{name}: no table"
    unitless = [c for c in cells if NUMBER.match(c["text"]) and not (UNIT.search(c["column"]) or UNIT.search(c["row"]))]
    assert unitless == [], f"{name}: numbers without a unit in their column or row name: {unitless[:8]}"
    plots = page.evaluate(AXES_JS)
    assert plots, f"{name}: no plot"
    for p in plots:
        if not p["cartesian"]:
            continue  # an energy-flow (Sankey) diagram has no axes; its unit is in its labels
        for ax in p["axes"]:
            assert ax["title"], f"{name}: axis {ax['id']} has no title"
            if ax["type"] != "category":
                assert UNIT.search(ax["title"]), f"{name}: axis {ax['id']} title {ax['title']!r} has no unit"


def test_sample_report_reads_as_an_engineering_document(sample_root: Path, tmp_path: Path) -> None:
    _browser_or_skip()
    from playwright.sync_api import sync_playwright

    out = sample_root / SAMPLE.name
    findings = json.loads((out / "findings.json").read_text(encoding="utf-8"))
    # the paper's second step: discovery again from the validated model (what the truck still hides)
    findings_next = json.loads((out / "findings-from-hybrid-improved.json").read_text(encoding="utf-8"))
    hidden = set(json.loads(SAMPLE_TRUTH.read_text(encoding="utf-8"))["effects"])
    shots = os.environ.get("HHVALID_SCREENSHOT_DIR")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            page, errors = _open(browser, out / "index.html")
            _check_page(page, "index.html")
            verdict = page.locator("#summary p.verdict").inner_text()
            # the paper's three causes (in the sample's vehicle file, missing from hybrid-initial), found from
            # hybrid-initial; beyond them only the truck's hidden causes (scripts/make_sample_campaign.py)
            for cause in ("gear strategy", "clutched motoring", "downshift fuelling"):
                assert cause in verdict, f"the verdict does not name {cause!r}: {verdict}"
            first = {f["mechanism"] for f in findings["findings"]}
            assert first - {"gear_strategy", "clutched_motoring", "downshift_fuelling"} <= hidden, first
            nxt = {f["mechanism"] for f in findings_next["findings"]}
            assert findings_next["from_variant"] == "hybrid-improved" and nxt and nxt <= hidden, nxt
            nxt_verdict = page.locator("#findings-next p.verdict").inner_text()
            assert "Starting from hybrid-improved" in nxt_verdict
            for m in nxt:
                assert m.replace("_", " ") in nxt_verdict, (m, nxt_verdict)
            for f in findings["findings"]:
                b, a = f["gain"]["before"], f["gain"]["after"]
                k = metric_label(f["gain"]["metric"])[2]  # SI → the unit the report shows (g, bar, %)
                sb, sa = _three_digits(b * k, a * k)
                assert f"{sb} → {sa}" in verdict, f"{f['mechanism']}: held-out {sb} → {sa} not in the verdict"
            for s in page.locator("main > section[data-status='ok']").all():
                sid = s.get_attribute("id")
                if sid not in ("provenance", "operating"):  # records and maps, not conclusions
                    assert s.locator("p.verdict").count() == 1, f"section {sid} opens without its verdict"
            assert page.locator("#findings .card").count() == len(findings["findings"])
            assert page.locator("#findings-next .card").count() == len(findings_next["findings"])
            assert page.locator("details.tbl").count() >= 2  # long tables folded under their figures
            # the baseline logs no DDPM channels: its energy-flow caption says so instead of naming a basis
            captions = " ".join(page.locator("div.caption").all_inner_texts())
            assert "from not logged" not in captions and "not logged" in captions, captions[:400]
            assert errors == []
            if shots:
                Path(shots).mkdir(parents=True, exist_ok=True)
                for s in page.locator("main > section").all():
                    s.screenshot(path=str(Path(shots) / f"index-{s.get_attribute('id')}.png"))
            page.close()
            session = sorted(out.glob("session-*.html"))[-1]
            page, errors = _open(browser, session)
            _check_page(page, session.name)
            assert errors == []
            page.close()
        finally:
            browser.close()


def test_report_pdf_has_the_figures(sample_root: Path, tmp_path: Path) -> None:
    _browser_or_skip()
    if shutil.which("pdftoppm") is None:
        if os.environ.get("HHVALID_REQUIRE_BROWSER") == "1":
            pytest.fail("pdftoppm not found (apt-get install poppler-utils)")
        pytest.skip("pdftoppm not found (apt-get install poppler-utils)")
    from hhvalid.cli import app

    root = tmp_path / "reports"
    shutil.copytree(sample_root, root)  # the cached sample report: unchanged inputs, only printed here
    result = CliRunner().invoke(app, ["report", str(SAMPLE), "--reports-dir", str(root), "--pdf", "--json"])
    assert result.exit_code == 0, result.output
    pdf = root / SAMPLE.name / "report.pdf"
    assert pdf.read_bytes()[:5] == b"%PDF-"
    subprocess.run(["pdftoppm", "-r", "40", str(pdf), str(tmp_path / "page")], check=True)  # PPM pages
    pages = sorted(tmp_path.glob("page-*.ppm"))
    assert len(pages) >= 4  # paginated, not one long strip
    text = subprocess.run(["pdftotext", str(pdf), "-"], capture_output=True, text=True, check=True).stdout
    for title in ("Fuel economy: model error with its validation interval", "Improvement and accumulator energy",
                  "each window from its own start", "Thermal time constant"):
        assert title in text, f"figure {title!r} not in the PDF"
    def blue_share(ppm: Path) -> float:  # the test colour #1f77b4 of the plots' markers and lines
        a = _read_ppm(ppm).astype(int)
        return float((np.abs(a - np.array([31, 119, 180])).sum(axis=2) < 60).mean())

    with_plots = [p for p in pages if blue_share(p) > 1e-4]
    assert len(with_plots) >= 3, f"plots drawn on {len(with_plots)} of {len(pages)} PDF pages"
