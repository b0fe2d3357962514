"""Logs without a terminal (CI, `| tee`): whole lines, named phases, at most one progress line per period."""

import re
import subprocess
import sys
import time

from piezo_smc.compare.run.executors import _Lines

#: the phases a run's log names (`compare.run.comparison`)
PHASE = re.compile(r"^(designs|simulations|ensemble growth|captures): (.*)$")
#: the log prints elapsed seconds to 0.1 s
PRINTED = 0.1


def _phases(stderr: str) -> dict[str, list[str]]:
    phases: dict[str, list[str]] = {}
    for line in stderr.splitlines():
        if m := PHASE.match(line):
            phases.setdefault(m[1], []).append(m[2])
    return phases


def _check_throttled(texts: list[str]) -> None:
    """A phase's lines: its start, progress lines at least `_Lines.PERIOD` apart, its end."""
    assert re.fullmatch(r"\d+ to do", texts[0]), texts
    assert re.fullmatch(r"(\d+)/\1 done in [0-9.]+ s", texts[-1]), texts
    elapsed = [0.0] + [float(re.match(r"\d+/\d+ done after ([0-9.]+) s", t)[1]) for t in texts[1:-1]]
    assert all(b - a >= _Lines.PERIOD - PRINTED for a, b in zip(elapsed, elapsed[1:])), texts


#: a line reaches the reader this much [s] later than it was printed, at most (a pipe on a loaded machine)
DELIVERY = 0.1 * _Lines.PERIOD


def test_a_run_logged_to_a_pipe_names_its_phases_and_throttles_its_lines(tmp_path):
    """A DSP-only run of ~1000 short seeds (~20 CPU-s: long enough for the throttle to act): every phase has its
    start, its end and progress lines at least a period apart, by the times printed and by the times read."""
    proc = subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--reference",
                             "sine:pp=10e-6,f=1", "--realizations", "dsp", "--seeds", "3", "--dsp-seeds", "1000",
                             "--no-budget", "--jobs", "1", "--out", str(tmp_path / "r")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    read = [(time.monotonic(), line.rstrip("\n")) for line in proc.stderr]
    assert proc.wait(timeout=600) == 0, read
    stderr = "\n".join(line for _, line in read)
    assert "\r" not in stderr and "\x1b[" not in stderr
    phases = _phases(stderr)
    assert "simulations" in phases, stderr               # the captures are drawn in its queue
    assert not [line for _, line in read if line.startswith("simulating")]
    for texts in phases.values():
        _check_throttled(texts)
    for name in phases:
        mine = [(t, line) for t, line in read if line.startswith(f"{name}: ")]
        progress = [mine[0][0]] + [t for t, line in mine if " done after " in line]
        assert all(b - a >= _Lines.PERIOD - DELIVERY for a, b in zip(progress, progress[1:])), mine


def test_the_lines_come_once_per_period_and_at_the_end(capsys):
    now = [0.0]
    lines = _Lines(100, "simulations", clock=lambda: now[0])
    for _ in range(100):              # one item per 0.5 s: 50 s in all
        now[0] += 0.5
        lines.set_postfix_str("x seed 1")
        lines.update()
    texts = _phases(capsys.readouterr().err)["simulations"]
    assert texts[0] == "100 to do" and texts[-1] == "100/100 done in 50.0 s"
    assert texts[1:-1] == [f"{20 * k}/100 done after {10.0 * k:.1f} s (running x seed 1)" for k in (1, 2, 3, 4)]
    _check_throttled(texts)


ANNOUNCED = """
import numba
from piezo_smc.compare.run.executors import silent_steps_announced
from piezo_smc.support import native

@numba.njit(cache=False)
def kernel(x):
    return 2.0 * x

def build(source):
    native.extension("test-kind", "_piezo_test", "double twice(double x);", source, "the test module")

with silent_steps_announced():
    assert kernel(1.5) == 3.0
    assert kernel(2.5) == 5.0              # compiled already: no second line
    build("double twice(double x) { return 2.0 * x; }")
assert kernel(1j) == 2j                    # compiled again, outside: no line
build("double twice(double x) { return x + x; }")
"""


def test_the_silent_steps_are_announced(tmp_path):
    """numba compiling and a C build each say so on stderr before they start (a fresh clone: minutes)."""
    import os
    done = subprocess.run([sys.executable, "-c", ANNOUNCED], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PIEZO_SMC_CACHE": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 2, done.stderr
    assert lines[0].startswith("piezo-smc: numba is compiling the simulation kernels (__main__.kernel first")
    assert lines[1].startswith("piezo-smc: compiling C with ") and "(the test module, _piezo_test_" in lines[1]
