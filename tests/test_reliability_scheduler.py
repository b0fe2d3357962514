"""A Dask scheduler lost in the middle of a sweep (issue 20, item 10 of its list): one line,
exit 1, the old results untouched. A real scheduler and worker (the `dask` programs of this
environment) are started, and the scheduler is killed once the sweep simulates."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

#: Starts a scheduler, a worker and a sweep: the slow group (`make test-slow`).
pytestmark = [pytest.mark.slow, pytest.mark.alone]

HANG_GUARD_S = 300.0          # [s] generous: the machine may be shared and loaded
DASK = Path(sys.executable).with_name("dask")


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + HANG_GUARD_S
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def test_a_scheduler_killed_mid_sweep_is_one_line_and_exit_1(tmp_path):
    old = tmp_path / "res"
    first = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.entry", "sweep", "--frequencies", "50",
                            "--sample-rates", "10000", "--realizations", "dsp", "--quiet", "--jobs", "1",
                            "--out", str(old)], capture_output=True, text=True, timeout=HANG_GUARD_S)
    assert first.returncode == 0, first.stderr
    before = {p.relative_to(old).as_posix(): p.read_bytes() for p in old.rglob("*") if p.is_file()}
    info = tmp_path / "scheduler.json"
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--scheduler-file", str(info), "--no-dashboard",
                                  "--host", "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        _wait(info.exists, "the scheduler never wrote its address")
        _wait(lambda: "address" in info.read_text(), "the scheduler file stays empty")
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen([str(DASK), "worker", "--scheduler-file", str(info), "--nworkers", "1",
                                   "--nthreads", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        sweep = subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.entry", "sweep", "--scheduler", address,
                                  "--frequencies", "1,5,20,50", "--sample-rates", "10000,20000", "--realizations",
                                  "dsp", "--quiet", "--out", str(old)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
        _wait(lambda: any(p.name.startswith(".res.stage-") for p in tmp_path.iterdir()) or sweep.poll() is not None,
              "the sweep never started simulating")
        assert sweep.poll() is None, sweep.communicate()
        time.sleep(2.0)
        scheduler.send_signal(signal.SIGKILL)
        _, err = sweep.communicate(timeout=HANG_GUARD_S)
    finally:
        for proc in (worker, scheduler):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    assert sweep.returncode == 1, err
    assert err.splitlines()[-1].startswith("piezo-smc: simulation failed: lost the Dask scheduler at"), err
    assert "Traceback" not in err
    assert {p.relative_to(old).as_posix(): p.read_bytes() for p in old.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "scheduler.json"]
    shutil.rmtree(old)
