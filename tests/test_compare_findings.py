"""CI checks on the error percentages: the comparison's findings, on a shortened run.

Shortened: 1.5 s runs evaluated over [0.5, 1.5] s (one full 1 Hz period on the
settled hysteresis loop, the same 1 s window length as the full runs). Bands:
- analog below DSP on the same reference (the paper's finding);
- the calibrated case (yannier-fig8, analog) within 20 % of the paper's 50 nm:
  the window holds a different stretch of the same seeded noise than the full run
  the value was calibrated on, and the pp of 1 s of noise varies by ~10 %;
- predictions within a factor of 3 of the paper (the papers give neither the stage,
  nor the amplifier bandwidths, nor the noise spectrum: docs/calibration.md);
- the same seed gives the same numbers, run to run.
"""

import dataclasses

import pytest

from compare.experiments import EXPERIMENTS
from compare.runner import Task, run_task

pytestmark = pytest.mark.ngspice


def _short(name):
    return dataclasses.replace(EXPERIMENTS[name], duration=1.5, startup=0.5)


@pytest.fixture(scope="module")
def rows():
    out = {}
    for name in ("yannier-fig6", "yannier-fig8"):
        for real in ("analog", "dsp"):
            out[name, real], _ = run_task(Task(_short(name), real))
    return out


@pytest.mark.parametrize("name", ["yannier-fig6", "yannier-fig8"])
def test_analog_beats_dsp_on_the_same_reference(rows, name):
    assert rows[name, "analog"]["error_pct"] < rows[name, "dsp"]["error_pct"]


def test_calibrated_case_matches_the_paper(rows):
    r = rows["yannier-fig8", "analog"]
    assert r["paper_error_pp_m"] == 50e-9
    assert r["error_pp_m"] == pytest.approx(50e-9, rel=0.20)


def test_dsp_prediction_within_a_factor_of_three(rows):
    r = rows["yannier-fig6", "dsp"]
    assert r["paper_error_pct"] == 2.5
    assert 1 / 3 < r["error_pct"] / r["paper_error_pct"] < 3


def test_same_seed_same_numbers(rows):
    again, _ = run_task(Task(_short("yannier-fig6"), "dsp"))
    assert again["error_pp_m"] == rows["yannier-fig6", "dsp"]["error_pp_m"]


def test_calibration_on_the_ideal_stand_in_lands_near_the_frozen_value():
    """The ideal loop sits ~1 nm below the circuit, so its noise lands a few % above 4.766 nm."""
    from compare.calibration import calibrate
    from plants.pea import PlantParams
    value = calibrate(realization="ideal", tolerance=1e-9, report=lambda line: None)
    frozen = PlantParams().sensor.noise_rms
    assert frozen <= value < 1.15 * frozen


def test_calibration_refuses_the_dsp_and_unreachable_targets():
    from compare.calibration import CalibrationFailed, calibrate
    from plants.config import ParameterError
    with pytest.raises(ParameterError, match="calibrate on one of analog, ideal"):
        calibrate(realization="dsp")
    with pytest.raises(CalibrationFailed, match="cannot reach it by noise alone"):
        calibrate(realization="ideal", bracket=(0.0, 1e-9), report=lambda line: None)
