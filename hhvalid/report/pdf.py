"""``hhvalid report --pdf``: the report printed by Chromium (playwright ``page.pdf``), figures included.

The page is opened as a browser would open it, every plot is waited for, the plots are laid out again
at the print width, and Chromium prints it with the page's print stylesheet (A4, no navigation, no CSV
links, figures and cards kept whole). No browser is downloaded: the system Chromium is driven, found at
``$HHVALID_CHROMIUM`` or ``/usr/bin/chromium``.
"""

from __future__ import annotations

import os
from pathlib import Path

from hhvalid.errors import HhvalidError
from hhvalid.paths import assert_not_under_raw, atomic_write_bytes

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run")
#: A4 less the print stylesheet's 12 mm side margins is 186 mm = 703 CSS px; pages are laid out at
#: 703 / PRINT_SCALE px, so the 1 000 px screen layout (tables, plot sizes) prints as it reads on screen
PRINT_SCALE = 0.7
PRINT_WIDTH_PX = round(703 / PRINT_SCALE)


def chromium_path() -> str:
    path = os.environ.get("HHVALID_CHROMIUM", CHROMIUM)
    if not Path(path).is_file():
        raise HhvalidError("Chromium not found for --pdf", file=Path(path),
                           hint="install it (apt-get install chromium) or set HHVALID_CHROMIUM")
    return path


def write_pdf(html: Path, pdf: Path, timeout_s: float = 120.0) -> Path:
    """Print the report page ``html`` to ``pdf`` (replaced atomically)."""
    assert_not_under_raw(pdf)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        raise HhvalidError("--pdf needs the python package playwright",
                           hint='pip install playwright (it is in the ".[test]" extra)') from exc
    exe = chromium_path()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=list(CHROMIUM_ARGS), headless=True)
        try:
            page = browser.new_page(viewport={"width": PRINT_WIDTH_PX, "height": 1200})
            page.goto(Path(html).resolve().as_uri(), wait_until="load", timeout=timeout_s * 1e3)
            page.wait_for_function(
                "() => Array.from(document.querySelectorAll('.js-plotly-plot'))"
                ".every(d => d.querySelector('.main-svg'))", timeout=timeout_s * 1e3)
            page.emulate_media(media="print")
            page.evaluate("() => Promise.all(Array.from(document.querySelectorAll('.js-plotly-plot'))"
                          ".map(d => Plotly.Plots.resize(d)))")
            data = page.pdf(format="A4", print_background=True, scale=PRINT_SCALE,
                            margin={"top": "14mm", "bottom": "14mm", "left": "12mm", "right": "12mm"},
                            display_header_footer=True, header_template="<span></span>",
                            footer_template='<div style="font-size:8px;width:100%;text-align:center;">'
                                            '<span class="title"></span> · page <span class="pageNumber"></span>'
                                            ' of <span class="totalPages"></span></div>')
        finally:
            browser.close()
    atomic_write_bytes(pdf, data)
    return pdf
