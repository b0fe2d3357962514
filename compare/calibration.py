"""Calibration on ONE experiment (yannier-fig8, analog), frozen; the other five are predictions.

The paper leaves the sensor noise open, and its analog errors (46-54 nm) barely
depend on waveform or amplitude: a noise floor. The one calibrated value is
``sensor.noise_rms``, chosen so that the analog circuit's pp error on
yannier-fig8 equals the paper's 50 nm. `calibrate` recomputes it (bisection on
the pp error, which grows monotonically with the noise); the frozen value lives
in `plants.pea.SensorParams` (its single source) and is what every run uses.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from compare.experiments import EXPERIMENTS
from compare.runner import Task, run_task
from laws.smc_dob import DesignSpec
from plants.config import ParameterError
from plants.pea import PlantParams

CALIBRATION_EXPERIMENT = "yannier-fig8"
CALIBRATION_REALIZATION = "analog"
#: What `calibrate` may fit to the paper's analog figure: the circuit, or the ideal loop as a
#: 10x faster stand-in (the two agree within ~1 nm, docs/analog.md). The DSP is not one:
#: the paper measured fig8 on the circuit.
CALIBRATION_REALIZATIONS = ("analog", "ideal")
CALIBRATED_FIELDS = ("sensor.noise_rms",)


class CalibrationFailed(RuntimeError):
    """The bisection cannot reach the paper's figure (the message says why)."""


def calibrate(plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
              realization: str = CALIBRATION_REALIZATION, experiment: str = CALIBRATION_EXPERIMENT,
              tolerance: float = 0.5e-9, bracket: tuple[float, float] = (0.0, 20e-9),
              report: Callable[[str], None] = print) -> float:
    """The sensor noise RMS [m] that makes `realization` hit the paper's analog pp error on `experiment`.

    Bisection until the pp error is within `tolerance` [m] of the paper's figure.
    `realization` is one of `CALIBRATION_REALIZATIONS`.
    """
    if realization not in CALIBRATION_REALIZATIONS:
        raise ParameterError(f"realization: calibrate on one of {', '.join(CALIBRATION_REALIZATIONS)}, "
                             f"got {realization!r} (the paper measured {experiment} on the analog circuit)")
    exp = EXPERIMENTS[experiment]
    target, _ = exp.paper_figures(CALIBRATION_REALIZATION)
    if target is None:
        raise ParameterError(f"experiment: the paper gives no analog figure for {experiment}")

    def pp_error(noise: float) -> float:
        p = dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_rms=noise))
        row, _ = run_task(Task(exp, realization, p, spec))
        report(f"  noise_rms = {noise * 1e9:6.3f} nm -> pp error {row['error_pp_m'] * 1e9:6.2f} nm")
        return row["error_pp_m"]

    lo, hi = bracket
    e_lo, e_hi = pp_error(lo), pp_error(hi)
    if not e_lo <= target <= e_hi:
        raise CalibrationFailed(f"the paper's {target * 1e9:.0f} nm is outside [{e_lo * 1e9:.1f}, {e_hi * 1e9:.1f}] nm "
                                f"for noise in [{lo * 1e9:g}, {hi * 1e9:g}] nm: "
                                "these parameters cannot reach it by noise alone")
    while True:
        mid = 0.5 * (lo + hi)
        e = pp_error(mid)
        if abs(e - target) <= tolerance or hi - lo < 0.01e-9:
            return mid
        lo, hi = (mid, hi) if e < target else (lo, mid)


def calibration_markdown(rows: list[dict[str, Any]]) -> str:
    """What was calibrated, on what, and how far the predictions land from the paper."""
    noise = PlantParams().sensor.noise_rms
    lines = ["## Calibration and predictions\n",
             f"One value is calibrated: `sensor.noise_rms` = {noise * 1e9:.3f} nm RMS, on "
             f"`{CALIBRATION_EXPERIMENT}` ({CALIBRATION_REALIZATION}, paper 50 nm pp), then frozen "
             "(`piezo-smc calibrate` recomputes it). Every other number is a documented choice or a source "
             "value (`piezo-smc params` lists them); every other experiment is a prediction:\n",
             "| experiment | realization | paper [nm] | simulated [nm] | simulated / paper | role |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("paper_error_pp_m") is None or not r["experiment"].startswith("yannier-"):
            continue
        role = "calibration" if (r["experiment"], r["realization"]) == (
            CALIBRATION_EXPERIMENT, CALIBRATION_REALIZATION) else "prediction"
        lines.append(f"| {r['experiment']} | {r['realization']} | {r['paper_error_pp_m'] * 1e9:.0f} | "
                     f"{r['error_pp_m'] * 1e9:.1f} | {r['error_pp_m'] / r['paper_error_pp_m']:.2f} | {role} |")
    return "\n".join(lines) + "\n"
