"""Bad input to the public API is refused as the command line refuses it: one `ValueError` naming the parameter
and how to fix it, raised before anything is designed or simulated (issue 32). Each limit is the one a parameter
file or the command line already applies (`support.config.param`, `compare.run.preflight`), not a new number."""

import math
import re
from dataclasses import replace

import pytest

import piezo_smc as ps

NAN = math.nan
REF = ps.Sine(pp=10e-6, f=5)


@pytest.mark.parametrize("field, value, says", [
    ("gain_scale", NAN, "must be finite, got nan"), ("tau", NAN, "must be finite, got nan"),
    ("observer_hz", NAN, "must be finite"), ("surface_hz", -5.0, "must be between 0.01 and 1e+06, got -5.0")])
def test_a_design_figure_out_of_its_range_is_refused_when_made(field, value, says):
    """The same words a parameter file's [design] table gets (tests/test_reliability_params.py), for a spec made
    in a script: at `DesignSpec(...)` and at `replace(...)` of a frozen design's, before any loop is built."""
    with pytest.raises(ValueError, match=rf"^design\.{field}: {re.escape(says)}"):
        ps.DesignSpec(**{field: value})
    with pytest.raises(ValueError, match=rf"^design\.{field}: {re.escape(says)}"):
        replace(ps.design("dsp").spec, **{field: value})


@pytest.mark.parametrize("table, field, value, says", [
    ("stage", "stiffness", -3e5, "must be between 1000 and 1e+10, got -300000.0"),
    ("stage", "resonance_hz", 0.0, "must be between 10 and 20000, got 0.0"),
    ("sensor", "noise_rms", NAN, "must be finite, got nan"),
    ("amplifier", "gain", math.inf, "must be finite, got inf")])
def test_a_plant_parameter_out_of_its_range_is_refused_when_made(table, field, value, says):
    """The checks of a --params file's plant tables, for a plant made in a script (so no simulate, design, run or
    experiment can be handed one)."""
    plant = ps.PlantParams()
    with pytest.raises(ValueError, match=rf"^{table}\.{field}: {re.escape(says)}"):
        replace(plant, **{table: replace(getattr(plant, table), **{field: value})})


def test_an_unknown_op_amp_is_refused_with_the_known_names(tmp_path):
    with pytest.raises(ValueError, match=r"^options\.opamp: unknown op-amp 'bogus'; choose from .*tl07x"):
        ps.simulate("analog", REF, options=ps.RunOptions(opamp="bogus"))
    with pytest.raises(ValueError, match=r"^options\.opamp: unknown op-amp 'bogus'"):
        ps.design("ideal", options=ps.RunOptions(opamp="bogus"))      # the ideal loop shares the circuit's design
    with pytest.raises(ValueError, match=r"^options\.opamp: unknown op-amp 'bogus'"):
        ps.run(tmp_path / "r", realizations=["analog"], options=ps.RunOptions(opamp="bogus"))
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("seeds", [0, -1, 1.5, True])
def test_a_seed_count_that_is_no_count_is_refused(seeds):
    with pytest.raises(ValueError, match=rf"^seeds: must be a whole number >= 1 .*got {seeds!r}"):
        ps.experiment("yannier-fig6").run(realizations=("ideal",), seeds=seeds)
    with pytest.raises(ValueError, match=rf"^options\.seeds: must be a whole number >= 1 .*got {seeds!r}"):
        ps.RunOptions(seeds=seeds)


@pytest.mark.parametrize("field", ["analog_seeds", "dsp_seeds"])
def test_the_other_seed_counts_are_checked_too(field, tmp_path):
    with pytest.raises(ValueError, match=rf"^options\.{field}: must be a whole number >= 1"):
        ps.run(tmp_path / "r", options=ps.RunOptions(**{field: 0}))
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("jobs", [0, -2])
def test_a_worker_count_below_one_is_refused(jobs):
    """As ``--jobs 0`` is: None, not 0, is "one per core"."""
    with pytest.raises(ValueError, match=rf"^jobs: must be a whole number >= 1 .*None: one per core.*got {jobs}"):
        ps.experiment("yannier-fig6").run(realizations=("ideal",), seeds=1, jobs=jobs)
    with pytest.raises(ValueError, match=r"^jobs: must be a whole number >= 1"):
        ps.executor(jobs)


@pytest.mark.parametrize("rate", [100.0, NAN, 1e9])
def test_a_dsp_rate_the_command_line_refuses_is_refused(rate, tmp_path):
    """`piezo-smc run --sample-rate 100` says "the DSP needs 600..1e+06 Hz (at least twice design.surface_hz)";
    `simulate` and an experiment's ``run`` say the same of ``options.sample_rate``, `run` what the command says."""
    options = ps.RunOptions(sample_rate=rate)
    says = rf"^options\.sample_rate {re.escape(f'{rate:g}')}: the DSP needs 600\.\.1e\+06 Hz "
    with pytest.raises(ValueError, match=says + r"\(at least twice design\.surface_hz = 300 Hz"):
        ps.simulate("dsp", REF, options=options)
    with pytest.raises(ValueError, match=r"^options\.sample_rate"):
        ps.experiment("yannier-fig6").run(realizations=("dsp",), seeds=1, options=options)
    with pytest.raises(ValueError, match=r"sample.rate .*: the DSP needs"):    # run's own check (check_run)
        ps.run(tmp_path / "r", realizations=["dsp"], options=options)


@pytest.mark.parametrize("make, says", [
    (lambda: ps.Sine(pp=-1e-6), r"^Sine: pp must be > 0, got -1e-06"),
    (lambda: ps.Sine(pp=1e-6, f=0), r"^Sine: f must be > 0, got 0"),
    (lambda: ps.Sine(pp=1e-6, f=NAN), r"^Sine: f must be finite, got nan"),
    (lambda: ps.Triangle(pp=1e-6, offset=2e-3), r"^Triangle: offset=0\.002 m is beyond any piezo stroke"),
    (lambda: ps.Pulse(pp=1e-6, period=0), r"^Pulse: period must be > 0, got 0"),
    (lambda: ps.Pulse(pp=1e-6, start=-1), r"^Pulse: start must be >= 0"),
    (lambda: ps.Heartbeat(pp=1e-6, f=-1), r"^Heartbeat: f must be > 0, got -1"),
    (lambda: ps.Heartbeat(pp=1e-6, ramp=1e-7), r"^Heartbeat: ramp=1e-07 s is shorter than the 1e-05 s output step"),
    (lambda: ps.LoadStep(NAN, 0.1), r"^LoadStep\.level: must be a finite number, got nan"),
    (lambda: ps.LoadStep(0.3, -1), r"^LoadStep\.at: must be >= 0"),
    (lambda: ps.LoadSine(0.3, 0, 0.1), r"^LoadSine\.frequency: must be > 0, got 0")])
def test_a_reference_or_load_out_of_the_command_lines_limits_is_refused_when_made(make, says):
    """The limits of ``--reference`` (`compare.cases.references.field_problem`, one list for both)."""
    with pytest.raises(ValueError, match=says):
        make()


@pytest.mark.parametrize("duration", [NAN, math.inf, 0.0, -1.0])
def test_a_run_length_that_is_no_time_is_refused(duration):
    with pytest.raises(ValueError, match=rf"^duration: must be a finite time > 0 \[s\].*got {duration!r}"):
        ps.simulate("ideal", REF, duration=duration)


def test_a_reference_the_output_grid_cannot_resolve_is_refused():
    with pytest.raises(ValueError, match=r"^reference Sine\(.*\): frequency 100000 Hz is above 5000 Hz"):
        ps.simulate("ideal", ps.Sine(pp=1e-6, f=1e5))


@pytest.fixture(scope="module")
def short_run():
    """A 0.2 s ideal run (its last sample at 0.2 s)."""
    return ps.simulate("ideal", REF, duration=0.2)


@pytest.mark.parametrize("window, says", [(-1, "give a start >= 0"), (NAN, "give a start >= 0"),
                                          ((0.1, 0.05), "stop > start"), (0.2, "leaves 1 sample"),
                                          (0.5, "leaves 0 sample")])
def test_a_metrics_window_without_two_samples_is_refused(short_run, window, says):
    with pytest.raises(ValueError, match=rf"^window {re.escape(repr(window))}: .*{says}.*the run covers 0\.\.0\.2 s"):
        short_run.metrics(window)
    assert short_run.metrics(0.1).error_pp > 0                  # a window of many samples still answers
