"""Before/after of one noisy analog transient (yannier-fig8, the circuit's design): how the noise
enters ngspice decides the solver's steps.

    .venv/bin/python scripts/bench_noise.py [--converged] [--repeat 1]

Rows: the noise as before 0.2 (linear interpolant of the 50 kHz samples, on from t = 0, 2 s
run with a 1 s start-up) and as now (C2 cubic spline of the same samples, on 50 ms before the
window, 1.5 s run with a 0.5 s start-up, the noise-free start-up at a 100 us max step), and
the changes one at a time. Accuracy: each
row's max |x - x_converged| over its evaluation window, x_converged the same deck at
reltol 1e-5 and a 1 us max step (--converged; ~10x slower), and the pp errors.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from piezo_smc.circuits.closed_loop import MAX_STEP, QUIET_MAX_STEP, simulate_analog
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.run.design import analog_design
from piezo_smc.compare.run.ensemble import NOISE_SETTLE
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

CONVERGED = ".options reltol=1e-5 chgtol=1e-5"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--converged", action="store_true", help="also the converged reference per row")
    p.add_argument("--repeat", type=int, default=1, help="runs per row; the best wall time is shown")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    exp = EXPERIMENTS["yannier-fig8"]
    plant = PlantParams()
    spec = analog_design(plant, DesignSpec(), DesignRule()).spec
    print(f"yannier-fig8, seed {args.seed}, load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'noise':>7s} {'onset':>6s} {'run [s]':>7s} {'start-up step':>13s} {'wall [s]':>8s} {'points':>7s} "
          f"{'pp [nm]':>8s} {'true pp':>8s} {'max|x-x_conv| [nm]':>18s}")
    rows = [("linear", 0.0, 2.0, 1.0, MAX_STEP), ("cubic", 0.0, 2.0, 1.0, MAX_STEP),
            ("linear", None, 1.5, 0.5, MAX_STEP), ("cubic", None, 1.5, 0.5, MAX_STEP),
            ("cubic", None, 1.5, 0.5, QUIET_MAX_STEP)]
    for kind, onset, duration, startup, quiet in rows:
        onset = startup - NOISE_SETTLE if onset is None else onset
        pl = replace(plant, sensor=replace(plant.sensor, noise_seed=args.seed, noise_onset=onset))
        walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            r = simulate_analog(exp.reference, duration, pl, spec, smooth_noise=kind == "cubic", quiet_max_step=quiet)
            walls.append(time.perf_counter() - t0)
        m = tracking_metrics(r.time, r.reference, r.error, startup)
        mt = tracking_metrics(r.time, r.reference, r.true_error, startup)
        dx = "-"
        if args.converged:
            c = simulate_analog(exp.reference, duration, pl, spec, smooth_noise=kind == "cubic", max_step=1e-6,
                                tran_options=CONVERGED, quiet_max_step=1e-6)
            sel = r.time >= startup
            dx = f"{np.max(np.abs(r.position[sel] - c.position[sel])) * 1e9:.2f}"
        print(f"{kind:>7s} {onset:6.2f} {duration:7.2f} {quiet * 1e6:10.0f} us {min(walls):8.2f} {r.metadata['time_points']:7d} "
              f"{m.error_pp * 1e9:8.2f} {mt.error_pp * 1e9:8.2f} {dx:>18s}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
