"""Run (experiment, realization) pairs, locally in a process pool, and turn them into rows.

A realization is a function ``simulate(reference, duration, plant, spec, **options)
-> TrackingResult``; `realization` imports each where it is asked for, so that an ideal-only run
never loads PySpice.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from piezo_smc.compare.cases.experiments import Experiment
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.cases.rows import CodeDifferences, LawCheck, RunRow, Variant
from piezo_smc.laws.result import TrackingResult
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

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
    """Simulate one task; return its summary row and its traces (None unless `task.traces`)."""
    exp = task.experiment
    start = time.perf_counter()
    try:
        result = realization(task.realization)(exp.reference, exp.duration, task.plant, task.spec,
                                               **solver_options(task))
    except ParameterError:
        raise
    except (ValueError, OSError, RuntimeError, FloatingPointError) as exc:
        raise SimulationFailed(f"{task.key}: {exc}") from exc
    except MemoryError:
        raise SimulationFailed(f"{task.key}: out of memory (the run is too long for this machine)") from None
    wall = time.perf_counter() - start
    bad = ~(np.isfinite(result.position) & np.isfinite(result.measured) & np.isfinite(result.control))
    if bad.any():
        raise SimulationFailed(f"{task.key}: the simulation diverged (non-finite state from t = "
                               f"{result.time[np.argmax(bad)]:.6g} s); check the parameters")
    return row(task, result, wall), (result if task.traces else None)


@dataclass(frozen=True)
class Batch:
    """Several tasks as one work item (an ensemble's seeds: one trip to a worker instead of one each)."""

    tasks: tuple[Task, ...]


def run_batch(batch: Batch) -> list[tuple[RunRow, TrackingResult | None]]:
    """`run_task` of each of `batch`'s tasks, in order, in this process (the same runs, so the same rows)."""
    return [run_task(t) for t in batch.tasks]


def row(task: Task, result: TrackingResult, wall: float) -> RunRow:
    """The summary row of one run (SI units; None where the paper has no figure or a figure is not finite)."""
    exp = task.experiment
    m = tracking_metrics(result.time, result.reference, result.error, exp.startup)
    true = tracking_metrics(result.time, result.reference, result.true_error, exp.startup)
    paper_pp, paper_pct = exp.paper_figures(task.realization)
    law_check = None
    if "python_measured" in result.signals:          # a C law's run: the Python law beside it, same window
        python = tracking_metrics(result.time, result.reference, result.reference - result.signals["python_measured"],
                                  exp.startup)
        check = result.metadata["law_check"]
        law_check = LawCheck(result.metadata["law"], CodeDifferences(**check["closed_loop"]),
                             CodeDifferences(**check["replay"]), _plain(m.error_pp), _plain(python.error_pp))
    return RunRow(
        experiment=exp.name, realization=task.realization, variant=task.variant,
        reference_pp_m=_plain(m.reference_pp), error_pp_m=_plain(m.error_pp), error_pct=_plain(m.error_pct),
        paper_error_pp_m=_plain(paper_pp), paper_error_pct=_plain(paper_pct), error_rms_m=_plain(m.error_rms),
        error_max_abs_m=_plain(m.error_max_abs), true_error_pp_m=_plain(true.error_pp), seed=task.seed,
        noise_onset_s=_plain(task.plant.sensor.noise_onset), startup_s=_plain(exp.startup),
        duration_s=_plain(exp.duration), wall_s=wall, solver=result.metadata.get("solver", ""),
        settings=_plain({k: v for k, v in result.metadata.items() if k not in ("realization", "solver", "law_check")}),
        law_check=law_check)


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
