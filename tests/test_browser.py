"""The report read in a real browser: headless Chromium (Debian's, /usr/bin/chromium) driven by Playwright.

One small run (ideal + DSP on yannier-fig6, no budget) is shared by the tests. The
checks: every image decoded, no raw `|`-table text, one h1 and no skipped heading
level, no horizontal overflow of the page at 900 px, every link and anchor resolves.
If Chromium cannot start, the tests FAIL with the reason: a skip would pass CI
without a browser. `make test` installs Chromium (Makefile `test-deps`); never
`playwright install`. `PIEZO_SMC_REPORT=results/report.html pytest tests/test_browser.py`
checks an existing report (e.g. the full `make run`) instead of the small run.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.report.html import Document

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
#: A line of a markdown table left unrendered: starts and ends with a pipe, or is a |---| rule.
RAW_TABLE = re.compile(r"^\s*\|.*\|\s*$|\|\s*:?-{3,}", re.MULTILINE)


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import Error, sync_playwright
    except ImportError as exc:
        pytest.fail(f"playwright is not installed ({exc}); `make install` installs the test extras")
    with sync_playwright() as pw:
        try:
            chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        except Error as exc:
            pytest.fail(f"headless Chromium ({CHROMIUM}) cannot start: {str(exc).splitlines()[0]}; "
                        "`make test-deps` installs Debian's chromium")
        yield chromium
        chromium.close()


@pytest.fixture(scope="session")
def small_report(tmp_path_factory) -> Path:
    if os.environ.get("PIEZO_SMC_REPORT"):
        return Path(os.environ["PIEZO_SMC_REPORT"]).resolve()
    out = tmp_path_factory.mktemp("browser") / "res"
    assert main(["run", "--realizations", "ideal,dsp", "--experiments", "yannier-fig6", "--no-budget",
                 "--out", str(out), "--quiet"]) == 0
    return out / "report.html"


def page_problems(browser, report: Path, width: int, screenshot: Path | None = None) -> list[str]:
    """What a reader would find wrong with `report` in a `width`-px window (empty: nothing)."""
    page = browser.new_page(viewport={"width": width, "height": 1000})
    try:
        page.goto(report.as_uri(), wait_until="load")
        problems = []
        images = page.eval_on_selector_all("figure img", "els => els.map(e => [e.alt, e.complete, e.naturalWidth])")
        problems += [f"image not decoded: {alt}" for alt, complete, natural in images if not (complete and natural > 0)]
        prose = page.evaluate("""() => { const body = document.body.cloneNode(true);
            body.querySelectorAll('table, pre, code, script').forEach(e => e.remove());
            document.documentElement.appendChild(body); const text = body.innerText; body.remove(); return text; }""")
        problems += [f"raw table text: {m.group(0).strip()[:80]}" for m in RAW_TABLE.finditer(prose)]
        levels = page.eval_on_selector_all("h1, h2, h3, h4, h5, h6", "els => els.map(e => +e.tagName[1])")
        if levels[:1] != [1] or levels.count(1) != 1:
            problems.append(f"headings: want exactly one h1, first; got levels {levels[:8]}")
        problems += [f"heading level jumps from h{a} to h{b}" for a, b in zip(levels, levels[1:]) if b > a + 1]
        overflow = page.evaluate("document.documentElement.scrollWidth - document.documentElement.clientWidth")
        if overflow > 0:
            problems.append(f"the page scrolls sideways by {overflow} px at {width} px")
        hrefs = page.eval_on_selector_all("a[href]", "els => els.map(e => e.getAttribute('href'))")
        for href in hrefs:
            if href.startswith("#"):
                if not page.evaluate("id => document.getElementById(id) !== null", unquote(href[1:])):
                    problems.append(f"anchor {href} has no target")
            elif not urlparse(href).scheme and not (report.parent / unquote(href)).exists():
                problems.append(f"link {href} points to no file")
        if screenshot is not None:
            page.screenshot(path=str(screenshot), full_page=True)
        return problems
    finally:
        page.close()


@pytest.mark.slow
@pytest.mark.parametrize("width", [1400, 900])
def test_report_reads_well_in_chromium(browser, small_report, width, tmp_path):
    shot = tmp_path / f"report-{width}.png"
    assert page_problems(browser, small_report, width, shot) == []
    assert shot.stat().st_size > 20_000


@pytest.mark.slow
def test_report_has_contents_and_figures(browser, small_report):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    try:
        page.goto(small_report.as_uri(), wait_until="load")
        toc = page.eval_on_selector_all("nav.toc a", "els => els.map(e => e.textContent)")
        assert toc[:1] == ["Findings"] and "Provenance" in toc
        assert page.locator("figure img").count() >= 2          # ideal and dsp of yannier-fig6 at least
        page.locator("figure a.zoom").first.click()               # a click opens the capture full size
        assert page.evaluate("document.getElementById('zoom').open")
    finally:
        page.close()


def _broken_table_report(tmp_path: Path, monkeypatch, escaped: bool) -> Path:
    """A report holding Liu's `peak |U| [V]` table, with the one escaping place working or disabled."""
    import piezo_smc.compare.report.tables as tables
    if not escaped:
        monkeypatch.setattr(tables, "escape", lambda cell: "" if cell is None else str(cell))
    doc = Document("pipes")
    doc.add("## Table\n\n" + tables.md_table(["case", "peak |U| [V]"], [["|phi4| >= 9.08", "1.5"]]))
    doc.write(tmp_path / "pipes.md", tmp_path / "pipes.html")
    return tmp_path / "pipes.html"


def test_the_checks_catch_an_unescaped_pipe(browser, tmp_path, monkeypatch):
    assert page_problems(browser, _broken_table_report(tmp_path, monkeypatch, escaped=True), 900) == []
    problems = page_problems(browser, _broken_table_report(tmp_path, monkeypatch, escaped=False), 900)
    assert any(p.startswith("raw table text: | case | peak |U| [V] |") for p in problems), problems


@pytest.mark.slow
def test_summary_tables_keep_their_columns(small_report):
    """The markdown beside the page: a pipe left in a cell would silently shift or drop cells."""
    from test_report_layout import table_rows
    tables = table_rows((small_report.parent / "summary.md").read_text())
    assert tables
    for table in tables:
        assert {len(r) for r in table} == {len(table[0])}, table[0]
