"""The full comparison behind `piezo-smc run`: runs, traces, figures, summary, budget, report.

Everything is written into a staging folder that `compare.run.output.atomic_dir`
moves into place only when every run succeeded.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.compare.cases import heartbeat, variants as var
from piezo_smc.compare.cases.experiments import Experiment, Outcome, Scripted
from piezo_smc.compare.cases.rows import BudgetRow, DelayBand, GapRow, RunRow
from piezo_smc.compare.report import lawcheck
from piezo_smc.compare.report.build import (SWEEP_FOLDER, FrequencySection, ReportContent, build_report, error_spans,
                                           scope_figures, spectra_figure)
from piezo_smc.compare.report.sections import budget_chart, verification_sections
from piezo_smc.compare.run import budget as bud
from piezo_smc.compare.run import ensemble as ens
from piezo_smc.compare.run.design import FIXED, Infeasible, resolve
from piezo_smc.compare.run.ensemble import ANALOG_SEEDS, DSP_SEEDS, SEEDS
from piezo_smc.compare.run.console import say
from piezo_smc.compare.run.executors import Phase
from piezo_smc.compare.run import dsp_space
from piezo_smc.compare.run import frequency as fr
from piezo_smc.compare.run.dsp_space import BEST_DSP, best_tasks
from piezo_smc.compare.run.registry import ON_THE_STAGE, SYSTEMS
from piezo_smc.compare.run.runner import Batch, Task, run_batch, run_task, same_call
from piezo_smc.discrete.platform import DEFAULT_DELAY, DELAY_BAND
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


@dataclass
class Plan:
    """What one `run` does.

    experiments : both kinds (`compare.cases.experiments`): reference runs on `realizations`, scripted ones once
    options : by realization, e.g. ``{"dsp": {"sample_rate": 20e3}}``
    system_options : by system, given to its scripted experiments, e.g. ``{"liu": {"parameter_set": "robust"}}``
    """

    experiments: list[Experiment | Scripted]
    realizations: list[str]
    plant: PlantParams = field(default_factory=PlantParams)
    spec: DesignSpec = field(default_factory=DesignSpec)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    system_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    budget: bool = True
    params_file: str | None = None
    rule: DesignRule = field(default_factory=DesignRule)
    seeds: int = SEEDS
    analog_seeds: int = ANALOG_SEEDS
    dsp_seeds: int | None = None       # the DSP's main rows: None = from DSP_SEEDS until the standard error < 1 nm
    fixed_gains: bool = False          # True: every realization runs `spec` as given (no design rule)


def _scripted_job(job: tuple[Scripted, Path, dict[str, Any]]) -> Outcome:
    experiment, out, options = job
    return experiment.run(out, options)


def _system_options(plan: Plan, name: str) -> dict[str, Any]:
    """The options system `name`'s experiments and closing get: its own (`Plan.system_options`), and for a system
    on the Yannier stage (`registry.ON_THE_STAGE`) the run's realizations, plant, base spec, design rule and
    whether the gains are fixed (`Plan.fixed_gains`)."""
    options = dict(plan.system_options.get(name, {}))
    if name in ON_THE_STAGE:
        options.update(realizations=tuple(plan.realizations), plant=plan.plant, spec=plan.spec, rule=plan.rule,
                       fixed_gains=plan.fixed_gains)
    return options


def _closings(plan: Plan, scripted: list[Scripted], jobs: list[Job]) -> dict[str, "Then"]:
    """Per system of the plan's `scripted` experiments (in order) with their `jobs`: the `Then` writing the markdown
    closing its section once they are done (`_closing`; the closing also gets its outcomes' summary rows as
    ``rows``)."""
    return {name: Then([j for e, j in zip(scripted, jobs) if e.system == name],
                       lambda outs, name=name: [(f"{name} closing", _closing, (name, _system_options(plan, name),
                                                                               [r for o in outs for r in o.rows]))])
            for name in dict.fromkeys(e.system for e in scripted)}


def _closing(name: str, options: dict[str, Any], rows: list[dict]) -> str:
    """System `name`'s closing (`compare.cases.experiments.System.closing`) with its `options` and `rows`."""
    return SYSTEMS[name].closing(**options, rows=rows)


def _systems(scripted: list[Scripted], outcomes: list[Outcome], closings: dict[str, "Then"]) -> list[tuple]:
    """Per system of the plan's scripted experiments (in order): (`System`, its outcomes, the markdown closing
    its section, `closings`' output)."""
    return [(SYSTEMS[name], [o for e, o in zip(scripted, outcomes) if e.system == name], then.outputs[0])
            for name, then in closings.items()]


#: A piece of work besides the simulations, run on the same executor: (label, function, arguments);
#: the function is module-level (picklable) and writes into the staging folder.
Job = tuple[str, Any, tuple]


@dataclass
class Then:
    """Jobs made from the outputs of earlier work, queued on the run's executor the moment the last of it is done
    (beside the simulations still running, not after them).

    needs : the work it waits for: `Task`s (by `_ident`, also inside a `Batch`) and `Job`s (by identity)
    make : (their outputs, in `needs`' order) -> the `Job`s to queue
    outputs : what those jobs returned, in `make`'s order (filled by `_simulate`)
    """

    needs: list
    make: Any
    outputs: list = field(default_factory=list)


def _need(item) -> Any:
    """How a `Then` names a piece of work: a task by `_ident`, a job by its identity."""
    return id(item) if isinstance(item, tuple) else _ident(item)


def _work(item: "Task | Batch | Job"):
    """What the executor runs: a simulation (`run_task`), a batch of them (`run_batch`) or a `Job`."""
    if isinstance(item, Task):
        return run_task(item)
    return run_batch(item) if isinstance(item, Batch) else item[1](*item[2])


def _groups(plan: Plan) -> dict[tuple, list[Task]]:
    """Every ensemble the plan needs: (experiment, realization[, delay]) -> its seeded tasks.

    The first task of a main (experiment, realization) group keeps its traces. The ideal
    ensemble is also run for an analog-only plan (the analog control variate needs it),
    and the DSP once per delay of `DELAY_BAND` (the report's band)."""
    groups: dict[tuple, list[Task]] = {}
    n = plan.seeds if plan.plant.sensor.noise_rms > 0 else 1
    first = int(plan.plant.sensor.noise_seed)
    for e in plan.experiments:
        reals = list(plan.realizations)
        if "analog" in reals and "ideal" not in reals:
            reals.append("ideal*")                 # hidden: only for the control variate
        for r in reals:
            name = r.rstrip("*")
            base = Task(e, name, plan.plant, plan.spec, dict(plan.options.get(name, {})))
            count = min(plan.analog_seeds, n) if name == "analog" else n
            if name == "dsp" and n > 1:
                count = plan.dsp_seeds or DSP_SEEDS
            groups[(e.name, r)] = [replace(ens.seeded(base, s), traces=(s == first and r == name))
                                   for s in ens.seeds(plan.plant, count)]
            if name == "dsp":
                main_delay = _main_delay(base)
                for d in DELAY_BAND:
                    if d == main_delay:                  # the main ensemble is this delay's
                        groups[(e.name, r, d)] = groups[(e.name, r)]
                        continue
                    band = replace(base, options={**base.options, "delay": d})
                    groups[(e.name, r, d)] = [replace(ens.seeded(band, s), traces=False)
                                              for s in ens.seeds(plan.plant, n)]
                if plan.budget and not plan.fixed_gains:         # the best 10 kHz code (docs/dsp.md), on the DSP's seeds
                    groups[(e.name, BEST_DSP)] = [replace(t, traces=False) for t in best_tasks(groups[(e.name, r)])]
    if plan.budget and "yannier-fig11" in [e.name for e in plan.experiments] and n > 1:
        for label, e in heartbeat.experiments():
            for r in heartbeat.REALIZATIONS:
                base = Task(e, r, plan.plant, plan.spec, dict(plan.options.get(r, {})))
                groups[(HEARTBEAT, label, r)] = [replace(ens.seeded(base, s), traces=False)
                                                 for s in ens.seeds(plan.plant, n)]
    return groups


#: Group key of the heartbeat-sensitivity ensembles (`compare.cases.heartbeat`).
HEARTBEAT = "heartbeat-sensitivity"


def _resolve(plan: Plan, tasks: list[Task], executor, optional=lambda task: False) -> list[Task]:
    """`tasks` with the specs of the design rule (or `plan.spec` as given with `fixed_gains`); an
    `optional` task the rule finds no design for is an `Infeasible` message instead."""
    if plan.fixed_gains:
        tasks = [replace(t, spec=plan.spec) for t in tasks]
    return resolve(tasks, plan.rule, plan.options.get("analog", {}), Phase(executor, "designs"), plan.fixed_gains,
                   optional)


#: Expected CPU [s] of one run per second of experiment it simulates, by realization and whether the sensor is
#: noisy; a DSP run with a generated C law adds `C_LAW_COST` (its build, when not cached). Measured on a default
#: run's items (2026-12-22, 2 cores, quiet, warm caches: the order is all they set, never a number).
_COST_PER_S = {("analog", True): 2.0, ("analog", False): 0.8, ("ideal", True): 0.08, ("ideal", False): 0.08,
               ("dsp", True): 0.02, ("dsp", False): 0.02}
C_LAW_COST = 2.5
#: Expected CPU [s] of the side jobs by name, measured like `_COST_PER_S` (the schematics and the frequency
#: domain's tables as computed, not as read from the cache: a fresh clone's run queues them early); another
#: job: `JOB_COST`, a job that runs a `Task`: that task's.
JOB_COSTS = {"liu-fig15": 7.0, "liu-fig14": 2.5, "liu-fig11": 1.6, "liu-fig13": 1.7, "schematics": 3.5,
             "frequency domain": 3.0, "disturbance-sine": 2.0, "disturbance-step-tracking": 1.2,
             "disturbance-sine-tracking": 1.0, "dsp design space": 0.5, "loop gain": 0.5, "disturbance-step-rest": 0.3}
JOB_COST = 1.5


def _cost(item) -> float:
    """The expected CPU [s] of a work item (`_COST_PER_S`, `JOB_COSTS`)."""
    if isinstance(item, Batch):
        return sum(_cost(t) for t in item.tasks)
    if isinstance(item, Task):
        law = C_LAW_COST if item.options.get("law", "python") != "python" else 0.0
        return _COST_PER_S[(item.realization, ens.is_noisy(item))] * item.experiment.duration + law
    if item[1] is run_task:
        return _cost(item[2][0])
    return JOB_COSTS.get(item[0], JOB_COST)


def _order(item) -> tuple[float, int]:
    """Where a work item runs: the most expensive first (`_cost`), so that the short ones fill the pool's tail;
    then by seed, so that a worker's next run mostly finds its noise table already made
    (`plants.pea.noise_sequence`)."""
    return -_cost(item), _first(item).seed if not isinstance(item, tuple) else 0


def _first(item) -> Task:
    """A task's self, a batch's first task."""
    return item.tasks[0] if isinstance(item, Batch) else item


#: Runs per work item of the ideal and DSP ensembles (`_batched`): one ensemble call's runs
#: (`compare.run.runner.run_batch`: ~6 ms of CPU a DSP run, ~40 ms an ideal one), so ~0.1-0.7 s an item, one trip
#: to a worker instead of 16, and short enough to even out the pool's tail.
BATCH = 16


def _batched(tasks: list[Task]) -> list[Task | Batch]:
    """`tasks` with the ideal and DSP runs that keep no traces as `Batch`es of up to `BATCH` runs of one ensemble
    call (`compare.run.runner.same_call`: a DSP loop's seeds, the ideal loop's of several experiments), in seed
    order (within a seed in `tasks`' order); the batches in the order of their first seed, then by realization
    and duration, then in `tasks`' order: a worker's next batch then mostly finds its seeds' noise tables made
    (`plants.pea.noise_sequence`, `NOISE_CACHE` of them) and its loops' noise-free start-ups too
    (`laws.result.StartUps`). An analog run, a run that keeps its traces and a batch of one alone."""
    alone = [t for t in tasks if t.realization == "analog" or t.traces]
    loops: dict[tuple, list[Task]] = {}
    for t in tasks:
        if not (t.realization == "analog" or t.traces):
            loops.setdefault(same_call(t), []).append(t)
    chunks = []
    for order, members in enumerate(loops.values()):
        ordered = sorted(members, key=lambda t: t.seed)
        chunks += [(c[0].seed, c[0].realization, c[0].experiment.duration, order, c)
                   for c in (ordered[i:i + BATCH] for i in range(0, len(ordered), BATCH))]
    chunks.sort(key=lambda c: c[:4])
    return alone + [Batch(tuple(c[-1])) if len(c[-1]) > 1 else c[-1][0] for c in chunks]


def _label(item) -> str:
    """A work item's name in the progress: a task's key, its compute delay when given (the DSP's band), and its
    seed (a batch's first run and its count); a side job's name."""
    if isinstance(item, tuple):
        return item[0]
    task = _first(item)
    delay = f" delay {task.options['delay']:g}" if "delay" in task.options else ""
    if isinstance(item, Batch):
        return f"{task.key}{delay} seed {task.seed} and {len(item.tasks) - 1} more runs"
    return f"{task.key}{delay} seed {task.seed}"


def _ident(task: Task) -> tuple:
    """What makes two tasks the same simulation (labels and trace-keeping aside)."""
    e = task.experiment
    return (e.name, repr(e.reference), e.duration, e.startup, e.reltol, task.realization, task.plant, task.spec,
            repr(sorted(task.options.items())))


def _simulate(plan: Plan, executor, side=None, draw=None, after=(), chart=None):
    """Run the ensembles and the budget; return (main rows, traces, budget rows, heartbeat rows,
    the circuit's spec, the results of `side`, what `chart`'s job returned (None without it), the decomposition's
    rows); traces: (task, its result, (its capture, its experiment's spectra) as `draw`'s jobs returned them, or
    None) of each main row's traced run.

    `side(circuit spec) -> list[Job]`: work that shares the executor with the simulations, queued by
    expected cost with the runs that are not batched (`_order`); the batches (`_batched`) after them.
    `draw([(task, result), ...]) -> [Job, ...]`: one experiment's traced runs (in `plan.realizations`' order)
    to its capture jobs (one a run, in that order) and its spectra job, queued as soon as all of them are done.
    `after`: `Then`s on `side`'s jobs (their `outputs` filled). `chart(budget rows) -> Job`: queued once every
    budget run is done."""
    groups = _groups(plan)
    keys = list(groups)
    analog = Task(plan.experiments[0], "analog", plan.plant, plan.spec, dict(plan.options.get("analog", {}))) \
        if plan.experiments else None
    raw = bud.budget_tasks(plan.plant, plan.spec, plan.realizations, plan.options,
                           [e.name for e in plan.experiments]) if plan.budget else []
    raw = [replace(ens.seeded(t, int(plan.plant.sensor.noise_seed)), traces=False) for t in raw]
    gap_raw = gap = _decomposition_tasks(plan)
    everything = [t for k in keys for t in groups[k]] + raw + gap + ([analog] if analog else [])
    # the band's other delays, the budget's variants and the gap's steps may have no design: said in their rows
    optional = {id(t) for k in keys if len(k) == 3 and k[1] == "dsp" and k[2] != _main_delay(groups[k[:2]][0])
                for t in groups[k]} | {id(t) for t in raw + gap} | {id(t) for k in keys if k[1:] == (BEST_DSP,) for t in groups[k]}
    resolved = _resolve(plan, everything, executor, lambda t: id(t) in optional)   # every design, in parallel
    it = iter(resolved)
    groups = {k: [next(it) for _ in groups[k]] for k in keys}
    extra = [next(it) for _ in raw]
    gap = [next(it) for _ in gap]
    circuit = next(it).spec if analog else plan.spec
    extra = [t if isinstance(t, Infeasible) else
             replace(t, spec=circuit if f.options.get("gains") == FIXED and not plan.fixed_gains else t.spec)
             for t, f in zip(extra, raw)]
    no_design = {k: g[0] for k, g in groups.items() if isinstance(g[0], Infeasible)}
    groups = {k: g for k, g in groups.items() if k not in no_design}
    keys = [k for k in keys if k not in no_design]
    flat = [t for k in keys for t in groups[k]]
    unique: dict[tuple, Task] = {}
    for t in flat + [t for t in extra + gap if not isinstance(t, Infeasible)]:   # a budget's "as built" is a main run
        if _ident(t) not in unique or t.traces:
            unique[_ident(t)] = t
    jobs = side(circuit) if side else []
    runs = _batched(list(unique.values()))
    batches = [b for b in runs if isinstance(b, Batch)]             # in seed order: the noise tables are reused
    items = sorted([t for t in runs if not isinstance(t, Batch)] + jobs, key=_order) + batches
    growth = _Growth(groups) if plan.dsp_seeds is None else None
    drawing = {e.name: _drawing([groups[(e.name, r)][0] for r in plan.realizations], draw)
               for e in plan.experiments} if draw else {}       # an experiment's captures share one error scale
    budget_runs = [t for t in extra if not isinstance(t, Infeasible)]
    charted = Then(budget_runs, lambda outs: [chart(bud.budget_rows(_budget(extra, raw, dict(
        zip(map(_ident, budget_runs), outs)))))]) if chart and raw else None
    waiting = [*drawing.values(), *after] + ([charted] if charted else [])
    outputs: dict[Any, Any] = {}                       # by `_need`: what the work `waiting` needs returned
    wanted = {_need(x) for t in waiting for x in t.needs}
    made: dict[int, Then] = {}                         # id of a job a `Then` made -> that `Then`
    added: list = []                                   # what `more` handed the executor, in its order

    def ready() -> list[Job]:
        """The jobs of every waiting `Then` whose needs are all done."""
        new = []
        for then in [t for t in waiting if all(_need(x) in outputs for x in t.needs)]:
            waiting.remove(then)
            jobs_ = then.make([outputs[_need(x)] for x in then.needs])
            made.update((id(j), then) for j in jobs_)
            new += jobs_
        return new

    def more(item, out) -> list:
        pairs = zip(item.tasks, out) if isinstance(item, Batch) else [(item, out)]
        outputs.update((k, o) for k, o in ((_need(x), o) for x, o in pairs) if k in wanted)
        new = (growth.more(item, out) if growth else []) + ready()
        added.extend(new)
        return new
    items += ready()                                   # a `Then` that needs nothing
    done = executor.map(_work, items, label=_label, what="simulations", more=more if growth or waiting else None)
    if waiting:
        raise RuntimeError(f"{len(waiting)} follow-up jobs were never queued: the work they need did not run")
    result = _results(items + added, done)
    drawn = {id(job): out for job, out in zip(items + added, done) if isinstance(job, tuple)}
    side_results = [drawn[id(job)] for job in jobs]                 # in `side`'s order, not the queue's
    for job in items + added:
        if id(job) in made:
            made[id(job)].outputs.append(drawn[id(job)])
    if growth:
        _grow_dsp_ensembles(groups, result, executor)

    def rows_of(tasks):
        return [result[_ident(t)][0] for t in tasks]

    main, traces = [], []
    for e in plan.experiments:
        for r in plan.realizations:
            tasks = groups[(e.name, r)]
            rows = rows_of(tasks)
            noisy = ens.is_noisy(tasks[0]) and len(tasks) > 1
            if r == "analog":
                ideal = rows_of(groups.get((e.name, "ideal")) or groups[(e.name, "ideal*")])
                row_ = ens.control_variate(rows, ideal) if ens.is_noisy(tasks[0]) else ens.aggregate(rows, "noise-free: one run")
            else:
                row_ = ens.aggregate(rows, f"{r} on every seed ({len(rows)})" if noisy else "noise-free: one run")
            if r == "dsp":
                band = {d: ens.aggregate(rows_of(groups[(e.name, r, d)]), "") for d in DELAY_BAND
                        if (e.name, r, d) in groups}
                row_ = replace(row_, law_check=lawcheck.combine(rows), delay_band=DelayBand(
                    delay_samples=tuple(DELAY_BAND),
                    error_pp_m=tuple(band[d].error_pp_m if d in band else None for d in DELAY_BAND),
                    error_pp_std_m=tuple(band[d].ensemble.error_pp_m.std if d in band else None for d in DELAY_BAND),
                    error_pct=tuple(band[d].error_pct if d in band else None for d in DELAY_BAND),
                    spec=tuple(band[d].settings.get("spec") if d in band else None for d in DELAY_BAND),
                    no_design={f"{d:g}": str(no_design[(e.name, r, d)]) for d in DELAY_BAND
                               if (e.name, r, d) in no_design}))
            main.append(row_)
            figures = drawing[e.name].outputs if drawing else []          # its captures, then its spectra
            traces.append((tasks[0], result[_ident(tasks[0])][1],
                           (figures[plan.realizations.index(r)], figures[-1]) if figures else None))
    best = [rows_of(groups[(e.name, BEST_DSP)]) for e in plan.experiments if (e.name, BEST_DSP) in groups]
    for b in best:                                                     # the paper ran its Euler code: no paper figure
        row_ = ens.aggregate(b, f"{BEST_DSP} on every seed ({len(b)})" if len(b) > 1 else "noise-free: one run")
        main.append(replace(row_, paper_error_pp_m=None, paper_error_pct=None,   # a C law's checks over the seeds
                            law_check=lawcheck.combine(b)))

    beats = {k[1:]: ens.aggregate(rows_of(groups[k]), f"{k[2]} on every seed") for k in keys if k[0] == HEARTBEAT}
    budget = _budget(extra, raw, result)
    decomposition = _decomposition(plan, main, gap_raw, gap, rows_of) if gap else []
    return (main, traces, budget, beats, circuit, side_results, charted.outputs[0] if charted else None,
            decomposition)


def _drawing(traced: list[Task], draw) -> Then:
    """The `Then` drawing one experiment's captures and spectra (`draw`) from its traced runs' results."""
    return Then(traced, lambda outs: draw([(t, out[1]) for t, out in zip(traced, outs)]))


def _budget(extra: list, raw: list[Task], result: dict[tuple, Any]) -> list[tuple[Task, RunRow | str]]:
    """The budget's (task, its run's row or why it has no design), from its resolved tasks `extra` (an
    `Infeasible` where a variant has no design), their plan `raw` and the runs' outputs by `_ident`."""
    return [(f, str(t) if isinstance(t, Infeasible) else replace(result[_ident(t)][0], variant=t.variant))
            for t, f in zip(extra, raw)]


def _main_delay(task: Task) -> float:
    """A DSP task's compute delay [samples]."""
    return float(task.options.get("delay", DEFAULT_DELAY))


def _decomposition_tasks(plan: Plan) -> list[Task]:
    """The gap's runs (`compare.run.budget.decomposition_tasks`) on seeds 1..N, when the run has the DSP and a
    circuit (analog, else the ideal loop) and the budget."""
    if not (plan.budget and "dsp" in plan.realizations and {"analog", "ideal"} & set(plan.realizations)
            and not plan.fixed_gains):
        return []
    n = plan.seeds if plan.plant.sensor.noise_rms > 0 else 1
    tasks = bud.decomposition_tasks(plan.plant, plan.spec, plan.options, plan.experiments)
    return [replace(ens.seeded(t, s), traces=False) for t in tasks
            for s in ens.seeds(plan.plant, n if ens.is_noisy(t) else 1)]


def _decomposition(plan: Plan, main: list[RunRow], raw: list[Task], gap: list, rows_of) -> list[GapRow]:
    """The decomposition's rows from its runs (`gap`: resolved `raw`, an `Infeasible` where a step has no
    design) and the main rows (`compare.run.budget.decomposition_rows`)."""
    from piezo_smc.compare.run.design import at_search_bound, design_for
    from piezo_smc.support.config import ParameterError
    circuit_real = "analog" if "analog" in plan.realizations else "ideal"
    circuit = {r.experiment: r for r in main if r.name == circuit_real}
    by: dict[tuple[str, str], list] = {}
    for t, done in zip(raw, gap):
        by.setdefault((t.experiment.name, t.variant.gap_step), []).append(done)
    steps = {k: None if any(isinstance(t, Infeasible) for t in ts) else ens.aggregate(rows_of(ts), "")
             for k, ts in by.items()}
    analog_options = plan.options.get("analog", {})
    variants = var.decomposition_variants(plan.plant, plan.options.get("dsp", {}))
    step = {name: (real, opts) for name, real, _, opts in variants}
    loops = {"circuit": ("analog", analog_options), "continuous law behind the hold + delay": step[var.STEPS[0]],
             "the law as Tustin code": step[var.STEPS[1]], "the law as built": step[var.STEPS[4]]}
    coefficients, at_bound = {}, {}
    for name, (real, opts) in loops.items():
        try:
            d = design_for(real, plan.plant, plan.spec, plan.rule, opts, analog_options)
            coefficients[name], at_bound[name] = d.error_coefficient, at_search_bound(d)
        except ParameterError:
            coefficients[name] = None
    return bud.decomposition_rows(circuit, steps, coefficients, at_bound)


def _results(items: list, done: list) -> dict[tuple, Any]:
    """Each simulation's output by `_ident`, from the work `items` (tasks, batches, jobs) and what they returned."""
    result = {}
    for item, out in zip(items, done):
        if isinstance(item, Task):
            result[_ident(item)] = out
        elif isinstance(item, Batch):
            result.update((_ident(t), o) for t, o in zip(item.tasks, out))
    return result


def _growing(groups: dict[tuple, list[Task]]) -> list[tuple]:
    """The keys of the noisy main DSP ensembles (the ones `_grow_dsp_ensembles` grows)."""
    return [k for k, ts in groups.items() if len(k) == 2 and k[1] == "dsp" and ens.is_noisy(ts[0]) and len(ts) > 1]


def _more_seeds(tasks: list[Task], n: int) -> list[Task]:
    """The seeds after `tasks`' up to `n` in all, as ensemble members of `tasks`' run."""
    first = tasks[0].seed
    return [replace(ens.seeded(tasks[0], s), traces=False) for s in range(first + len(tasks), first + n)]


class _Growth:
    """The executor's `more` of the simulations: once every seed of a noisy main DSP ensemble's first batch has
    run, the seeds `ensemble.seeds_predicted` gives from its spread, submitted at once (batched), so that they
    run beside the rest of the queue instead of in rounds after it; then the rounds of `_grow_dsp_ensembles`
    replayed as their seeds finish, a round's shortfall submitted then, so that none runs after the queue."""

    def __init__(self, groups: dict[tuple, list[Task]]):
        self.rows: dict[tuple, RunRow] = {}
        self.round = {k: groups[k] for k in _growing(groups)}               # the tasks of the round so far
        self.pending = {k: {_ident(t) for t in ts} for k, ts in self.round.items()}   # theirs not yet run
        self.submitted = {k: len(ts) for k, ts in self.round.items()}       # the seeds queued so far
        self.rounds = dict.fromkeys(self.round, 0)                          # rounds replayed (None: done)

    def more(self, item, out) -> list[Batch]:
        if not isinstance(item, (Task, Batch)):
            return []
        pairs = [(item, out)] if isinstance(item, Task) else zip(item.tasks, out)
        self.rows.update((_ident(t), o[0]) for t, o in pairs)
        new: list[Batch] = []
        for key in self.round:
            new += self._round(key)
        return new

    def _round(self, key: tuple) -> list[Batch]:
        """The seeds to queue for `key`'s ensemble once its round's seeds have all run (`_grow_dsp_ensembles`'
        rounds: the count `ensemble.seeds_needed` gives on all seeds so far, at most `GROWTH_ROUNDS`)."""
        new: list[Batch] = []
        while self.rounds[key] is not None:
            self.pending[key] = {i for i in self.pending[key] if i not in self.rows}
            if self.pending[key]:
                break
            tasks = self.round[key]
            values = [self.rows[_ident(t)].error_pp_m for t in tasks]
            need = ens.seeds_needed(values)
            if need == len(tasks) or self.rounds[key] == GROWTH_ROUNDS:
                self.rounds[key] = None
                break
            want = max(need, ens.seeds_predicted(values)) if self.rounds[key] == 0 else need
            if want > self.submitted[key]:
                new += _batched(_more_seeds(tasks, want)[self.submitted[key] - len(tasks):])
                self.submitted[key] = want
            self.round[key] = tasks + _more_seeds(tasks, need)
            self.pending[key] = {_ident(t) for t in self.round[key][len(tasks):]}
            self.rounds[key] += 1
        return new


#: Rounds of `ensemble.seeds_needed` an ensemble grows by at most.
GROWTH_ROUNDS = 8


def _grow_dsp_ensembles(groups: dict[tuple, list[Task]], result: dict[tuple, Any], executor) -> None:
    """More seeds for every noisy main DSP ensemble until its standard error is below
    `ensemble.DSP_STANDARD_ERROR` (`ensemble.seeds_needed`, re-estimated round by round on all seeds so far, at most
    `GROWTH_ROUNDS`); a seed already in `result` (`_Growth`'s, run beside the queue) is not run again, so only the
    rounds the prediction fell short of run here. `groups` and `result` grow in place."""
    for _ in range(GROWTH_ROUNDS):
        new = {key: _more_seeds(groups[key], ens.seeds_needed([result[_ident(t)][0].error_pp_m
                                                                 for t in groups[key]]))
               for key in _growing(groups)}
        new = {key: ts for key, ts in new.items() if ts}
        if not new:
            return
        todo = sorted(_batched([t for ts in new.values() for t in ts if _ident(t) not in result]), key=_order)
        if todo:
            result.update(_results(todo, executor.map(_work, todo, label=_label, what="ensemble growth")))
        for key, ts in new.items():
            groups[key] = groups[key] + ts
            if (*key, _main_delay(groups[key][0])) in groups:
                groups[(*key, _main_delay(groups[key][0]))] = groups[key]         # the band's point at the main delay is the main ensemble


def _opamp(plan: Plan) -> str:
    """The built-in op-amp model the verification section uses (a vendor file's runs use TL07x there)."""
    from piezo_smc.circuits.opamps import OPAMPS
    opamp = plan.options.get("analog", {}).get("opamp", BOARD_OPAMP)
    return opamp if opamp in OPAMPS else BOARD_OPAMP


def _verification_jobs(plan: Plan, stage: Path, circuit: DesignSpec) -> list[Job]:
    """The loop gain (ngspice `.ac`) and the schematics of the circuit as designed, into `stage`/verification."""
    from piezo_smc.circuits.schematics import write_schematics
    from piezo_smc.compare.run import verification as vf
    folder = stage / "verification"
    folder.mkdir(exist_ok=True)
    values = plan.options.get("analog", {}).get("values")          # run --parts: the user's board
    return [("loop gain", vf.loop_gain_figure, (folder, plan.plant, circuit, _opamp(plan), values)),
            ("schematics", write_schematics, (folder / "schematics", plan.plant, circuit)),
            ("static error", vf.static_error, (plan.plant, circuit, _opamp(plan), values))]


def _board_differences(plan: Plan, circuit: DesignSpec, values: dict) -> list[tuple]:
    """(designator, block, part, sized, board) of each part of `values` off the sizing."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.bom import differences
    from piezo_smc.circuits.parts import Board
    from piezo_smc.laws.smc_dob import design
    return differences(controller_blocks(plan.plant, design(plan.plant, circuit)), Board(values, {}, "--parts"))


def _verification(plan: Plan, stage: Path, circuit: DesignSpec, loop_gain, drawn) -> list[tuple[str, str, list]]:
    """The circuit as designed, for the report: its BOM (`bom.csv`, written here), loop gain and schematics
    (`loop_gain`, `drawn`: the results of `_verification_jobs`), laid out by `compare.report.sections`."""
    from piezo_smc.compare.report.verification import margins_text
    from piezo_smc.compare.run import verification as vf
    opamp = _opamp(plan)
    _, bom = vf.write_bom(stage, plan.plant, circuit, opamp)
    found, bode = loop_gain
    values = plan.options.get("analog", {}).get("values")
    differences = None if values is None else _board_differences(plan, circuit, values)
    return verification_sections(opamp, bom, differences, margins_text(found), bode, drawn)


def _trace_files(task: Task, result, traces: Path, figs: Path, spans: dict[str, float]) -> Path:
    """A main run's traces (`traces`/EXPERIMENT_REALIZATION.csv) and scope capture (in `figs`, its path returned;
    `spans`: every experiment's shared error span, `compare.report.build.error_spans`)."""
    result.to_csv(traces / f"{task.experiment.name}_{task.realization}.csv")
    trace = f"noise seed {task.seed}" if task.plant.sensor.noise_rms > 0 else ""
    return scope_figures(figs, [(task.experiment, task.realization, result)], spans, trace)[0]


def run_plan(plan: Plan, stage: Path, executor) -> str:
    """Run `plan` into `stage`; return the summary printed at the end (`compare.report.build.terminal_summary`)."""
    runs = replace(plan, experiments=[e for e in plan.experiments if isinstance(e, Experiment)])   # reference runs
    scripted = [e for e in plan.experiments if isinstance(e, Scripted)]
    verify = "analog" in plan.realizations and bool(runs.experiments)

    frequency_work = _frequency_work(plan, executor) if _has_frequency(runs) else None
    frequency_jobs = frequency_work.jobs if frequency_work else []
    dsp_jobs = [("dsp design space", dsp_space.front_job, (stage / "figures",))] if _has_frequency(runs) else []

    scripted_jobs = [(e.name, _scripted_job, ((e, stage / e.system, _system_options(plan, e.system)),))
                     for e in scripted]
    closings = _closings(plan, scripted, scripted_jobs)     # their rows are their outcomes' (summary.json after these)

    def side(circuit: DesignSpec) -> list[Job]:
        return scripted_jobs + frequency_jobs + dsp_jobs + (_verification_jobs(plan, stage, circuit) if verify else [])

    traces, figs = stage / "traces", stage / "figures"
    traces.mkdir()
    figs.mkdir()

    def draw(runs: list[tuple[Task, Any]]) -> list[Job]:    # one experiment's traced runs, drawn on the workers
        spans = error_spans([(task.experiment, task.realization, result) for task, result in runs])
        return [(f"{task.key} capture", _trace_files, (task, result, traces, figs, spans)) for task, result in runs] \
            + [(f"{runs[0][0].experiment.name} error spectra", spectra_figure,
                (figs, [(task.experiment, task.realization, result) for task, result in runs]))]

    frequency_figures = Then(fr.curve_jobs(frequency_work), lambda outs: [fr.figures_job(frequency_work, outs, figs)]) \
        if frequency_work else None                      # the frequency-domain section's figures
    sweep_files = Then(fr.sweep_needs(frequency_work), lambda outs: [fr.sweep_job(frequency_work, outs, stage)]) \
        if frequency_work else None                      # its sweep's files

    def chart(rows: list[BudgetRow]) -> Job:
        return ("error budget chart", budget_chart, (rows, figs / "error_budget.png"))

    rows, main, budget, beats, circuit, side_results, charted, decomposition = _simulate(
        runs, executor, side, draw, [*closings.values(), *([frequency_figures, sweep_files] if frequency_work else [])],
        chart)
    outcomes, side_results = side_results[:len(scripted)], side_results[len(scripted):]
    frequency_results, side_results = side_results[:len(frequency_jobs)], side_results[len(frequency_jobs):]
    front, checked = side_results[:len(dsp_jobs)], side_results[len(dsp_jobs):]
    pngs = [capture for _, _, (capture, _) in main]
    spectra = {task.experiment.name: spectrum for task, _, (_, spectrum) in main}
    budget_rows = bud.budget_rows(budget)
    systems = _systems(scripted, outcomes, closings)

    frequency = _frequency_section(stage, frequency_work, frequency_results, rows, frequency_figures.outputs[0]) \
        if frequency_figures else None
    ngspice = next((r.settings["ngspice"] for r in rows if "ngspice" in r.settings), None)     # the analog runs'
    verification = _verification(plan, stage, circuit, *checked[:2]) if verify else []
    static = checked[2] if verify else None                    # the circuit's offset at rest, for the findings
    scopes = list(zip(rows[:len(main)], pngs))
    dsp_sections = dsp_space.report_sections(front[0], rows) if front else []
    logged, started = getattr(executor, "progress", False), time.monotonic()      # the report phase's lines
    if logged:
        say("report: writing summary.json, summary.md and report.html")
    content = ReportContent(rows, runs.experiments, scopes, budget_rows=budget_rows,
                            dsp_options=plan.options.get("dsp", {}) if "dsp" in plan.realizations else None,
                            decomposition=decomposition, beats=beats, systems=systems, dsp_space=dsp_sections,
                            extra_sections=verification, sweep=stage / SWEEP_FOLDER, ngspice=ngspice,
                            plant=plan.plant if runs.experiments else None, params_file=plan.params_file,
                            frequency=frequency, static=static, spectra=spectra, budget_chart=charted)
    summary = build_report(stage, content)
    if logged:
        say(f"report: done in {time.monotonic() - started:.1f} s")
    return summary


def _has_frequency(plan: Plan) -> bool:
    """Whether the run is a default comparison (every realization, the design rule, the budget): then it gets
    the frequency-domain section (`compare.run.frequency`)."""
    return (plan.budget and not plan.fixed_gains and bool(plan.experiments)
            and {"ideal", "analog", "dsp"} <= set(plan.realizations))


def _frequency_work(plan: Plan, executor):
    """The frequency-domain section's jobs (`compare.run.frequency.frequency_jobs`), run beside the ensembles."""
    return fr.frequency_jobs(plan.plant, plan.rule, plan.options, executor)


def _frequency_section(stage: Path, work, results: list, rows: list[RunRow], figures: list) -> FrequencySection:
    """The frequency-domain section from its jobs' `results` (`compare.run.frequency.finish`) and its `figures`
    (drawn by `compare.run.frequency.figures_job`), laid out by `compare.report.frequency`."""
    from piezo_smc.compare.report import frequency as words
    summary = fr.finish(work, results, stage, rows)
    return FrequencySection(words.markdown(summary), figures, summary)
