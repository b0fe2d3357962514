"""The run's queue: ensembles as batches of seeds (the same rows as one run a seed), and the DSP ensembles'
growth submitted at once (the same seed counts as the rounds of `ensemble.seeds_needed`)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS, Experiment
from piezo_smc.compare.run import comparison as cmp
from piezo_smc.compare.run import ensemble as ens
from piezo_smc.compare.run.executors import LocalExecutor, idle_seconds
from piezo_smc.compare.run.runner import Batch, Task

from test_report_layout import row

#: Row fields that time the run (the only ones a batch may change).
TIMING = ("wall_s", "real_time_factor")


def _untimed(value):
    """`value` without its timing fields, at any depth (a row as summary.json holds it)."""
    if hasattr(value, "to_dict"):
        value = value.to_dict()
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _short(name: str) -> Experiment:
    """Experiment `name` cut to 0.15 s, its window from 0.1 s (a few ms of CPU a seed)."""
    return replace(EXPERIMENTS[name], duration=0.15, startup=0.1)


def test_batched_and_per_seed_ensembles_give_identical_rows(monkeypatch):
    """A plan's main rows (ideal and DSP ensembles on 5 seeds, the DSP's delay band) with the seeds in batches of
    `BATCH` and one work item a seed: the same numbers to the bit (timing fields aside)."""
    plan = cmp.Plan([_short("yannier-fig6")], ["ideal", "dsp"], seeds=5, dsp_seeds=5, budget=False)
    executor = LocalExecutor(1, progress=False)
    batched = cmp._simulate(plan, executor)[0]
    monkeypatch.setattr(cmp, "BATCH", 1)
    seen, batched_of = [], cmp._batched

    def recorded(tasks):
        seen.extend(batched_of(tasks))
        return batched_of(tasks)
    monkeypatch.setattr(cmp, "_batched", recorded)
    single = cmp._simulate(plan, executor)[0]
    assert not any(isinstance(item, Batch) for item in seen)
    assert [r.ensemble.n for r in batched] == [5, 5]
    assert _untimed(batched) == _untimed(single)


def test_the_default_runs_references_fit_the_sampled_memo():
    """`laws.result.SAMPLED_CACHE` holds every sampled reference of the default run's ideal and DSP runs (the ideal
    loop samples its reference on one grid, the DSP loop on two: its ticks and the output grid): a worker cycles
    through a seed's runs, so a memo one entry short evaluates them at every run."""
    from piezo_smc.laws.result import SAMPLED_CACHE
    plan = cmp.Plan(list(EXPERIMENTS.values()), ["ideal", "dsp"])
    runs = {(t.realization, t.experiment.reference, t.experiment.duration)
            for group in cmp._groups(plan).values() for t in group if t.realization in ("ideal", "dsp")}
    grids = sum({"ideal": 1, "dsp": 2}[real] for real, _, _ in runs)
    assert 0 < grids <= SAMPLED_CACHE


def test_batches_take_one_calls_runs_in_seed_order():
    """`_batched`: every ideal or DSP member in exactly one batch of 2..`BATCH` runs of one ensemble call
    (`same_call`: a DSP loop's seeds, the ideal loop's of both experiments), seeds ascending; the batches by
    first seed, then realization, then the given order (the noise tables and start-ups a worker reuses); the
    analog runs, the runs that keep traces and a batch of one alone."""
    from piezo_smc.compare.run.runner import same_call
    fig6, fig7 = EXPERIMENTS["yannier-fig6"], EXPERIMENTS["yannier-fig7"]
    tasks = [ens.seeded(Task(e, r, traces=False), s) for e in (fig6, fig7) for r in ("ideal", "dsp", "analog")
             for s in range(1, 2 * cmp.BATCH + 2)]
    tasks[0] = replace(tasks[0], traces=True)
    tasks.append(ens.seeded(Task(fig6, "analog", traces=False), 1))
    items = cmp._batched(tasks)
    members = [t for item in items for t in (item.tasks if isinstance(item, Batch) else [item])]
    assert sorted(map(id, members)) == sorted(map(id, tasks))
    batches = [item for item in items if isinstance(item, Batch)]
    for item in batches:
        assert 2 <= len(item.tasks) <= cmp.BATCH and len({same_call(t) for t in item.tasks}) == 1
        assert [t.seed for t in item.tasks] == sorted(t.seed for t in item.tasks)
        assert not any(t.traces or t.realization == "analog" for t in item.tasks)
    loops = list(dict.fromkeys(same_call(t) for t in tasks[1:] if t.realization != "analog"))
    keys = [(b.tasks[0].seed, b.tasks[0].realization, loops.index(same_call(b.tasks[0]))) for b in batches]
    assert keys == sorted(keys) and len(batches) == 4 * 2
    alone = [item for item in items if isinstance(item, Task) and item.realization != "analog" and not item.traces]
    # the DSP: 33 seeds a loop, 16 + 16 + 1; the ideal: 32 + 33 traceless runs of one call, 4 x 16 + 1
    assert len(alone) == 3 and all(t.seed == 2 * cmp.BATCH + 1 for t in alone)
    assert sum(b.tasks[0].realization == "ideal" for b in batches) == 4
    assert tasks[0] in items and tasks[-1] in items


def test_the_queue_runs_the_most_expensive_first():
    """`_order`: liu-fig15 (the longest job), then a noisy ngspice transient, a noise-free one, the loop-gain job,
    a batch of 16 short DSP runs; a job that runs a task costs that task."""
    fig8 = EXPERIMENTS["yannier-fig8"]
    noisy = ens.seeded(Task(fig8, "analog"), 1)
    quiet = replace(noisy, plant=replace(noisy.plant, sensor=replace(noisy.plant.sensor, noise_rms=0.0)))
    batch = Batch(tuple(ens.seeded(Task(fig8, "dsp", traces=False), s) for s in range(1, cmp.BATCH + 1)))
    fig15, loop_gain, sweep = ("liu-fig15", print, ()), ("loop gain", print, ()), ("sweep", cmp.run_task, (quiet,))
    assert sorted([batch, quiet, loop_gain, noisy, fig15], key=cmp._order) == [fig15, noisy, quiet, loop_gain, batch]
    assert cmp._cost(sweep) == cmp._cost(quiet)


class _Rows:
    """An executor that 'runs' a task by looking its seed's pp error up in `pp` [m] (and counts what it ran)."""

    def __init__(self, pp: dict[int, float]):
        self.pp, self.ran = pp, []

    def out(self, task: Task):
        return replace(row(task.experiment.name, task.realization, self.pp[task.seed]), seed=task.seed), None

    def map(self, fn, items, label=str, what="", more=None):
        assert more is None
        self.ran += [t for item in items for t in item.tasks]
        return [[self.out(t) for t in item.tasks] for item in items]


def _rounds(values: list[float], first: int) -> int:
    """The seed count of the rounds of `ensemble.seeds_needed` from `first` seeds (the rule the growth keeps)."""
    n = first
    for _ in range(cmp.GROWTH_ROUNDS):
        need = ens.seeds_needed(values[:n])
        if need == n:
            break
        n = need
    return n


@pytest.mark.parametrize("quiet_first_batch", [False, True])
def test_the_growth_in_the_queue_keeps_the_rounds_seed_count(monkeypatch, quiet_first_batch):
    """The DSP ensemble's seeds predicted from its first batch and handed to the queue at once (`_Growth`), then
    the rounds replayed as their seeds finish, a shortfall (a first batch quieter than the rest) queued then:
    the seed count of the rounds run one after another (`_grow_dsp_ensembles`, which then runs nothing); no
    seed runs twice."""
    batch = 8
    monkeypatch.setattr(ens, "seeds_needed", functools.partial(ens.seeds_needed, batch=batch))
    monkeypatch.setattr(ens, "seeds_predicted", functools.partial(ens.seeds_predicted, batch=batch))
    rng = np.random.default_rng(3)
    spread = rng.standard_normal(ens.DSP_MAX_SEEDS) * 6e-9
    if quiet_first_batch:
        spread[:batch] *= 0.4
    pp = {s + 1: 100e-9 + v for s, v in enumerate(spread)}
    task = Task(EXPERIMENTS["yannier-fig8"], "dsp")
    first = [replace(ens.seeded(task, s), traces=s == 1) for s in range(1, batch + 1)]
    groups = {("yannier-fig8", "dsp"): first}
    executor = _Rows(pp)
    growth = cmp._Growth(groups)
    result, queued = {}, list(first)
    queue = list(first)
    while queue:                                  # the queue, its items finishing one by one
        item = queue.pop(0)
        out = executor.out(item) if isinstance(item, Task) else [executor.out(t) for t in item.tasks]
        result.update(cmp._results([item], [out]))
        new = growth.more(item, out)
        queue += new
        queued += [t for b in new for t in b.tasks]
    cmp._grow_dsp_ensembles(groups, result, executor)
    values = [pp[s] for s in sorted(pp)]
    n = _rounds(values, batch)
    assert n > batch                              # the case grows
    assert [t.seed for t in groups[("yannier-fig8", "dsp")]] == list(range(1, n + 1))
    assert sorted(t.seed for t in queued) == list(range(1, len(queued) + 1))        # each seed queued once
    assert len(queued) == max(n, ens.seeds_predicted(values[:batch]))
    assert executor.ran == []                     # nothing after the queue
    assert (n > ens.seeds_predicted(values[:batch])) == quiet_first_batch


def test_seeds_predicted_are_the_rule_with_its_safety_in_whole_batches(monkeypatch):
    """At least the first round of `seeds_needed`, more with a safety above 1, all when the values suffice."""
    values = list(np.random.default_rng(1).standard_normal(64) * 20e-9)
    need = ens.seeds_needed(values)
    assert need > 64
    raw = (np.std(values, ddof=1) / ens.DSP_STANDARD_ERROR) ** 2 + 1
    assert ens.seeds_predicted(values) == max(need, math.ceil(raw * ens.GROWTH_SAFETY / 64) * 64)
    assert ens.seeds_predicted(list(np.full(64, 1e-7) + np.arange(64) * 1e-12)) == 64
    monkeypatch.setattr(ens, "GROWTH_SAFETY", 1.25)
    assert ens.seeds_predicted(values) == math.ceil(raw * 1.25 / 64) * 64 > need


def test_idle_seconds_count_the_time_with_fewer_busy_workers():
    """Two workers over [0, 10] s: both busy on [1, 4] and [5, 6], one on [0, 1], [4, 5] and [6, 8], none on [8, 10]."""
    spans = [(0.0, 4.0), (1.0, 6.0), (5.0, 8.0)]
    assert idle_seconds(spans, 0.0, 10.0, 2) == pytest.approx(6.0)
    assert idle_seconds(spans, 0.0, 10.0, 1) == pytest.approx(2.0)


def _square(x: int) -> int:
    return x * x


class _MoreBelow4:
    """`more`: two items after each item under 4 (1 -> 4, 5; 2 -> 8, 9; 3 -> 12, 13), recorded as handed out."""

    def __init__(self):
        self.handed: list[int] = []

    def __call__(self, item: int, result: int) -> list[int]:
        assert result == item * item
        new = [4 * item, 4 * item + 1] if item < 4 else []
        self.handed += new
        return new


@pytest.mark.parametrize("jobs", [1, 2])
def test_more_items_run_in_the_same_map_after_the_others(jobs):
    """`LocalExecutor.map(..., more=)`: the items `more` returns run in the same map; their results follow the
    items' in the order returned; the phase's profile counts them."""
    executor, more = LocalExecutor(jobs, progress=False), _MoreBelow4()
    out = executor.map(_square, [1, 2, 3], more=more)
    assert sorted(more.handed) == [4, 5, 8, 9, 12, 13]
    assert out == [1, 4, 9] + [x * x for x in more.handed]
    assert executor.profiles[-1].items == 9


def test_more_items_on_a_dask_cluster():
    distributed = pytest.importorskip("distributed")
    from piezo_smc.compare.run.executors import DaskExecutor
    more = _MoreBelow4()
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        executor = DaskExecutor(cluster.scheduler_address, progress=False)
        out = executor.map(_square, [1, 2, 3], more=more)
        executor.client.close()
    assert sorted(more.handed) == [4, 5, 8, 9, 12, 13]
    assert out == [1, 4, 9] + [x * x for x in more.handed]


def test_a_phase_profile_line_reads_back():
    """The log's profile line (`PhaseProfile.line`) is what `scripts/benchmark.py` parses (`PROFILE_LINE`)."""
    from piezo_smc.compare.run.executors import PROFILE_LINE, PhaseProfile
    line = PhaseProfile("ensemble growth", 12, 2, 3.456, 6.5, 0.25).line()
    m = PROFILE_LINE.match(line)
    assert m and (m["what"], m["items"], m["workers"], m["wall"], m["cpu"], m["idle"]) == \
        ("ensemble growth", "12", "2", "3.46", "6.50", "0.25")


def test_the_side_jobs_results_come_in_their_order_not_the_queues():
    """`_simulate`'s `side` jobs run where their cost puts them (liu-fig15 first), their results come back in
    the order `side` gave them."""
    plan = cmp.Plan([_short("yannier-fig6")], ["ideal"], seeds=2, budget=False)
    side = lambda circuit: [("loop gain", _square, (2,)), ("liu-fig15", _square, (3,)), ("other", _square, (4,))]
    assert cmp._simulate(plan, LocalExecutor(1, progress=False), side)[5] == [4, 9, 16]


def _captured(name, points: int) -> tuple:
    return name, points


def test_captures_and_growth_handed_out_together_keep_their_results(monkeypatch):
    """`_simulate` with `draw` and a growing DSP ensemble: an experiment's captures (queued once its traced runs
    have finished, here beside the DSP's growth) each get their own run's result, and the DSP row its grown
    seeds."""
    monkeypatch.setattr(ens, "seeds_needed", functools.partial(ens.seeds_needed, target=0.3e-9))
    monkeypatch.setattr(cmp, "_COST_PER_S", {**cmp._COST_PER_S, ("ideal", True): 100.0})
    plan = cmp.Plan([_short("yannier-fig6")], ["ideal", "dsp"], seeds=2, budget=False)
    draw = lambda runs: [("capture", _captured, (task.realization, len(result.time))) for task, result in runs] \
        + [("spectra", _captured, (runs[0][0].experiment.name, len(runs)))]
    rows, traces, *_ = cmp._simulate(plan, LocalExecutor(1, progress=False), draw=draw)
    assert rows[1].ensemble.n > ens.DSP_SEEDS
    assert [drawn for _, _, drawn in traces] == [((task.realization, len(result.time)), ("yannier-fig6", 2))
                                                 for task, result, _ in traces]


def test_a_then_is_queued_once_the_jobs_it_needs_are_done_and_keeps_its_outputs():
    """A `Then` on two side jobs gets their results in its own order and its job's result lands in its `outputs`;
    one that needs work the run never does is an error, not a silent gap in the report."""
    plan = cmp.Plan([_short("yannier-fig6")], ["ideal"], seeds=2, budget=False)
    a, b = ("a", _square, (2,)), ("b", _square, (3,))
    then = cmp.Then([b, a], lambda outs: [("difference", _square, (outs[0] - outs[1],))])
    got = cmp._simulate(plan, LocalExecutor(2, progress=False), lambda circuit: [a, b], after=[then])
    assert got[5] == [4, 9] and then.outputs == [25]
    stray = cmp.Then([("never queued", _square, (1,))], lambda outs: [])
    with pytest.raises(RuntimeError, match="never queued"):
        cmp._simulate(plan, LocalExecutor(1, progress=False), lambda circuit: [a], after=[stray])


def _rows(rows):
    return rows


def test_the_budget_chart_is_drawn_from_the_rows_the_budget_ends_with():
    """`_simulate`'s `chart` job (queued once the budget's runs are done, beside the rest) gets the budget's rows
    exactly as the run ends with them."""
    from piezo_smc.compare.run import budget as bud
    plan = cmp.Plan([_short("yannier-fig6")], ["ideal", "dsp"], seeds=2, dsp_seeds=2)
    got = cmp._simulate(plan, LocalExecutor(2, progress=False), chart=lambda rows: ("chart", _rows, (rows,)))
    assert got[6] and got[6] == bud.budget_rows(got[2])


def _blas_threads(_) -> list[int]:
    import numpy  # noqa: F401 - load their BLAS, if not yet loaded
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_a_worker_runs_one_blas_thread():
    """The workers are the parallelism: a worker's BLAS keeps one thread (its own idle threads spun ~2.5 CPU-s of
    a default run beside the two workers), whatever this process's BLAS has."""
    threads = LocalExecutor(2, progress=False).map(_blas_threads, [0, 1])
    assert all(t and set(t) == {1} for t in threads)
