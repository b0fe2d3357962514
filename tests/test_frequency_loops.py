"""The loops in the frequency domain (`laws.frequency`, `discrete.frequency`, `compare.run.frequency`) against
simulation: the DSP's sampled loop against a simulated sine, the circuit's model against ngspice `.ac`, the noise
read-out against a simulated ensemble at rest."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.run import frequency as fr
from piezo_smc.compare.run.design import _get, frozen_keys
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


@pytest.mark.ngspice
def test_the_section_has_bode_nyquist_and_sensitivity_figures_for_the_circuit_and_the_dsp(tmp_path):
    """The section's work (its jobs run here, in order), finished and laid out: the figures exist, the text names
    both designs, every check agrees, and summary.json's part carries the margins of every frozen design."""
    from piezo_smc.compare.report import frequency as words
    from piezo_smc.compare.run.executors import LocalExecutor
    from piezo_smc.laws.design_rule import DesignRule
    plant, rule = PlantParams(), DesignRule()
    work = fr.frequency_jobs(plant, rule, {}, LocalExecutor(1, progress=False))
    results = [job[1](*job[2]) for job in work.jobs]
    _, write, args = fr.sweep_job(work, [results[work.jobs.index(job)] for job in fr.sweep_needs(work)], tmp_path)
    write(*args)
    summary = fr.finish(work, results, tmp_path, [])
    (tmp_path / "figures").mkdir()
    curves = [results[work.jobs.index(job)] for job in fr.curve_jobs(work)]
    label, draw, args = fr.figures_job(work, curves, tmp_path / "figures")
    figures = draw(*args)
    captions = " ".join(c for c, _ in figures)
    assert all(p.is_file() and p.stat().st_size > 10_000 for _, p in figures)
    assert "Bode" in captions and "Nyquist" in captions and "|S| and |T|" in captions
    text = words.markdown(summary)
    assert fr.CIRCUIT_DESIGN in text and fr.DSP_DESIGN in text
    for stem in ("dsp-10kHz-euler-delay1", "dsp-10kHz-tustin-wd1.5kHz-delay0.2"):     # k at its lower bound
        assert f"| {stem} (**gain_scale at a search bound**) |" in text
    assert f"| {fr.DSP_DESIGN} |" in text and f"{fr.DSP_DESIGN} (**" not in text
    assert {d["design"] for d in summary["designs"]} == {stem for stem, _ in frozen_keys()}
    assert all(len(d["cases"]) == 6 and all(c["stable"] for c in d["cases"]) for d in summary["designs"])
    assert all(r["agrees"] for r in summary["ngspice_ac"] + summary["sine_check"])
    dsp = next(r for r in summary["step"] if r["realization"] == "dsp")
    analog = next(r for r in summary["step"] if r["realization"] == "analog")
    assert dsp["settling_s"] > 10 * analog["settling_s"]          # the Euler design's slow tail
    assert (tmp_path / "sweep" / "sweep.json").is_file() and len(summary["sweep"]) == 2 * len(fr.SWEEP_HZ)


def test_each_designs_tables_carry_its_search_bounds_as_the_design_names_them():
    """The section's summary of a design holds `at_search_bound` (the rule's `Design.binding`): the 1-sample Euler
    design's k is at its lower bound, the default DSP design has none; the tables flag the first by name."""
    from piezo_smc.compare.report.frequency import _design
    from piezo_smc.laws.design_rule import DesignRule
    at, _ = fr.design_frequency("dsp-10kHz-euler-delay1", _frozen("dsp-10kHz-euler-delay1"), DesignRule())
    plain, _ = fr.design_frequency(fr.DSP_DESIGN, _frozen(fr.DSP_DESIGN), DesignRule())
    assert (at["at_bound"], plain["at_bound"]) == (["gain_scale"], [])
    assert _design(at) == "dsp-10kHz-euler-delay1 (**gain_scale at a search bound**)" and _design(plain) == fr.DSP_DESIGN


def test_the_report_carries_the_section_and_summary_json_its_numbers(tmp_path):
    """`build_report` with a frequency section: its heading and figure in the report, its summary in summary.json."""
    import json

    from PIL import Image

    from piezo_smc.compare.report.build import FrequencySection, ReportContent, build_report
    png = tmp_path / "bode.png"
    Image.new("RGB", (64, 40), "white").save(png)
    summary = {"designs": [{"design": "analog-tl07x", "cases": [{"ms": 1.81}]}]}
    section = FrequencySection("## Every loop in the frequency domain\n\ntext", [("Bode of L", png)], summary)
    build_report(tmp_path, ReportContent([], [], [], frequency=section))
    assert "## Every loop in the frequency domain" in (tmp_path / "summary.md").read_text()
    assert "Bode of L" in (tmp_path / "report.html").read_text()
    assert json.loads((tmp_path / "summary.json").read_text())["frequency"] == summary


@pytest.mark.parametrize("rate", [50e3, 10e3])
def test_the_noise_psd_integrates_to_the_noise_variance(rate):
    from piezo_smc.laws.frequency import noise_psd
    sensor = PlantParams().sensor
    f = np.linspace(0.0, rate / 2, 200001)
    assert abs(np.trapezoid(noise_psd(sensor, f, rate), f) / sensor.noise_rms ** 2 - 1) < 1e-6


def test_the_delay_margin_is_the_delay_that_destabilizes_the_loop():
    """The ideal law's loop with the circuit's design: stable behind 0.9 x its delay margin, unstable behind 1.1 x
    (the delay as the rule's Pade approximant, exact in phase to ~5 rad: beyond the crossovers here)."""
    from piezo_smc.laws.design_rule import case_margins
    from piezo_smc.laws.frequency import loop_figures
    plant = PlantParams()
    gains = design(plant, _get(_frozen(fr.CIRCUIT_DESIGN)).spec)
    margin = loop_figures(ContinuousLoop(plant), gains, 0.0, 1.0).delay_margin_s
    assert 10e-6 < margin < 1e-3
    assert case_margins(ContinuousLoop(plant, delay=0.9 * margin), gains, 0.0, 1.0, classical=False).stable
    assert not case_margins(ContinuousLoop(plant, delay=1.1 * margin), gains, 0.0, 1.0, classical=False).stable
