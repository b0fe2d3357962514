"""The analog control variate against a full ngspice ensemble (the residual docs/design.md states).

    .venv/bin/python scripts/validate_ensemble.py [--experiment yannier-fig8] [--seeds 8] [--jobs 2]

Runs the circuit in ngspice on every seed 1..N and the ideal loop on the same seeds, then
prints the full ensemble's mean and spread beside the control-variate estimates that use
ngspice on the first 1, 2 and 4 seeds only (what `run --analog-seeds K` computes), and the
residual of each.
"""

from __future__ import annotations

import argparse

import numpy as np

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.rows import RunRow
from piezo_smc.compare.run.design import analog_design
from piezo_smc.compare.run.ensemble import aggregate, control_variate, seeded
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.compare.run.runner import Task, run_task
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


def _row(task: Task) -> RunRow:
    return run_task(task)[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiment", default="yannier-fig8")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    plant = PlantParams()
    spec = analog_design(plant, DesignSpec(), DesignRule()).spec
    exp = EXPERIMENTS[args.experiment]
    tasks = [seeded(Task(exp, r, plant, spec, traces=False), s) for r in ("analog", "ideal")
             for s in range(1, args.seeds + 1)]
    rows = LocalExecutor(args.jobs).map(_row, tasks, label=lambda t: f"{t.key} seed {t.seed}")
    analog, ideal = rows[:args.seeds], rows[args.seeds:]
    full = aggregate(analog, "ngspice on every seed").ensemble.error_pp_m
    print(f"{exp.name}: pp error [nm] over seeds 1..{args.seeds}")
    print(f"  ngspice, every seed:  mean {full.mean * 1e9:.2f}  sigma {full.std * 1e9:.2f}  "
          f"min..max {full.min * 1e9:.2f}..{full.max * 1e9:.2f}")
    d = np.array([a.error_pp_m - i.error_pp_m for a, i in zip(analog, ideal)]) * 1e9
    print(f"  analog - ideal per seed [nm]: {', '.join(f'{x:+.2f}' for x in d)} (sigma {d.std(ddof=1):.2f})")
    for k in (1, 2, 4):
        if k >= args.seeds:
            continue
        cv = control_variate(analog[:k], ideal).ensemble.error_pp_m
        print(f"  control variate, ngspice on {k} seed(s): mean {cv.mean * 1e9:.2f}  "
              f"(residual {(cv.mean - full.mean) * 1e9:+.2f} nm)  min..max {cv.min * 1e9:.2f}.."
              f"{cv.max * 1e9:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
