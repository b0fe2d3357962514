"""Sweeps: reference frequency (analog and DSP) and DSP sample rate — where does the DSP meet the circuit?

Frequency sweep: a 10.8 um pp sine (the paper's Fig. 7 amplitude) at each
frequency, evaluated over one period after a start-up of max(1 period, 0.1 s); its DSP
runs at the paper's 10 kHz. Sample-rate sweep: the same sine at 1 Hz on the DSP at each
rate, with the analog circuit's error at 1 Hz as the line to meet. The two are coupled
there: that line is the frequency sweep's analog point at 1 Hz, so it is drawn only when
1 Hz is among the frequencies and the analog circuit among the realizations.

Each point is a small noise ensemble (`SWEEP_SEEDS` seeds, the same at every point;
one run when the sensor is noise-free): its row holds the mean, with ± one sigma.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piezo_smc.compare.cases.experiments import Experiment
from piezo_smc.compare.cases.references import Sine, check_timing, run_length, startup
from piezo_smc.compare.cases.rows import RunRow, Variant
from piezo_smc.compare.report.build import sweep_table, write_json, write_sweep
from piezo_smc.compare.run.design import resolve
from piezo_smc.compare.run.ensemble import aggregate, seeded, seeds
from piezo_smc.compare.run.runner import Task, run_tasks
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

SWEEP_PP = 10.8e-6
DEFAULT_FREQUENCIES = (1.0, 5.0, 20.0, 50.0, 100.0, 200.0)
DEFAULT_SAMPLE_RATES = (5e3, 10e3, 20e3, 50e3, 100e3, 200e3)
#: Noise seeds per point: enough for a ± (its spread), few enough that a sweep stays a sweep.
SWEEP_SEEDS = 4


def sine_experiment(f: float) -> Experiment:
    """A 10.8 um pp sine at `f` [Hz], one evaluated period after the start-up of
    `compare.cases.references.startup` (>= 1 period and 0.1 s)."""
    ref = Sine(SWEEP_PP, f)
    check_timing(ref, f"--frequencies {f:g}")
    return Experiment(f"sine-{f:g}Hz", "-", f"sweep: {SWEEP_PP * 1e6:g} um pp sine at {f:g} Hz",
                      ref, "none", None, None, duration=run_length(ref), startup=startup(ref))


@dataclass(frozen=True)
class SweepPlan:
    """The sweep's tasks, `per_point` consecutive tasks (one per noise seed) a point; each is designed by `rule`
    for its own loop (every sample rate its own DSP design)."""

    frequency_tasks: list[Task]
    rate_tasks: list[Task]
    rule: DesignRule = DesignRule()
    analog_options: dict = field(default_factory=dict)
    per_point: int = 1


def plan(frequencies, sample_rates, realizations, plant: PlantParams, spec: DesignSpec,
         options: dict[str, dict[str, Any]], rule: DesignRule = DesignRule(), n_seeds: int = SWEEP_SEEDS) -> SweepPlan:
    """Tasks of both sweeps for the realizations asked (analog and/or dsp), each point on `n_seeds` noise seeds
    from `sensor.noise_seed` on (one when the sensor is noise-free)."""
    drawn = list(seeds(plant, n_seeds if plant.sensor.noise_rms > 0 else 1))
    freq = [seeded(Task(sine_experiment(f), r, plant, spec, options.get(r, {}), variant=Variant(frequency_hz=f)), s)
            for f in frequencies for r in realizations for s in drawn]
    rates = []
    if "dsp" in realizations:
        rates = [seeded(Task(sine_experiment(1.0), "dsp", plant, spec,
                             {**options.get("dsp", {}), "sample_rate": fs},
                             variant=Variant(frequency_hz=1.0, sample_rate_hz=fs)), s)
                 for fs in sample_rates for s in drawn]
    return SweepPlan(freq, rates, rule, options.get("analog", {}), len(drawn))


def _points(rows: list[RunRow], per_point: int) -> list[RunRow]:
    """One row per point: its seeds' mean with the ensemble (`compare.run.ensemble.aggregate`), or the one run
    (the point's frequency and sample rate: its `Variant`)."""
    return [rows[k] if per_point == 1 else aggregate(rows[k:k + per_point], f"plain mean of {per_point} seeds")
            for k in range(0, len(rows), per_point)]


def run_sweep(plan_: SweepPlan, executor, stage: Path) -> str:
    """Run both sweeps into `stage` (sweep.json, sweep.md, sweep.html, two figures); return a text table.

    A `stage` that is the `compare.report.build.SWEEP_FOLDER` of a run's folder goes into that run's report.
    """
    tasks = resolve(plan_.frequency_tasks + plan_.rate_tasks, plan_.rule, plan_.analog_options, executor)
    return sweep_files(plan_, tasks, [row for _, row, _ in run_tasks(tasks, executor)], stage)


def sweep_files(plan_: SweepPlan, tasks: list[Task], rows: list[RunRow], stage: Path) -> str:
    """`run_sweep`'s files from its designed `tasks` and their `rows` (in order) into `stage` (made if missing);
    its text table. The comparison writes its frequency sweep so, on a worker, once the runs are done."""
    stage.mkdir(exist_ok=True)
    rows = _points(rows, plan_.per_point)
    split = len(plan_.frequency_tasks) // plan_.per_point
    freq_rows, rate_rows = rows[:split], rows[split:]
    ngspice = next((r.settings["ngspice"] for r in rows if "ngspice" in r.settings), None)
    write_json(stage / "sweep.json", [r.to_dict() for r in rows], ngspice)
    write_sweep(stage, rows, freq_rows, rate_rows, ngspice, tasks[0].plant if tasks else None, SWEEP_PP)
    return sweep_table(rows)
