"""The report phase in a log without a terminal: named like the other phases, with its start and its end."""

import re
import subprocess
import sys


def test_the_report_phase_is_named_in_the_log(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--reference",
                           "sine:pp=10e-6,f=1", "--realizations", "ideal", "--seeds", "1", "--no-budget",
                           "--jobs", "1", "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    phases = [line.split(":")[0] for line in lines if re.match(r"^[a-z ]+: ", line)]
    assert phases[-2:] == ["report", "report"], lines
    assert lines[-2] == "report: writing summary.json, summary.md and report.html"
    assert re.fullmatch(r"report: done in [0-9.]+ s", lines[-1]), lines
    assert phases.index("simulations") < phases.index("report")      # the captures are drawn among the simulations


def test_a_quiet_run_logs_no_report_phase(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--reference",
                           "sine:pp=10e-6,f=1", "--realizations", "ideal", "--seeds", "1", "--no-budget", "--quiet",
                           "--jobs", "1", "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "report:" not in proc.stderr
