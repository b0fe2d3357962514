"""The disturbance experiments: the load force in every realization, the observer off, predicted against
simulated rejection (real ngspice for the circuit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezo_smc.compare.cases import disturbance as dist
from piezo_smc.compare.run import disturbance as run
from piezo_smc.plants.pea import PlantParams

PLANT = PlantParams()


@pytest.fixture(scope="module")
def specs():
    return run.designs(PLANT)


@pytest.fixture(scope="module")
def level():
    return dist.force_level(PLANT)


def _sine(frequency):
    return dist.sine_at_rest(frequency)


@pytest.mark.parametrize("realization", run.REALIZATIONS)
def test_predicted_rejection_matches_simulated_at_100_hz(realization, specs, level):
    """|x/F| of the sine force at 100 Hz at rest, observer on: the simulated fundamental within the bracket of
    the loop model (hysteresis slopes the run's piezo swing spans, widened by the fit's 5 %)."""
    row = run.measure(realization, _sine(100.0), PLANT, specs[realization], level, True)
    low, high = row["predicted_low_m_per_n"], row["predicted_high_m_per_n"]
    assert low <= row["x_over_f_m_per_n"] <= high, (realization, row["x_over_f_m_per_n"], low, high)
    assert row["agrees"]
    # the bracket is a tolerance, not a free pass: at most 20 % wide on this small swing
    assert high / low < 1.2


@pytest.mark.parametrize("realization", run.REALIZATIONS)
def test_observer_off_makes_low_frequency_rejection_worse(realization, specs, level):
    """At 10 Hz the simulated |x/F| without the observer is above the observer-on one by more than both
    tolerances (off's lowest bracket edge above on's highest), in every realization."""
    on, off = (run.measure(realization, _sine(10.0), PLANT, specs[realization], level, state) for state in (True, False))
    assert on["agrees"] and off["agrees"]
    assert off["x_over_f_m_per_n"] > on["predicted_high_m_per_n"] / on["predicted_low_m_per_n"] * on["x_over_f_m_per_n"]
    assert off["predicted_low_m_per_n"] > on["predicted_high_m_per_n"]


def test_observer_off_prediction_is_worse_below_the_crossover(specs):
    """The loop models: with the observer |x/F| falls as f^2 at low frequency, without it as f (the SMC's PI
    alone), so below 3 Hz the observer rejects better in every realization."""
    f = np.array([0.3, 1.0, 3.0])
    for r in run.REALIZATIONS:
        on = np.abs(run.predicted(r, PLANT, specs[r], f, True))
        off = np.abs(run.predicted(r, PLANT, specs[r], f, False))
        assert np.all(off > 10 * on), r
        assert on[1] / on[0] == pytest.approx((1.0 / 0.3) ** 2, rel=0.05)
        assert off[1] / off[0] == pytest.approx(1.0 / 0.3, rel=0.05)


def test_zero_load_is_the_unloaded_run_to_the_bit(specs):
    """A load of 0 N changes nothing in the ideal loop and the DSP (the force enters as - 0.0)."""
    from piezo_smc.discrete.loop import simulate_dsp
    from piezo_smc.laws.ideal import simulate_ideal
    ref = dist.TRACKING
    for simulate, spec in ((simulate_ideal, specs["ideal"]), (simulate_dsp, specs["dsp"])):
        plain = simulate(ref, 0.05, PLANT, spec)
        zero = simulate(ref, 0.05, PLANT, spec, load=dist.LoadStep(0.0, 0.01))
        assert np.array_equal(plain.position, zero.position)
        assert np.array_equal(plain.control, zero.control)


def test_dsp_load_column_agrees_with_rk4(specs, level):
    """The DSP's exact integrator with the load column against RK4 at 1 us on `plant_rhs` (the force as its
    argument), ideal converters: the load step's response within 0.1 % of its peak. The exact map holds the
    force over each 10 us sub-step at its midpoint value, a second-order error of ~(w_n h)^2 / 12 = 2.1e-4 of
    the response at the 800 Hz stage resonance; the bound is 5x that."""
    from dataclasses import replace
    from piezo_smc.discrete.loop import simulate_dsp
    quiet = replace(PLANT, sensor=replace(PLANT.sensor, noise_rms=0.0))
    load = dist.LoadStep(level, 0.005)
    kw = dict(adc=None, dac=None, load=load)
    exact = simulate_dsp(dist.Rest(), 0.05, quiet, specs["dsp"], **kw)
    rk4 = simulate_dsp(dist.Rest(), 0.05, quiet, specs["dsp"], integrator="rk4", plant_step=1e-6, **kw)
    assert np.max(np.abs(exact.position)) > 1e-6            # the load moved the stage
    w_n, h = 2 * math.pi * PLANT.stage.resonance_hz, exact.metadata["plant_step_s"]
    bound = 5 * (w_n * h) ** 2 / 12
    assert bound < 1.5e-3
    assert np.max(np.abs(exact.position - rk4.position)) < bound * np.max(np.abs(exact.position))


def test_static_load_is_held_by_every_loop(specs, level):
    """The step's residual is far below the open-loop deflection F/k in every loop (each law integrates: the
    SMC's PI on phi). The circuit's and the ideal loop's peak stays below F/k (stiffer than the flexure alone);
    the DSP's goes above it, as its loop model predicts: its |x/F| exceeds 1/k in its mid band (the second
    crossover near 26 Hz)."""
    step = dist.DISTURBANCES["disturbance-step-rest"][0]
    static = level / PLANT.stage.stiffness
    for r in run.REALIZATIONS:
        softest = np.max(np.abs(run.predicted(r, PLANT, specs[r], np.logspace(0, 3.5, 400), True)))
        for on in (True, False):
            row = run.measure(r, step, PLANT, specs[r], level, on)
            assert abs(row["residual_m"]) < 0.01 * static, (r, on)
            assert row["recovery_time_s"] is not None
            if r == "dsp":
                assert row["peak_deviation_m"] > static and softest > 1 / PLANT.stage.stiffness
            else:
                assert row["peak_deviation_m"] < static, (r, on)


def test_observer_off_circuit_grounds_the_estimate():
    """The observer-off deck ties the output summer's u_hat input to ground; the observer-on deck is unchanged."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.closed_loop import OBSERVER_SUM, controller_netlist
    from piezo_smc.laws.smc_dob import design
    import piezo_smc as ps
    gains = design(PLANT, ps.design("analog").spec)
    blocks = controller_blocks(PLANT, gains)
    on, off = controller_netlist(blocks, "tl07x"), controller_netlist(blocks, "tl07x", observer=False)
    line = next(ln for ln in on.splitlines() if ln.startswith(f"X{OBSERVER_SUM[0]} "))
    assert OBSERVER_SUM[1] in line.split()
    assert off == on.replace(line, line.replace(f" {OBSERVER_SUM[1]} ", " 0 "))


def test_observer_off_law_has_no_estimate():
    """Observer off: the ideal law's u equals the SMC part alone (the observer's state gone, its output 0)."""
    import piezo_smc as ps
    from piezo_smc.laws.smc_dob import block_polynomials, blocks, controller, design, law_polynomials, without_observer
    gains = design(PLANT, ps.design("ideal").spec)
    assert controller(gains, without_observer(blocks(gains))).nstates == controller(gains).nstates - 1
    num, den = law_polynomials(gains, without_observer(block_polynomials(gains)))
    # u_smc / x_m = -K Phi_n td / (dd^2 (td - tn)): the SMC's PI on phi only
    G = gains
    w = 2 * math.pi * 50.0
    s = 1j * w
    dz = s / (1 + s / G.w_d)
    expected = -G.K * (G.C * G.D + (G.C + G.D) * dz + dz**2) * (1 + 1 / (G.tau * s))
    assert np.polyval(num, s) / np.polyval(den, s) == pytest.approx(expected, rel=1e-9)


def test_step_metrics_and_fundamental_on_known_signals():
    t = np.arange(0, 0.1, 1e-5)
    d = np.where(t >= 0.01, 1e-6 * np.exp(-(t - 0.01) / 0.005), 0.0)
    m = dist.step_metrics(t, d, 0.01)
    assert m["peak_deviation_m"] == pytest.approx(1e-6)
    assert m["recovery_time_s"] == pytest.approx(0.005 * math.log(1 / dist.RECOVERY_FRACTION), abs=2e-5)
    sig = 3e-9 * np.cos(2 * np.pi * 50 * t + 0.4) + 1e-9
    assert dist.fundamental(t[:2000], sig[:2000], 50.0) == pytest.approx(3e-9 * np.exp(0.4j), rel=1e-9)


def test_sine_timing_is_whole_periods_ending_on_the_ms():
    for f in dist.SINE_FREQUENCIES + (7.0, 333.0):
        fit, end = dist.sine_timing(f, dist.REST_ONSET)
        assert (end - fit) * f == pytest.approx(round((end - fit) * f))
        assert end * 1e3 == pytest.approx(round(end * 1e3))
        assert fit - dist.REST_ONSET >= max(dist.SINE_SETTLE, 2 / f) - 1e-9


def test_registry_lists_the_disturbance_experiments():
    from piezo_smc.compare.run.registry import REGISTRY, SYSTEMS
    names = [n for n in REGISTRY if n.startswith("disturbance-")]
    assert names == list(dist.DISTURBANCES)
    assert all(REGISTRY[n].system == "disturbance" for n in names)
    assert "disturbance" in SYSTEMS


def test_run_help_lists_and_a_run_reports_them(tmp_path, capsys):
    """`piezo-smc run --help` names every disturbance experiment; a run of one on the ideal loop writes its rows
    (observer on and off) into summary.json and its section into the report, and runs no other realization."""
    import json
    from piezo_smc.compare.cli.main import main
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    for name in dist.DISTURBANCES:
        assert name in help_text.replace("- ", "-")
    out = tmp_path / "r"
    assert main(["run", "--experiments", "disturbance-step-rest", "--realizations", "ideal", "--out", str(out),
                 "--quiet"]) == 0
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [(r["realization"], r["observer"]) for r in rows] == [("ideal", "on"), ("ideal", "off")]
    assert rows[1]["peak_deviation_m"] > rows[0]["peak_deviation_m"] > 0
    assert "What the observer buys" in (out / "summary.md").read_text()


@pytest.mark.parametrize("decades", [(-5, 1), (-6, 2), (-2, 1)])
def test_the_rejection_figure_s_fixed_layout_is_tight_layout_s(decades):
    """Curves spanning 10^-5..10^1 um/N (the run's), 10^-6..10^2 and 10^-2..10^1 (every decade labelled, its
    exponent of one digit, negative or not), with simulated points on them: `REJECTION_LAYOUT` holds the text as
    tight_layout would."""
    from test_report_figures import _fits_tight_layout
    from piezo_smc.compare.report.disturbance import CURVE_HZ, _rejection
    from piezo_smc.compare.report.figures import _pyplot
    lo, hi = decades
    slope = np.logspace(lo, hi, CURVE_HZ.size) * 1e-6                     # [m/N]
    curves = {(r, state): slope * (1 if state == "on" else 2) for r in run.REALIZATIONS for state in ("on", "off")}
    rows = [{"realization": r, "observer": state, "frequency_hz": float(CURVE_HZ[k]),
             "x_over_f_m_per_n": float(curves[(r, state)][k])} for (r, state) in curves for k in (50, 150, 250)]
    fig = _rejection(rows, curves, slope[::-1])
    problems = _fits_tight_layout(fig)
    _pyplot().close(fig)
    assert not problems, problems
