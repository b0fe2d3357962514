"""One command-line grammar: lists by commas or spaces with "did you mean", help texts that are complete
and correct, `params` saying what a file can set, the example file true to the defaults, `calibrate`'s
line to paste, and `sweep` saying where its page is."""

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from piezo_smc.compare.api.parameters import TOML_TABLES, settable
from piezo_smc.compare.cli.inputs import load_params
from piezo_smc.compare.cli.main import main
from piezo_smc.compare.cli.parser import build_parser
from piezo_smc.support.config import ParameterError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "params.toml"


@pytest.mark.parametrize("argv", [["yannier-fig6,yannier-fig7"], ["yannier-fig6", "yannier-fig7"],
                                  ["yannier-fig6,", "yannier-fig7"], ["yannier-fig6, yannier-fig7"]])
def test_experiments_take_commas_and_spaces(argv):
    args = build_parser().parse_args(["run", "--experiments", *argv])
    assert args.experiments == ["yannier-fig6", "yannier-fig7"]


@pytest.mark.parametrize("argv", [["ideal,dsp"], ["ideal", "dsp"], ["ideal, dsp"], ["ideal,dsp", "dsp"]])
def test_realizations_take_commas_and_spaces(argv):
    assert build_parser().parse_args(["run", "--realizations", *argv]).realizations == ["ideal", "dsp"]
    assert build_parser().parse_args(["sweep", "--realizations", *argv]).realizations == ["ideal", "dsp"]


def test_sweep_points_take_commas_and_spaces():
    args = build_parser().parse_args(["sweep", "--frequencies", "1,5", "20", "--sample-rates", "5000 10000"])
    assert args.frequencies == [1.0, 5.0, 20.0] and args.sample_rates == [5000.0, 10000.0]


@pytest.mark.parametrize("argv, says", [
    (["run", "--experiments", "fig6"], "unknown experiment 'fig6' (did you mean yannier-fig6?)"),
    (["run", "--experiments", "yannier-fig6,yanier-fig7"],
     "unknown experiment 'yanier-fig7' (did you mean yannier-fig7"),
    (["run", "--realizations", "ideal", "dps"], "unknown realization 'dps' (did you mean dsp?)"),
    (["sweep", "--realizations", "analgo"], "unknown realization 'analgo' (did you mean analog?)"),
])
def test_an_unknown_name_gets_did_you_mean(tmp_path, capsys, argv, says):
    with pytest.raises(SystemExit) as stop:
        main(argv + ["--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and says in err, err
    assert not (tmp_path / "r").exists()


def test_an_unknown_opamp_gets_did_you_mean(capsys):
    assert main(["verify", "--opamp", "tl07"]) == 2
    err = capsys.readouterr().err
    assert "unknown op-amp model (did you mean tl07x?)" in err, err


def test_two_experiments_by_commas_run_both(tmp_path):
    out = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--experiments",
                          "yannier-fig6,yannier-fig7", "--realizations", "ideal", "--seeds", "2", "--no-budget",
                          "--quiet", "--jobs", "1", "--out", str(tmp_path / "r")], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    rows = json.loads((tmp_path / "r" / "summary.json").read_text())["rows"]
    assert [(r["experiment"], r["realization"]) for r in rows] == [("yannier-fig6", "ideal"), ("yannier-fig7", "ideal")]


def _help(capsys, *command) -> str:
    with pytest.raises(SystemExit):
        main([*command, "--help"])
    return " ".join(capsys.readouterr().out.split())


def _commands() -> list[str]:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return list(sub.choices)


def test_no_help_text_shows_an_escaped_percent(capsys):
    for command in _commands():
        assert "%%" not in _help(capsys, command), command
    assert "sits more than 1 % above" in _help(capsys, "design")


def test_every_params_help_names_every_table(capsys):
    tables = ", ".join(f"[{t}]" for t in TOML_TABLES)
    with_params = [c for c in _commands() if "--params FILE.toml" in _help(capsys, c)]
    assert {"run", "verify", "design", "codegen", "sweep", "calibrate", "params"} <= set(with_params)
    for command in with_params:
        assert f"TOML with tables {tables} overriding" in _help(capsys, command), command


def test_verify_help_counts_the_corners_its_output_has(capsys):
    from piezo_smc.circuits.montecarlo import corners
    assert "three worst-case corners (the M_s corner and two tracking corners)" in _help(capsys, "verify")
    assert "The M_s corner and the two tracking corners" in corners.__doc__


def _rows(capsys) -> list[tuple[str, str, str]]:
    """(name, printed value, toml|fixed) of every row `piezo-smc params` prints."""
    assert main(["params"]) == 0
    rows = []
    for line in capsys.readouterr().out.splitlines():
        m = re.match(r"(\S+)\s+(\S+)\s+.*?\s(toml|fixed)\s", line)
        assert m, line
        rows.append(m.groups())
    return rows


def _toml(name: str, value: str) -> str:
    table, key = name.rsplit(".", 1)
    literal = value.lower() if value in ("True", "False") else repr(float(value))
    return f"[{table}]\n{key} = {literal}\n"


def test_params_marks_what_a_file_can_set(tmp_path, capsys):
    rows = _rows(capsys)
    marks = {mark for _, _, mark in rows}
    assert marks == {"toml", "fixed"}
    assert all(mark == "fixed" for name, _, mark in rows if name.split(".")[0] in ("dsp_platform", "liu"))
    for i, (name, value, mark) in enumerate(rows):
        assert (mark == "toml") == settable(name), name
        path = tmp_path / f"p{i}.toml"
        path.write_text(_toml(name, value))
        if mark == "toml":
            load_params(path)                      # its own value, set by a file: accepted
        else:
            with pytest.raises(ParameterError):
                load_params(path)


def test_the_example_file_says_which_values_it_changes(capsys):
    defaults = {name: value for name, value, _ in _rows(capsys)}
    text = EXAMPLE.read_text()
    tables = tomllib.loads(text)
    comments = {}
    table = None
    for line in text.splitlines():
        if m := re.match(r"\[(\w+)\]", line):
            table = m[1]
        elif m := re.match(r"(\w+)\s*=\s*[^#]+#\s*(.*)", line):
            comments[f"{table}.{m[1]}"] = m[2]
    given = {f"{t}.{k}": v for t, keys in tables.items() for k, v in keys.items()}
    assert given and set(given) == set(comments)
    for name, value in given.items():
        default = float(defaults[name])
        changed = re.match(r"changed from ([0-9.e+-]+)", comments[name])
        if value == pytest.approx(default, rel=1e-9):
            assert changed is None, name
        else:
            assert changed, f"{name} = {value} is off the default {default:g}: say 'changed from {default:g}'"
            assert float(changed[1]) == pytest.approx(default, rel=5e-4), f"{name}: the default is {default:.4g}"


def test_calibrate_names_the_value_in_use_and_prints_the_line_to_paste(tmp_path, capsys, monkeypatch):
    """The printed lines around the bisection (its result stands in: the bisection is `calibrate`'s own test)."""
    from piezo_smc.compare.run import calibration
    found = 6.1234e-9
    monkeypatch.setattr(calibration, "calibrate", lambda *a, **k: found)
    assert main(["calibrate", "--realization", "ideal"]) == 0
    out = capsys.readouterr().out
    assert "frozen" not in out and "(the value in use: 5.039 nm, the default, in plants/pea.py)" in out, out
    line = out.splitlines()[-1]
    path = tmp_path / "p.toml"
    path.write_text(f"[sensor]\n{line}\n")
    assert load_params(path)[0].sensor.noise_rms == pytest.approx(found, rel=1e-3)
    assert main(["calibrate", "--realization", "ideal", "--params", str(EXAMPLE)]) == 0
    assert f"(the value in use: 10.000 nm, from {EXAMPLE})" in capsys.readouterr().out


def test_sweep_prints_where_its_page_is(tmp_path):
    out = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "sweep", "--realizations", "dsp",
                          "--frequencies", "5", "--sample-rates", "10000", "--jobs", "1", "--out", str(tmp_path / "s")],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    page = tmp_path / "s" / "sweep.html"
    assert f"page: {page} " in out.stdout and page.is_file()
