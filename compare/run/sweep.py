"""Sweeps: reference frequency (analog and DSP) and DSP sample rate — where does the DSP meet the circuit?

Frequency sweep: a 10.8 um pp sine (the paper's Fig. 7 amplitude) at each
frequency, evaluated over one period after a start-up of max(1 period, 0.1 s).
Sample-rate sweep: the same sine at 1 Hz on the DSP at each rate, with the analog
circuit's error at 1 Hz as the line to meet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piezo_smc.compare.cases.experiments import Experiment
from piezo_smc.compare.cases.references import Sine, check_timing, run_length, startup
from piezo_smc.compare.report.build import sweep_table, write_json, write_sweep
from piezo_smc.compare.run.design import resolve
from piezo_smc.compare.run.ensemble import seeded
from piezo_smc.compare.run.runner import Task, run_tasks
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

SWEEP_PP = 10.8e-6
DEFAULT_FREQUENCIES = (1.0, 5.0, 20.0, 50.0, 100.0, 200.0)
DEFAULT_SAMPLE_RATES = (5e3, 10e3, 20e3, 50e3, 100e3, 200e3)


def sine_experiment(f: float) -> Experiment:
    """A 10.8 um pp sine at `f` [Hz], one evaluated period after the start-up of
    `compare.cases.references.startup` (>= 1 period and 0.1 s)."""
    ref = Sine(SWEEP_PP, f)
    check_timing(ref, f"--frequencies {f:g}")
    return Experiment(f"sine-{f:g}Hz", "-", f"sweep: {SWEEP_PP * 1e6:g} um pp sine at {f:g} Hz",
                      ref, "none", None, None, duration=run_length(ref), startup=startup(ref))


@dataclass(frozen=True)
class SweepPlan:
    """The sweep's tasks; each is designed by `rule` for its own loop (every sample rate its own DSP design)
    and runs on noise seed `sensor.noise_seed` (one draw per point: a sweep shows trends, the main table the
    ensembles)."""

    frequency_tasks: list[Task]
    rate_tasks: list[Task]
    rule: DesignRule = DesignRule()
    analog_options: dict = field(default_factory=dict)


def plan(frequencies, sample_rates, realizations, plant: PlantParams, spec: DesignSpec,
         options: dict[str, dict[str, Any]], rule: DesignRule = DesignRule()) -> SweepPlan:
    """Tasks of both sweeps for the realizations asked (analog and/or dsp)."""
    seed = int(plant.sensor.noise_seed)
    freq = [seeded(Task(sine_experiment(f), r, plant, spec, options.get(r, {}), label=f"@{f:g}Hz"), seed)
            for f in frequencies for r in realizations]
    rates = []
    if "dsp" in realizations:
        rates = [seeded(Task(sine_experiment(1.0), "dsp", plant, spec,
                             {**options.get("dsp", {}), "sample_rate": fs}, label=f"@{fs:g}Sps"), seed)
                 for fs in sample_rates]
    return SweepPlan(freq, rates, rule, options.get("analog", {}))


def run_sweep(plan_: SweepPlan, executor, stage: Path) -> str:
    """Run both sweeps into `stage` (sweep.json, sweep.md, sweep.html, two figures); return a text table.

    A `stage` that is the `compare.report.build.SWEEP_FOLDER` of a run's folder goes into that run's report.
    """
    tasks = resolve(plan_.frequency_tasks + plan_.rate_tasks, plan_.rule, plan_.analog_options, executor)
    outcome = run_tasks(tasks, executor)
    rows = [{**row, "frequency_hz": t.experiment.reference.f,
             "sample_rate_hz": t.options.get("sample_rate")} for t, row, _ in outcome]
    freq_rows, rate_rows = rows[:len(plan_.frequency_tasks)], rows[len(plan_.frequency_tasks):]
    ngspice = next((r["settings"]["ngspice"] for r in rows if "ngspice" in r.get("settings", {})), None)
    write_json(stage / "sweep.json", rows, ngspice)
    write_sweep(stage, rows, freq_rows, rate_rows, ngspice, tasks[0].plant if tasks else None, SWEEP_PP)
    return sweep_table(rows)
