"""The leaderboard page (``aae leaderboard html``) as a browser shows it: headless Chromium loads every plot.

The page is built from the committed results; the screenshot is kept in ``results/leaderboard/page.png``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from aae.cli import main
from leaderboard.results import COMMITTED_DIR
from leaderboard.suites import suite_versions
from leaderboard.tables import BUILDERS, plot_name, suite_table

BROWSERS = ("chromium-headless-shell", "chromium")
"""Chromium builds that Playwright can drive (``scripts/setup.sh`` installs the first from Debian)."""
SCREENSHOT = Path(__file__).resolve().parents[1] / "results" / "leaderboard" / "page.png"


def _browser() -> str:
    found = next((path for path in map(shutil.which, BROWSERS) if path), None)
    if found is None:
        pytest.skip(f"no headless Chromium ({' or '.join(BROWSERS)}) on PATH: bash scripts/setup.sh installs it")
    return found


def test_the_page_renders_in_headless_chromium_with_every_plot_loaded(tmp_path, capsys):
    playwright = pytest.importorskip("playwright.sync_api", reason="bash scripts/setup.sh installs playwright")
    main(["leaderboard", "html", "--out", str(tmp_path / "page"), "--results", str(COMMITTED_DIR)])
    page_path = Path(capsys.readouterr().out.strip())
    plotted = [plot_name(name, version) for name in BUILDERS for version in suite_versions()
               if suite_table(name, [("committed", COMMITTED_DIR)], version).bars]
    assert plotted, "the committed results fill no table"
    with playwright.sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=_browser())
        try:
            page = browser.new_page(viewport=dict(width=1400, height=900))
            failed = []
            page.on("requestfailed", lambda request: failed.append(request.url))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            images = page.evaluate("[...document.images].map(i => [i.getAttribute('src'), i.complete, i.naturalWidth,"
                                   " i.getBoundingClientRect().width])")
            titles = page.locator("h2").all_inner_texts()
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(SCREENSHOT), full_page=True)
        finally:
            browser.close()
    assert not failed
    # one plot per filled table, each decoded (a broken image has no natural width) and laid out on the page
    assert sorted(src for src, *_ in images) == sorted(plotted)
    assert all(complete and natural > 0 and shown > 0 for _, complete, natural, shown in images), images
    assert any(title.startswith("Table I:") for title in titles)
    assert SCREENSHOT.stat().st_size > 20_000
