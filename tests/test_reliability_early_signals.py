"""Signals from the program's first instruction (issue 20, item 12 of its list): a signal while
the command line is still being imported is the same one line and exit 130 as later, and
every signal path - a second one after the first's cleanup included - exits 130."""

import os
import signal
import subprocess
import sys
import time

import pytest

from piezo_smc.compare.run.console import EXIT_INTERRUPTED, INTERRUPTED

#: Each test starts the program and signals it: the slow group (`make test-slow`).
pytestmark = [pytest.mark.slow, pytest.mark.alone]

HANG_GUARD_S = 300.0          # [s] a run that never ends fails
FAST = ["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=20", "--no-budget", "--quiet", "--jobs", "1"]


def _program(*args) -> subprocess.Popen:
    """The installed program's entry point, as `piezo-smc` runs it."""
    return subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.entry", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
@pytest.mark.parametrize("after", [0.3, 1.5])
def test_a_signal_during_the_imports_is_one_line_and_130(tmp_path, sig, after):
    proc = _program(*FAST, "--out", str(tmp_path / "res"))
    time.sleep(after)                      # the command line takes seconds to import
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert err.splitlines() == [INTERRUPTED], err
    assert list(tmp_path.iterdir()) == []


def test_signals_repeated_until_the_end_always_exit_130(tmp_path):
    """A SIGTERM once the run simulates, then one every 20 ms until the process is gone: whichever
    lands during the cleanup or the interpreter's shutdown, the exit code stays 130."""
    proc = _program(*FAST, "--out", str(tmp_path / "res"))
    deadline = time.monotonic() + HANG_GUARD_S
    while not any(p.name.startswith(".res.stage-") for p in tmp_path.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    while proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.02)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert not (tmp_path / "res").exists()                  # nothing swapped in


def _model_check_child(proc: subprocess.Popen) -> int:
    """The pid of `proc`'s child that runs ngspice on a model (`circuits.vendor.sandboxed`), once it runs."""
    deadline = time.monotonic() + HANG_GUARD_S
    while True:
        found = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "piezo_smc.circuits.vendor"],
                               capture_output=True, text=True).stdout.split()
        if found:
            return int(found[0])
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)


def _gone(pid: int) -> bool:
    for _ in range(50):                               # within five seconds
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signal_while_ngspice_runs_away_on_a_model_stops_it(tmp_path, sig):
    """A model on which ngspice grows without bound: SIGTERM ends the command (130) and its child at
    once; after a SIGKILL of the command the child dies with it (parent-death signal)."""
    from test_reliability_models import _bomb
    lib = _bomb(tmp_path, 7)
    proc = _program("verify", "--opamp", f"{lib}:BOMB", "--out", str(tmp_path / "v"))
    child = _model_check_child(proc)
    time.sleep(1.0)                                   # ngspice is expanding the subcircuits
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    if sig == signal.SIGTERM:
        assert proc.returncode == EXIT_INTERRUPTED and err.splitlines() == [INTERRUPTED], err
    assert _gone(child)
