"""The command-line contract: --version, run, exit codes, atomic results."""

import json

import pytest

from piezo_smc.compare.cli.main import main


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("piezo-smc ")


def test_run_ideal_writes_summary(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", "--realizations", "ideal", "--experiments", "yannier-fig6", "--out", str(out),
                 "--quiet", "--jobs", "1"]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert set(doc) >= {"version", "ngspice", "rows"}
    (row,) = doc["rows"]
    for key in ("experiment", "realization", "reference_pp_m", "error_pp_m", "error_pct",
                "paper_error_pp_m", "paper_error_pct"):
        assert key in row
    assert row["experiment"] == "yannier-fig6" and row["realization"] == "ideal"
    assert row["paper_error_pp_m"] is None          # the paper measured fig6 on the DSP only
    assert row["reference_pp_m"] == pytest.approx(4.5e-6, rel=1e-4)
    assert (out / "summary.md").read_text().count("| yannier-fig6 |") == 2     # one row: headline, diagnostics
    assert "yannier-fig6" in capsys.readouterr().out      # the table is printed at the end


def _one_line_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("argv, text", [
    (["run", "--reference", "sine:pp=abc"], "not a number"),
    (["run", "--reference", "wobble:pp=1e-6"], "unknown kind"),
    (["run", "--opamp", "lm741"], "unknown op-amp model"),
    (["run", "--liu-set", "nope"], "unknown parameter set"),
    (["run", "--max-step", "0.01"], "must be between 1e-07 and 0.001 s"),
    (["run", "--realizations", "dsp", "--sample-rate", "2e6", "--experiments", "yannier-fig6"],
     "--sample-rate 2e+06: the DSP needs 600..1e+06 Hz"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, text):
    code, err = _one_line_error(capsys, argv + ["--out", str(tmp_path / "r")])
    assert code == 2 and text in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("toml, text", [
    ("[stage]\nstiffness = -3e5\n", "stage.stiffness: must be between 1000 and 1e+10"),
    ("[amplifier]\ngain = 0\n", "amplifier.gain: must be between 0.1 and 1000"),
    ("[sensor]\nnoise_rms = nan\n", "sensor.noise_rms: must be finite"),
    ("[stage]\nmass = 0.01\n", "stage.mass: unknown parameter"),
    ("[plant]\nx = 1\n", "unknown table [plant]"),
    ("[design\n", "malformed TOML"),
])
def test_bad_params_file_exits_2(tmp_path, capsys, toml, text):
    path = tmp_path / "p.toml"
    path.write_text(toml)
    code, err = _one_line_error(capsys, ["run", "--params", str(path), "--out", str(tmp_path / "r")])
    assert code == 2 and text in err


def test_unwritable_output_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, err = _one_line_error(capsys, ["run", "--experiments", "yannier-fig6", "--out", str(blocker / "res")])
    assert code == 2 and "file is a file, not a folder" in err


def test_verify_unknown_opamp_exits_2(capsys):
    code, err = _one_line_error(capsys, ["verify", "--opamp", "nope"])
    assert code == 2 and "unknown op-amp model" in err


def test_params_lists_sources(capsys):
    assert main(["params"]) == 0
    out = capsys.readouterr().out
    assert "sensor.noise_rms" in out and "ensemble mean of yannier-fig8" in out and "design.tau" in out
    assert "rule.max_sensitivity" in out and "dsp_platform.adc_conversion_s" in out


def test_max_step_help_names_the_default(capsys):
    """The help text cannot import circuits (3 s); this keeps its default honest."""
    from piezo_smc.circuits.closed_loop import MAX_STEP, MAX_STEP_RANGE
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert f"default {MAX_STEP:g}" in out and f"between {MAX_STEP_RANGE[0]:g} and {MAX_STEP_RANGE[1]:g}" in out


def test_usage_errors_exit_2(capsys):
    """argparse's errors too are one line (with where to read more), exit 2."""
    for argv in (["run", "--sample-rate", "0"], ["run", "--jobs", "-1"], ["frobnicate"],
                 ["run", "--realizations", "spice"], ["sweep", "--frequencies", "1,-5"],
                 ["sweep", "--sample-rates", "abc"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--help" in err, err


@pytest.mark.slow
@pytest.mark.ngspice
def test_analog_options_reach_the_run_and_are_recorded(tmp_path, capsys):
    """--opamp and --max-step go to ngspice; summary.json says which were used."""
    params = tmp_path / "quiet.toml"
    params.write_text("[sensor]\nnoise_rms = 0.0\n")
    out = tmp_path / "res"
    assert main(["run", "--realizations", "analog", "--reference", "sine:pp=10e-6,f=20", "--params", str(params),
                 "--opamp", "op27", "--max-step", "1e-4", "--no-budget", "--quiet", "--jobs", "1",
                 "--out", str(out)]) == 0
    (row,) = json.loads((out / "summary.json").read_text())["rows"]
    assert row["settings"]["opamp"] == "op27" and row["settings"]["max_step_s"] == 1e-4
    assert row["settings"]["time_points"] < 1.05 * row["duration_s"] / 1e-4   # the max step sets the points


@pytest.mark.parametrize("argv, text", [
    (["run", "--reference", "sine:pp=1e-6", "--experiments", "liu-fig14"], "either --reference or --experiments"),
    (["verify", "--monte-carlo", "3", "--seed", "-1"], "must be a whole number >= 0 and <= 9.22337e+18"),
    (["run", "--jobs", "1.5"], "is not a whole number"),
    (["run", "--experiments", "yannier-fig99"], "unknown experiment"),
    (["run", "--bogus"], "see 'piezo-smc run --help'"),
    (["sweep", "--frequencies", "1e9"], "above 5000 Hz"),
    (["sweep", "--frequencies", "1e-6"], "keep it under 20 s"),
    (["calibrate", "--realization", "dsp"], "invalid choice"),
    (["netlists", "--check", "--dir", "/nonexistent/decks"], "no such folder"),
    (["netlists", "--params", "examples/params.toml"], "--params needs --dir"),
])
def test_more_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, text):
    try:
        code, err = _one_line_error(capsys, argv + (["--out", str(tmp_path / "r")] if argv[0] in ("run", "sweep") else []))
    except SystemExit as stop:                    # argparse's own errors
        code, err = stop.code, capsys.readouterr().err
        assert err.count("\n") == 1, err
    assert code == 2 and text in err and err.startswith("piezo-smc: error: "), err
    assert not (tmp_path / "r").exists()


def test_params_file_not_utf8_exits_2(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b"[stage]\nstiffness = 300000  # 0.3 N/\xb5m\n")
    code, err = _one_line_error(capsys, ["params", "--params", str(path)])
    assert code == 2 and "not UTF-8 text" in err


def test_experiment_names_ignore_case(tmp_path, capsys):
    from piezo_smc.compare.cases.experiments import select
    assert select(["YANNIER-FIG7", "Yannier-fig1*"], ["yannier-fig7", "yannier-fig10", "yannier-fig11"]) == [
        "yannier-fig7", "yannier-fig10", "yannier-fig11"]


def test_liu_set_reaches_the_liu_experiments_only(tmp_path):
    """--liu-set is the Liu system's option: its experiments and its audit get it; a Liu-only run has no
    Yannier findings table."""
    out = tmp_path / "res"
    assert main(["run", "--experiments", "liu-fig13", "--liu-set", "robust", "--out", str(out), "--quiet",
                 "--jobs", "1"]) == 0
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert rows and {r["parameter_set"] for r in rows} == {"robust"} and {r["experiment"] for r in rows} == {"liu-fig13"}
    text = (out / "summary.md").read_text()
    assert "audit (set `robust`)" in text and "## Findings" not in text and (out / "liu" / "liu-fig13.png").is_file()
