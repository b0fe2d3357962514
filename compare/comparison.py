"""The full comparison behind `piezo-smc run`: runs, traces, figures, summary, budget, report.

Everything is written into a staging folder that `compare.output.atomic_dir`
moves into place only when every run succeeded.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from compare import budget as bud
from compare.calibration import calibration_markdown
from compare.experiments import Experiment
from compare.figures import bar_chart, scope_figure
from compare.metrics import tracking_lost
from compare.html import write_html
from compare.report import markdown_table, package_version, ratio_markdown, write_json
from compare.runner import Task, run_tasks
from laws.smc_dob import DesignSpec
from plants.pea import PlantParams


@dataclass
class Plan:
    """What one `run` does."""

    experiments: list[Experiment]
    realizations: list[str]
    plant: PlantParams = field(default_factory=PlantParams)
    spec: DesignSpec = field(default_factory=DesignSpec)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    liu: list[str] = field(default_factory=list)
    liu_set: str | None = None
    budget: bool = True
    params_file: str | None = None


def ngspice_version() -> str | None:
    """ngspice's version when the analog realization is usable here, else None."""
    try:
        from circuits.ngspice import version
        return version()
    except Exception:       # noqa: BLE001 - any failure means: no ngspice to report
        return None


def _liu_job(job: tuple[str, Path, str | None]):
    from compare import liu
    name, out, parameter_set = job
    out.mkdir(parents=True, exist_ok=True)
    kwargs = {} if parameter_set is None else {"parameter_set": parameter_set}
    return liu.EXPERIMENTS[name](out, **kwargs)


def run_plan(plan: Plan, stage: Path, executor) -> str:
    """Run `plan` into `stage`; return the table printed at the end."""
    tasks = [Task(e, r, plan.plant, plan.spec, plan.options.get(r, {}))
             for e in plan.experiments for r in plan.realizations]
    names = [e.name for e in plan.experiments]
    extra = bud.budget_tasks(plan.plant, plan.spec, plan.realizations, plan.options, names) if plan.budget else []
    # a budget's "as built" run is a main-table run: reuse its row instead of simulating it twice
    unlabelled = [replace(t, label="") for t in extra]
    same = {i: tasks.index(u) for i, u in enumerate(unlabelled) if u in tasks}
    outcome = run_tasks(tasks + [t for i, t in enumerate(extra) if i not in same], executor)
    main, ran = outcome[:len(tasks)], iter(outcome[len(tasks):])
    budget = [(t, {**main[same[i]][1], "realization": t.realization + t.label}, None) if i in same else next(ran)
              for i, t in enumerate(extra)]

    traces, figs = stage / "traces", stage / "figures"
    traces.mkdir()
    figs.mkdir()
    figures: list[tuple[str, Path]] = []
    for task, row, result in main:
        stem = f"{task.experiment.name}_{task.realization}"
        result.to_csv(traces / f"{stem}.csv")
        paper_pp, _ = task.experiment.paper_figures(task.realization)
        title = f"{task.experiment.name} ({task.experiment.figure}) - {task.realization}"
        figures.append((title, scope_figure(result, title, task.experiment.startup, figs / f"{stem}.png", paper_pp)))
    rows = [row for _, row, _ in main]

    budget_rows = bud.budget_rows([row for _, row, _ in budget])
    budget_md = ""
    if budget_rows:
        budget_md = "## Error budget: one impairment removed at a time\n\n" + bud.budget_markdown(budget_rows)
        labels = list(dict.fromkeys(f"{r['experiment']} {r['realization']}" for r in budget_rows))
        variants = list(dict.fromkeys(r["variant"] for r in budget_rows))
        lost = {r["variant"] for r in budget_rows if tracking_lost(r)}
        groups = {v + (" (no tracking: not drawn)" if v in lost else ""):
                  [next((None if tracking_lost(r) else r["error_pp_m"] * 1e9 for r in budget_rows
                         if f"{r['experiment']} {r['realization']}" == lab and r["variant"] == v), None)
                   for lab in labels] for v in variants}
        figures.append(("error budget", bar_chart(labels, groups, "Error budget: pp error with one impairment removed",
                                                  "pp error [nm]", figs / "error_budget.png")))

    liu_outcomes = []
    if plan.liu:
        jobs = [(name, stage / "liu", plan.liu_set) for name in plan.liu]
        liu_outcomes = executor.map(_liu_job, jobs, label=lambda j: j[0])
        for o in liu_outcomes:
            rows += o.rows
            figures += [(f"{o.experiment}: {p.stem}", p) for p in o.figures]

    yannier = [r for r in rows if r["experiment"] in {e.name for e in plan.experiments}]
    table = markdown_table(yannier) if yannier else ""
    sections = [f"# piezo-smc {package_version()}: analog vs DSP\n",
                "pp tracking error after each experiment's start-up window (measured position, as the "
                "paper's oscilloscope error channel); `paper` is the figure printed for the realization the "
                "paper measured (fig6-7 DSP, fig8-11 analog).\n", table]
    if plan.params_file:
        sections.append(f"**Parameters from `{plan.params_file}`** (`piezo-smc params --params {plan.params_file}` "
                        "lists them). The calibration was made with the defaults, so with other parameters every "
                        "row, fig8 included, is a prediction.\n")
    sections.append(ratio_markdown(rows))
    sections.append(calibration_markdown(rows))
    sections.append(budget_md)
    if liu_outcomes:
        from compare import liu
        sections += [o.markdown for o in liu_outcomes]
        sections.append(liu.audit_markdown(*([plan.liu_set] if plan.liu_set else [])))
    summary_md = "\n".join(s for s in sections if s)
    ngspice = ngspice_version() if "analog" in plan.realizations else None
    write_json(stage / "summary.json", rows, ngspice, {"params_file": plan.params_file, "budget": budget_rows})
    (stage / "summary.md").write_text(summary_md)
    write_html(stage / "report.html", "piezo-smc report", summary_md, figures)
    return table
