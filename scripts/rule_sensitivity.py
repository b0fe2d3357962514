"""How the design rule's two constants move the designs and the predicted errors.

    .venv/bin/python scripts/rule_sensitivity.py [--seeds 8] [--jobs 2]

For M_s <= 1.6 / 2 / 2.5 and gain headroom 1 / 1.25 / 1.5: the circuit's and the 10 kHz DSP's
(delay 0.2) error coefficients, and the ensemble-mean pp errors of the ideal loop (the circuit's
design; the circuit follows it to ~1 nm) on fig8, fig10, fig11 and of the DSP on fig6, fig11.
The default rule is (2, 1.25). Prints a markdown table (docs/design.md quotes it).
"""

from __future__ import annotations

import argparse

import numpy as np

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.report.tables import md_table
from piezo_smc.compare.run.design import analog_design, dsp_design
from piezo_smc.compare.run.ensemble import seeded
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.compare.run.runner import Task, run_task
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

CASES = [("ideal", "yannier-fig8"), ("ideal", "yannier-fig10"), ("ideal", "yannier-fig11"),
         ("dsp", "yannier-fig6"), ("dsp", "yannier-fig11")]


def _designs(rule: DesignRule):
    p, s = PlantParams(), DesignSpec()
    return rule, analog_design(p, s, rule), dsp_design(p, s, rule)


def _pp(task: Task) -> float:
    return run_task(task)[0].error_pp_m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=None)
    args = ap.parse_args(argv)
    ex = LocalExecutor(args.jobs, progress=True)
    rules = [DesignRule(m, h) for m in (1.6, 2.0, 2.5) for h in (1.0, 1.25, 1.5)]
    designs = ex.map(_designs, rules, label=lambda r: f"M_s {r.max_sensitivity:g}, h {r.gain_headroom:g}")
    tasks, index = [], []
    for rule, a, d in designs:
        for real, name in CASES:
            spec = a.spec if real == "ideal" else d.spec
            for seed in range(1, args.seeds + 1):
                tasks.append(seeded(Task(EXPERIMENTS[name], real, PlantParams(), spec, traces=False), seed))
                index.append((rule, real, name))
    pps = ex.map(_pp, tasks, label=lambda t: t.key)
    body = []
    for rule, a, d in designs:
        cells = [f"{rule.max_sensitivity:g}", f"{rule.gain_headroom:g}", f"{a.error_coefficient:.3g}",
                 f"{d.error_coefficient:.3g}"]
        for real, name in CASES:
            v = [pp for (r, re, n), pp in zip(index, pps) if (r, re, n) == (rule, real, name)]
            cells.append(f"{np.mean(v) * 1e9:.1f} ± {np.std(v, ddof=1) * 1e9:.1f}")
        body.append(cells)
    heads = ["M_s bound", "headroom", "analog coeff [s^2]", "DSP coeff [s^2]"] + \
        [f"{n.split('-')[1]} {r} [nm]" for r, n in CASES]
    print(md_table(heads, body))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
