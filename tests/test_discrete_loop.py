"""The sampled-data DSP loop: against the ideal baseline, integrator convergence, interface."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.run.design import dsp_design
from piezo_smc.discrete.converters import ADC
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.discrete.platform import DEFAULT_DELAY
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.result import OUTPUT_STEP
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

#: The design rule's starting figures (hand-picked gains): what these tests of the loop itself were written on;
#: the simulations take no default design.
HAND_PICKED = DesignSpec()

FIG8 = EXPERIMENTS["yannier-fig8"]
DSP_SPEC = dsp_design(PlantParams(), DesignSpec(), DesignRule()).spec
QUIET = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_rms=0.0))


def pp(r, e):
    return tracking_metrics(r.time, r.reference, r.error, e.startup).error_pp


def test_200khz_ideal_converters_no_delay_approach_ideal_loop():
    """Noise-free, 200 kHz, ideal ADC/DAC, delay 0: position within 0.05 nm of the ideal loop.

    (Measured 0.0004 nm; the ideal loop's 20 kHz differentiator filter vs the DSP's
    pure differences is the remaining difference.)
    """
    ri = simulate_ideal(FIG8.reference, FIG8.duration, QUIET, HAND_PICKED)
    rd = simulate_dsp(FIG8.reference, FIG8.duration, QUIET, HAND_PICKED, sample_rate=200e3, adc=None, dac=None, delay=0)
    assert np.max(np.abs(ri.position - rd.position)) < 0.05e-9
    assert abs(pp(ri, FIG8) - pp(rd, FIG8)) < 0.05e-9


def test_exact_integrator_matches_rk4_reference():
    """Smooth loop (ideal converters): 10 us exact-linear steps vs RK4 at 1 us, within 0.05 nm."""
    kw = dict(adc=None, dac=None, spec=DSP_SPEC)
    a = simulate_dsp(FIG8.reference, FIG8.duration, **kw)
    b = simulate_dsp(FIG8.reference, FIG8.duration, integrator="rk4", plant_step=1e-6, **kw)
    c = simulate_dsp(FIG8.reference, FIG8.duration, integrator="rk4", plant_step=0.5e-6, **kw)
    assert np.max(np.abs(b.position - c.position)) < 0.01e-9          # RK4 itself converged
    assert np.max(np.abs(a.position - b.position)) < 0.05e-9


def test_result_grid_and_metadata():
    r = simulate_dsp(FIG8.reference, 0.05, spec=DSP_SPEC)
    assert r.time[0] == 0 and r.time[-1] == pytest.approx(0.05) and np.allclose(np.diff(r.time), OUTPUT_STEP)
    m = r.metadata
    assert m["realization"] == "dsp" and m["sample_rate_hz"] == 10e3 and m["method"] == "euler"
    assert m["delay_samples"] == DEFAULT_DELAY and m["spec"]["gain_scale"] == DSP_SPEC.gain_scale
    assert m["adc_bits"] == 16
    assert m["dac_bits"] == 12 and "K" in m["gains"] and m["output_grid"] == "sub-steps on the grid"


def test_dac_output_is_held_and_on_codes():
    r = simulate_dsp(FIG8.reference, 0.05, spec=DSP_SPEC)
    u = r.control
    lsb = 20 / 4096
    np.testing.assert_allclose((u + 10) / lsb, np.round((u + 10) / lsb), atol=1e-6)
    # held over each 100 us period: changes only at sample instants plus the compute delay
    # (every 10th output point, shifted by delay x 10 points)
    changes = np.nonzero(np.diff(u))[0] + 1
    assert np.all(changes % 10 == round(DEFAULT_DELAY * 10))


def test_one_sample_delay_shifts_the_drive_by_one_period():
    """Same gains for both: the first nonzero DAC value appears one sample (100 us) later."""
    ref = lambda t: 1e-6 * np.ones_like(t)
    a = simulate_dsp(ref, 0.002, spec=HAND_PICKED, adc=None, dac=None, delay=0)
    b = simulate_dsp(ref, 0.002, spec=HAND_PICKED, adc=None, dac=None, delay=1)
    ia, ib = np.argmax(a.control != 0), np.argmax(b.control != 0)
    assert (ib - ia) * OUTPUT_STEP == pytest.approx(1e-4)
    np.testing.assert_allclose(a.control[ia:ia + 10], b.control[ib:ib + 10], rtol=1e-12)


def test_uneven_sample_rate_interpolates():
    r = simulate_dsp(FIG8.reference, 0.01, sample_rate=7e3, spec=DSP_SPEC)
    assert r.metadata["output_grid"] == "interpolated" and len(r.time) == 1001


def test_paper_dsp_cases_run_with_finite_error():
    e = EXPERIMENTS["yannier-fig6"]
    r = simulate_dsp(e.reference, e.duration, spec=DSP_SPEC)
    assert 20e-9 < pp(r, e) < 2e-6                                    # stable; measured ~85 nm


@pytest.mark.parametrize("kwargs, name", [
    (dict(sample_rate=0), "sample_rate"), (dict(sample_rate=-5.0), "sample_rate"),
    (dict(delay=-1), "delay"), (dict(method="zoh"), "method"),
    (dict(plant_step=0), "plant_step"), (dict(adc="16bit"), "adc"),
])
def test_bad_settings(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        simulate_dsp(FIG8.reference, 0.01, spec=HAND_PICKED, **kwargs)
    with pytest.raises(ParameterError, match="adc.bits"):
        ADC(bits=0)


@pytest.mark.parametrize("options", [{}, {"delay": 0.5}, {"sample_rate": 15e3}, {"adc": None, "dac": None}])
def test_the_noise_free_start_up_is_simulated_once_and_changes_nothing(options, monkeypatch):
    """Seeds share the ticks before the noise (one memo entry), and the split run is the one-piece run of the
    same kernel to the last bit: records, ADC and DAC codes; a noise-free run, all start-up, as well."""
    from piezo_smc.compare.cases.references import Sine
    from piezo_smc.discrete import loop
    reference = Sine(10e-6, 20.0)
    loop._start_ups.clear()
    captured = []
    split_run = loop._python_law_run

    def both(reference, args, nc):
        split = split_run(reference, args, nc)
        captured.append((split, loop._whole_run(args, nc, None)))
        return split
    monkeypatch.setattr(loop, "_python_law_run", both)
    for seed in (1, 2):
        p = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_seed=seed, noise_onset=0.05))
        simulate_dsp(reference, 0.1, p, DSP_SPEC, **options)
    simulate_dsp(reference, 0.1, QUIET, DSP_SPEC, **options)
    assert len(loop._start_ups) == 2                       # the noisy seeds' start-up, the noise-free run's
    for split, whole in captured:
        assert all(np.array_equal(a, b) for a, b in zip(split, whole))
    assert not np.array_equal(captured[0][0][0], captured[1][0][0])          # the seeds' noise differs after it
