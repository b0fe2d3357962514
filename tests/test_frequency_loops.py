"""The loops in the frequency domain (`laws.frequency`, `discrete.frequency`, `compare.run.frequency`) against
simulation: the DSP's sampled loop against a simulated sine, the circuit's model against ngspice `.ac`, the noise
read-out against a simulated ensemble at rest."""

from dataclasses import replace

import numpy as np

from piezo_smc.compare.run import frequency as fr
from piezo_smc.compare.run.design import _get, _model, frozen_keys
from piezo_smc.laws.design_rule import ContinuousLoop
from piezo_smc.laws.frequency import noise_readout
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams


def _frozen(stem):
    return dict(frozen_keys())[stem]


def test_dsp_sampled_loop_matches_a_simulated_sine():
    key = _frozen(fr.DSP_DESIGN)
    rate, method, delay = key[4]
    check = fr.sine_check(PlantParams(), _get(key).spec, rate, method, delay, 200.0)
    assert check["relative_error"] <= fr.SINE_TOLERANCE, check


def test_circuit_model_matches_ngspice_ac_loop_gain():
    rows = fr.ac_check(fr.circuit_ac(PlantParams(), _get(_frozen(fr.CIRCUIT_DESIGN)).spec))
    assert len(rows) == 2
    for r in rows:
        assert r["gain_error"] <= fr.AC_GAIN_TOLERANCE and r["phase_error_deg"] <= fr.AC_PHASE_TOLERANCE_DEG, r


def test_noise_readout_matches_a_simulated_ensemble_at_rest():
    """The ideal loop at rest (x_d = 0; Bouc-Wen from rest: the a = A bracket), sensor noise only: the RMS of the
    measured error and of the stage position over 0.05..0.25 s, 4 seeds, within 3 standard errors of the mean."""
    plant = PlantParams()
    spec = _get(_frozen(fr.CIRCUIT_DESIGN)).spec
    predicted = noise_readout(ContinuousLoop(plant), design(plant, spec), plant.sensor, plant.stage.bw_alpha)
    measured, position = [], []
    for seed in range(1, 5):
        run = simulate_ideal(lambda t: np.zeros_like(np.asarray(t, float)), 0.25,
                             replace(plant, sensor=replace(plant.sensor, noise_seed=seed)), spec)
        window = run.time > 0.05
        measured.append(np.std(run.measured[window]))
        position.append(np.std(run.position[window]))
    for simulated, prediction in ((measured, predicted.measured_rms), (position, predicted.position_rms)):
        standard_error = np.std(simulated, ddof=1) / np.sqrt(len(simulated))
        assert abs(np.mean(simulated) - prediction) <= 3 * standard_error, (np.mean(simulated), prediction)


def test_step_figures_read_a_first_order_response():
    t = np.linspace(0.0, 0.1, 100001)
    x = np.where(t >= 0.01, 1e-7 * (1 - np.exp(-(t - 0.01) / 1e-3)), 0.0)
    got = fr.step_figures(t, x, 1e-7, 0.01)
    assert abs(got["rise_s"] - 1e-3 * np.log(9)) < 2e-6
    assert abs(got["settling_s"] - 1e-3 * np.log(100)) < 2e-6
    assert got["overshoot_pct"] == 0.0
