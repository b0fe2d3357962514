"""Time from an interrupt to the exit of `piezo-smc run` [s], for the cases of issue 11.

Each case starts a run into a scratch folder, waits until it simulates (its staging
folder exists, plus `--settle` seconds), sends the signal and prints the time to exit
and the exit code. Usage: python scripts/interrupt_latency.py [--settle 4]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = {
    "analog in-process (ngspice), SIGTERM": (["--realizations", "analog", "--experiments", "yannier-fig6"],
                                             signal.SIGTERM),
    "analog in-process (ngspice), SIGINT": (["--realizations", "analog", "--experiments", "yannier-fig6"],
                                            signal.SIGINT),
    "analog,dsp on 2 workers, SIGTERM": (["--realizations", "analog,dsp", "--experiments", "yannier-*",
                                          "--jobs", "2"], signal.SIGTERM),
}


def measure(args: list[str], signum: int, settle: float) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "res"
        proc = subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", *args, "--no-budget", "--quiet",
                                 "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not any(p.name.startswith(".res.stage-") for p in Path(tmp).iterdir()):
            if proc.poll() is not None:
                raise SystemExit(f"the run ended before simulating (exit {proc.returncode})")
            time.sleep(0.05)
        time.sleep(settle)
        start = time.perf_counter()
        proc.send_signal(signum)
        proc.wait()
        return time.perf_counter() - start, proc.returncode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settle", type=float, default=4.0, help="seconds between simulating and the signal")
    settle = parser.parse_args().settle
    for name, (args, signum) in CASES.items():
        elapsed, code = measure(args, signum, settle)
        print(f"{name:<40} exit {code} after {elapsed:.2f} s")


if __name__ == "__main__":
    main()
