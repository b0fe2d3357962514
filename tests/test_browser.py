"""The report read in a real browser: headless Chromium (Debian's, /usr/bin/chromium) driven by Playwright.

One small run (ideal + DSP on yannier-fig6, no budget) is shared by the tests. The
checks: every image decoded, no raw `|`-table text, one h1 and no skipped heading
level, no horizontal overflow of the page at 900 px, every link and anchor resolves;
and the layout measured at 900 and 1400 px (`LAYOUT`): no table or figure wider than its
box, an experiment's captures in one row, drawn at 2x. If Chromium cannot start, the tests FAIL with the reason: a skip would pass CI
without a browser. `make test` installs Chromium (Makefile `test-deps`); never
`playwright install`. `PIEZO_SMC_REPORT=results/report.html pytest tests/test_browser.py`
checks an existing report (e.g. the full `make run`) instead of the small run.
"""

from __future__ import annotations

import os
import re
from dataclasses import replace
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest
from PIL import Image

import piezo_smc.compare.report.html as html
from piezo_smc.compare.cases.rows import BudgetRow, DelayBand, Ensemble, Stat
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cli.main import main
from piezo_smc.compare.report.build import ReportContent, build_report, error_spans, scope_figures
from piezo_smc.compare.report.html import Document, Figure
from piezo_smc.compare.report.tables import md_table
from piezo_smc.laws.result import TrackingResult
from piezo_smc.plants.pea import PlantParams

from test_report_layout import row, table_rows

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
    tables = table_rows((small_report.parent / "summary.md").read_text())
    assert tables
    for table in tables:
        assert {len(r) for r in table} == {len(table[0])}, table[0]


# ----------------------------------------------------------------------------- layout, measured
# At 900 and 1400 px: no table wider than its box, no figure outside its box, an experiment's captures in one
# row, captures drawn at 2x their shown size. On two reports: one built from synthetic rows (four
# realizations, the widest cells a run writes: ensembles, delay bands, flags; real captures drawn from
# synthetic traces; a schematic with its SVG), and the small real run above.
WIDTHS = (900, 1400)
#: What the page measures: every table against the box that holds it (its scroll wrapper) and the page's
#: content column; every figure's image against its figure and the figure against its group; the tops of
#: each capture row's figures; each capture's natural width against its shown width.
LAYOUT = """() => {
  const out = [], column = document.body.getBoundingClientRect();
  const right = column.right - parseFloat(getComputedStyle(document.body).paddingRight);
  document.querySelectorAll('table').forEach((t, i) => {
    const box = t.parentElement.getBoundingClientRect(), r = t.getBoundingClientRect();
    const name = t.querySelector('th') ? t.querySelector('th').textContent : String(i);
    if (r.width > box.width + 0.5 || r.right > right + 0.5)
      out.push(`table ${i} ('${name}...') is ${Math.round(r.width)} px wide in a ${Math.round(box.width)} px box`);
  });
  document.querySelectorAll('figure').forEach((f, i) => {
    const img = f.querySelector('img').getBoundingClientRect(), fig = f.getBoundingClientRect();
    const group = f.parentElement.getBoundingClientRect();
    if (img.right > fig.right + 0.5 || img.left < fig.left - 0.5 || fig.right > group.right + 0.5 || fig.right > right + 0.5)
      out.push(`figure ${i} (${f.querySelector('img').alt.slice(0, 40)}) overflows its box`);
  });
  document.querySelectorAll('.figs.row').forEach((g, i) => {
    const tops = new Set([...g.querySelectorAll('figure')].map(f => Math.round(f.getBoundingClientRect().top)));
    if (tops.size !== 1) out.push(`capture row ${i}: its ${g.children.length} figures sit on ${tops.size} rows`);
    g.querySelectorAll('img').forEach(img => {
      if (img.naturalWidth < 2 * img.getBoundingClientRect().width - 1)
        out.push(`capture ${img.alt.slice(0, 40)}: ${img.naturalWidth} px drawn for ${Math.round(img.getBoundingClientRect().width)} px shown`);
    });
  });
  return out;
}"""
REALIZATIONS = ("ideal", "analog", "dsp", "dsp-best")


def _ensemble(mean: float, ref_pp: float, n: int = 64) -> Ensemble:
    stats = Stat(mean, 0.07 * mean, 0.07 * mean / n ** 0.5, 0.8 * mean, 1.3 * mean)
    pct = Stat(*(100 * v / ref_pp for v in (stats.mean, stats.std, stats.se, stats.min, stats.max)))
    return Ensemble(n, tuple(range(1, n + 1)), "plain mean", "+-1 sigma", stats, pct, Stat(None, None, None, None, None))


@pytest.fixture(scope="module")
def synthetic_report(tmp_path_factory) -> Path:
    """A report with the findings of four realizations on two experiments, their captures, the budget and a
    schematic with its SVG: every table a run's findings write, at its widest."""
    stage = tmp_path_factory.mktemp("layout")
    (stage / "figures").mkdir()
    t = np.arange(0, 1.5, 1e-5)
    rows, runs = [], []
    for name, pps in {"yannier-fig6": (52e-9, 58e-9, 104.4e-9, 90e-9), "yannier-fig10": (49.6e-9, 50.1e-9, 1028e-9, 800e-9)}.items():
        e = EXPERIMENTS[name]
        ref = e.reference(t)
        for real, pp in zip(REALIZATIONS, pps):
            extra = {"ensemble": _ensemble(pp, e.reference.pp)}
            if real == "dsp":
                extra["delay_band"] = DelayBand((0.0, 0.2, 0.5, 1.0), (70.6e-9, pp, 1.5 * pp, 3e-6), (None,) * 4,
                                                (1.0, 2.0, 3.0, 8.66), (None,) * 4)
            rows.append(replace(row(name, real, pp, e.reference.pp, **extra), error_rms_m=pp / 4))
            error = 0.5 * pp * np.sin(2 * np.pi * 7 * t)
            runs.append((e, real, TrackingResult(t, ref, ref + error, ref + error, 0 * t)))
    scopes = list(zip(rows, scope_figures(stage / "figures", runs, error_spans(runs), "noise seed 1")))
    budget = [BudgetRow(r.experiment, r.realization, v, r, d) for r in rows if r.realization == "dsp"
              for v, d in (("as built", 0.0), ("ideal ADC (re-designed)", -12e-9), ("100 kHz (re-designed)", -40e-9))]
    schematic = stage / "controller.png"
    Image.new("RGB", (1500, 900), "white").save(schematic, dpi=(150, 150))     # as circuits.schematics draws it
    (stage / "controller.svg").write_text("<svg xmlns='http://www.w3.org/2000/svg' width='10' height='10'/>")
    build_report(stage, ReportContent(rows, [EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig10"]], scopes,
                 budget_rows=budget, plant=PlantParams(),
                 extra_sections=[("Schematics", "The controller.", [("the controller", schematic)])]))
    return stage / "report.html"


def layout_problems(browser, report: Path, width: int) -> list[str]:
    page = browser.new_page(viewport={"width": width, "height": 1000})
    try:
        page.goto(report.as_uri(), wait_until="load")
        return page.evaluate(LAYOUT)
    finally:
        page.close()


@pytest.mark.parametrize("width", WIDTHS)
def test_synthetic_report_fits_at_every_width(browser, synthetic_report, width):
    assert layout_problems(browser, synthetic_report, width) == []
    assert page_problems(browser, synthetic_report, width) == []                       # links, headings, page


def test_the_measure_sees_a_wide_table_and_a_broken_row(browser, tmp_path, monkeypatch):
    """The same measure on a page whose table cannot wrap and whose capture row wraps: both found."""
    png = tmp_path / "a.png"
    Image.new("RGB", (1280, 920), "black").save(png, dpi=(200, 200))
    doc = Document("wide")
    doc.add("## Table\n\n" + md_table([f"column-{i}-unbreakable" for i in range(12)], [["x" * 20] * 12]))
    doc.figures([Figure(f"capture {i}", png) for i in range(3)], row=True)
    monkeypatch.setattr(html, "STYLE", html.STYLE + ".figs.row { grid-template-columns: repeat(2, 1fr); }")
    doc.write(tmp_path / "wide.md", tmp_path / "wide.html")
    problems = layout_problems(browser, tmp_path / "wide.html", 900)
    assert any(p.startswith("table 0 ('column-0-unbreakable...') is") for p in problems), problems
    assert "capture row 0: its 3 figures sit on 2 rows" in problems


def test_the_report_s_own_figures_are_drawn_at_twice_their_shown_size(synthetic_report):
    pngs = sorted((synthetic_report.parent / "figures").glob("*.png"))
    assert len(pngs) == 2 * len(REALIZATIONS) + 1                        # the captures and the budget chart
    for png in pngs:
        with Image.open(png) as image:
            assert image.size == tuple(2 * v for v in html.display_size(png.read_bytes())), png.name


@pytest.mark.slow
@pytest.mark.parametrize("width", WIDTHS)
def test_a_real_run_s_report_fits(browser, small_report, width):                
    assert layout_problems(browser, small_report, width) == []
