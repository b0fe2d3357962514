"""The command line is a client of the public API (issue 32): it parses arguments and calls the functions a
script calls. From below the API it takes only `HELPERS`: names that parse or check what was typed, the
constants its options show, the error types its exit codes map and the terminal's IO; nothing that
simulates, designs, verifies or writes. The commands print what the API returns."""

import ast
from pathlib import Path

import pytest

import piezo_smc as ps
from piezo_smc.compare.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
API = "piezo_smc.compare.api"
CLI = "piezo_smc.compare.cli"
#: What the command line may import from below the API, by module.
HELPERS = {
    "piezo_smc.compare.run.console": {"EXIT_INTERRUPTED", "INTERRUPTED", "StdoutLost", "catch_interrupts", "emit",
                                      "one_line", "say", "shorten", "silence_stdout"},      # the terminal
    "piezo_smc.compare.cases.references": {"parse_reference", "ReferenceError"},            # --reference
    "piezo_smc.compare.cases.experiments": {"Experiment", "select", "UnknownExperiment"},   # --experiments
    "piezo_smc.compare.run.registry": {"REGISTRY", "SYSTEM_OPTIONS", "ON_THE_STAGE"},   # the names, a system's
                                                                         # own options, who runs on the stage
    "piezo_smc.circuits.opamps": {"OPAMPS"},                                 # --opamp's names
    "piezo_smc.circuits.vendor": {"GBW_TAG", "VendorModelError", "check_loads", "vendor_opamp"},   # --opamp FILE
    "piezo_smc.circuits.closed_loop": {"MAX_STEP_RANGE"},                    # --max-step's range
    "piezo_smc.discrete.law": {"MAX_DELAY"},                                 # --delay's range
    "piezo_smc.compare.run.ensemble": {"DSP_SEEDS"},                         # --dsp-seeds' help
    "piezo_smc.compare.run.sweep": {"SWEEP_SEEDS"},                          # sweep --seeds' help
    "piezo_smc.compare.report.build": {"package_version"},                   # --version
    "piezo_smc.support.config": {"ParameterError"},                          # exit 2
    "piezo_smc.compare.run.output": {"OutputError"},                         # exit 2
    "piezo_smc.circuits.ngspice": {"OperatingPointError"},                   # exit 2
    "piezo_smc.compare.run.runner": {"SimulationFailed"},                    # exit 1
    "piezo_smc.compare.run.preflight": {"check_rate"},                       # design/codegen --sample-rate, as run
}


def beneath_the_api(source: str) -> list[str]:
    """The imports of `source` (a module of the command line) that reach below the API other than `HELPERS`: a
    module imported whole (``import m``, ``from pkg import module``) or a name not in its module's helpers."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad += [f"line {node.lineno}: import {a.name}" for a in node.names
                    if a.name.startswith("piezo_smc") and not a.name.startswith((API, CLI))]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                bad.append(f"line {node.lineno}: a relative import")
            elif node.module.startswith("piezo_smc") and not node.module.startswith((API, CLI)):
                allowed = HELPERS.get(node.module, set())
                bad += [f"line {node.lineno}: {node.module}.{a.name}" for a in node.names if a.name not in allowed]
    return bad


def _cli_modules() -> list[Path]:
    found = sorted((ROOT / "compare" / "cli").glob("*.py"))
    assert len(found) >= 5, "compare/cli/ holds no command line: the guard would check nothing (was it moved?)"
    return found


@pytest.mark.parametrize("path", _cli_modules(), ids=lambda p: p.name)
def test_the_command_line_imports_only_the_api_and_its_helpers(path):
    assert not beneath_the_api(path.read_text()), beneath_the_api(path.read_text())


def test_every_helper_is_used():
    """A helper no command-line module imports any more leaves the list (it would let a later import through)."""
    used = {(n.module, a.name) for p in _cli_modules() for n in ast.walk(ast.parse(p.read_text()))
            if isinstance(n, ast.ImportFrom) and n.module in HELPERS for a in n.names}
    assert {(m, name) for m, names in HELPERS.items() for name in names} == used


@pytest.mark.parametrize("line", ["from piezo_smc.compare.run.sweep import run_sweep",
                                  "from piezo_smc.compare.run import preflight",
                                  "import piezo_smc.compare.run.board",
                                  "def f():\n    from piezo_smc.circuits.bom import read_bom",
                                  "from ..run.output import atomic_dir"])
def test_the_guard_catches_a_lower_call(line):
    assert beneath_the_api(line)


def test_params_prints_the_apis_table(tmp_path, capsys):
    """`piezo-smc params --params FILE` is `ps.params(FILE)`, one line per entry in its order."""
    path = tmp_path / "p.toml"
    path.write_text("[stage]\nresonance_hz = 1200\n[rule]\nmax_sensitivity = 1.9\n")
    rows = ps.params(path)
    assert main(["params", "--params", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [r.name for r in rows]
    changed = {r.name: r for r in rows if r.source.startswith(f"from {path}")}
    assert set(changed) == {"stage.resonance_hz", "rule.max_sensitivity"}
    assert changed["stage.resonance_hz"].value == 1200 and changed["stage.resonance_hz"].settable
    assert not next(r for r in rows if r.name.startswith("dsp_platform.")).settable


def test_a_bad_parameter_file_is_one_valueerror_for_a_script_and_exit_2_for_the_command_line(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text("[sensor]\nnoise_onset = 0.1\n")
    with pytest.raises(ValueError, match="noise_onset is set by the runner"):
        ps.read_params(path)
    with pytest.raises(ValueError, match="noise_onset is set by the runner"):
        ps.plant(path)
    assert main(["params", "--params", str(path)]) == 2
    assert "noise_onset is set by the runner" in capsys.readouterr().err


def test_write_board_refuses_an_unknown_noise_opamp_before_writing(tmp_path):
    with pytest.raises(ValueError, match="unknown op-amp model"):
        ps.write_board(tmp_path / "b", noise_opamps=["nosuch"])
    assert not (tmp_path / "b").exists()

