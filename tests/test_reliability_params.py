"""Every parameter that is accepted is used, or refused (issue 20, item 8 of its list).

`test_every_documented_parameter_changes_the_run_or_is_refused` walks every row that
`piezo-smc params` prints: a --params file changing that one value either changes the run
(its summary rows or its traces) or is refused in one line, exit 2.
"""

import json
from pathlib import Path

import pytest

from piezo_smc.compare.cli.main import main

QUICK = ["run", "--reference", "sine:pp=10e-6,f=100", "--seeds", "1", "--no-budget", "--quiet", "--jobs", "1"]


def _run(tmp_path: Path, name: str, toml: str | None, *extra: str) -> tuple[int, Path]:
    out = tmp_path / name
    argv = QUICK + list(extra) + ["--out", str(out)]
    if toml is not None:
        (tmp_path / f"{name}.toml").write_text(toml)
        argv += ["--params", str(tmp_path / f"{name}.toml")]
    return main(argv), out


def _what(out: Path) -> tuple:
    """What a run produced that a parameter may change: every row's figures and every trace."""
    rows = json.loads((out / "summary.json").read_text())["rows"]
    figures = [(r["realization"], r["error_pp_m"], r["error_rms_m"], r["true_error_pp_m"], r["seed"]) for r in rows]
    return figures, {p.name: p.read_bytes() for p in sorted((out / "traces").iterdir())}


def test_noise_seed_in_a_params_file_is_used(tmp_path, capsys):
    code, default = _run(tmp_path, "default", None, "--realizations", "ideal")
    assert code == 0
    code, seven = _run(tmp_path, "seven", "[sensor]\nnoise_seed = 7\n", "--realizations", "ideal")
    assert code == 0
    row = json.loads((seven / "summary.json").read_text())["rows"][0]
    assert row["seed"] == 7 and row["ensemble"]["seeds"] == [7]
    trace = Path("traces") / "custom_ideal.csv"
    assert (seven / trace).read_bytes() != (default / trace).read_bytes()


def test_noise_onset_in_a_params_file_is_refused(tmp_path, capsys):
    code, _ = _run(tmp_path, "onset", "[sensor]\nnoise_onset = 0.05\n", "--realizations", "ideal")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "sensor.noise_onset" in err and "set by the runner" in err, err


def test_a_rule_table_with_fixed_gains_is_refused(tmp_path, capsys):
    code, _ = _run(tmp_path, "rule", "[rule]\nmax_sensitivity = 1.8\n", "--realizations", "ideal", "--gains", "fixed")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "[rule] table" in err and "would be ignored" in err, err


def _documented(capsys) -> list[tuple[str, str]]:
    """(name, value) of every row `piezo-smc params` prints."""
    assert main(["params"]) == 0
    return [tuple(line.split()[:2]) for line in capsys.readouterr().out.splitlines() if line.strip()]


#: Limits that only bind when the drive reaches them: changed to values the quick reference's drive
#: (~10 V, ~3e3 V/s at 100 Hz) runs into.
BINDING = {"amplifier.slew_rate": "500.0", "amplifier.rail_high": "6.0"}


def _changed(name: str, value: str) -> str:
    if name in BINDING:
        return BINDING[name]
    if value in ("True", "False"):
        return "false" if value == "True" else "true"
    v = float(value)
    return repr(v + 6 if v.is_integer() and abs(v) < 100 else v * 1.2 if v else 0.01)


@pytest.mark.slow
def test_every_documented_parameter_changes_the_run_or_is_refused(tmp_path, capsys):
    rows = _documented(capsys)
    assert len(rows) > 30
    fixed = ("--realizations", "ideal,dsp,analog", "--gains", "fixed", "--simulate-anyway")
    # without the analog realization (no ngspice): a value that changes the ideal or DSP run is used, as it
    # would change them beside the analog one (each realization runs on its own); the others run `fixed`
    first = ("--realizations", "ideal,dsp", "--gains", "fixed", "--simulate-anyway")
    rule = ("--realizations", "ideal,dsp")
    baseline = {}
    for name, extra in (("fixed", fixed), ("first", first), ("rule", rule)):
        code, out = _run(tmp_path, f"base-{name}", None, *extra)
        assert code == 0
        baseline[name] = _what(out)
    rows_full, traces_full = baseline["fixed"]
    assert baseline["first"] == ([r for r in rows_full if r[0] != "analog"],
                                 {k: v for k, v in traces_full.items() if "analog" not in k})
    capsys.readouterr()
    ignored = []
    for i, (name, value) in enumerate(rows):
        table, key = name.split(".", 1)
        toml = f"[{table}]\n{key} = {_changed(name, value)}\n" if "." not in key else \
            f"[{table}.{key.rsplit('.', 1)[0]}]\n{key.rsplit('.', 1)[1]} = {_changed(name, value)}\n"
        mode = "rule" if table == "rule" else "fixed"
        if mode == "fixed":
            code, out = _run(tmp_path, f"q{i}", toml, *first)
            capsys.readouterr()
            if code == 0 and _what(out) != baseline["first"]:
                continue
        code, out = _run(tmp_path, f"p{i}", toml, *(rule if mode == "rule" else fixed))
        err = capsys.readouterr().err
        if code == 2:
            assert err.count("\n") == 1 and "Traceback" not in err, (name, err)
            continue
        assert code == 0, (name, err)
        if _what(out) == baseline[mode]:
            ignored.append(name)
    assert ignored == [], f"accepted but not used: {ignored}"
