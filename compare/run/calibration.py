"""Calibration on ONE experiment (yannier-fig8, analog), frozen; the other five are predictions.

The paper leaves the sensor noise open, and its analog errors (46-54 nm) barely
depend on waveform or amplitude: a noise floor. The one calibrated value is
``sensor.noise_rms``, chosen so that the *ensemble mean* (seeds from `sensor.noise_seed` on,
`compare.run.ensemble`) of the analog circuit's pp error on yannier-fig8 equals the paper's 50 nm, with the
circuit designed by the design rule. `calibrate` recomputes it: bisection on the ideal
loop's ensemble mean plus the circuit's offset (analog - ideal on the first seed, from ngspice:
the control variate of the runs), the offset re-measured at the result until it moves by
less than the tolerance. The frozen value lives in `plants.pea.SensorParams` (its single
source) and is what every run uses.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from piezo_smc.compare.cases.experiments import CALIBRATION_EXPERIMENT, CALIBRATION_REALIZATION, EXPERIMENTS
from piezo_smc.compare.run.design import analog_design
from piezo_smc.compare.run.ensemble import SEEDS, seeded
from piezo_smc.compare.run.ensemble import seeds as ens_seeds
from piezo_smc.compare.run.runner import Task, run_task
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

#: What `calibrate` may fit to the paper's analog figure: the circuit, or the ideal loop as a
#: 10x faster stand-in (the two agree within ~1 nm, docs/analog.md). The DSP is not one:
#: the paper measured fig8 on the circuit.
CALIBRATION_REALIZATIONS = ("analog", "ideal")


class CalibrationFailed(RuntimeError):
    """The bisection cannot reach the paper's figure (the message says why)."""


def calibrate(plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
              realization: str = CALIBRATION_REALIZATION, experiment: str = CALIBRATION_EXPERIMENT,
              tolerance: float = 0.2e-9, bracket: tuple[float, float] = (0.0, 20e-9), seeds: int = SEEDS,
              rule: DesignRule = DesignRule(), report: Callable[[str], None] = print) -> float:
    """The sensor noise RMS [m] whose ensemble-mean pp error of `realization` on `experiment` is the paper's.

    'analog': the ideal ensemble + the circuit's ngspice offset (see the module docstring);
    'ideal': the ideal loop's ensemble alone (a stand-in within ~1 nm). Bisection to `tolerance` [m].
    """
    if realization not in CALIBRATION_REALIZATIONS:
        raise ParameterError(f"realization: calibrate on one of {', '.join(CALIBRATION_REALIZATIONS)}, "
                             f"got {realization!r} (the paper measured {experiment} on the analog circuit)")
    exp = EXPERIMENTS[experiment]
    target, _ = exp.paper_figures(CALIBRATION_REALIZATION)
    if target is None:
        raise ParameterError(f"experiment: the paper gives no analog figure for {experiment}")
    spec = analog_design(plant, spec, rule).spec

    def with_noise(noise: float, seed: int) -> Task:
        p = dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_rms=noise))
        return seeded(Task(exp, "ideal", p, spec, traces=False), seed)

    def ideal_mean(noise: float) -> float:
        return float(np.mean([run_task(with_noise(noise, s))[0].error_pp_m for s in ens_seeds(plant, seeds)]))

    def offset(noise: float) -> float:
        if realization == "ideal" or noise == 0:
            return 0.0
        t = with_noise(noise, int(plant.sensor.noise_seed))
        d = run_task(dataclasses.replace(t, realization="analog"))[0].error_pp_m - run_task(t)[0].error_pp_m
        report(f"  circuit offset at noise_rms = {noise * 1e9:.3f} nm: {d * 1e9:+.2f} nm "
               f"(analog - ideal, seed {t.seed})")
        return d

    lo, hi = bracket
    shift = offset(plant.sensor.noise_rms)
    for _ in range(4):
        noise = _bisect(lambda n: ideal_mean(n) + shift, target, lo, hi, tolerance, report)
        again = offset(noise)
        if abs(again - shift) <= tolerance:
            return noise
        shift = again
    return noise


def _bisect(mean, target: float, lo: float, hi: float, tolerance: float, report) -> float:
    """The noise in [lo, hi] with mean(noise) within `tolerance` of `target` (mean grows with the noise)."""
    e_lo, e_hi = mean(lo), mean(hi)
    if not e_lo <= target <= e_hi:
        raise CalibrationFailed(f"the paper's {target * 1e9:.0f} nm is outside [{e_lo * 1e9:.1f}, {e_hi * 1e9:.1f}] nm "
                                f"for noise in [{lo * 1e9:g}, {hi * 1e9:g}] nm: "
                                "these parameters cannot reach it by noise alone")
    while True:
        mid = 0.5 * (lo + hi)
        e = mean(mid)
        report(f"  noise_rms = {mid * 1e9:6.3f} nm -> ensemble-mean pp error {e * 1e9:6.2f} nm")
        if abs(e - target) <= tolerance or hi - lo < 0.005e-9:
            return mid
        lo, hi = (mid, hi) if e < target else (lo, mid)
