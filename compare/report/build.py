"""The run's report: summary.json, summary.md and report.html (the results folder itself: `compare.run.output`).

`build_report` lays the report out for reading: findings first (the table, what
lands within the stated tolerance of the paper, the ratios), then one section per
experiment with its realizations' scope captures side by side, the error budget,
the sweep, verification, each system with scripted experiments (Liu et al.), and the provenance.
`terminal_summary` is the compact table printed at the end of `run`.
"""

from __future__ import annotations

import datetime
import json
import platform
import subprocess
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

from piezo_smc.compare.cases.experiments import CALIBRATION_EXPERIMENT, CALIBRATION_REALIZATION, EXPERIMENTS
from piezo_smc.compare.cases.rows import BudgetRow, GapRow, RunRow
from piezo_smc.compare.report import lawcheck
from piezo_smc.compare.report.findings import (agreement_markdown, bounds_footnote, ensemble_note, markdown_table,
                                               pct_spread, printed, ratio_markdown, row_bounds, sim_over_paper)
from piezo_smc.compare.report.figures import error_span, scope_figure, spectrum_figure, sweep_figure
from piezo_smc.compare.report.html import Document, Figure
from piezo_smc.compare.report.sections import budget_chart, budget_section, decomposition_markdown, heartbeat_markdown
from piezo_smc.compare.report.tables import delay_band, md_table, nm, pct, spread
from piezo_smc.compare.report.verification import static_markdown


def package_version() -> str:
    """The installed piezo-smc version."""
    try:
        return metadata.version("piezo-smc")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def write_json(path: Path, rows: list[dict[str, Any]], ngspice: str | None, extra: dict | None = None) -> None:
    """summary.json: {"version", "ngspice", "rows", ...extra}; `rows` as JSON holds them (`RunRow.to_dict`)."""
    doc = {"version": package_version(), "ngspice": ngspice, "rows": rows, **(extra or {})}
    path.write_text(json.dumps(doc, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")




# ----------------------------------------------------------------------------- provenance
def source_commit() -> str:
    """The git commit of the source tree this package runs from ("+dirty" with local edits)."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return head + ("+dirty" if dirty else "")


def _settings(rows: Iterable[RunRow], realization: str, key: str) -> str:
    values = {str(r.settings.get(key)) for r in rows if r.realization == realization and r.settings.get(key) is not None}
    return ", ".join(sorted(values)) or "-"


def provenance(rows: list[RunRow], ngspice: str | None, plant=None, params_file: str | None = None,
               other_seeds: Iterable[int] = ()) -> dict[str, str]:
    """What a reader needs to reproduce the run: date, commit, versions, solver settings, inputs (`other_seeds`:
    the noise seeds of the scripted experiments' rows, `compare.cases.experiments.Outcome.seeds`)."""
    seeds = sorted({s for r in rows if r.ensemble for s in r.ensemble.seeds} | set(other_seeds))
    one_draw = "one draw per run" + ("" if plant is None else f" (seed {plant.sensor.noise_seed:g})")
    return {
        "date (UTC)": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S"),
        "commit": source_commit(),
        "piezo-smc version": package_version(),
        "Python": platform.python_version(),
        "ngspice": ngspice or "not used",
        "analog op-amp model": _settings(rows, "analog", "opamp"),
        "analog max step [s]": _settings(rows, "analog", "max_step_s"),
        "DSP sample rate [Hz]": _settings(rows, "dsp", "sample_rate_hz"),
        "DSP compute delay [samples]": _settings(rows, "dsp", "delay_samples"),
        "parameters file": params_file or "none (the defaults; `piezo-smc params` lists them)",
        "sensor noise RMS": "-" if plant is None else f"{plant.sensor.noise_rms * 1e9:.3f} nm",
        "noise seeds": seed_ranges(seeds) or one_draw,
    }


def seed_ranges(seeds: Sequence[float]) -> str:
    """Sorted seeds as runs, e.g. ``1-384`` or ``1-8, 11``; "" for none."""
    runs: list[list[float]] = []
    for s in seeds:
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    return ", ".join(f"{a:g}" if a == b else f"{a:g}-{b:g}" for a, b in runs)


def provenance_section(doc: Document, facts: dict[str, str]) -> None:
    """The provenance block, last in a report."""
    doc.add("## Provenance\n\n" + md_table(["what", "value"], list(facts.items()), align="ll"))


# ----------------------------------------------------------------------------- terminal
def terminal_summary(rows: list[RunRow], width: int = 100, names: dict[str, str] | None = None) -> str:
    """The compact aligned table printed at the end of `run`: pp error [nm] per realization, and
    sim/paper; columns that do not fit `width` are dropped from the right; `names`: the experiments'
    shown names (`shown_name`)."""
    rows = [r for r in rows if r.error_pp_m is not None and r.reference_pp_m is not None]
    if not rows:
        return ""
    reals = list(dict.fromkeys(r.name for r in rows))
    by = {(r.experiment, r.name): r for r in rows}
    head = ["experiment", "ref [um]", "paper [nm]"] + [f"{real} [nm]" for real in reals] + ["sim/paper"]
    lines = []
    for exp in dict.fromkeys(r.experiment for r in rows):
        paper = next((r for r in rows if r.experiment == exp and r.paper_error_pp_m is not None), None)
        ratio = paper and sim_over_paper(paper)
        figure = printed(exp, rows)
        cells = [(names or {}).get(exp, exp), f"{by[next(k for k in by if k[0] == exp)].reference_pp_m * 1e6:.2f}",
                 "-" if figure is None else f"{nm(figure[0])} {figure[2]}"]
        for real in reals:
            r = by.get((exp, real))
            cells.append("-" if r is None else "LOST" if r.tracking_lost
                         else spread(r, "error_pp_m", 1e9, 1).replace(" ± ", "±") + (" (bound)" if row_bounds(r) else ""))
        cells.append("-" if not ratio else f"{ratio[0]:.2f}")
        lines.append(cells)
    shown = [i for i in range(len(head)) if i < 2 or any(c[i] != "-" for c in lines)]     # no empty paper columns
    head, lines = [head[i] for i in shown], [[c[i] for i in shown] for c in lines]
    widths = [max(len(c[i]) for c in [head] + lines) for i in range(len(head))]
    keep = len(head)
    while keep > 2 and sum(widths[:keep]) + 2 * (keep - 1) > width:
        keep -= 1
    def fmt(cells):
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells[:keep], widths)))
    note = "" if not any("±" in c for line in lines for c in line) else "\n(± one sigma over the noise ensemble)"
    return ("\n".join([fmt(head), "  ".join("-" * w for w in widths[:keep])] + [fmt(c) for c in lines]) + note + "\n"
            + bounds_footnote(rows, names, flag="(bound)"))


# ----------------------------------------------------------------------------- the report
def title(rows: list[RunRow]) -> str:
    """The report's title: "analog vs DSP" only when both ran."""
    reals = [r for r in dict.fromkeys(row.name for row in rows if row.error_pp_m is not None)]
    what = "analog vs DSP" if {"analog", "dsp"} <= set(reals) else (", ".join(reals) or "results")
    return f"piezo-smc {package_version()}: {what}"


def shown_name(experiment) -> str:
    """The name a reader sees: a paper's experiment by its name, the user's own (`--reference`) by its
    description, the reference in words (`compare.cases.references.describe`)."""
    return experiment.name if experiment.name in EXPERIMENTS else experiment.description


def _caption(row: RunRow) -> str:
    """A capture's caption: the realization's pp error (an ensemble's mean ± sigma and min..max, said so)."""
    n = row.ensemble.n if row.ensemble else 1
    text = f"{row.name}: {spread(row, 'error_pp_m', 1e9, 1, extremes=True)} nm pp ({pct(row.error_pct)} %)"
    if n > 1:
        text += f", mean ± sigma (min..max) of {n} noise seeds"
    if row.tracking_lost:
        text += ", no tracking"
    if row.paper_error_pp_m is not None:
        text += f"; paper {nm(row.paper_error_pp_m)} nm"
    if row.delay_band:
        text += f"; {delay_band(row)}"
    return text


def experiment_sections(doc: Document, experiments: Sequence, scopes: Sequence[tuple[RunRow, Path]],
                        spectra: dict[str, Path] | None = None) -> None:
    """One h3 per experiment: what it is, its realizations' scope captures in one row, and their error spectra
    on one axis (`spectra`: experiment name -> PNG, where drawn)."""
    if not scopes:
        return
    doc.add("## Experiments\n\nEach capture: channel 1 the reference (yellow, dashed) over channel 2 the measured "
            "position (green), on one scale and one zero (the marker 1,2 at the left); channel 3 the error (blue), "
            "on one scale for all of an experiment's captures, so that their errors compare by eye. A capture "
            "shows one noise draw (named in its title); its caption has the ensemble's numbers. Click a capture "
            "for full size.")
    for e in experiments:
        mine = [(row, path) for row, path in scopes if row.experiment == e.name]
        if not mine:
            continue
        if e.name not in EXPERIMENTS:
            doc.add(f"### {shown_name(e)}\n\nYour reference (`--reference`): {e.description}; evaluated after "
                    f"{e.startup:g} s of {e.duration:g} s.")
        else:
            paper = ("" if e.paper_error_pp is None else
                     f" The paper: {nm(e.paper_error_pp)} nm pp ({pct(e.paper_error_pct)} %) on the {e.paper_realization}.")
            figure = "" if e.figure in ("", "-") else f" ({e.figure})"
            doc.add(f"### {e.name}{figure}\n\n{e.description}; evaluated after {e.startup:g} s of "
                    f"{e.duration:g} s.{paper}")
        doc.figures([Figure(_caption(row), path) for row, path in mine], row=True)
        if (spectra or {}).get(e.name):
            doc.figures([Figure("the error's amplitude spectrum of each realization (the captures' noise draw; a "
                                "sine of amplitude A on a 1 Hz bin reads A)", spectra[e.name])], single=True)


def sweep_table(rows: list[RunRow]) -> str:
    """The sweep's points: which sweep, realization, frequency, sample rate, pp error (± one sigma over its
    seeds), %, seeds, wall time."""
    body = [["sample rate" if r.variant.sample_rate_hz else "frequency", r.realization,
             f"{r.variant.frequency_hz:g}", f"{r.variant.sample_rate_hz:g}" if r.variant.sample_rate_hz else "-",
             spread(r, "error_pp_m", 1e9, 1), pct_spread(r), str(r.ensemble.n if r.ensemble else 1),
             f"{r.wall_s:.2f}"] for r in rows]
    return md_table(["sweep", "realization", "frequency [Hz]", "sample rate [Hz]", "pp error [nm]", "error [%]",
                     "seeds", "wall [s]"], body)


#: A sweep in the run's folder (written by `piezo-smc sweep --out DIR/sweep`) goes into the report.
SWEEP_FOLDER = "sweep"
SWEEP_NOTE = ("The frequency sweep's DSP runs at 10 kHz; the sample-rate sweep runs at 1 Hz, its analog line is the "
              "frequency sweep's 1 Hz analog point (so the two sweeps are coupled there). A point with noise is the "
              "mean over its seeds (`seeds`), ± one sigma; its figure draws the sigma as an error bar.")
SWEEP_FIGURES = (("sweep_frequency.png", "error vs reference frequency"),
                 ("sweep_sample_rate.png", "DSP error vs sample rate, the analog circuit as the line to meet"))


def sweep_section(doc: Document, folder: Path | None, level: int = 2) -> None:
    """The sweep held in `folder` (sweep.json and its figures), when there is one."""
    if folder is None or not (Path(folder) / "sweep.json").is_file():
        return
    rows = [RunRow.from_dict(r) for r in json.loads((Path(folder) / "sweep.json").read_text())["rows"]]
    doc.add(f"{'#' * level} Sweep: where does the DSP meet the circuit?\n\n" + SWEEP_NOTE + "\n\n" + sweep_table(rows))
    doc.figures([Figure(caption, Path(folder) / name) for name, caption in SWEEP_FIGURES
                 if (Path(folder) / name).is_file()])


def error_spans(runs: Sequence[tuple[Any, str, Any]]) -> dict[str, float]:
    """{experiment name: the largest pp error [m] of its (experiment, realization, `TrackingResult`) runs after
    its start-up}: the span each experiment's shared error scale must hold."""
    spans: dict[str, float] = {}
    for exp, _, result in runs:
        spans[exp.name] = max(spans.get(exp.name, 0.0), error_span(result, exp.startup))
    return spans


def scope_figures(folder: Path, runs: Sequence[tuple[Any, str, Any]], spans: dict[str, float] | None = None,
                  trace: str = "") -> list[Path]:
    """One oscilloscope-style capture per (experiment, realization, `TrackingResult`), into
    `folder`/EXPERIMENT_REALIZATION.png; `spans`: each experiment's shared error span [m] (`error_spans`;
    default: the captures given); `trace`: the draw shown, e.g. "noise seed 1"."""
    spans = spans or error_spans(runs)
    out = []
    for exp, real, result in runs:
        figure = "" if exp.figure in ("", "-") else f" ({exp.figure})"
        out.append(scope_figure(result, f"{shown_name(exp)}{figure} - {real}", exp.startup,
                                folder / f"{exp.name}_{real}.png", spans[exp.name], trace))
    return out


def _pct_sigma(row: RunRow) -> float:
    """A sweep row's error % sigma over its seeds (0 for one run)."""
    stats = row.ensemble.error_pct if row.ensemble and row.ensemble.n > 1 else None
    return (stats.std if stats else None) or 0.0


def spectra_figure(folder: Path, runs: Sequence[tuple[Any, str, Any]]) -> Path:
    """The error spectra of one experiment's (experiment, realization, `TrackingResult`) runs on one axis,
    over its evaluated window, into `folder`/EXPERIMENT_spectra.png."""
    exp = runs[0][0]
    errors = {real: (r.time[r.time >= exp.startup], r.error[r.time >= exp.startup]) for _, real, r in runs}
    return spectrum_figure(errors, f"{shown_name(exp)}: error amplitude spectrum of each realization (the captures' "
                           "draw)", folder / f"{exp.name}_spectra.png")


def write_sweep(stage: Path, rows: list[RunRow], freq_rows: list[RunRow], rate_rows: list[RunRow],
                ngspice: str | None, plant, pp: float) -> None:
    """The sweep's two figures and its page (`stage`/sweep.md, sweep.html) from its rows (`rows` = the
    frequency rows, then the sample-rate rows; `pp`: the swept sine's pp [m])."""
    by_real: dict[str, list[float]] = {}
    sigma: dict[str, list[float]] = {}
    freqs = sorted({r.variant.frequency_hz for r in freq_rows})
    for r in sorted(freq_rows, key=lambda r: r.variant.frequency_hz):
        by_real.setdefault(r.realization, []).append(r.error_pct)
        sigma.setdefault(r.realization, []).append(_pct_sigma(r))
    if freq_rows:
        sweep_figure(freqs, by_real, "reference frequency [Hz]",
                     f"{pp * 1e6:g} µm pp sine: error vs frequency", stage / SWEEP_FIGURES[0][0], errors=sigma)
    if rate_rows:
        rates = [r.variant.sample_rate_hz / 1e3 for r in rate_rows]
        analog = next((r for r in freq_rows if r.realization == "analog" and r.variant.frequency_hz == 1.0), None)
        lines = {"analog circuit at 1 Hz": analog.error_pct} if analog else {}
        versus = " vs the analog circuit" if analog else " (no analog 1 Hz point to compare: give 1 among --frequencies)"
        sweep_figure(rates, {"dsp": [r.error_pct for r in rate_rows]}, "DSP sample rate [kHz]",
                     f"{pp * 1e6:g} µm pp 1 Hz sine: DSP{versus}", stage / SWEEP_FIGURES[1][0], lines,
                     errors={"dsp": [_pct_sigma(r) for r in rate_rows]})
    doc = Document(f"piezo-smc {package_version()} sweep")
    sweep_section(doc, stage)
    provenance_section(doc, provenance(rows, ngspice, plant))
    doc.write(stage / "sweep.md", stage / "sweep.html")


def _static_json(static) -> dict[str, Any]:
    """The static offset for summary.json: [m] at 1 sigma and worst case, or the reason there is none."""
    if isinstance(static, str):
        return {"reason": static}
    return {"opamp": static.opamp, "rss_m": static.rss, "worst_m": static.worst}


def _outcome_caption(experiment: str, png: Path) -> str:
    stem = png.stem.replace("_", " ")
    return experiment if stem == experiment else f"{experiment}: {stem}"


def _full_size(png: Path) -> Path | None:
    """The SVG drawn beside a PNG (a schematic), for the reader to zoom into; None without one."""
    svg = png.with_suffix(".svg")
    return svg if svg.is_file() else None


def system_sections(doc: Document, systems: Sequence[tuple]) -> None:
    """One h2 per system with scripted experiments: each outcome's section and figures, then its closing."""
    for system, outcomes, closing in systems:
        doc.add(f"## {system.title}: {system.subject}")
        for outcome in outcomes:
            doc.add(outcome.markdown)
            doc.figures([Figure(_outcome_caption(outcome.experiment, Path(p)), Path(p)) for p in outcome.figures],
                        single=True)
        doc.add(closing)


@dataclass(frozen=True)
class FrequencySection:
    """The frequency-domain section (`compare.run.frequency`, laid out by `compare.report.frequency`): its
    Markdown, its figures as (caption, PNG), and its JSON-ready summary (summary.json's "frequency")."""

    markdown: str
    figures: Sequence[tuple[str, Path]]
    summary: dict[str, Any]


@dataclass(frozen=True)
class ReportContent:
    """Everything one report shows (`build_report` writes it).

    rows : the reference runs' rows (the scripted experiments' are their outcomes', in `systems`); experiments :
    the reference runs (`Experiment`s); scopes : (row, PNG) per main run; budget_rows : the error budget's
    (`compare.run.budget.budget_rows`);
    dsp_options : the run's DSP options (the budget's DAC-step note), None without the DSP;
    decomposition : the DSP/analog gap's rows (`compare.run.budget.decomposition_rows`), after the findings;
    beats : the heartbeat's ensembles, {(variant, realization): row};
    systems : (`compare.cases.experiments.System`, its `Outcome`s, its closing markdown) per system with scripted experiments;
    dsp_space : the DSP design space's sections (`compare.report.dsp_space.sections`): (title, markdown,
        [(caption, PNG), ...]), each its own section after the gap's decomposition;
    extra_sections : (title, markdown, [(caption, PNG), ...]) rendered under "Verification";
    sweep : a folder holding a sweep (see `sweep_section`); ngspice : its version, None without the circuit;
    plant : for the noise seed/RMS; params_file : the run's --params file, None for the defaults;
    frequency : the frequency-domain section (`FrequencySection`), its summary under "frequency" in summary.json;
    static : the analog circuit's static offset at rest (`compare.cases.acceptance.StaticError`, or why there is
        none), in the findings and summary.json; None without the circuit;
    spectra : experiment name -> its error spectra's PNG (`spectra_figure`), under its captures;
    budget_chart : the budget's bar chart (`compare.report.sections.budget_chart` of `budget_rows`) when drawn
        already, else drawn here.
    """

    rows: Sequence[RunRow] = ()
    experiments: Sequence = ()
    scopes: Sequence[tuple[RunRow, Path]] = ()
    budget_rows: Sequence[BudgetRow] = ()
    dsp_options: dict[str, Any] | None = None
    decomposition: Sequence[GapRow] = ()
    beats: dict[tuple[str, str], RunRow] | None = None
    systems: Sequence[tuple] = ()
    dsp_space: Sequence[tuple[str, str, Sequence]] = ()
    extra_sections: Sequence[tuple[str, str, Sequence]] = ()
    sweep: Path | None = None
    ngspice: str | None = None
    plant: Any = None
    params_file: str | None = None
    frequency: FrequencySection | None = None
    static: Any = None
    spectra: dict[str, Path] | None = None
    budget_chart: Path | None = None


def build_report(stage: Path, content: ReportContent) -> str:
    """Write `stage`/summary.json, summary.md and report.html (and the budget's chart into `stage`/figures) from
    `content`; return `terminal_summary` of its main rows with the C-law check's lines."""
    shown = {e.name: shown_name(e) for e in content.experiments}
    main = [r for r in content.rows if r.experiment in shown]
    with_paper = any(r.paper_error_pp_m is not None for r in main)
    doc = Document(title(main) if main or not content.systems else
                   f"piezo-smc {package_version()}: " + ", ".join(system.title for system, _, _ in content.systems))
    if main:
        scope = "the paper's oscilloscope error channel" if with_paper else "an oscilloscope's error channel shows it"
        paper = ("; `paper` is the figure printed for the realization the paper measured (fig6-7 DSP, fig8-11 analog)"
                 if with_paper else "")
        doc.add(f"## Findings\n\npp tracking error after each experiment's start-up window (measured position, as "
                f"{scope}){paper}.")
        doc.add(markdown_table(main, shown))
        doc.add(ensemble_note(main))
        if content.params_file:
            doc.add(f"**Parameters from `{content.params_file}`** (`piezo-smc params --params "
                    f"{content.params_file}` lists them). The calibration was made with the defaults, so with "
                    "other parameters every row, fig8 included, is a prediction.")
        elif with_paper:
            noise = "" if content.plant is None else f" = {content.plant.sensor.noise_rms * 1e9:.3f} nm RMS"
            doc.add(f"One value is calibrated: `sensor.noise_rms`{noise}, on the ensemble mean of "
                    f"`{CALIBRATION_EXPERIMENT}` ({CALIBRATION_REALIZATION}, the paper's 50 nm pp), then frozen "
                    "(`piezo-smc calibrate` recomputes it); every other "
                    "number is a documented choice or a source value (`piezo-smc params` lists them), and every "
                    "other row is a prediction.")
        if content.static is not None:
            doc.add(static_markdown(content.static))
        doc.add(agreement_markdown(main, calibrated=not content.params_file))
        doc.add(ratio_markdown(main, shown))
    if content.decomposition:
        doc.add(decomposition_markdown(list(content.decomposition)))
    for heading, text, figures in content.dsp_space:
        doc.add(f"## {heading}\n\n{text}")
        doc.figures([Figure(c, Path(p)) for c, p in figures], single=True)
    experiment_sections(doc, content.experiments, content.scopes, content.spectra)
    if content.budget_rows:
        (stage / "figures").mkdir(exist_ok=True)
        doc.add(budget_section(list(content.budget_rows), content.plant, content.dsp_options))
        chart = content.budget_chart or budget_chart(list(content.budget_rows), stage / "figures" / "error_budget.png")
        doc.figures([Figure("error budget: each variant's pp error beside the as-built loop's (dashed), on seed 1",
                            chart)], single=True)
    if content.beats:
        doc.add(heartbeat_markdown(content.beats, main))
    checked_laws = lawcheck.markdown(main, list(content.budget_rows))
    if checked_laws:
        doc.add(checked_laws)
    if content.frequency:
        doc.add(content.frequency.markdown)
        doc.figures([Figure(c, Path(p)) for c, p in content.frequency.figures], single=True)
    sweep_section(doc, content.sweep)
    if content.extra_sections:
        doc.add("## Verification")
        for heading, text, figures in content.extra_sections:
            doc.add(f"### {heading}\n\n{text}")
            doc.figures([Figure(c, Path(p), _full_size(Path(p))) for c, p in figures], single=True)
    system_sections(doc, content.systems)
    scripted = [o for _, outcomes, _ in content.systems for o in outcomes]
    facts = provenance(list(content.rows), content.ngspice, content.plant, content.params_file,
                       [s for o in scripted for s in o.seeds])
    provenance_section(doc, facts)
    extra = {"params_file": content.params_file, "budget": [r.to_dict() for r in content.budget_rows],
             "decomposition": [r.to_dict() for r in content.decomposition], "provenance": facts}
    if content.static:
        extra["static_offset"] = _static_json(content.static)
    if content.frequency:
        extra["frequency"] = content.frequency.summary
    write_json(stage / "summary.json", [r.to_dict() for r in content.rows] + [r for o in scripted for r in o.rows],
               content.ngspice, extra)
    doc.write(stage / "summary.md", stage / "report.html")
    return terminal_summary(main, names=shown) + lawcheck.terminal(main, list(content.budget_rows))
