"""The predictions against the simulation's own frozen values (tests/data/predictions.json).

The frozen file holds each predicted pair's ensemble mean, sigma and standard error from a full
`make run` (`scripts/freeze_predictions.py` regenerates it). Runs are seeded and the designs
frozen (designs/), so a rerun on any machine reproduces them up to floating point; the tolerance
is two standard errors of the mean (the ensemble's own resolution) plus the spread another
machine could add: for the DSP the measured move under a 1e-12 perturbation of the plant
(`perturbation_spread_m`, 0.0 nm: no quantizer code flips), for the analog ngspice's solver
jitter (`NGSPICE_JITTER`). A change of the model, the rule or the noise beyond that fails here.
The DSP pairs rerun their whole ensembles; the analog pairs rerun the ideal ensemble and
one ngspice run (seed 1) for the control variate's offset (slow: three ngspice transients).
"""

import json
from pathlib import Path

import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.executors import LocalExecutor

FROZEN = json.loads((Path(__file__).parent / "data" / "predictions.json").read_text())["pairs"]


#: ngspice's pp jitter [m]: +-0.4 nm for a 1e-5 change of the noise (docs/analog.md), rounded up.
NGSPICE_JITTER = 0.5e-9


def _tolerance(p) -> float:
    spread = p["perturbation_spread_m"] if p["realization"] == "dsp" else NGSPICE_JITTER
    return 2 * p["se_m"] + spread


def _rerun(pairs, realizations):
    plan = Plan([EXPERIMENTS[p["experiment"]] for p in pairs], realizations, budget=False)
    rows = _simulate(plan, LocalExecutor(progress=False))[0]
    return {(r.experiment, r.name): r for r in rows}


def test_dsp_predictions_hold():
    pairs = [p for p in FROZEN if p["realization"] == "dsp"]
    rows = _rerun(pairs, ["dsp"])
    for p in pairs:
        now = rows[(p["experiment"], "dsp")].error_pp_m
        assert now == pytest.approx(p["mean_m"], abs=_tolerance(p)), p["experiment"]


@pytest.mark.ngspice
@pytest.mark.slow
def test_analog_predictions_hold():
    pairs = [p for p in FROZEN if p["realization"] == "analog" and p["experiment"] != "yannier-fig8"]
    rows = _rerun(pairs, ["analog"])
    for p in pairs:
        r = rows[(p["experiment"], "analog")]
        assert r.ensemble.error_pp_m.offset == pytest.approx(p["ngspice_offset_m"], abs=0.5e-9)
        assert r.error_pp_m == pytest.approx(p["mean_m"], abs=_tolerance(p)), p["experiment"]


def test_calibrated_case_reproduces_the_paper_on_the_ideal_ensemble():
    """The frozen noise: the ideal ensemble of fig8 plus the frozen circuit offset is the paper's
    50 nm within the calibration's tolerance (0.2 nm) and the ensemble's resolution."""
    p = next(p for p in FROZEN if p["experiment"] == "yannier-fig8")
    rows = _rerun([p], ["ideal"])
    total = rows[("yannier-fig8", "ideal")].error_pp_m + p["ngspice_offset_m"]
    assert total == pytest.approx(50e-9, abs=0.2e-9 + _tolerance(p))
