"""The DSP law as generated C (discrete/codegen.py, discrete/cbuild.py, `piezo-smc codegen`,
`run --dsp-law`): real gcc, real compiles, the C law in the real loop beside the Python law.

Tolerances: double is the same float64 arithmetic in another order (block form against the
state space), so 0 differing DAC codes. float32 rounds every operation to a 24-bit mantissa:
u moves by far less than one 12-bit DAC step (4.9 mV) per sample, but the PI integrator of
phi sums the roundings, so an open-loop replay drifts by a code or a few (measured on
yannier-fig6, noise seed 1, 2026-12-17: 9 of 15000 codes, by 1; over 8 seeds of fig6 and fig7
up to 3). The tests hold seed 1 to twice the measured count and to 1 code.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cli.inputs import load_rule
from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.design import dsp_design
from piezo_smc.compare.run.output import MARKER
from piezo_smc.discrete import cbuild
from piezo_smc.discrete.codegen import CFLAGS, FILES, PRECISIONS, LawTarget, describe_gains, law_sources
from piezo_smc.discrete.converters import ADC, DAC
from piezo_smc.discrete.law import METHODS
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

FIG6 = EXPERIMENTS["yannier-fig6"]
#: At most this fraction of a 32-bit law's (float32, Q31) replayed DAC codes may differ from the float64
#: law's, by one code: the 24- or 31-bit word moves a code only where the float64 value sits within a
#: few 1e-7 of a code boundary (measured on yannier-fig6 seed 1 with the frozen design: float32 19,
#: Q31 85 of 15 000).
ROUNDING_SHARE = 0.01


def _spec(method="euler"):
    """The rule's DSP design at 10 kHz for `method` (what `run` and `codegen` use)."""
    return dsp_design(PlantParams(), DesignSpec(), load_rule(None), 10e3, method).spec


def _sources(method, precision):
    plant = PlantParams()
    g = design(plant, _spec(method))
    target = LawTarget(g, 1e-4, method, precision, ADC(), DAC(), plant.sensor.sensitivity,
                       describe_gains(g, 1e-4, method))
    return law_sources(target, "test")


def _write(folder: Path, files: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("method", METHODS)
def test_the_law_compiles_without_warnings_and_calls_nothing(tmp_path, method, precision):
    """-Wall -Wextra -std=c99 -pedantic -Werror; the object has no undefined symbol (no libc, no libm)."""
    folder = _write(tmp_path, _sources(method, precision))
    obj = folder / "piezo_law.o"
    done = subprocess.run(["gcc", *CFLAGS.split(), "-Werror", "-c", "piezo_law.c", "-o", str(obj)], cwd=folder,
                          capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    assert undefined == []


@pytest.mark.parametrize("precision", PRECISIONS)
def test_no_dynamic_memory_and_no_math_header(precision):
    files = _sources("tustin", precision)
    for name, text in files.items():
        for word in ("malloc", "calloc", "realloc", "free(", "alloca", "<math.h>"):
            assert word not in text, f"{name} has {word}"
    assert f"typedef {PRECISIONS[precision]} piezo_law_" in files["piezo_law.h"]


def test_gains_are_named_with_units():
    text = _sources("euler", "double")["piezo_law.c"]
    g = design(PlantParams(), _spec())
    for name, value, unit in (("C_SURF", g.C, "[1/s]"), ("K_SMC", g.K, "[V s^2/m]"), ("TAU", g.tau, "[s]"),
                              ("G_OBS", g.g, "[1/s]")):
        line = next(x for x in text.splitlines() if x.startswith(f"#define {name} "))
        assert float(line.split()[2]) == value and unit in line


def test_codegen_writes_a_module_whose_check_passes(tmp_path, capsys):
    """The issue's first proof: `piezo-smc codegen --out DIR && make -C DIR check`."""
    out = tmp_path / "law"
    assert main(["codegen", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted([*FILES, MARKER])       # and its manifest
    for name in ("piezo_law.h", "piezo_law.c", "check.c"):
        text = (out / name).read_text()
        assert not [w for w in ("malloc", "calloc", "realloc", "free(") if w in text], name
    assert "make -C" in capsys.readouterr().out
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "15000 samples; against the Python law (float64) 0 DAC codes differ" in done.stdout
    assert "(all must match) 0 differ: PASS" in done.stdout
    assert "-Wall -Wextra" in done.stdout and "warning" not in done.stdout + done.stderr


def test_the_check_fails_on_a_wrong_code(tmp_path):
    out = tmp_path / "law"
    assert main(["codegen", "--out", str(out)]) == 0
    lines = (out / "recorded.txt").read_text().splitlines()
    adc, x_ref, dac = lines[1000].split()
    lines[1000] = f"{adc} {x_ref} {int(dac) + 1}"
    (out / "recorded.txt").write_text("\n".join(lines) + "\n")
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode != 0 and "1 DAC codes differ" in done.stdout and "FAIL" in done.stdout


@pytest.mark.parametrize("precision, law", [("float32", "firmware"), ("q15", "paper")])
def test_other_precisions_check_their_own_codes(tmp_path, capsys, precision, law):
    """The fourth column (the law's codes at generation) must match exactly; the Python law's
    are counted, and an altered own code fails the check."""
    out = tmp_path / precision
    assert main(["codegen", "--out", str(out), "--precision", precision, "--law", law]) == 0
    printed = capsys.readouterr().out
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode == 0 and "this law's own recorded codes 0 differ: PASS" in done.stdout, done.stdout
    if precision == "float32":
        count = int(re.search(r"(\d+) of 15000 DAC codes differ \(largest 1\)", printed).group(1))
        assert 0 < count <= ROUNDING_SHARE * 15000
        assert f"(float64) {count} DAC codes differ, by at most 1" in done.stdout
    lines = (out / "recorded.txt").read_text().splitlines()
    adc, x_ref, python, own = lines[500].split()
    lines[500] = f"{adc} {x_ref} {python} {int(own) + 1}"
    (out / "recorded.txt").write_text("\n".join(lines) + "\n")
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode != 0 and "own recorded codes 1 differ: FAIL" in done.stdout


def test_codegen_refuses_a_folder_it_did_not_write(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["codegen", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "notes.txt" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("method", METHODS)
def test_c_double_in_the_loop_gives_the_python_law_codes(method):
    """Every DAC code equal in closed loop and on replay, so the traces are identical too."""
    r = simulate_dsp(FIG6.reference, FIG6.duration, PlantParams(), _spec(method), method=method, law="c")
    check = r.metadata["law_check"]
    assert check["closed_loop"]["samples"] == 15000
    assert check["closed_loop"]["differing"] == 0 and check["replay"]["differing"] == 0
    assert np.array_equal(r.measured, r.signals["python_measured"])


def test_c_float32_in_the_loop_is_counted():
    r = simulate_dsp(FIG6.reference, FIG6.duration, PlantParams(), _spec(), law="c-float32")
    check = r.metadata["law_check"]
    assert 0 < check["replay"]["differing"] <= ROUNDING_SHARE * 15000 and check["replay"]["max_difference"] == 1
    assert check["closed_loop"]["differing"] >= check["replay"]["differing"]       # the loops part ways
    assert not np.array_equal(r.measured, r.signals["python_measured"])


def test_c_q31_in_the_loop_is_within_a_code_on_replay():
    """32-bit words: as fine as float32 (`ROUNDING_SHARE`), by one code."""
    r = simulate_dsp(FIG6.reference, FIG6.duration, PlantParams(), _spec(), law="c-q31")
    check = r.metadata["law_check"]["replay"]
    assert 0 < check["differing"] <= ROUNDING_SHARE * 15000 and check["max_difference"] == 1


def test_c_q15_costs_tracking():
    """16-bit words: the reference is quantized to one ADC code (5.5 nm) and the PI integrator
    loses increments under one word step (1/16 DAC code); measured on fig6 seed 1: 135 nm
    against the Python law's 84 nm."""
    from piezo_smc.compare.cases.metrics import tracking_metrics
    r = simulate_dsp(FIG6.reference, FIG6.duration, PlantParams(), _spec(), law="c-q15")
    q15 = tracking_metrics(r.time, r.reference, r.error, FIG6.startup).error_pp
    python = tracking_metrics(r.time, r.reference, r.reference - r.signals["python_measured"], FIG6.startup).error_pp
    assert python + 20e-9 < q15 < 3 * python


@pytest.mark.parametrize("precision", ["q15", "q31"])
def test_fixed_point_saturates_instead_of_wrapping(precision):
    """The ADC steps from mid-scale to code 0: e = x_ref - x_m is one word step above the word's
    range; saturated it stays positive and the DAC goes to its top, wrapped it would go negative."""
    files = _sources("euler", precision)
    law = cbuild.compiled(files["piezo_law.h"], files["piezo_law.c"])
    adc = np.array([32768] * 4 + [0] * 4)
    dac = law.replay(adc, np.zeros(adc.size))
    assert list(dac[:4]) == [2048] * 4 and dac[4] == 4095


def _cli(args, **env):
    return subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", *args], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=300)


def test_a_missing_compiler_is_one_line_and_exit_2(tmp_path):
    done = _cli(["run", "--experiments", "yannier-fig6", "--realizations", "dsp", "--dsp-law", "c",
                 "--out", str(tmp_path / "res")], CC="/nonexistent/gcc")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "C compiler" in lines[0] and "/nonexistent/gcc" in lines[0], done.stderr
    assert not (tmp_path / "res").exists()


def test_a_compiled_law_is_cached_outside_the_source_tree():
    """Built once into `build_dir`; a process without a compiler then loads it from there."""
    files = _sources("euler", "float32")
    law = cbuild.compiled(files["piezo_law.h"], files["piezo_law.c"])
    path = Path(law.module.__file__)
    assert path.parent == cbuild.build_dir() and path.exists()
    assert Path(__file__).resolve().parents[1] / "discrete" not in path.parents
    code = ("import sys; from piezo_smc.discrete import cbuild; "
            "h, c = sys.stdin.read().split('\\0'); "
            "law = cbuild.compiled(h, c); law.reset(); print(law.step(32768, 0.0))")
    done = subprocess.run([sys.executable, "-c", code], input=files["piezo_law.h"] + "\0" + files["piezo_law.c"],
                          capture_output=True, text=True, env={**os.environ, "CC": "/nonexistent/gcc"})
    assert done.returncode == 0, done.stderr
    assert 0 <= int(done.stdout) < 4096


def test_the_budget_has_a_c_float32_row():
    from piezo_smc.compare.cases.variants import C_FLOAT32, dsp_variants
    variants = {label: opts for label, _, opts in dsp_variants(PlantParams(), {})}
    assert variants[C_FLOAT32]["law"] == "c-float32"
    assert "law" not in variants["ideal ADC"]                    # a default run's ideal converters: as before


@pytest.mark.slow
def test_run_with_the_c_law_counts_and_shows_the_codes(tmp_path, capsys):
    """The issue's second proof, on the DSP: `run --experiments yannier-fig6 --dsp-law c`."""
    out = tmp_path / "res"
    assert main(["run", "--experiments", "yannier-fig6", "--realizations", "dsp", "--dsp-law", "c",
                 "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    n = 64 * 15000                                # 64 seeds (the DSP's first batch; SE < 1 nm) x 1.5 s at 10 kHz
    for realization in ("dsp", "dsp-best"):       # the paper's DSP and the best 10 kHz code, each on its seeds
        assert (f"C law c vs Python, yannier-fig6 {realization} (all seeds): 0 of {n} DAC codes differ in closed "
                f"loop, 0 of {n} on replay (largest 0), as expected of the same float64 arithmetic") in printed
    doc = json.loads((out / "summary.json").read_text())
    check = doc["rows"][0]["law_check"]
    assert check["closed_loop"]["differing"] == 0 and check["error_pp_m"] == check["python_error_pp_m"]
    c32 = next(r for r in doc["budget"] if r["variant"].startswith("C float32"))
    assert c32["law_check"]["replay"]["max_difference"] == 1
    assert "## The generated C law in the loop" in (out / "summary.md").read_text()


def _law_row(law: str, closed: int, replay: int):
    """A DSP row of fig6 whose C law `law` differed in `closed` codes in closed loop and `replay` on replay."""
    from piezo_smc.compare.cases.rows import CodeDifferences, LawCheck
    from test_report_layout import row
    part = lambda k: CodeDifferences(15000, k, min(k, 2))  # noqa: E731
    return row("yannier-fig6", "dsp", 84.08e-9, law_check=LawCheck(law, part(closed), part(replay), 84.08e-9, 81.41e-9,
                                                                 runs=1))


def test_the_end_of_run_says_what_each_c_law_is_expected_to_do():
    """A double C law is expected to give the Python law's codes, another arithmetic to part from it:
    the lines say which, and a double law that differs is named as not expected."""
    from piezo_smc.compare.report.lawcheck import terminal
    same, differs, f32 = terminal([_law_row("c", 0, 0), _law_row("c", 3, 0), _law_row("c-float32", 9516, 6)],
                                  []).splitlines()
    assert same.endswith("as expected of the same float64 arithmetic")
    assert "3 of 15000 DAC codes differ" in differs and "NOT expected" in differs
    assert f32.startswith("C law c-float32 vs Python, yannier-fig6 dsp (all seeds): pp 84.08 nm (C) vs 81.41 nm")
    assert "as expected: 9516 of 15000 DAC codes differ in closed loop, 6 of 15000 on replay (largest 2)" in f32
