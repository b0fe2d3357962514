"""Logs without a terminal (CI, `| tee`): whole lines, no progress-bar redraws."""

import subprocess
import sys


def test_a_run_logged_to_a_pipe_writes_whole_lines(tmp_path):
    out = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--reference", "sine:pp=10e-6,f=100",
                          "--realizations", "ideal", "--seeds", "3", "--jobs", "1", "--out", str(tmp_path / "r")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "\r" not in out.stderr and "\x1b[" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.startswith("simulating: ")]
    assert [line.split()[1] for line in lines] == ["1/3", "2/3", "3/3"]
