"""Sweeps: reference frequency (analog and DSP) and DSP sample rate — where does the DSP meet the circuit?

Frequency sweep: a 10.8 um pp sine (the paper's Fig. 7 amplitude) at each
frequency, evaluated over one period after a start-up of max(1 period, 20 ms).
Sample-rate sweep: the same sine at 1 Hz on the DSP at each rate, with the analog
circuit's error at 1 Hz as the line to meet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from compare.experiments import Experiment
from compare.references import Sine
from compare.runner import Task
from laws.smc_dob import DesignSpec
from plants.pea import PlantParams

SWEEP_PP = 10.8e-6
DEFAULT_FREQUENCIES = (1.0, 5.0, 20.0, 50.0, 100.0, 200.0)
DEFAULT_SAMPLE_RATES = (5e3, 10e3, 20e3, 50e3, 100e3, 200e3)


def sine_experiment(f: float) -> Experiment:
    """A 10.8 um pp sine at `f` [Hz], one evaluated period after start-up."""
    startup = max(1.0 / f, 0.02)
    return Experiment(f"sine-{f:g}Hz", "-", f"sweep: {SWEEP_PP * 1e6:g} um pp sine at {f:g} Hz",
                      Sine(SWEEP_PP, f), "none", None, None, duration=startup + 1.0 / f, startup=startup)


@dataclass(frozen=True)
class SweepPlan:
    frequency_tasks: list[Task]
    rate_tasks: list[Task]


def plan(frequencies, sample_rates, realizations, plant: PlantParams, spec: DesignSpec,
         options: dict[str, dict[str, Any]]) -> SweepPlan:
    """Tasks of both sweeps for the realizations asked (analog and/or dsp)."""
    freq = [Task(sine_experiment(f), r, plant, spec, options.get(r, {}), label=f"@{f:g}Hz")
            for f in frequencies for r in realizations]
    rates = []
    if "dsp" in realizations:
        rates = [Task(sine_experiment(1.0), "dsp", plant, spec,
                      {**options.get("dsp", {}), "sample_rate": fs}, label=f"@{fs:g}Sps") for fs in sample_rates]
    return SweepPlan(freq, rates)
