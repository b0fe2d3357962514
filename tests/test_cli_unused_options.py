"""Every option a command accepts changes the run or is refused: an option given where nothing selected reads
it, an option given twice, a DSP sample rate the design cannot sample, each is one line on stderr, exit 2 and
nothing written, before any simulation. Run as a user runs it: the installed program in a subprocess."""

import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.compare.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "examples" / "params.toml")


def _refused(tmp_path, argv: list[str]) -> str:
    """Run ``piezo-smc ARGV --out DIR``; assert exit 2, one line on stderr and no DIR; return the line."""
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.entry", *argv, "--out", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert not out.exists()
    return done.stderr


FIG6_IDEAL = ["run", "--experiments", "yannier-fig6", "--realizations", "ideal"]
LIU = ["run", "--experiments", "liu-fig11"]


@pytest.mark.parametrize("argv, says", [
    (FIG6_IDEAL + ["--delay", "0.7"], "--delay changes nothing here: no selected run is on the dsp realization"),
    (FIG6_IDEAL + ["--sample-rate", "20000"], "--sample-rate changes nothing here: no selected run is on the dsp"),
    (FIG6_IDEAL + ["--dsp-law", "c"], "--dsp-law changes nothing here"),
    (FIG6_IDEAL + ["--dsp-seeds", "5"], "--dsp-seeds changes nothing here: no selected run is on the dsp"),
    (FIG6_IDEAL + ["--analog-seeds", "5"], "--analog-seeds changes nothing here: no selected run is on the analog"),
    (FIG6_IDEAL + ["--max-step", "1e-6"], "--max-step changes nothing here: no selected run is on the analog"),
    (FIG6_IDEAL + ["--gains", "fixed", "--opamp", "op27"], "--opamp changes nothing here"),
    (["run", "--experiments", "yannier-fig6", "--liu-set", "robust"],
     "--liu-set changes nothing here: no selected experiment is Liu et al. (2005)'s"),
    (LIU + ["--seeds", "4"], "--seeds changes nothing here: no selected experiment is a reference run"),
    (LIU + ["--params", EXAMPLE], "--params changes nothing here"),
    (LIU + ["--realizations", "ideal"], "--realizations changes nothing here"),
    (LIU + ["--gains", "rule"], "--gains changes nothing here"),
    (LIU + ["--delay", "0.5"], "--delay changes nothing here: no selected experiment is a reference run"),
    (LIU + ["--no-budget"], "--no-budget changes nothing here"),
    (["run", "--experiments", "disturbance-sine", "--simulate-anyway"], "--simulate-anyway changes nothing here"),
    (["sweep", "--realizations", "analog", "--frequencies", "5", "--sample-rates", "5000", "--seeds", "1"],
     "--sample-rates changes nothing here: the sample-rate sweep is the DSP's"),
    (["verify", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler changes nothing here: it is the Monte Carlo's"),
    (["verify", "--seed", "7"], "--seed changes nothing here"),
    (["verify", "--jobs", "3"], "--jobs changes nothing here"),
    (["run", "--reference", "sine:pp=1e-6", "--reference", "sine:pp=2e-6"], "argument --reference: given twice"),
    (["run", "--seeds", "2", "--seeds", "3"], "argument --seeds: given twice"),
])
def test_an_option_that_changes_nothing_is_refused(tmp_path, argv, says):
    err = _refused(tmp_path, argv)
    assert says in err, err


@pytest.mark.parametrize("argv", [["design", "--realization", "dsp", "--sample-rate", "100"],
                                  ["codegen", "--sample-rate", "100"]])
def test_design_and_codegen_refuse_the_rates_run_refuses(tmp_path, argv):
    """The design of a DSP at 100 Hz would have its sliding surface above the sample rate: refused as `run` does."""
    err = _refused(tmp_path, argv) if argv[0] == "codegen" else _design_refused(argv)
    assert "--sample-rate 100: the DSP needs 600..1e+06 Hz (at least twice design.surface_hz = 300 Hz" in err, err


def _design_refused(argv: list[str]) -> str:
    """`piezo-smc design ARGV` (no --out): exit 2 and one line; return it."""
    done = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.entry", *argv], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and not done.stdout, (done.returncode, done.stderr)
    return done.stderr


def test_seed_counts_of_a_noise_free_sensor_are_refused(tmp_path):
    quiet = tmp_path / "quiet.toml"
    quiet.write_text("[sensor]\nnoise_rms = 0.0\n")
    err = _refused(tmp_path, ["run", "--reference", "sine:pp=10e-6,f=20", "--params", str(quiet), "--seeds", "3"])
    assert "--seeds changes nothing here: the sensor is noise-free (sensor.noise_rms = 0)" in err, err


def test_a_default_kept_is_not_given():
    """Only what the user typed is refused: the defaults (--gains rule, verify --seed 1) are not "given"."""
    from piezo_smc.compare.cli.inputs import given
    args = build_parser().parse_args(["run", "--experiments", "liu-fig11"])
    assert not any(given(args, d) for d in ("gains", "seeds", "realizations", "no_budget", "params"))
    assert not given(build_parser().parse_args(["verify"]), "seed")


def test_the_options_that_matter_elsewhere_are_accepted():
    """--opamp designs the ideal loop's gains (the circuit's design), --params and --realizations reach the
    disturbance experiments, a repeated list option appends."""
    from piezo_smc.compare.cli.inputs import refuse_unused_options
    parse = build_parser().parse_args
    refuse_unused_options(parse(["run", "--opamp", "op27"]), runs=True, realizations=["ideal"], systems={"yannier"},
                          fixed_gains=False)
    refuse_unused_options(parse(["run", "--params", EXAMPLE, "--realizations", "dsp", "--gains", "fixed"]),
                          runs=False, realizations=["dsp"], systems={"disturbance"}, fixed_gains=True)
    refuse_unused_options(parse(["run", "--no-budget", "--seeds", "2"]), runs=True, realizations=["ideal"],
                          systems={"yannier"}, fixed_gains=False)
    args = parse(["run", "--experiments", "yannier-fig6", "--experiments", "liu-*,yannier-fig6"])
    assert args.experiments == ["yannier-fig6", "liu-*"]
    args = parse(["sweep", "--frequencies", "1", "--frequencies", "5,20"])
    assert args.frequencies == [1.0, 5.0, 20.0]


@pytest.mark.parametrize("argv, says", [
    (["run", "--sample-rate", "-1e4"], "argument --sample-rate: must be a number > 0, got -1e4"),
    (["run", "--delay", "-.5"], "argument --delay: must be a number >= 0 and <= 10, got -.5"),
    (["codegen", "--delay", "50"], "argument --delay: must be a number >= 0 and <= 10, got 50"),
])
def test_a_negative_number_reaches_the_range_check(tmp_path, argv, says):
    """``--sample-rate -1e4`` is a value out of range, not a missing value."""
    err = _refused(tmp_path, argv)
    assert says in err, err


def test_a_negative_temperature_is_a_value():
    assert build_parser().parse_args(["board", "--temperature", "-10..50"]).temperature == (-10.0, 50.0)
