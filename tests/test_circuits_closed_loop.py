"""The analog closed loop against the ideal loop (same law, same plant)."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.circuits.closed_loop import simulate_analog
from piezo_smc.compare.cases.references import Sine
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.result import OUTPUT_STEP
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

#: The design rule's starting figures (hand-picked gains): what these tests of the loop itself were written on;
#: the simulations take no default design.
HAND_PICKED = DesignSpec()

pytestmark = pytest.mark.ngspice


@pytest.mark.slow
def test_noise_free_sine_tracks_like_the_ideal_loop():
    plant = PlantParams()
    plant = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
    ref = Sine(35.69e-6, 1.0)
    dur = 0.3
    a = simulate_analog(ref, dur, plant, HAND_PICKED, opamp="ideal")
    i = simulate_ideal(ref, dur, plant, HAND_PICKED)
    assert a.time[1] - a.time[0] == pytest.approx(OUTPUT_STEP)
    assert a.time[-1] == pytest.approx(dur)
    sel = a.time >= 0.1
    # Same law; the circuit differs by E96 rounding (<= 0.6 %) and the differentiators' 200 kHz
    # feedback pole. The noise-free error is ~1 nm, so positions agree within 2 nm.
    assert np.max(np.abs(a.position[sel] - i.position[sel])) < 2e-9
    assert np.ptp(a.error[sel]) < 5e-9
    md = a.metadata
    assert md["realization"] == "analog" and md["opamp"] == "ideal" and md["ngspice"]
    assert md["max_step_s"] > 0 and "C" in md["gains"] and "ngspice" in md["solver"]


def test_bad_options_are_clear():
    with pytest.raises(ValueError, match="unknown op-amp"):
        simulate_analog(Sine(1e-6), 0.01, spec=HAND_PICKED, opamp="lm741")
    with pytest.raises(ValueError, match="duration"):
        simulate_analog(Sine(1e-6), -1.0, spec=HAND_PICKED)


def test_the_linear_twins_have_no_nonlinear_source():
    from piezo_smc.circuits.opamps import OPAMP_MODELS
    from piezo_smc.circuits.plant_circuit import hv_amp_subckt
    twin = OPAMP_MODELS["tl07x"].variant("x", 3e6, 2e-3).linear()
    text = twin.subckt()
    assert twin.subckt_name == "oa_tl07x_x_linear" and "B1" not in text and "B2" not in text
    assert "G1 0 n1 inp inn 200000" in text and "I1 0 n1 400" in text          # A0 (vd + offset)
    assert "Bvd" not in hv_amp_subckt(PlantParams(), linear=True)


QUIET = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_rms=0.0))


def test_a_run_that_stays_linear_keeps_the_linear_twins():
    a = simulate_analog(Sine(10e-6, 50.0), 0.04, QUIET, HAND_PICKED)
    assert a.metadata["stages"].startswith("linear twins")
    b = simulate_analog(Sine(10e-6, 50.0), 0.04, QUIET, HAND_PICKED, stages="nonlinear")
    assert b.metadata["stages"] == "nonlinear models"
    assert np.max(np.abs(a.position - b.position)) < 0.5e-9      # inactive nonlinearities: the same circuit


def test_a_run_that_leaves_the_linear_region_is_rerun_with_the_macromodel():
    """An HV amplifier whose upper rail (8 V) sits inside the drive the 10 um sine needs: the linear twin's
    drive passes it, so the run is redone with the clipping amplifier and the reason is recorded."""
    low_rail = replace(QUIET, amplifier=replace(QUIET.amplifier, rail_high=8.0))
    r = simulate_analog(Sine(10e-6, 50.0), 0.04, low_rail, HAND_PICKED)
    assert r.metadata["stages"].startswith("nonlinear models (the linear run left the linear region: "
                                           "the HV amplifier's drive")
    with pytest.raises(ValueError, match="stages"):
        simulate_analog(Sine(1e-6), 0.01, spec=HAND_PICKED, stages="fast")


@pytest.mark.slow
def test_the_linear_twins_track_the_noisy_fig8_within_2_nm_of_the_macromodel():
    """Issue 23's accuracy bound on the evaluation window (measured 1.17 nm; both 1.25-1.28 nm from a
    converged reltol 1e-5, 1 us run), at ~2.2x less CPU (5 s against 11-13 s here)."""
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.run import ensemble as ens
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.compare.run.runner import Task
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    e = EXPERIMENTS["yannier-fig8"]
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule()).spec
    plant = ens.seeded(Task(e, "analog", PlantParams(), spec), 1).plant
    a = simulate_analog(e.reference, e.duration, plant, spec)
    b = simulate_analog(e.reference, e.duration, plant, spec, stages="nonlinear")
    assert a.metadata["stages"].startswith("linear twins")
    window = a.time >= e.startup
    assert np.max(np.abs(a.position[window] - b.position[window])) < 2e-9


def test_a_triangles_corners_are_breakpoints_of_the_transient():
    from piezo_smc.circuits.closed_loop import breakpoints
    from piezo_smc.compare.cases.references import Triangle
    assert Triangle(1e-6, 1.0).kinks(1.5) == [0.5, 1.0, 1.5]
    assert breakpoints([0.5, 1.0]) == "\nVbrk brk 0 PWL(0 0 0.5 1 1 0)\nRbrk brk 0 1"
    assert breakpoints([]) == ""
    r = simulate_analog(Triangle(10e-6, 20.0), 0.06, QUIET, HAND_PICKED, max_step=1e-3)     # steps of 1 ms, corners 25 ms apart
    assert r.metadata["time_points"] > 0


def test_ideal_op_amps_run_with_the_hv_amplifiers_twin_checked_on_the_trace():
    """Ideal op-amps have no rails or input stage to check: only the HV amplifier is, and run as its twin
    while it stays linear (the same circuit: within 0.5 nm of the clipping amplifier), else rerun."""
    a = simulate_analog(Sine(10e-6, 50.0), 0.04, QUIET, HAND_PICKED, opamp="ideal")
    assert a.metadata["stages"].startswith("linear twins")
    b = simulate_analog(Sine(10e-6, 50.0), 0.04, QUIET, HAND_PICKED, opamp="ideal", stages="nonlinear")
    assert np.max(np.abs(a.position - b.position)) < 0.5e-9
    low_rail = replace(QUIET, amplifier=replace(QUIET.amplifier, rail_high=8.0))
    r = simulate_analog(Sine(10e-6, 50.0), 0.04, low_rail, HAND_PICKED, opamp="ideal")
    assert r.metadata["stages"].startswith("nonlinear models (the linear run left the linear region: "
                                           "the HV amplifier's drive")


def _benchmark():
    """scripts/benchmark.py as a module (its native-source variant is what `drive` is for)."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).parents[1] / "scripts" / "benchmark.py"
    spec = importlib.util.spec_from_file_location("piezo_smc_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_native_pwl_sources_are_the_linear_interpolant_of_their_knots(monkeypatch):
    """The hat-function groups sum to the samples at their times and to the chord between them, across
    group boundaries (three groups of 7 knots here), with no breakpoints of their own."""
    from piezo_smc.circuits import ngspice
    bench = _benchmark()
    monkeypatch.setattr(bench, "PWL_CHUNK", 7)
    t = np.arange(20) * 1e-4
    v = np.random.default_rng(3).standard_normal(20) * 1e-3
    deck = bench._pwl_sources("x", "a", t, v)
    assert deck.count("I=pwl(time,") == 3 and deck.endswith("Rx a 0 1")
    vec = ngspice.run(f"* pwl\n{deck}\n.tran 1e-5 1.9e-3 0 1e-5\n.end\n", ["time", "v(a)"], deck="pwl.cir")
    np.testing.assert_allclose(vec["v(a)"], np.interp(vec["time"], t, v), rtol=0, atol=1e-11)
    pwl_v = " ".join(f"{a:.12g} {b:.9g}" for a, b in zip(t, v))           # a PWL voltage source's breakpoints
    cut = ngspice.run(f"* pwl\nVa a 0 PWL({pwl_v})\n.tran 1e-5 1.9e-3 0 1e-5\n.end\n", ["time"], deck="pwlv.cir")
    assert len(vec["time"]) < 1.9e-3 / 1e-5 + 10 < len(cut["time"])         # 10 us steps throughout, no cuts


def test_native_drive_matches_the_external_sources():
    """`drive` replaces the external sources: the same reference and seeded noise as ngspice-native sources
    (`native_drive`) track like the callbacks' run, on the window and with tight solver tolerances (so the
    difference is the interpolant's): with 8 knots a noise sample (linear within 3.3 % of the noise rms of
    the cubic) within 1 nm; with the benchmark's 2 (within 33 %) within 2.5 nm (measured 1.8 nm; on the
    full fig8 at default tolerances 1.4 nm from a converged run against 0.6 nm)."""
    bench = _benchmark()
    ref = Sine(10e-6, 20.0)
    plant = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_onset=0.05))
    tight = dict(tran_options=".options reltol=1e-4 chgtol=1e-4", max_step=5e-6)
    a = simulate_analog(ref, 0.15, plant, HAND_PICKED, **tight)
    window = a.time >= 0.1                                      # as the runs: 50 ms after the noise's onset
    for knots, bound in ((8, 1e-9), (2, 2.5e-9)):
        b = simulate_analog(ref, 0.15, plant, HAND_PICKED, drive=bench.native_drive(ref, 0.15, plant, knots), **tight)
        assert "external source" in a.metadata["noise"] and "given sources" in b.metadata["noise"]
        assert a.metadata["stages"] == b.metadata["stages"]
        dx = np.max(np.abs(a.position - b.position)[window])
        print(f"{knots} knots: max |dx| {dx * 1e9:.3f} nm")
        assert 0 < dx < bound, knots                            # a different source, not the same run


def test_an_experiment_runs_its_analog_transient_at_its_own_tolerance():
    """Fig. 9 at the rule's 1e-3 (scripts/bench_reltol.py), the heartbeat at the default; DSP and ideal runs
    take no ngspice options."""
    from piezo_smc.circuits.closed_loop import TRAN_OPTIONS, tran_options
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.run.runner import Task, run_task, solver_options
    used = {}
    for name in ("yannier-fig9", "yannier-fig11"):
        e = replace(EXPERIMENTS[name], duration=0.01, startup=0.005)
        _, result = run_task(Task(e, "analog", QUIET))
        used[name] = result.metadata["tran_options"]
        assert solver_options(Task(e, "dsp", QUIET)) == {} == solver_options(Task(e, "ideal", QUIET))
    assert used == {"yannier-fig9": ".options reltol=1e-3 chgtol=1e-3", "yannier-fig11": TRAN_OPTIONS}
    assert TRAN_OPTIONS == tran_options(5e-4) == ".options reltol=5e-4 chgtol=5e-4"
    with pytest.raises(ValueError, match="reltol"):
        tran_options(0.0)


def test_ideal_op_amps_converge_in_fewer_newton_iterations_at_their_current_tolerance(monkeypatch):
    # The ideal VCVS (gain 1e8) at ngspice's default abstol takes extra Newton iterations a point in the noisy
    # window (fig8: 3.1); at IDEAL_OPTIONS' 1e-10 A fewer (fig8: 2.5), on the same points within 5 %.
    from piezo_smc.circuits import closed_loop
    plant = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_onset=0.02))

    def run():
        r = simulate_analog(Sine(10e-6, 50.0), 0.06, plant, HAND_PICKED, opamp="ideal")
        return r.metadata, r.position
    tol, x = run()
    monkeypatch.setattr(closed_loop, "IDEAL_OPTIONS", "")
    default, x0 = run()
    assert tol["tran_options"].endswith("\n.options abstol=1e-10") and "abstol" not in default["tran_options"]
    per_point = {k: m["newton_iterations"] / m["solved_points"] for k, m in (("tol", tol), ("default", default))}
    assert per_point["tol"] < 0.92 * per_point["default"]                 # measured 2.35 against 2.64
    assert abs(tol["solved_points"] / default["solved_points"] - 1) < 0.05
    # the same loop: this start-up from rest is solved only to ~30 nm by either (against reltol 1e-5 at 1 us: 28.3 and
    # 31.4 nm); the tolerance's accuracy is measured on fig8's window against a converged run (docs/analog.md)
    assert np.max(np.abs(x - x0)) < 0.01 * 10e-6
