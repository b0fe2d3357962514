"""Speed figures of piezo-smc on this machine (run by `make bench`); prints, asserts nothing.

    python scripts/benchmark.py [--quick] [--full-run]

- ideal loop: wall time of a 2 s yannier-fig8 run (RK4 at 1 us)
- analog: wall time of one 2 s closed-loop ngspice transient at the default max
  step, the same without sensor noise at 20 and 100 us, and the max step's effect
  on the pp error (0.4 s windows)
- DSP: x real time of the 10 kHz loop with its plant sub-steps
- one sweep point (analog 50 Hz sine)
- with --full-run: the whole `piezo-smc run` into a temporary folder
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from compare.experiments import EXPERIMENTS
from compare.metrics import tracking_metrics
from plants.pea import PlantParams


def _timed(fn, *args, repeat: int = 1, **kw):
    """(result, best wall time [s] of `repeat` calls)."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn(*args, **kw)
        best = min(best, time.perf_counter() - start)
    return out, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="0.4 s runs instead of 2 s")
    ap.add_argument("--full-run", action="store_true", help="also time the whole `piezo-smc run`")
    args = ap.parse_args(argv)
    exp = EXPERIMENTS["yannier-fig8"]
    duration = 0.4 if args.quick else exp.duration
    startup = min(exp.startup, duration / 2)

    from laws.ideal import simulate_ideal
    simulate_ideal(exp.reference, 0.01)                                   # compile (cached after)
    res, wall = _timed(simulate_ideal, exp.reference, duration, repeat=3)
    print(f"ideal  : {duration:g} s of yannier-fig8 in {wall:.2f} s wall (best of 3) ({duration / wall:.1f}x real time)")

    from discrete.loop import simulate_dsp
    simulate_dsp(exp.reference, 0.01)
    res, wall = _timed(simulate_dsp, exp.reference, duration, repeat=5)
    print(f"dsp    : {duration:g} s at 10 kHz in {wall:.3f} s wall (best of 5) ({duration / wall:.0f}x real time)")

    from circuits.closed_loop import MAX_STEP, simulate_analog
    res, wall = _timed(simulate_analog, exp.reference, duration)
    m = tracking_metrics(res.time, res.reference, res.error, startup)
    print(f"analog : {duration:g} s closed loop at max step {MAX_STEP * 1e6:g} us in {wall:.1f} s wall "
          f"({res.metadata['time_points']} time points), pp error {m.error_pp * 1e9:.1f} nm")
    quiet = replace(PlantParams(), sensor=replace(PlantParams().sensor, noise_rms=0.0))
    for step in (MAX_STEP, 100e-6):
        r, w = _timed(simulate_analog, exp.reference, duration, quiet, max_step=step)
        mm = tracking_metrics(r.time, r.reference, r.error, startup)
        print(f"analog : the same without sensor noise at max step {step * 1e6:g} us: {w:.1f} s wall "
              f"({duration / w:.2f}x real time, {r.metadata['time_points']} points), pp error {mm.error_pp * 1e9:.2f} nm")
    print("analog : max step vs pp error over 0.4 s (window after 0.2 s):")
    for step in (40e-6, 20e-6, 10e-6, 5e-6):
        r, w = _timed(simulate_analog, exp.reference, 0.4, max_step=step)
        mm = tracking_metrics(r.time, r.reference, r.error, 0.2)
        mt = tracking_metrics(r.time, r.reference, r.true_error, 0.2)
        print(f"         max step {step * 1e6:4g} us: {w:6.1f} s wall, {r.metadata['time_points']:7d} points, "
              f"measured pp {mm.error_pp * 1e9:6.2f} nm, true pp {mt.error_pp * 1e9:6.2f} nm")

    from compare.runner import Task, run_task
    from compare.sweep import sine_experiment
    (row, _), wall = _timed(run_task, Task(sine_experiment(50.0), "analog"))
    print(f"sweep  : one point (analog, 50 Hz sine, {row['duration_s']:.3f} s simulated) in {wall:.1f} s wall")

    if args.full_run:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "compare.cli", "run", "--quiet", "--out", str(Path(tmp) / "r")],
                           check=True, stdout=subprocess.DEVNULL)
            print(f"run    : whole `piezo-smc run` in {time.perf_counter() - start:.1f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
