"""Interrupts, dead workers and a killed main process, through real subprocesses.

Each test starts `piezo-smc run` on a results folder that holds earlier results, waits
until the run has created its staging folder (it simulates from then on), then signals
it. The waits below are hang guards (a run that never ends fails), not speed checks:
the time to exit is measured by scripts/interrupt_latency.py.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: Each test starts whole runs and signals them: the slow group (`make test-slow`).
pytestmark = [pytest.mark.slow, pytest.mark.alone]

HANG_GUARD_S = 300.0          # [s] generous: the machine may be shared and loaded
FAST = ["--realizations", "ideal", "--reference", "sine:pp=10e-6,f=20", "--no-budget", "--quiet", "--jobs", "1"]


def _piezo(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.fixture(scope="module")
def old_results(tmp_path_factory) -> Path:
    """A finished results folder to copy: what every interrupted run must leave untouched."""
    out = tmp_path_factory.mktemp("old") / "res"
    proc = _piezo("run", *FAST, "--out", str(out))
    proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 0
    return out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _copy(old: Path, parent: Path) -> Path:
    import shutil
    out = parent / "res"
    shutil.copytree(old, out)
    return out


def _wait_for_stage(parent: Path, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + HANG_GUARD_S
    while not any(p.name.startswith(".res.stage-") for p in parent.iterdir()):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never started simulating"
        time.sleep(0.1)


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(k) for k in (task / "children").read_text().split()]
    return kids


def _wait_for_children(proc: subprocess.Popen, n: int) -> list[int]:
    deadline = time.monotonic() + HANG_GUARD_S
    while len(kids := _children(proc.pid)) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the workers never started"
        time.sleep(0.1)
    return kids


def _gone(pid: int) -> bool:
    """The process has exited (a zombie waiting for its reaper counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] in "ZX"
    except FileNotFoundError:
        return True


def _wait_gone(workers: list[int]) -> None:
    """Until every worker has exited (they die with the main process)."""
    deadline = time.monotonic() + HANG_GUARD_S
    while not all(_gone(w) for w in workers):
        assert time.monotonic() < deadline, "workers outlived the main process"
        time.sleep(0.1)


def _workers_run(parent: Path, old_results: Path):
    """A two-worker run over a copy of `old_results` in `parent`, caught simulating:
    (its --out, that folder's snapshot, the process, the worker pids)."""
    out = _copy(old_results, parent)
    before = _snapshot(out)
    proc = _piezo("run", "--realizations", "ideal,dsp", "--experiments", "yannier-*", "--no-budget", "--quiet",
                  "--jobs", "2", "--out", str(out))
    _wait_for_stage(parent, proc)
    return out, before, proc, _wait_for_children(proc, 2)


def _assert_left_alone(out: Path, before: dict[str, bytes]) -> None:
    assert _snapshot(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["res"]      # no staging folder, no lock file


@pytest.mark.ngspice
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_interrupting_an_analog_run_halts_ngspice_and_keeps_the_old_results(tmp_path, old_results, signum):
    """One analog run goes in this process, in ngspice: the signal halts it (no 'Exception ignored'). The
    reference is slow (0.25 Hz: 8 s simulated, ~20 s in ngspice), so 4 s after the stage appears the run is
    inside the transient on any machine (yannier-fig6's took 3.5 s once the callbacks were in C, and the
    signal came during the interpreter's shutdown after a finished run)."""
    out = _copy(old_results, tmp_path)
    before = _snapshot(out)
    proc = _piezo("run", "--realizations", "analog", "--reference", "sine:pp=20e-6,f=0.25", "--quiet",
                  "--out", str(out))
    _wait_for_stage(tmp_path, proc)
    time.sleep(4.0)                                 # imports done: inside the transient
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["piezo-smc: interrupted; the output folder was left as it was"], err
    _assert_left_alone(out, before)


def test_interrupting_workers_kills_them_and_keeps_the_old_results(tmp_path, old_results):
    out, before, proc, workers = _workers_run(tmp_path, old_results)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130, err
    assert all(_gone(w) for w in workers)
    _assert_left_alone(out, before)


def test_a_second_signal_exits_at_once_and_the_next_run_cleans_up(tmp_path, old_results):
    out, before, proc, workers = _workers_run(tmp_path, old_results)
    proc.send_signal(signal.SIGTERM)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130
    _wait_gone(workers)
    assert _snapshot(out) == before
    again = _piezo("run", *FAST, "--out", str(out))
    again.communicate(timeout=HANG_GUARD_S)
    assert again.returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_a_killed_worker_is_one_line_and_cancels_the_rest(tmp_path, old_results):
    out, before, proc, workers = _workers_run(tmp_path, old_results)
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 1, err
    (line,) = err.strip().splitlines()
    # the signal's name when the worker is read before the pool reaps it, else "ended" (a race with
    # the pool's own thread; both are one line naming the pid and the runs in flight)
    assert line.startswith("piezo-smc: simulation failed: a worker process died") and \
        ("SIGKILL" in line or "ended" in line) and f"pid {workers[0]}" in line, err
    assert all(_gone(w) for w in workers)
    _assert_left_alone(out, before)


def test_killing_the_main_process_takes_its_workers_along(tmp_path, old_results):
    out, before, proc, workers = _workers_run(tmp_path, old_results)
    proc.kill()
    proc.communicate(timeout=HANG_GUARD_S)
    _wait_gone(workers)
    assert _snapshot(out) == before
    again = _piezo("run", *FAST, "--out", str(out))             # removes the dead run's staging folder
    again.communicate(timeout=HANG_GUARD_S)
    assert again.returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    assert json.loads((out / "summary.json").read_text())["rows"][0]["experiment"] == "custom"
