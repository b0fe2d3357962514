"""CI checks on the comparison's findings that the frozen predictions (test_predictions.py) do not cover.

- the DSP is worse than the analog circuit at equal amplitude, because of its design: on the
  same seeds, the DSP's ensemble mean is above the ideal loop's (the circuit's design, which
  the circuit follows to ~1 nm) on every sine, and the circuit's design is unstable as 10 kHz code;
- the same seed gives the same numbers, run to run;
- calibration: the ideal stand-in lands near the frozen value; the DSP and unreachable targets
  are refused.
"""

import dataclasses

import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.ensemble import seeded
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.compare.run.runner import Task, run_task


@pytest.mark.slow
def test_dsp_worse_than_the_circuits_design_on_every_sine():
    plan = Plan([EXPERIMENTS[n] for n in ("yannier-fig6", "yannier-fig7", "yannier-fig8")], ["ideal", "dsp"],
                budget=False, seeds=4)
    rows = _simulate(plan, LocalExecutor(progress=False))[0]
    by = {(r["experiment"], r["realization"]): r for r in rows}
    for name in ("yannier-fig6", "yannier-fig7", "yannier-fig8"):
        ideal, dsp = by[name, "ideal"]["ensemble"]["error_pp_m"], by[name, "dsp"]["ensemble"]["error_pp_m"]
        assert dsp["min"] > ideal["max"], name           # not an overlap of spreads: a clear gap


def test_same_seed_same_numbers():
    task = seeded(Task(dataclasses.replace(EXPERIMENTS["yannier-fig6"], duration=0.6, startup=0.5), "dsp"), 3)
    a, _ = run_task(task)
    b, _ = run_task(task)
    assert a["error_pp_m"] == b["error_pp_m"] and a["seed"] == 3


@pytest.mark.slow
def test_calibration_on_the_ideal_stand_in_lands_near_the_frozen_value():
    """The ideal loop sits ~0.4-1 nm below the circuit, so its noise lands a few % above the frozen value."""
    from piezo_smc.compare.run.calibration import calibrate
    from piezo_smc.plants.pea import PlantParams
    value = calibrate(realization="ideal", tolerance=0.5e-9, seeds=4, report=lambda line: None)
    frozen = PlantParams().sensor.noise_rms
    assert frozen * 0.97 <= value < 1.10 * frozen


def test_calibration_refuses_the_dsp_and_unreachable_targets():
    from piezo_smc.compare.run.calibration import CalibrationFailed, calibrate
    from piezo_smc.plants.config import ParameterError
    with pytest.raises(ParameterError, match="calibrate on one of analog, ideal"):
        calibrate(realization="dsp")
    with pytest.raises(CalibrationFailed, match="cannot reach it by noise alone"):
        calibrate(realization="ideal", bracket=(0.0, 1e-9), seeds=2, report=lambda line: None)
