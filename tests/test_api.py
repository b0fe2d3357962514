"""The public API (`import piezo_smc as ps`): light import, the frozen designs as defaults, a refused design,
one result type with metrics, labels, pandas and plots, ensembles as `run` makes them."""

import runpy
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import piezo_smc as ps
from piezo_smc.compare.api import public
from piezo_smc.compare.cases.experiments import EXPERIMENTS, custom
from piezo_smc.compare.run.design import FROZEN_DIR, design_for, read_frozen
from piezo_smc.compare.run.runner import Task, run_task
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.result import tracking_metrics

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ps.Sine(pp=10e-6, f=5)
#: `REFERENCE`'s evaluation window: from its start-up on (`compare.cases.references.startup`) [s]
WINDOW = custom(REFERENCE).startup


def test_import_stays_light():
    """``import piezo_smc`` and ``import piezo_smc.plants`` load nothing numerical: the API's names load on use."""
    code = ("import sys, piezo_smc, piezo_smc.plants; "
            "print(sorted(m for m in ('numpy', 'numba', 'matplotlib', 'control', 'PySpice', 'scipy', "
            "'piezo_smc.compare.api.public') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_the_public_names_are_one_list():
    assert ps.__all__ == public.__all__
    assert all(getattr(ps, name) is getattr(public, name) for name in ps.__all__)
    assert set(ps.__all__) <= set(dir(ps))
    with pytest.raises(AttributeError, match="no attribute 'simulate_dsp'"):
        ps.simulate_dsp


def test_the_defaults_are_the_frozen_designs_run_uses():
    """`design` without options is the design `run` takes for each realization (its options unset), read from
    designs/*.toml; the ideal loop shares the circuit's."""
    rule, plant, base = DesignRule(), ps.PlantParams(), ps.DesignSpec()
    for realization, stem in (("analog", "analog-tl07x"), ("dsp", "dsp-10kHz-euler-delay0.2")):
        d = ps.design(realization)
        assert d is design_for(realization, plant, base, rule, {}, {})
        assert d.source == f"frozen (designs/{stem}.toml)"
        frozen = read_frozen(FROZEN_DIR / f"{stem}.toml")["spec"]
        assert {k: getattr(d.spec, k) for k in frozen} == frozen
    assert ps.design("ideal") is ps.design("analog")
    with pytest.raises(ValueError, match="unknown realization 'spice'"):
        ps.design("spice")


@pytest.mark.parametrize("realization", ["ideal", "dsp"])
def test_simulate_is_the_runners_run_with_the_frozen_design(realization):
    """The API's run of a reference is `run`'s task of it with the frozen design, to the bit."""
    result = ps.simulate(realization, REFERENCE)
    task = Task(custom(REFERENCE), realization, ps.PlantParams(), ps.design(realization).spec)
    _, runner = run_task(task)
    assert np.array_equal(result.position, runner.position) and np.array_equal(result.measured, runner.measured)
    assert result.info.realization == realization
    assert result.info.design == {k: getattr(ps.design(realization).spec, k) for k in result.info.design}
    assert result.info.seed == 1 and result.info.noise_rms == ps.PlantParams().sensor.noise_rms
    assert {"python", "piezo-smc", "numpy", "numba"} <= set(result.info.versions)


def test_an_unstable_design_is_refused_naming_its_figures():
    """The old hand-picked gains (DesignSpec()) on the 10 kHz DSP: `simulate` refuses them, naming the figures
    and the case; with check=False they run and the stage does not track (a limit cycle at the rails)."""
    with pytest.raises(ps.DesignRejected, match=r"dsp loop .* unstable .*design\.gain_scale = 1 \(its design's "
                                                 r"0\.2438\).*check=False"):
        ps.simulate("dsp", REFERENCE, design=ps.DesignSpec())
    assert issubclass(ps.DesignRejected, ValueError)
    lost = ps.simulate("dsp", REFERENCE, design=ps.DesignSpec(), check=False).metrics(WINDOW)
    assert lost.error_pp > lost.reference_pp                     # measured 316 um against 10 um


def test_a_design_past_the_rules_bound_is_refused():
    """A stable design whose M_s breaks the rule's bound is refused too (K x1.5: M_s 2.08 at the loop gain
    x1.25, measured), naming the one figure changed; the frozen designs hold on their loops."""
    hot = replace(ps.design("analog").spec, gain_scale=1.5 * ps.design("analog").spec.gain_scale)
    with pytest.raises(ps.DesignRejected, match=r"ideal loop \(ideal law\) has M_s 2\.0\d+, above the rule's bound 2, "
                                                 r"at a = 0, loop gain x1\.25 .* with design\.gain_scale = 1\.036 "
                                                 r"\(its design's 0\.6908\);"):
        ps.simulate("ideal", REFERENCE, design=hot)
    for realization in ps.REALIZATIONS:
        public.check_design(realization, ps.design(realization).spec)


def test_the_refusal_names_an_unstable_case_before_one_past_the_bound():
    """The frozen DSP design with K x4: M_s 6.7 at the loop gain x0.8, unstable linearized at x1 and x1.25
    (measured); the message names the unstable case, not the first case the rule lists."""
    bold = replace(ps.design("dsp").spec, gain_scale=4 * ps.design("dsp").spec.gain_scale)
    with pytest.raises(ps.DesignRejected, match=r"dsp loop .* is unstable \(its slowest mode grows at [\d.]+ 1/s\) "
                                                 r"at a = 0, loop gain x1 \(6 of 6 cases .* with "
                                                 r"design\.gain_scale = 0\.9752 \(its design's 0\.2438\);"):
        ps.simulate("dsp", REFERENCE, design=bold)


def test_the_lower_level_simulations_take_no_default_design():
    """`simulate_dsp(reference, duration, plant)` once ran the hand-picked gains silently: now it asks."""
    from piezo_smc.discrete.loop import simulate_dsp
    from piezo_smc.laws.ideal import simulate_ideal
    for simulate in (simulate_dsp, simulate_ideal):
        with pytest.raises(TypeError, match=r"give the design figures `spec`.*piezo_smc.design"):
            simulate(REFERENCE, 0.01, ps.PlantParams())


def test_the_result_has_labelled_signals_metrics_pandas_and_a_plot():
    result = ps.simulate("ideal", REFERENCE)
    assert result.names[:7] == ["time", "reference", "position", "measured", "error", "true_error", "control"]
    assert [result.unit(n) for n in ("time", "position", "control")] == ["s", "m", "V"]
    assert np.array_equal(result["error"], result.reference - result.measured)
    with pytest.raises(KeyError, match="no signal 'phi'; this run has time, reference"):
        result["phi"]
    m = result.metrics(WINDOW)
    assert m == tracking_metrics(result.time, result.reference, result.error, WINDOW)
    part = result.metrics((WINDOW, 0.3))
    assert part.error_pp <= m.error_pp and part.reference_pp == pytest.approx(REFERENCE.pp, rel=1e-3)
    assert result.metrics(WINDOW, true_error=True).error_pp < m.error_pp      # the sensor noise is not in it
    frame = result.to_pandas()
    assert list(frame.columns) == result.names[1:] and frame.index.name == "time"
    assert frame.attrs["units"]["position"] == "m" and np.array_equal(frame["position"].to_numpy(), result.position)
    import matplotlib
    matplotlib.use("Agg")
    fig = result.plot()
    assert len(fig.axes) == 2 and [a.get_ylabel() for a in fig.axes] == ["[um]", "[V]"]


def test_to_pandas_says_what_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="needs pandas: pip install pandas"):
        ps.simulate("ideal", REFERENCE, duration=0.01).to_pandas()


@pytest.mark.ngspice
def test_the_example_gets_the_frozen_design_figures():
    """examples/three_realizations.py (the public API only) runs ideal, analog (ngspice) and DSP on one
    reference and gets `run`'s figures for the frozen designs: each run equals the runner's task; the analog
    run also returns its internal nodes, which add up as the output summer does (u = u_smc + u_hat within
    1 % of max |u|: the op-amp's finite gain and bandwidth; measured 0.54 %)."""
    example = runpy.run_path(str(ROOT / "examples" / "three_realizations.py"), run_name="example")
    results = example["run"]()
    assert list(results) == list(ps.REALIZATIONS)
    for realization, result in results.items():
        _, runner = run_task(Task(custom(REFERENCE), realization, ps.PlantParams(), ps.design(realization).spec))
        assert result.metrics(WINDOW) == runner.metrics(WINDOW), realization
    analog = results["analog"]
    assert {"phi", "u_smc", "u_hat", "v(phin)", "v(uhn)"} <= set(analog.signals)
    assert analog.unit("phi") == "m/s^2" and analog.unit("u_hat") == "V"
    summed = analog["u_smc"] + analog["u_hat"]
    assert np.max(np.abs(analog.control - summed)) < 0.01 * np.max(np.abs(analog.control))
    assert analog.info.versions["ngspice"] and "ngspice" in analog.info.solver


def test_an_experiment_runs_as_run_does():
    """`experiment(name).run` makes `run`'s ensembles: the seeds, the rows and their statistics (mean, 1 sigma,
    standard error), the paper's figure on the realization it measured."""
    from piezo_smc.compare.run import ensemble as ens
    short = replace(EXPERIMENTS["yannier-fig6"], duration=0.3, startup=0.1)
    out = public.ExperimentRunner(short).run(realizations=("ideal", "dsp"), seeds=3, jobs=1)
    for realization in ("ideal", "dsp"):
        e = out[realization]
        assert e.seeds == (1, 2, 3) and e.trace.info.seed == 1
        base = Task(short, realization, ps.PlantParams(), ps.design(realization).spec,
                    ps.RunOptions().realization_options(realization))
        rows = [run_task(ens.seeded(base, s))[0].error_pp_m for s in (1, 2, 3)]
        assert e.error_pp.mean == pytest.approx(np.mean(rows), rel=1e-12)
        assert e.error_pp.std == pytest.approx(np.std(rows, ddof=1), rel=1e-9)
        assert e.error_pp.se == pytest.approx(np.std(rows, ddof=1) / np.sqrt(3), rel=1e-9)
    assert out["dsp"].paper_error_pp == 110e-9 and out["ideal"].paper_error_pp is None
    with pytest.raises(ValueError, match="unknown experiment 'fig99'; known: yannier-fig6"):
        ps.experiment("fig99")
    assert ps.experiments()[:1] == ["yannier-fig6"] and "liu-fig15" in ps.experiments()


@pytest.mark.ngspice
def test_verify_checks_the_frozen_board():
    """`verify` is `circuits.verify.verify` on the frozen board: the BOM of its parts and every block's `.ac`
    within tolerance (True), printed where asked."""
    import io

    from piezo_smc.circuits.verify import verify
    mine, theirs = io.StringIO(), io.StringIO()
    assert ps.verify(out=mine) is True
    assert verify(ps.PlantParams(), ps.design("analog").spec, out=theirs) is True
    assert mine.getvalue() == theirs.getvalue() and "blocks: PASS" in mine.getvalue()


@pytest.mark.slow
@pytest.mark.ngspice
def test_an_experiment_reproduces_the_frozen_predictions():
    """`experiment(name).run()` with `run`'s defaults gives the predictions of a full `make run`
    (tests/data/predictions.json, within test_predictions' tolerance: two standard errors and the machine's
    spread): the DSP's fig6 (64 seeds and more) and the analog's fig9 (ngspice on seed 1 + the ideal ensemble)."""
    from test_predictions import FROZEN, _tolerance
    for name, realization in (("yannier-fig6", "dsp"), ("yannier-fig9", "analog")):
        (frozen,) = [p for p in FROZEN if (p["experiment"], p["realization"]) == (name, realization)]
        e = ps.experiment(name).run(realizations=(realization,), jobs=2)[realization]
        assert len(e.seeds) == frozen["n"]
        assert e.error_pp.mean == pytest.approx(frozen["mean_m"], abs=_tolerance(frozen)), name
        assert e.error_pp.se == pytest.approx(frozen["se_m"], rel=0.05), name


def test_a_reference_beyond_the_stroke_is_refused_as_run_refuses_it():
    """`simulate` checks the reach as `run` does (`compare.run.preflight.check_reach`, the stage's -1.46..108.7 um
    at the default rails): a span wider than the stroke and an offset past its upper end are each one
    ValueError naming the end and the fix; check=False runs it (the stage saturates short of the reference: the
    stroke's ends are a slow cycle's, a 5 Hz one overshoots them by a few um)."""
    from piezo_smc.plants.pea import stroke
    low, high = stroke(ps.PlantParams())
    wide = ps.Sine(pp=2 * (high - low), f=5)
    with pytest.raises(ValueError, match=r"^the reference spans .* wider than the .* um the stage reaches at the "
                                         r"amplifier rails .*: lower its pp .* give simulate\(\.\.\., check=False\)"):
        ps.simulate("ideal", wide)
    with pytest.raises(ValueError, match=r"^the reference reaches .* above the upper end .*lower its offset"):
        ps.simulate("dsp", ps.Sine(pp=10e-6, f=5, offset=high))
    with pytest.raises(ValueError, match=r"^the reference .* wider than"):      # a function with a duration
        ps.simulate("ideal", lambda t: wide(t), duration=0.3)
    saturated = ps.simulate("ideal", wide, check=False)            # the rails hold it: it spans ~0.53 x its 220 um
    assert np.ptp(saturated.position) < 0.75 * wide.pp


@pytest.mark.parametrize("realization", ["ideal", "dsp"])
def test_a_load_with_the_observer_off_is_the_disturbance_experiments_run(realization):
    """`simulate(..., load=, observer=)` is the disturbance experiments' run (`compare.run.disturbance.simulate`)
    to the bit, observer on and off, and the load moves the stage at rest (the observer off: further)."""
    from piezo_smc.compare.cases import disturbance as dist
    from piezo_smc.compare.run import disturbance as dz
    plant = ps.PlantParams()
    quiet = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
    step = dist.DISTURBANCES["disturbance-step-rest"][0]
    level = dist.force_level(plant)
    spec = ps.design(realization).spec
    peak = {}
    for observer in (True, False):
        theirs = dz.simulate(realization, step, plant, spec, level, observer)
        mine = ps.simulate(realization, ps.Rest(), plant=quiet, design=spec, duration=step.duration,
                           load=ps.LoadStep(level, step.onset), observer=observer)
        assert np.array_equal(mine.position, theirs.position) and np.array_equal(mine.control, theirs.control)
        peak[observer] = np.max(np.abs(mine.position))
    assert 0 < peak[True] < peak[False]


def test_verify_board_refuses_a_folder_it_did_not_write_before_printing(tmp_path):
    """`verify_board` replaces its folder as `run` does: one holding a file piezo-smc did not write is refused
    (an OSError naming it) before anything is printed or simulated."""
    import io

    from piezo_smc.compare.run.output import OutputError
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "todo.txt").write_text("mine\n")
    printed = io.StringIO()
    with pytest.raises(OutputError, match="todo.txt"):
        ps.verify_board(mine, out=printed)
    assert printed.getvalue() == "" and (mine / "todo.txt").read_text() == "mine\n"


@pytest.mark.slow
@pytest.mark.ngspice
def test_verify_board_is_what_the_command_line_prints(tmp_path):
    """``piezo-smc verify`` is a client of `verify_board`: the command's output is the function's, then the
    files written and the verdict; the frozen board passes and its files are there."""
    import io

    printed = io.StringIO()
    verdict = ps.verify_board(tmp_path / "api", out=printed)
    assert verdict.passed and verdict.failures == ()
    assert all((tmp_path / "api" / name.rstrip("/")).exists() for name in verdict.files)
    done = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "verify", "--out", str(tmp_path / "cli")],
                          capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert done.returncode == 0, done.stderr
    assert done.stdout == printed.getvalue() + (f"written: {tmp_path / 'cli'}/bom.csv, bom.md, loop_gain.png, "
                                                "schematics/\nverify: PASS\n")


def test_codegen_writes_the_module_the_command_line_writes(tmp_path, capsys):
    """``piezo-smc codegen`` is a client of `codegen`: the same law, byte for byte, for the same options (the
    20 kHz design here, the command's --sample-rate), and the same words printed (its folder named)."""
    from piezo_smc.compare.cli.main import main
    text = ps.codegen(tmp_path / "api", options=ps.RunOptions(sample_rate=20e3), precision="float32")
    assert main(["codegen", "--out", str(tmp_path / "cli"), "--sample-rate", "20000", "--precision", "float32"]) == 0
    assert capsys.readouterr().out == text.replace(str(tmp_path / "api"), str(tmp_path / "cli"))
    for name in ("piezo_law.c", "piezo_law.h", "recorded.txt"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert "20000" in (tmp_path / "api" / "piezo_law.h").read_text()


def test_run_options_given_are_the_ones_that_differ_from_the_defaults():
    """What a run's plan carries per realization: only what differs from `RunOptions()` (an unchanged default is
    no option), so `ps.run` and ``piezo-smc run`` with the same values make the same plan."""
    assert ps.RunOptions().given() == {}
    assert ps.RunOptions(sample_rate=20e3, opamp="op27", seeds=3).given() == {"dsp": {"sample_rate": 20e3},
                                                                            "analog": {"opamp": "op27"}}
    assert ps.RunOptions(sample_rate=ps.RunOptions().sample_rate).given() == {}


@pytest.mark.slow
def test_run_writes_what_the_command_line_writes(tmp_path):
    """``piezo-smc run`` is a client of `run`: one reference on the ideal and the DSP loop, two seeds, the DSP
    at 20 kHz, gives the same rows (every figure to the bit, the timings aside) from the function as from the
    command."""
    import json
    table = ps.run(tmp_path / "api", experiments=[ps.Sine(pp=10e-6, f=5)], realizations=("ideal", "dsp"),
                   options=ps.RunOptions(sample_rate=20e3, seeds=2, dsp_seeds=2), budget=False)
    done = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--reference",
                           "sine:pp=10e-6,f=5", "--realizations", "ideal,dsp", "--seeds", "2", "--sample-rate", "20000",
                           "--quiet", "--out", str(tmp_path / "cli")], capture_output=True, text=True, cwd=ROOT,
                          timeout=900)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(table)
    rows = [json.loads((tmp_path / side / "summary.json").read_text())["rows"] for side in ("api", "cli")]
    assert [r["realization"] for r in rows[0]] == ["ideal", "dsp"] and len(rows[0]) == len(rows[1])
    assert _untimed(rows[0]) == _untimed(rows[1])


#: A row's figures that are the machine's time, not the run's result.
TIMINGS = ("wall_s", "real_time_factor")


def _untimed(value):
    """`value` (rows of summary.json) without its `TIMINGS`, at every depth."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMINGS}
    return [_untimed(v) for v in value] if isinstance(value, list) else value


def test_the_netlists_written_are_the_checked_in_ones_and_an_edit_is_stale(tmp_path):
    """`write_netlists` writes the decks `piezo-smc netlists` checks in (the package's netlists/ is current);
    a deck edited afterwards is the one `stale_netlists` names."""
    assert public.NETLISTS_DIR == ROOT / "netlists" and ps.stale_netlists() == []
    paths = ps.write_netlists(tmp_path)
    assert sorted(p.name for p in paths) == sorted(p.name for p in (ROOT / "netlists").glob("*") if p.name != "README.md")
    assert all(p.read_text() == (ROOT / "netlists" / p.name).read_text() for p in paths)
    assert ps.stale_netlists(tmp_path) == []
    (tmp_path / "closed_loop_fig8.cir").write_text("* edited\n")
    assert ps.stale_netlists(tmp_path) == ["closed_loop_fig8.cir"]
