"""Benchmark of the analog closed loop: wall time of one 2 s transient (yannier-fig8) per
max step, and the max step's effect on the pp error.

    .venv/bin/python scripts/bench_analog.py [--steps 5e-6,10e-6,20e-6] [--opamp tl07x]
"""

from __future__ import annotations

import argparse
import time

from circuits import ngspice
from circuits.closed_loop import MAX_STEP, TRAN_OPTIONS, simulate_analog
from compare.experiments import EXPERIMENTS
from compare.metrics import tracking_metrics


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", default="5e-6,10e-6,20e-6", help="comma-separated max steps [s]")
    p.add_argument("--opamp", default="tl07x")
    p.add_argument("--experiment", default="yannier-fig8")
    args = p.parse_args(argv)
    exp = EXPERIMENTS[args.experiment]
    print(f"{exp.name}, {exp.duration:g} s simulated, op-amp {args.opamp}, {ngspice.solver_name()}, "
          f"{TRAN_OPTIONS} (default max step {MAX_STEP:g} s)")
    print(f"{'max step [s]':>12s} {'wall [s]':>9s} {'x real time':>11s} {'points':>8s} {'pp err [nm]':>11s} {'%':>7s}")
    for step in (float(s) for s in args.steps.split(",")):
        start = time.perf_counter()
        r = simulate_analog(exp.reference, exp.duration, opamp=args.opamp, max_step=step)
        wall = time.perf_counter() - start
        m = tracking_metrics(r.time, r.reference, r.error, exp.startup)
        print(f"{step:12.3g} {wall:9.2f} {wall / exp.duration:11.2f} {r.metadata['time_points']:8d} "
              f"{m.error_pp * 1e9:11.2f} {m.error_pct:7.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
