"""The PySpice adaptation module."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.circuits import ngspice


def test_notes_are_not_errors():
    assert not ngspice._is_error("Note: Starting dynamic gmin stepping")
    assert not ngspice._is_error("Warning: ... dc value used for op")
    assert not ngspice._is_error("Circuit: * error subtractor bench")
    assert ngspice._is_error("Error: unknown subckt: xq a b foo")
    assert ngspice._is_error("doAnalyses: TRAN:  Timestep too small; time = 1e-3")


@pytest.mark.ngspice
def test_version_is_recorded():
    assert ngspice.version().startswith("39") or ngspice.version()[0].isdigit()
    assert "PySpice 1.5 shared" in ngspice.solver_name()


@pytest.mark.ngspice
def test_the_progress_print_and_its_clock_call_per_point_are_off():
    """`set norefvalue` once per process: ngspice 39 then makes no clock() system call per time point."""
    ngspice.run("rc\nV1 a 0 1\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-5 1e-3 uic\n", ["time"], deck="rc.cir")
    assert "norefvalue" in ngspice._command("set", deck="(variables)").split()


@pytest.mark.ngspice
def test_bad_deck_is_one_line_error():
    with pytest.raises(ngspice.NgspiceError) as exc:
        ngspice.run("bad\nR1 a 0 1k\nXq a b foo\n.tran 1e-6 1e-3\n", ["time"], deck="bad.cir")
    msg = str(exc.value)
    assert msg.startswith("bad.cir: ngspice: ") and "unknown subckt" in msg and "\n" not in msg


@pytest.mark.ngspice
def test_run_after_error_still_works():
    vec = ngspice.run("rc\nV1 a 0 1\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-5 5e-3 uic\n", ["time", "v(b)"], deck="rc.cir")
    assert vec["v(b)"][-1] == pytest.approx(1 - 2.718281828 ** -5, abs=2e-3)


def test_missing_library_message():
    # A fresh process: PySpice's cffi declarations can be loaded only once per process.
    code = ("from PySpice.Spice.NgSpice import Shared\n"
            "Shared.NgSpiceShared.LIBRARY_PATH = 'libngspice_missing{}.so'\n"
            "from circuits import ngspice\n"
            "try:\n    ngspice.version()\nexcept ngspice.NgspiceError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert "libngspice.so could not be loaded" in out and "apt-get install ngspice libngspice0-dev" in out
    assert len(out.strip().splitlines()) == 1


def test_table_interpolates_linearly_and_clamps():
    tab = ngspice.Table([0.0, 1.0, -1.0], 10.0)            # samples at 0, 0.1, 0.2 s
    assert tab(0.05) == pytest.approx(0.5)
    assert tab(0.15) == pytest.approx(0.0)
    assert tab(-1.0) == 0.0 and tab(0.2) == pytest.approx(-1.0)
    with pytest.raises(ValueError):
        ngspice.Table([1.0], 10.0)


@pytest.mark.ngspice
def test_external_sources_follow_their_tables():
    # Two external sources (as in the closed loop) through a resistive divider: v(b) = (va + vb)/2
    # at every time point, from the fast callback; a source without a table is 0 V.
    import numpy as np
    ta = ngspice.Table(np.sin(np.arange(1001) * 0.01), 1e4)
    tb = ngspice.Table(np.arange(1001) * 1e-3, 1e4)
    deck = "ext\nVa a 0 external\nVb b 0 external\nVc c 0 external\nR1 a m 1k\nR2 b m 1k\n.tran 1e-5 0.05 0 2e-5\n"
    vec = ngspice.run(deck, ["time", "v(m)", "v(c)"], deck="ext.cir", sources={"va": ta, "Vb": tb})
    t = vec["time"]
    want = (np.array([ta(x) for x in t]) + np.array([tb(x) for x in t])) / 2
    assert np.max(np.abs(vec["v(m)"] - want)) < 1e-9
    assert np.all(vec["v(c)"] == 0.0)


@pytest.mark.ngspice
def test_step_cap_limits_the_steps_from_its_time_on():
    # An RC driven by a slow sine: noise-free, ngspice runs at the .tran's tmax (1 ms); from
    # t = 20 ms on, the synchronization callback caps every step at 50 us. A later run without
    # a cap is back at the tmax (the cap does not leak into the next transient).
    import numpy as np
    deck = "cap\nV1 a 0 sin(0 1 10)\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-3 0.05 0 1e-3 uic\n"
    t = ngspice.run(deck, ["time"], deck="cap.cir", step_cap=(0.02, 50e-6))["time"]
    steps = np.diff(t)
    late = t[1:] > 0.02 + 1e-12
    assert np.max(steps[late]) <= 50e-6 * (1 + 1e-9)
    assert np.max(steps[~late]) > 0.5e-3
    free = np.diff(ngspice.run(deck, ["time"], deck="cap.cir")["time"])
    assert np.max(free[len(free) // 2:]) > 0.5e-3


@pytest.mark.ngspice
def test_the_step_safety_takes_each_proposed_step_at_its_factor_from_its_time_on():
    # An RC driven by an external table of random samples: the truncation error sets the steps, and ngspice
    # grows a step up to 2x its last one. With step_safety 0.8 from t = 20 ms on, every step after an accepted
    # point is 0.8 of ngspice's proposal, so no step there is more than 1.6x the one before; before 20 ms the
    # points are ngspice's own, to the bit. A later run without it is back to ngspice's control.
    import numpy as np
    table = ngspice.Table(np.random.default_rng(1).standard_normal(2001), 4e4)
    deck = "rnd\nVa a 0 external\nR1 a b 1k\nC1 b 0 10n\n.tran 1e-6 0.04 0 1e-4 uic\n"

    counts = {}

    def times(**kw):
        counts[kw.get("step_safety", 1.0)] = stats = {}
        return ngspice.run(deck, ["time"], deck="rnd.cir", sources={"va": table}, step_cap=(0.02, 1e-4), stats=stats,
                           **kw)["time"]
    own, safe, again = times(), times(step_safety=0.8), times()
    early = np.searchsorted(own, 0.02)
    assert np.array_equal(own[:early], safe[:early]) and np.array_equal(own, again)
    # ngspice's own counts: every solved point is an accepted one (the output's, within ngspice's count of its
    # start) or a rejected one, each at least one Newton iteration (~2); the safety factor rejects fewer
    for t, c in ((own, counts[1.0]), (safe, counts[0.8])):
        assert abs(c["solved_points"] - c["rejected_points"] - len(t)) <= 1
        assert c["solved_points"] <= c["newton_iterations"] <= 3 * c["solved_points"]
    assert counts[0.8]["rejected_points"] < 0.9 * counts[1.0]["rejected_points"]     # (half the run is the same)
    growth = lambda t: np.diff(t)[1:] / np.diff(t)[:-1]
    assert np.max(growth(own[early:])) > 1.9 and np.max(growth(safe[np.searchsorted(safe, 0.02) + 1:])) <= 1.6 * (1 + 1e-9)
    with pytest.raises(ValueError, match="step_safety must be in"):
        times(step_safety=0.5)


_EXT_CAP = """ext
Va a 0 external
Vb b 0 external
R1 a m 1k
R2 b m 1k
C1 m 0 100n
.tran 1e-5 0.05 0 1e-4
"""
_EXT_RUN = """
import hashlib, sys
import numpy as np
from piezo_smc.circuits import ngspice
ta = ngspice.Table(np.column_stack([np.sin(np.arange(500) * 0.1), np.cos(np.arange(500) * 0.1),
                                    -0.5 * np.sin(np.arange(500) * 0.1), np.full(500, 0.01)]), 1e4)
tb = ngspice.Table(np.arange(501) * 1e-3, 1e4)
vec = ngspice.run(sys.stdin.read(), ["time", "v(m)"], sources={"va": ta, "VB": tb}, step_cap=(0.02, 3e-6),
                  step_safety=0.8)
print(ngspice.solver_name().split(" in ")[-1].split(" ")[0], len(vec["time"]),
      hashlib.sha256(vec["time"].tobytes() + vec["v(m)"].tobytes()).hexdigest())
"""


def test_the_c_callbacks_give_the_python_callbacks_run_to_the_bit():
    """The C source and step callbacks (`circuits.native_sources`) against the Python ones, which a
    process without a C compiler and without an earlier build uses: the same time points and values,
    bit for bit, on a cubic table, a linear one and a step cap with its safety factor."""
    def run(**env):
        done = subprocess.run([sys.executable, "-c", _EXT_RUN], input=_EXT_CAP, capture_output=True, text=True,
                              env={**os.environ, **env}, timeout=120)
        assert done.returncode == 0, done.stderr
        return done.stdout.split()
    c = run()
    python = run(CC="/nonexistent/gcc", PIEZO_SMC_CACHE="off")
    unwritable = run(PIEZO_SMC_CACHE=str(Path(__file__)))        # a cache "folder" that is a file: no build
    assert c[0] == "C" and python[0] == unwritable[0] == "Python"
    assert int(c[1]) > 0.03 / 3e-6 and c[1:] == python[1:] == unwritable[1:]


_RC = """* rc
V1 in 0 SIN(0 1 1k)
R1 in out 1k
C1 out 0 1u
.tran 1e-6 5e-3
{options}
"""


def test_options_of_one_circuit_do_not_reach_the_next():
    """A circuit's .options (reltol, method) end with it; `interp`, which shared ngspice 39 would keep on
    for every later circuit of the process (a static in outitf.c), is refused in one line."""
    plain = len(ngspice.run(_RC.format(options=""), ["time"])["time"])
    ngspice.run(_RC.format(options=".options reltol=0.1 method=gear"), ["time"])
    assert len(ngspice.run(_RC.format(options=""), ["time"])["time"]) == plain
    with pytest.raises(ngspice.NgspiceError, match="interp is refused"):
        ngspice.run(_RC.format(options=".OPTIONS noacct interp"), ["time"])
    assert len(ngspice.run(_RC.format(options=""), ["time"])["time"]) == plain


def test_a_run_without_the_c_callbacks_says_so_in_one_line():
    """`run`'s preflight builds the C callbacks before the workers start; where it cannot (no compiler, no
    earlier build), one warning line says the analog runs will take the Python ones, and why."""
    code = ("from piezo_smc.compare.run import preflight; preflight.warn_python_callbacks(['ideal']); "
            "print('--'); preflight.warn_python_callbacks(['analog'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "CC": "/nonexistent/gcc", "PIEZO_SMC_CACHE": "off"})
    assert done.returncode == 0 and done.stdout.strip() == "--", done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("piezo-smc: warning: ngspice's source callbacks will run in Python") and \
        "'/nonexistent/gcc'" in line and "install gcc" in line, line
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == "", done.stderr
