"""The report opened in a real browser: Debian chromium driven by playwright (no browser download).

Skips with the reason when /usr/bin/chromium is absent, unless HHVALID_REQUIRE_BROWSER=1 (set by
.ci/run), where it fails instead. HHVALID_SCREENSHOT=PATH also saves the screenshot there (docs/report.png).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from tests.report.report_source import build_report_for_browser

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--no-first-run"]

pytestmark = pytest.mark.browser


def _browser_or_skip() -> None:
    missing = None
    if not Path(CHROMIUM).exists():
        missing = f"{CHROMIUM} not found (apt-get install chromium)"
    else:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            missing = "python playwright not installed (pip install -e '.[test]')"
    if missing:
        if os.environ.get("HHVALID_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser test required (HHVALID_REQUIRE_BROWSER=1) but {missing}")
        pytest.skip(missing)


def _open(page, path: Path) -> tuple[list[str], list[str]]:  # noqa: ANN001 - playwright Page
    errors: list[str] = []
    failed: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("requestfailed", lambda r: failed.append(f"{r.url} {r.failure}"))
    page.goto(path.resolve().as_uri(), wait_until="load", timeout=60_000)
    page.wait_for_selector(".plot-container .main-svg", timeout=30_000)
    page.wait_for_load_state("networkidle")
    return errors, failed


def test_report_renders_in_chromium(tmp_path: Path) -> None:
    _browser_or_skip()
    from playwright.sync_api import sync_playwright

    index, session_pages = build_report_for_browser(tmp_path / "reports")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            for page_path in [index, *session_pages]:
                page = browser.new_page(viewport={"width": 1280, "height": 1500})
                errors, failed = _open(page, page_path)
                assert errors == [], f"{page_path.name}: JavaScript errors {errors}"
                assert failed == [], f"{page_path.name}: failed requests {failed}"
                n_divs = page.locator(".js-plotly-plot").count()
                n_rendered = page.locator(".js-plotly-plot .plot-container .main-svg").count()
                assert n_divs > 0
                # every plot container rendered: each plot div holds its own main-svg layers
                rendered = page.evaluate(
                    "() => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                    ".map(d => d.querySelectorAll('.plot-container .main-svg').length > 0)")
                assert all(rendered), f"{page_path.name}: {rendered.count(False)} of {n_divs} plots not rendered"
                assert n_rendered >= n_divs
                assert page.locator("table.data").count() > 0, f"{page_path.name}: no table"
                # the markup fixture text is shown as text, never executed
                assert page.locator("script", has_text="alert('x')").count() == 0
                if page_path == index:
                    shot = tmp_path / "report.png"
                    page.screenshot(path=str(shot), full_page=False)
                    assert shot.stat().st_size > 10_000
                    dest = os.environ.get("HHVALID_SCREENSHOT")
                    if dest:
                        shutil.copyfile(shot, dest)
                page.close()
        finally:
            browser.close()


def test_missing_browser_skips_locally_and_fails_in_ci(monkeypatch: pytest.MonkeyPatch) -> None:
    import tests.report.test_browser as mod

    monkeypatch.setattr(mod, "CHROMIUM", "/nonexistent/chromium")
    monkeypatch.delenv("HHVALID_REQUIRE_BROWSER", raising=False)
    with pytest.raises(pytest.skip.Exception, match="not found"):
        mod._browser_or_skip()
    monkeypatch.setenv("HHVALID_REQUIRE_BROWSER", "1")
    with pytest.raises(pytest.fail.Exception, match="required"):
        mod._browser_or_skip()
