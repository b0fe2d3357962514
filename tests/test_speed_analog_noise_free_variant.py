"""The analog budget's noise-free variant steps at the quiet start-up's max step: noise-free the max step sets
the points, and the run keeps its error (fig8: 0.001 nm from a converged run at 100 us, docs/analog.md)."""

import numpy as np

from piezo_smc.circuits.closed_loop import MAX_STEP, QUIET_MAX_STEP, simulate_analog
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.cases.variants import analog_variants
from piezo_smc.compare.run.design import analog_design
from piezo_smc.compare.run.runner import Task, solver_options
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


def _noise_free(options):
    return next((p, o) for label, p, o in analog_variants(PlantParams(), options) if label == "noise-free sensor")


def test_only_the_noise_free_variant_takes_the_quiet_step_and_a_given_step_wins():
    plant, options = _noise_free({})
    assert plant.sensor.noise_rms == 0 and options["max_step"] == QUIET_MAX_STEP
    assert all("max_step" not in o for label, _, o in analog_variants(PlantParams(), {}) if label != "noise-free sensor")
    assert _noise_free({"max_step": 5e-6})[1]["max_step"] == 5e-6


def test_the_noise_free_fig8_at_the_quiet_step_keeps_its_error():
    """Against the 20 us run (0.001 nm from a reltol 1e-5, 1 us run): max |dx| on the window within 0.05 nm and
    the pp errors within 0.01 nm, 50x and 30x what was measured; a quarter of the time points."""
    exp = EXPERIMENTS["yannier-fig8"]
    plant, options = _noise_free({})
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule(), "tl07x").spec        # the circuit's gains
    tran = solver_options(Task(exp, "analog"))                 # the experiment's tolerance (fig8: the default)
    runs = [simulate_analog(exp.reference, exp.duration, plant, spec, max_step=step, **tran)
            for step in (options["max_step"], MAX_STEP)]
    (quick, fine), window = runs, runs[0].time >= exp.startup
    assert quick.metadata["time_points"] < 0.3 * fine.metadata["time_points"]
    assert np.max(np.abs(quick.position[window] - fine.position[window])) < 0.05e-9
    for error in ("error", "true_error"):
        pp = [tracking_metrics(r.time, r.reference, getattr(r, error), exp.startup).error_pp for r in runs]
        assert abs(pp[0] - pp[1]) < 0.01e-9, error
