"""Benchmark of the analog closed loop against the ideal loop: wall time (best of --repeat),
ngspice time points, and the pp error (measured and true) of the analog and the ideal loop on
the same input, noise-free and with the seeded sensor noise, per max step.

    .venv/bin/python scripts/bench_analog.py [--duration 2] [--steps 20e-6] [--repeat 3]
        [--opamp tl07x] [--experiment yannier-fig8] [--noise both|clean|noisy]

Prints the load average too: the machine is shared, wall times scale with it.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.closed_loop import MAX_STEP, TRAN_OPTIONS, simulate_analog
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.run.design import analog_design
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", default=f"{MAX_STEP:g}", help="comma-separated max steps [s]")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default: the experiment's)")
    p.add_argument("--repeat", type=int, default=3, help="runs per point; the best wall time is shown")
    p.add_argument("--opamp", default="tl07x")
    p.add_argument("--experiment", default="yannier-fig8")
    p.add_argument("--noise", choices=("both", "clean", "noisy"), default="both")
    args = p.parse_args(argv)
    exp = EXPERIMENTS[args.experiment]
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule(), args.opamp).spec
    dur = args.duration or exp.duration
    startup = min(exp.startup, dur / 2)
    print(f"{exp.name}, {dur:g} s simulated, op-amp {args.opamp}, {ngspice.solver_name()}, {TRAN_OPTIONS}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'noise':>5s} {'max step':>8s} {'wall [s]':>8s} {'x RT':>5s} {'points':>7s} "
          f"{'meas pp [nm]':>13s} {'ideal':>6s} {'true pp [nm]':>13s} {'ideal':>6s} {'max|dx| [nm]':>12s}")
    for noisy in {"both": (False, True), "clean": (False,), "noisy": (True,)}[args.noise]:
        plant = PlantParams()
        if not noisy:
            plant = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
        ideal = simulate_ideal(exp.reference, dur, plant, spec)
        mi = tracking_metrics(ideal.time, ideal.reference, ideal.error, startup)
        ti = tracking_metrics(ideal.time, ideal.reference, ideal.true_error, startup)
        for step in (float(s) for s in args.steps.split(",")):
            walls = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                r = simulate_analog(exp.reference, dur, plant, spec, opamp=args.opamp, max_step=step)
                walls.append(time.perf_counter() - start)
            m = tracking_metrics(r.time, r.reference, r.error, startup)
            mt = tracking_metrics(r.time, r.reference, r.true_error, startup)
            sel = r.time >= startup
            dx = float(np.max(np.abs(r.position[sel] - ideal.position[sel])))
            w = min(walls)
            print(f"{'yes' if noisy else 'no':>5s} {step:8.3g} {w:8.2f} {w / dur:5.2f} {r.metadata['time_points']:7d} "
                  f"{m.error_pp * 1e9:13.2f} {mi.error_pp * 1e9:6.2f} {mt.error_pp * 1e9:13.2f} {ti.error_pp * 1e9:6.2f} "
                  f"{dx * 1e9:12.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
