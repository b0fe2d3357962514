"""The hostile-input battery of issue 11: each case is one line on stderr, the right exit code, no results."""

import os
import subprocess
import sys

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.console import ECHO_MAX


def _one_line(capsys, argv) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "Warning" not in err, err
    return code, err


def _toml(tmp_path, text: str):
    path = tmp_path / "p.toml"
    path.write_text(text)
    return str(path)


DIFFERENTIATOR = "[design]\ndifferentiator_hz = 1e9\n"


@pytest.mark.parametrize("argv", [
    ["verify"], ["netlists", "--dir", "{tmp}/decks"], ["run", "--realizations", "analog"],
    ["sweep", "--realizations", "analog"], ["calibrate"],
])
@pytest.mark.slow
def test_a_circuit_that_cannot_be_built_is_exit_2_everywhere_naming_the_parameter(tmp_path, capsys, argv):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--params", _toml(tmp_path, DIFFERENTIATOR)]
    if argv[0] in ("run", "sweep"):
        argv += ["--out", str(tmp_path / "r")]
    code, err = _one_line(capsys, argv)
    assert code == 2 and "design.differentiator_hz = 1e+09 Hz" in err and "keep differentiator_hz within" in err
    assert not (tmp_path / "r").exists() and not (tmp_path / "decks").exists()


def test_a_slow_amplifier_is_named_not_the_sample_rate(tmp_path, capsys):
    params = _toml(tmp_path, "[amplifier]\nbandwidth_hz = 50\n")
    code, err = _one_line(capsys, ["run", "--realizations", "dsp", "--experiments", "yannier-fig6", "--gains", "fixed",
                                   "--params", params, "--out", str(tmp_path / "r")])
    assert code == 2 and "amplifier.bandwidth_hz = 50" in err and "the default 10000 Hz" in err, err


def test_an_unstable_design_is_refused_before_simulating_and_the_flag_is_named(tmp_path, capsys):
    params = _toml(tmp_path, "[design]\ngain_scale = 50\n")
    code, err = _one_line(capsys, ["run", "--realizations", "ideal", "--experiments", "yannier-fig6", "--gains",
                                   "fixed", "--params", params, "--out", str(tmp_path / "r")])
    assert code == 2 and "unstable" in err and "design.gain_scale = 50" in err and "--simulate-anyway" in err
    assert not (tmp_path / "r").exists()


def test_simulate_anyway_simulates_the_unstable_design(tmp_path, capsys):
    params = _toml(tmp_path, "[design]\ngain_scale = 50\n")
    code = main(["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=20", "--no-budget", "--quiet",
                 "--jobs", "1", "--gains", "fixed", "--params", params, "--simulate-anyway", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert "--simulate-anyway" not in err                # the check was skipped: the loop ran and diverged
    assert code == 1 and "diverged" in err or code == 0, err


@pytest.mark.parametrize("reference, says", [
    ("sine:pp=200e-6,f=5", "spans 0..200 um (200 um), wider than the -1.459..108.7 um the stage reaches at the "
                           "amplifier rails (hysteresis included): lower its pp to at most 110.1 um"),
    ("sine:pp=10e-6,f=5,offset=100e-6", "reaches 110 um, above the upper end of the -1.459..108.7 um the stage "
                                        "reaches at the amplifier rails (hysteresis included): lower its offset by at "
                                        "least 1.333 um"),
    ("sine:pp=10e-6,f=5,offset=-5e-6", "goes down to -5 um, below the lower end of the -1.459..108.7 um the stage "
                                       "reaches at the amplifier rails (hysteresis included): raise its offset by at "
                                       "least 3.541 um"),
])
def test_a_reference_beyond_the_stroke_names_the_end_and_the_fix(tmp_path, capsys, reference, says):
    """The default stroke (-1.459..108.7 um, `plants.pea.stroke`); the fix moves the reference the right way."""
    code, err = _one_line(capsys, ["run", "--realizations", "ideal", "--reference", reference,
                                   "--out", str(tmp_path / "r")])
    assert code == 2 and f"custom {says}" in err and "--simulate-anyway" in err, err


def test_a_papers_reference_beyond_the_stroke_names_the_rail(tmp_path, capsys):
    """fig8 (0..35.69 um) on a stage whose amplifier tops out at 40 V (stroke -11.04..31.32 um): the rail is
    the fix (a paper's reference has no offset to move)."""
    params = _toml(tmp_path, "[amplifier]\nrail_high = 40\n")
    code, err = _one_line(capsys, ["run", "--realizations", "ideal", "--experiments", "yannier-fig8",
                                   "--params", params, "--out", str(tmp_path / "r")])
    assert code == 2 and "yannier-fig8 reaches 35.69 um, above the upper end of the -11.04..31.32 um" in err, err
    assert "raise amplifier.rail_high (now 40 V)" in err


@pytest.mark.parametrize("argv, text", [
    (["sweep", "--frequencies", "1,1", "--realizations", "dsp"], "--frequencies: 1 given twice"),
    (["sweep", "--sample-rates", "5000,5e3"], "--sample-rates: 5000 given twice"),
    (["run", "--params", "/dev/zero"], "/dev/zero: not a regular file"),
    (["run", "--realizations", "dsp", "--experiments", "yannier-fig6", "--sample-rate", "1e-300"],
     "--sample-rate 1e-300: the DSP needs 600..1e+06 Hz"),
    (["run", "--realizations", "ideal", "--reference", "sine:pp=1e-320"], "is below 1e-12 m"),
    (["run", "--realizations", "ideal", "--reference", "heartbeat:pp=1e-5,ramp=1e-320"],
     "shorter than the 1e-05 s output step"),
])
def test_the_smaller_cases_are_one_line(tmp_path, capsys, argv, text):
    code, err = _one_line(capsys, argv + ["--out", str(tmp_path / "r")])
    assert code == 2 and text in err, err
    assert not (tmp_path / "r").exists()


def test_a_huge_parameter_file_is_refused_unread(tmp_path, capsys):
    path = tmp_path / "big.toml"
    with open(path, "wb") as f:
        f.truncate(8 << 20)                                  # sparse: 8 MiB of zeros
    code, err = _one_line(capsys, ["params", "--params", str(path)])
    assert code == 2 and "bytes, over the" in err


def test_a_long_echoed_value_is_shortened(tmp_path, capsys):
    params = _toml(tmp_path, '[stage]\nstiffness = "' + "x" * 500_000 + '"\n')   # under the file limit
    code, err = _one_line(capsys, ["params", "--params", params])
    assert code == 2 and "stage.stiffness" in err and "(500002 characters)" in err   # as echoed, quotes included
    assert len(err) < 10 * ECHO_MAX


def test_high_sample_rates_warn_that_code_noise_swamps_the_loop():
    from piezo_smc.compare.run.preflight import warn_code_noise
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.pea import PlantParams
    import contextlib
    import io
    for rate, warned in ((2e5, False), (5e5, True), (1e6, True)):
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            warn_code_noise(PlantParams(), DesignSpec(), ["dsp"], rate)
        assert ("expect the loop to lose tracking" in err.getvalue()) == warned, (rate, err.getvalue())


@pytest.mark.slow
@pytest.mark.ngspice
def test_a_library_that_is_not_ngspice_is_one_line(tmp_path):
    libc = next((p for p in ("/lib/x86_64-linux-gnu/libc.so.6", "/usr/lib/x86_64-linux-gnu/libc.so.6",
                             "/lib64/libc.so.6") if os.path.exists(p)), None)
    if libc is None:
        pytest.skip("no libc.so.6 at a known path to stand in for a wrong library")
    proc = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--realizations", "analog", "--reference",
                           "sine:pp=10e-6,f=20", "--no-budget", "--quiet", "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=300, env={**os.environ, "NGSPICE_LIBRARY_PATH": libc})
    assert proc.returncode == 1 and proc.stderr.count("\n") == 1, proc.stderr
    assert "is not a usable libngspice" in proc.stderr and "NGSPICE_LIBRARY_PATH" in proc.stderr
    assert not (tmp_path / "r").exists()
