"""Run (experiment, realization) pairs, locally in a process pool, and turn them into rows.

A realization is a function ``simulate(reference, duration, plant, spec, **options)
-> TrackingResult``; `realization` imports each where it is asked for, so that an ideal-only run
never loads PySpice.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from piezo_smc.compare.cases.experiments import Experiment
from piezo_smc.compare.cases.metrics import Metrics, tracking_metrics
from piezo_smc.compare.cases.rows import CodeDifferences, LawCheck, RunRow, Variant
from piezo_smc.laws.result import TrackingResult
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams, unseeded

#: The realizations' names (`realization` gives each one's simulate function).
REALIZATIONS = ("ideal", "analog", "dsp")


class SimulationFailed(RuntimeError):
    """A realization could not produce a result (the message says which and why)."""


@dataclass(frozen=True)
class Task:
    """One simulation to run; picklable so it can cross to a worker process."""

    experiment: Experiment
    realization: str
    plant: PlantParams = PlantParams()
    spec: DesignSpec = DesignSpec()
    options: dict[str, Any] = field(default_factory=dict)
    variant: Variant = Variant()    # what the task varies from its realization as built (its rows carry it)
    traces: bool = True             # False: return the row only (ensemble members)

    @property
    def key(self) -> str:
        return f"{self.experiment.name}/{self.variant.label(self.realization)}"

    @property
    def seed(self) -> int:
        return int(self.plant.sensor.noise_seed)


def realization(name: str):
    """The simulate function of realization `name` (imported here: the analog one loads PySpice)."""
    if name == "ideal":
        from piezo_smc.laws.ideal import simulate_ideal
        return simulate_ideal
    if name == "analog":
        from piezo_smc.circuits.closed_loop import simulate_analog
        return simulate_analog
    if name == "dsp":
        from piezo_smc.discrete.loop import simulate_dsp
        return simulate_dsp
    raise ValueError(f"unknown realization {name!r}; choose from {', '.join(REALIZATIONS)}")


def solver_options(task: Task) -> dict[str, Any]:
    """The keyword arguments of `task`'s simulate function: its options, and for the analog circuit the
    experiment's ngspice tolerance (`Experiment.reltol`) where it has one."""
    reltol = task.experiment.reltol
    if task.realization != "analog" or reltol is None:
        return task.options
    from piezo_smc.circuits.closed_loop import tran_options
    return {"tran_options": tran_options(reltol), **task.options}


def run_task(task: Task) -> tuple[RunRow, TrackingResult | None]:
    """Simulate one task; return its summary row and its traces (None unless `task.traces`). A run without
    traces of the ideal or DSP loop is `run_batch`'s (its row alone, the same numbers)."""
    if not task.traces and summarized(task):
        return run_batch(Batch((task,)))[0]
    exp = task.experiment
    start = time.perf_counter()
    with _failures(task):
        result = realization(task.realization)(exp.reference, exp.duration, task.plant, task.spec,
                                               **solver_options(task))
    wall = time.perf_counter() - start
    bad = ~(np.isfinite(result.position) & np.isfinite(result.measured) & np.isfinite(result.control))
    if bad.any():
        raise _diverged(task, result.time[np.argmax(bad)])
    return row(task, result, wall), (result if task.traces else None)


@contextmanager
def _failures(task: Task):
    """A simulation's failures as `SimulationFailed` naming `task` (a `ParameterError` as it is)."""
    try:
        yield
    except ParameterError:
        raise
    except (ValueError, OSError, RuntimeError, FloatingPointError) as exc:
        raise SimulationFailed(f"{task.key}: {exc}") from exc
    except MemoryError:
        raise SimulationFailed(f"{task.key}: out of memory (the run is too long for this machine)") from None


def _diverged(task: Task, at: float) -> SimulationFailed:
    return SimulationFailed(f"{task.key}: the simulation diverged (non-finite state from t = {at:.6g} s); "
                            "check the parameters")


@dataclass(frozen=True)
class Batch:
    """Several tasks as one work item (an ensemble's seeds: one trip to a worker instead of one each)."""

    tasks: tuple[Task, ...]


def summarized(task: Task) -> bool:
    """Whether `task`'s row comes from a run without traces (`laws.ideal.ideal_summaries`,
    `discrete.loop.dsp_summaries`): the ideal loop, and the DSP loop with the Python law (a C law's check reads
    its traces)."""
    return task.realization == "ideal" or (task.realization == "dsp" and task.options.get("law", "python") == "python")


def same_loop(task: Task) -> tuple:
    """What `task`'s runs share with another's but the noise seed: the same loop."""
    e = task.experiment
    return (e.name, repr(e.reference), e.duration, e.startup, task.realization, unseeded(task.plant), task.spec,
            repr(sorted(task.options.items())))


def same_call(task: Task) -> tuple:
    """What the runs one ensemble call takes share (`run_batch`): for the ideal loop its dynamics (the loop but
    its reference: `laws.ideal.ideal_summaries` runs several experiments' seeds in its lanes), for the DSP
    `same_loop`."""
    if task.realization != "ideal":
        return same_loop(task)
    return (task.experiment.duration, task.realization, unseeded(task.plant), task.spec,
            repr(sorted(task.options.items())))


def run_batch(batch: Batch) -> list[tuple[RunRow, TrackingResult | None]]:
    """The rows (and traces, where a task keeps them) of `batch`'s tasks, in order, in this process: each run of
    the same loop as the one before it on another seed (`same_call`) without traces in one ensemble call
    (`summarized`: the loop set up once, metrics in the compiled pass), the rest by `run_task`; the same
    numbers as `run_task` of each with its traces."""
    out: list[tuple[RunRow, TrackingResult | None]] = []
    tasks = list(batch.tasks)
    i = 0
    while i < len(tasks):
        if tasks[i].traces or not summarized(tasks[i]):
            out.append(run_task(tasks[i]))
            i += 1
            continue
        j = i + 1
        while j < len(tasks) and not tasks[j].traces and same_call(tasks[j]) == same_call(tasks[i]):
            j += 1
        out += [(r, None) for r in _summary_rows(tasks[i:j])]
        i = j
    return out


def _summary_rows(tasks: list[Task]) -> list[RunRow]:
    """The rows of `tasks` (runs of one `same_call` on their seeds) from their ensemble call."""
    first, exp = tasks[0], tasks[0].experiment
    start = time.perf_counter()
    with _failures(first):
        if first.realization == "ideal":
            from piezo_smc.laws.ideal import ideal_summaries
            done = ideal_summaries([t.experiment.reference for t in tasks], exp.duration, [t.plant for t in tasks],
                                   first.spec, [t.experiment.startup for t in tasks], **solver_options(first))
        else:
            from piezo_smc.discrete.loop import dsp_summaries
            done = dsp_summaries(exp.reference, exp.duration, [t.plant for t in tasks], first.spec, exp.startup,
                                 **solver_options(first))
    wall = (time.perf_counter() - start) / len(tasks)
    rows, settings = [], None
    for task, s in zip(tasks, done):
        if s.diverged_at is not None:
            raise _diverged(task, s.diverged_at)
        # one loop's settings but its runs' timing: made JSON-safe once (`_plain` took ~0.8 ms a row)
        settings = _settings(s.metadata) if settings is None else \
            {**settings, **{k: _plain(s.metadata[k]) for k in TIMING if k in s.metadata}}
        rows.append(_row(task, s.metrics, s.true_error_pp, s.metadata, wall, None, settings))
    return rows


#: The settings that time a run (the only ones that differ between the runs of one loop).
TIMING = ("wall_s", "real_time_factor")


def _settings(metadata: dict) -> dict:
    """A row's settings: the realization's metadata but its name, solver and C-law check, JSON-safe."""
    return _plain({k: v for k, v in metadata.items() if k not in ("realization", "solver", "law_check")})


def row(task: Task, result: TrackingResult, wall: float) -> RunRow:
    """The summary row of one run (SI units; None where the paper has no figure or a figure is not finite)."""
    exp = task.experiment
    m = tracking_metrics(result.time, result.reference, result.error, exp.startup)
    true = tracking_metrics(result.time, result.reference, result.true_error, exp.startup)
    law_check = None
    if "python_measured" in result.signals:          # a C law's run: the Python law beside it, same window
        python = tracking_metrics(result.time, result.reference, result.reference - result.signals["python_measured"],
                                  exp.startup)
        check = result.metadata["law_check"]
        law_check = LawCheck(result.metadata["law"], CodeDifferences(**check["closed_loop"]),
                             CodeDifferences(**check["replay"]), _plain(m.error_pp), _plain(python.error_pp))
    return _row(task, m, true.error_pp, result.metadata, wall, law_check)


def _row(task: Task, m: Metrics, true_error_pp: float, metadata: dict, wall: float,
         law_check: LawCheck | None, settings: dict | None = None) -> RunRow:
    """The summary row of a run of `task` with the metrics `m` and the true error's pp [m] over its window
    (`settings`: `_settings` of its `metadata`, when known)."""
    exp = task.experiment
    paper_pp, paper_pct = exp.paper_figures(task.realization)
    return RunRow(
        experiment=exp.name, realization=task.realization, variant=task.variant,
        reference_pp_m=_plain(m.reference_pp), error_pp_m=_plain(m.error_pp), error_pct=_plain(m.error_pct),
        paper_error_pp_m=_plain(paper_pp), paper_error_pct=_plain(paper_pct), error_rms_m=_plain(m.error_rms),
        error_max_abs_m=_plain(m.error_max_abs), true_error_pp_m=_plain(true_error_pp), seed=task.seed,
        noise_onset_s=_plain(task.plant.sensor.noise_onset), startup_s=_plain(exp.startup),
        duration_s=_plain(exp.duration), wall_s=wall, solver=metadata.get("solver", ""),
        settings=_settings(metadata) if settings is None else settings, law_check=law_check)


def _plain(value):
    """`value` with non-finite floats as None and numpy scalars as Python numbers (JSON-safe)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_tasks(tasks: Iterable[Task], executor=None) -> list[tuple[Task, RunRow, TrackingResult]]:
    """Run `tasks` on `executor` (default: local processes, one per core); keep task order."""
    from piezo_smc.compare.run.executors import LocalExecutor
    tasks = list(tasks)
    executor = executor or LocalExecutor()
    done = executor.map(run_task, tasks, label=lambda t: f"{t.key} seed {t.seed}")
    return [(t, row_, result) for t, (row_, result) in zip(tasks, done)]
