"""The report's structure from synthetic rows (no simulation): sections in reading order,
custom runs showing only what they have, tables that never split a row on a pipe."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS, Outcome, custom
from piezo_smc.compare.cases.references import Sine
from piezo_smc.compare.cases.rows import BudgetRow, Ensemble, RunRow, Stat, Variant
from piezo_smc.compare.report.build import SWEEP_FIGURES, ReportContent, build_report
from piezo_smc.compare.run.registry import SYSTEMS
from piezo_smc.plants.pea import PlantParams

PAPER = {"yannier-fig6": "dsp", "yannier-fig7": "dsp", "yannier-fig8": "analog"}


def png(path: Path) -> Path:
    from PIL import Image
    Image.new("RGB", (64, 40), "black").save(path)
    return path


def row(exp: str, real: str, pp: float, ref_pp: float = 10e-6, variant: Variant = Variant(), **extra) -> RunRow:
    """A synthetic run row (`extra`: e.g. ``ensemble=``, ``delay_band=``)."""
    e = EXPERIMENTS.get(exp)
    paper_pp, paper_pct = e.paper_figures(real) if e else (None, None)
    return RunRow(experiment=exp, realization=real, variant=variant, reference_pp_m=ref_pp, error_pp_m=pp,
                  error_pct=100 * pp / ref_pp, paper_error_pp_m=paper_pp, paper_error_pct=paper_pct, error_rms_m=None,
                  error_max_abs_m=None, true_error_pp_m=None, seed=1, noise_onset_s=0.0, startup_s=0.0,
                  duration_s=1.0, wall_s=1.0, solver="", settings={}, **extra)


def stat(mean: float, std: float, low: float | None = None, high: float | None = None) -> Stat:
    """A statistic of `mean` +- `std` (min..max: `low`..`high`, default the mean)."""
    return Stat(mean, std, None, mean if low is None else low, mean if high is None else high)


def ensemble_of(n: int, pp: Stat, pct: Stat | None = None) -> Ensemble:
    """An ensemble of `n` seeds with the pp error's statistic `pp` (and the error %'s `pct`)."""
    none = Stat(None, None, None, None, None)
    return Ensemble(n, tuple(range(1, n + 1)), "every seed", "+-1 sigma", pp, pct or none, none)


def yannier_rows() -> list[RunRow]:
    rows = []
    for exp, pps in {"yannier-fig6": (50e-9, 60e-9, 104e-9), "yannier-fig8": (49e-9, 50e-9, 150e-9)}.items():
        ref = EXPERIMENTS[exp].reference.pp
        rows += [row(exp, real, pp, ref) for real, pp in zip(("ideal", "analog", "dsp"), pps)]
    return rows


def headings(markdown_text: str) -> list[str]:
    return re.findall(r"^(#{1,6} .*)$", markdown_text, re.MULTILINE)


def test_sections_in_reading_order(tmp_path):
    rows = yannier_rows()
    scopes = [(r, png(tmp_path / f"{r.experiment}_{r.realization}.png")) for r in rows]
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text(json.dumps({"rows": [
        row("sine-1Hz", "dsp", 120e-9, variant=Variant(frequency_hz=1.0)).to_dict()]}))
    png(sweep / SWEEP_FIGURES[0][0])

    liu = Outcome("liu-fig13", [], [png(tmp_path / "liu-fig13.png")], "### liu-fig13 -- IVSC\n\nA table.")

    budget = [BudgetRow(rows[2].experiment, rows[2].realization, "as built", rows[2], 0.0)]
    beat = replace(rows[2], ensemble=ensemble_of(8, stat(60e-9, 2e-9)))
    summary = build_report(tmp_path, ReportContent(rows, [EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig8"]], scopes,
                           budget_rows=budget, plant=PlantParams(), beats={("as in the main table", "dsp"): beat},
                           systems=[(SYSTEMS["liu"], [liu], "### Liu audit\n")],
                           extra_sections=[("Bill of materials", "the BOM", [("schematic", png(tmp_path / "s.png"))])],
                           sweep=sweep))
    text = (tmp_path / "summary.md").read_text()
    h2 = [h for h in headings(text) if h.startswith("## ")]
    assert h2 == ["## Findings", "## Experiments", "## Error budget: one change at a time",
                  "## Heartbeat: sensitivity to the assumed beat (fig11)",
                  "## Sweep: where does the DSP meet the circuit?",
                  "## Verification", "## Liu et al. (2005): piezo + voice-coil dual-stage positioner", "## Provenance"]
    assert headings(text)[0] == "# piezo-smc " + headings(text)[0].split(" ", 2)[2]    # one h1, first
    assert text.index("### liu-fig13") > text.index("## Liu et al.")               # Liu under its own h2
    assert "![dsp: 104.0 nm pp" in text and "](yannier-fig6_dsp.png)" in text   # captions carry the pp
    html = (tmp_path / "report.html").read_text()
    assert html.count('<nav class="toc">') == 1 and html.count("data:image/png;base64,") == 10
    assert "analog vs DSP" in headings(text)[0]
    assert "yannier-fig6" in summary and "104.0" in summary


def test_a_custom_run_shows_only_what_it_has(tmp_path):
    exp = custom(Sine(20e-6, 10.0))
    rows = [row("custom", "ideal", 50e-9, 20e-6), row("custom", "dsp", 40.2e-6, 20e-6)]   # dsp: 201 %
    build_report(tmp_path, ReportContent(rows, [exp], [(r, png(tmp_path / f"{r.realization}.png")) for r in rows]))
    text = (tmp_path / "summary.md").read_text()
    assert "analog vs DSP" not in text and "calibrat" not in text.lower()
    assert "sim/paper" not in text and "dsp/analog" not in text and "paper [nm]" not in text
    assert "Against the paper" not in text and "ratios" not in text
    assert "| 201 |" in text and "201." not in text


def test_a_user_s_run_reads_as_theirs(tmp_path):
    """A --reference run with all three realizations, the DSP at 30 %: named from its spec everywhere, no paper
    wording or 18-times section, the DSP's cell flagged with the stated threshold."""
    from piezo_smc.compare.cases.references import Triangle, parse_reference
    from piezo_smc.compare.report.findings import LARGE_ERROR_PCT
    exp = custom(parse_reference("triangle:pp=20e-6,f=5"))
    assert exp.reference == Triangle(20e-6, 5.0) and exp.description == "triangle 20 um pp, 5 Hz"
    rows = [row("custom", real, pp, 20e-6) for real, pp in (("ideal", 90e-9), ("analog", 91e-9), ("dsp", 6e-6))]
    summary = build_report(tmp_path, ReportContent(rows, [exp], [(r, png(tmp_path / f"{r.realization}.png")) for r in rows]))
    text = (tmp_path / "summary.md").read_text()
    assert "### triangle 20 um pp, 5 Hz" in text and "| triangle 20 um pp, 5 Hz |" in text
    assert "custom" not in text.replace("custom_", "") and "Triangle(" not in text
    assert "paper" not in text.lower() and "18 times" not in text and "fig6" not in text
    assert "| 6000.0 (**large**) | 30.0 |" in text and f"above {LARGE_ERROR_PCT:g} % of the reference's pp" in text
    assert "| 90.0 | 0.450 |" in text                              # the ideal loop's cell: not flagged
    head = summary.splitlines()[0].split()
    assert head[0] == "experiment" and "paper" not in head and "sim/paper" not in head
    assert summary.splitlines()[2].startswith("triangle 20 um pp, 5 Hz")


def table_rows(markdown_text: str) -> list[list[str]]:
    """Every table in `markdown_text` as lists of rows split at unescaped pipes."""
    tables, current = [], []
    for line in markdown_text.splitlines() + [""]:
        if line.startswith("|"):
            current.append([c for c in re.split(r"(?<!\\)\|", line)[1:-1]])
        elif current:
            tables.append(current)
            current = []
    return tables


def test_every_table_row_has_its_header_s_cells(tmp_path):
    """A pipe in a cell (Liu's `|phi4|`, `peak |U| [V]`) must not add a column anywhere."""
    rows = yannier_rows()
    rows[0] = replace(rows[0], realization="ideal |fast|")
    from piezo_smc.compare.report.tables import md_table
    extra = ("Pipes", md_table(["quantity", "peak |U| [V]"], [["|phi4| >= 9.08", "1.5"]]), [])
    build_report(tmp_path, ReportContent(rows, [EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig8"]], [],
                 extra_sections=[extra]))
    tables = table_rows((tmp_path / "summary.md").read_text())
    assert len(tables) >= 4
    for table in tables:
        assert {len(r) for r in table} == {len(table[0])}, table[0]


@pytest.mark.parametrize("width", [100, 60])
def test_terminal_summary_fits_and_aligns(width):
    from piezo_smc.compare.report.build import terminal_summary
    rows = [replace(r, ensemble=ensemble_of(8, stat(r.error_pp_m, 1.5e-9, r.error_pp_m - 3e-9, r.error_pp_m + 3e-9)))
            for r in yannier_rows()]
    lines = terminal_summary(rows, width).splitlines()
    table = [line for line in lines if not line.startswith("(")]
    assert max(len(line) for line in lines) <= width
    assert len({len(line.rstrip()) for line in table}) == 1          # every line as wide: aligned columns
    assert lines[0].split()[:2] == ["experiment", "ref"] and lines[3].startswith("yannier-fig8")
    assert ("150.0±1.5" in lines[3]) == (width >= 100)               # narrower: right-hand columns dropped


@pytest.mark.parametrize("seeds, text", [([], ""), ([1], "1"), ([1, 2, 3], "1-3"), ([1, 2, 3, 5, 7, 8], "1-3, 5, 7-8"),
                                         (list(range(1, 385)), "1-384")])
def test_provenance_states_the_seeds_as_runs(seeds, text):
    from piezo_smc.compare.report.build import seed_ranges
    assert seed_ranges(seeds) == text


def test_the_heartbeat_s_first_row_is_the_main_table_s():
    """'as in the main table' shows the main table's fig11 ensembles (their own seed counts), not the heartbeat
    variants' smaller ensemble of the same beat."""
    from piezo_smc.compare.cases.heartbeat import VARIANTS
    from piezo_smc.compare.report.sections import heartbeat_markdown

    def ens(mean, std, n):
        return ensemble_of(n, stat(mean, std))
    main = [row("yannier-fig11", "dsp", 4745.2e-9, 21.7e-6, ensemble=ens(4745.2e-9, 9.4e-9, 64)),
            row("yannier-fig11", "ideal", 60e-9, 21.7e-6, ensemble=ens(60e-9, 2e-9, 8))]
    beats = {(label, r): row("yannier-fig11", r, 1e-6, ensemble=ens(4742.2e-9 + k * 1e-9, 6.5e-9, 8))
             for k, (label, _, _) in enumerate(VARIANTS) for r in ("ideal", "dsp")}
    text = heartbeat_markdown(beats, main)
    assert f"| {VARIANTS[0][0]} | 60.0 ± 2.0 | 4745.2 ± 9.4 |" in text
    assert f"| {VARIANTS[1][0]} | 4743.2 ± 6.5 | 4743.2 ± 6.5 |" in text
    assert "main table: dsp 64, ideal 8; variants: dsp 8, ideal 8" in text


def test_the_static_offset_is_in_the_findings(tmp_path):
    """The circuit's offset at rest (`verify`'s static error) sits in the findings, beside the pp headline it
    is larger than, and in summary.json."""
    from piezo_smc.compare.cases.acceptance import StaticError
    static = StaticError("tl07x", 3e-3, 10e-3, 200e-12, 335e-9, 2790e-9, (("U2A", "phi_summer", -70e-9 / 1e-3),))
    rows = yannier_rows()
    build_report(tmp_path, ReportContent(rows, [EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig8"]], [], static=static))
    text = (tmp_path / "summary.md").read_text()
    findings = text[text.index("## Findings"):text.index("### Against the paper")]
    assert "**Static offset at rest**" in findings and "335 nm at 1 sigma (rss), 2790 nm worst case" in findings
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["static_offset"] == {"opamp": "tl07x", "rss_m": 335e-9, "worst_m": 2790e-9}


def test_the_dsp_design_space_is_a_section_of_its_own(tmp_path):
    """The DSP design space's section (`ReportContent.dsp_space`) is a top-level section after the findings, not a
    part of the verification."""
    from PIL import Image
    front = tmp_path / "front.png"
    Image.new("RGB", (64, 40), "white").save(front)
    section = ("The DSP design space", "the front's table", [("the front", front)])
    extra = ("Bill of materials", "the BOM", [])
    build_report(tmp_path, ReportContent(yannier_rows(), [EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig8"]],
                                         [], dsp_space=[section], extra_sections=[extra]))
    text = (tmp_path / "summary.md").read_text()
    assert text.index("## Findings") < text.index("## The DSP design space") < text.index("## Verification")
    assert "### The DSP design space" not in text
    assert "the front" in (tmp_path / "report.html").read_text()
