"""Tests of the Liu et al. experiments (compare/liu/), quick variants."""

from pathlib import Path

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu import audit, fig13
from piezo_smc.discrete.vcm_dsp import DerivativeFilter, SampledConfig
from piezo_smc.discrete.vcm_loop import run_dual
from piezo_smc.laws.vcm_switch import Mode
from piezo_smc.plants.liu_paper import FINAL_TOL_M, PRINTED_GAINS, REFERENCE_STEPS, SENSOR_LSB_M, STATED_POLES
from piezo_smc.plants.vcm_threebody import single_pulse_step

def test_interface(monkeypatch, tmp_path):
    """The registry's Liu entries are scripted experiments that reach the runners here, with the system's
    options; the system's closing section, parameters and parameter sets are this package's."""
    from piezo_smc.compare.run.registry import REGISTRY, SCRIPTED, SYSTEMS
    liu_names = [n for n, e in REGISTRY.items() if e.system == "liu"]
    assert liu_names == list(SCRIPTED) == ["liu-fig11", "liu-fig13", "liu-fig14", "liu-fig15"]
    system = SYSTEMS["liu"]
    with monkeypatch.context() as fake:
        for name in liu_names:
            function = f"run_fig{name[-2:]}"
            fake.setattr(liu, function, lambda out, _f=function, **options: (_f, out, options))
            assert SCRIPTED[name].run(tmp_path / name, {"parameter_set": "robust"}) == (
                function, tmp_path / name, {"parameter_set": "robust"})
        fake.setattr(liu, "audit_markdown", lambda **options: ("audit", options))
        assert system.closing(parameter_set="robust") == ("audit", {"parameter_set": "robust"})
    assert system.options[0].choices() == liu.PAPER_SETS and liu.PAPER_SETS[0] == "stated"
    assert system.parameters()[0][0].startswith("liu.")
    with pytest.raises(ValueError, match="unknown Liu parameter set 'nope'; choose one of: stated"):
        liu.get_set("nope")
    missing = Path("/nonexistent-never-created")
    with pytest.raises(ValueError):
        liu.run_fig13(missing, "nope")
    assert not missing.exists()


def test_derivative_filter_constant_acceleration():
    """Tustin filter returns a constant acceleration exactly after its transient."""
    f = DerivativeFilter(200.0, 1e-3)
    f.reset(0.0)
    for tk in np.arange(200) * 1e-3:
        x, v, a = f.update(1e-3 * tk ** 2)
    assert a == pytest.approx(2e-3, rel=1e-6)


def test_fig13_stated_poles_time_and_separate_verdicts(tmp_path):
    out = liu.run_fig13(tmp_path, quick=True)
    by = {(r["realization"], r["reading"], r["disturbance_N"]): r for r in out.rows}
    model = by[("model", "stated", 0.0)]
    # H(s) of Eq. 27 with the stated poles reaches 440 um at 0.4475 s; the sampled loop with
    # exact states within two samples + ZOH lag (10 ms)
    assert model["t440_s"] == pytest.approx(0.4475, abs=0.01)
    assert abs(model["x_at_2s_m"] - 450e-6) < 0.1e-6
    dist = by[("model", "stated", 10.0)]
    # no 10 V controller beats the physical bound of the excursion
    assert dist["excursion_m"] >= 0.99 * fig13.min_excursion()
    assert dist["recovers"] is False
    assert by[("model", "unsaturated", 10.0)]["recovers"] is True
    assert by[("model", "unsaturated", 10.0)]["u_peak_V"] > 10.0
    assert "peak \\|U\\| [V]" in out.markdown
    # one 16-bit VCM DAC step (0.31 mV) is 54 um/s of free VCM velocity: the DSP hunts by um, with 24 bits
    # by < 0.1 um (observed 4.5 um and 0.087 um)
    from piezo_smc.plants.vcm import TABLE_PLANT
    assert fig13.dac_velocity(TABLE_PLANT, SampledConfig())[1] == pytest.approx(54e-6, rel=0.01)
    assert by[("dsp", "stated", 0.0)]["hunt_max_m"] > 1e-6 > 10 * by[("dsp", "24-bit DAC", 0.0)]["hunt_max_m"]


def test_level_times_of_stated_poles_and_printed_gains():
    """Closed-form H(s) of Eq. 27: 440/450 of a step at 0.4475 s (stated poles), 0.227 s (printed gains)."""
    from piezo_smc.laws.vcm_ivsc import gains_from_poles
    assert audit.t_level(*gains_from_poles(STATED_POLES)) == pytest.approx(0.4475, abs=1e-3)
    assert audit.t_level(*PRINTED_GAINS) == pytest.approx(0.227, abs=1e-3)


def test_fig14_quick(tmp_path):
    out = liu.run_fig14(tmp_path, quick=True)
    r = out.rows[0]
    # Eq. 33 at 7-8 V with Fn = weight: within 10 % of the printed 1.84 um
    assert r["eq33_step_7_8V_m"] == pytest.approx(1.84e-6, rel=0.1)
    # the staircase's 7-8 V steps are single pulses from rest: their mean is the single-pulse step
    # at the band's middle within the V^2 spread of the band ((8/7)^2 = 1.3)
    assert r["mean_step_7_8V_m"] == pytest.approx(single_pulse_step(liu.get_set("stated").plant, 7.5), rel=0.3)
    assert r["step_agrees"] == (abs(r["mean_step_7_8V_m"] - 1.84e-6) <= 0.2 * 1.84e-6)
    assert r["conv_error_dt1e7_m"] < 1e-9


def test_fig15_quick_verdict_on_true_error(tmp_path):
    """Forward move: the reading ends within one sensor code; the verdict is the true error."""
    out = liu.run_fig15(tmp_path, quick=True)
    rows = {r["variant"]: r for r in out.rows if r["direction"] == "forward"}
    r = rows["suite"]
    assert r["t_rough_s"] is not None and r["t_rough_s"] < 1.0
    assert abs(r["final_error_m"]) <= SENSOR_LSB_M
    assert r["within_tol"] == (abs(r["true_final_error_m"]) <= FINAL_TOL_M)
    assert r["t_total_s"] is not None
    # the paper's IFC as printed (no threshold, fixed c) overshoots past the band
    assert rows["paper-IFC"]["max_overshoot_m"] > FINAL_TOL_M and not rows["paper-IFC"]["within_tol"]
    assert "true error within +-10 nm?" in out.markdown


def test_done_requires_rest_and_band():
    """Wherever the controller says DONE, the reading is within tol (the done-latch bug)."""
    s = liu.get_set("stated")
    tr = run_dual(s.plant, s.fig15, s.ifc, SampledConfig(dt_plant=2e-7), list(REFERENCE_STEPS[:1]), 1.5, s.dual)
    done = tr.signals["mode"] == Mode.DONE.value
    assert done.any()
    assert np.all(np.abs(tr.measured[done] - tr.reference[done]) <= s.dual.tol + 1e-15)


@pytest.mark.slow
def test_audit_verdicts_are_computed(monkeypatch):
    rows = {r["quantity"]: r for r in liu.audit_rows()}
    assert rows["a2 [1/s^2] (after Eq. 29)"]["agrees"] is False
    assert all(r["tolerance"] for r in rows.values())
    # the same row with the printed value equal to the suite's agrees: the verdict is computed
    from piezo_smc.laws.vcm_ivsc import plant_model_coefficients
    from piezo_smc.plants.vcm import TABLE_PLANT
    monkeypatch.setattr(audit, "PRINTED_COEFFS", plant_model_coefficients(TABLE_PLANT))
    rows = {r["quantity"]: r for r in liu.audit_rows()}
    assert rows["a2 [1/s^2] (after Eq. 29)"]["agrees"] is True
    md = liu.audit_markdown()
    assert "\\|phi4\\| vs Eq. 24" in md and "| quantity | printed | suite | tolerance | agrees? | note |" in md
