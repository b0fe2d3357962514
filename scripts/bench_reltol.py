"""The rule that sets each experiment's ngspice tolerance, and the measurement that applies it.

Rule (written before its results were seen, issue 23): an experiment's analog transient runs at
the loosest reltol of the ladder 1e-3, 5e-4 (chgtol the same) whose run on seed 1 (the plant of
`piezo-smc run`'s seed-1 run: noise from 50 ms before the window), against a converged transient of
the same deck (reltol = chgtol = 1e-5, 1 us max step from t = 0, the same linear twins), has

- its window's measured pp error and true pp error (the summary's figures) each within 1 nm, and
- max |x - x_converged| on the window <= 2 nm (the speed issue's bound for a faster transient).

When neither meets it the experiment stays at 5e-4 (every experiment's tolerance since 0.4) and
this table says by how much it misses. An analog budget variant runs at its experiment's tolerance,
and ``--variants`` checks that it meets the rule there too.

    .venv/bin/python scripts/bench_reltol.py [--experiments yannier-fig8,...] [--variants] [--jobs 2]
        [--step-safety S]

``--variants``: fig8's analog budget variants (`analog_variants`) instead of the experiments.
``--step-safety``: the ladder's runs at this step safety factor (default the runs', `STEP_SAFETY`; 1: ngspice's
own step control, the rule's first measurement). The converged runs always take ngspice's own (1).

Prints one line per run (points, CPU-s, the two pp errors, max |dx| on the window, the time points ngspice
solved with the rejected ones and its Newton iterations: the cost a loaded machine does not move) and, per
experiment, the tolerance the rule gives. The converged runs take ~1.2-1.7 million points
(21-23 CPU-s each with the C callbacks, the ideal op-amps variant's 46: 2026-12-22, a loaded machine).
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

#: The ladder, loosest first, and the fallback when no rung meets the rule.
LADDER = (1e-3, 5e-4)
FALLBACK = 5e-4
#: The rule's bounds [m]: each pp within PP_BOUND of the converged run, max |dx| <= DX_BOUND.
PP_BOUND = 1e-9
DX_BOUND = 2e-9
CONVERGED_RELTOL = 1e-5
CONVERGED_STEP = 1e-6


def _run(job: tuple[str, str | None, float]) -> dict:
    """One seed-1 transient of `job` = (experiment or fig8's budget variant, tran options, step safety factor;
    options None = converged, at ngspice's own step control)."""
    from piezo_smc.circuits.closed_loop import simulate_analog, tran_options
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.cases.metrics import tracking_metrics
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.pea import PlantParams
    name, options, safety = job
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule(), "tl07x").spec
    if name in EXPERIMENTS:
        exp, given = EXPERIMENTS[name], {}
        plant = _seed_1(exp)
    else:                                          # a budget variant: its plant and options, the circuit's gains
        exp, (plant, given) = EXPERIMENTS[VARIANTS_OF], _variants()[name]
    extra = ({"tran_options": tran_options(CONVERGED_RELTOL), "max_step": CONVERGED_STEP,
              "quiet_max_step": CONVERGED_STEP, "step_safety": 1.0} if options is None else
             {"tran_options": options, "step_safety": safety})
    cpu = time.process_time()
    r = simulate_analog(exp.reference, exp.duration, plant, spec, **{**given, **extra})
    cpu = time.process_time() - cpu
    sel = r.time >= exp.startup
    return {"experiment": name, "options": options or f"converged (reltol {CONVERGED_RELTOL:g}, 1 us)",
            "points": r.metadata["time_points"], "solved": r.metadata.get("solved_points"),
            "iterations": r.metadata.get("newton_iterations"), "cpu_s": cpu, "stages": r.metadata.get("stages"),
            "pp": tracking_metrics(r.time, r.reference, r.error, exp.startup).error_pp,
            "true_pp": tracking_metrics(r.time, r.reference, r.true_error, exp.startup).error_pp,
            "x": r.position[sel]}


#: The experiment whose analog budget variants `--variants` measures.
VARIANTS_OF = "yannier-fig8"


def _seed_1(exp):
    """The plant of `exp`'s seed-1 run in `piezo-smc run` (`compare.run.ensemble.seeded`: the noise from
    50 ms before the window on, the noise-free start-up before it at the quiet max step)."""
    from piezo_smc.compare.run.ensemble import seeded
    from piezo_smc.compare.run.runner import Task
    from piezo_smc.plants.pea import PlantParams
    return seeded(Task(exp, "analog", PlantParams()), 1).plant


def _variants() -> dict[str, tuple]:
    """fig8's analog budget variants but 'as built' (the experiment itself): label -> (plant, simulate options)."""
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.cases.variants import analog_variants
    return {label: (p, {k: v for k, v in o.items() if k != "gains"})
            for label, p, o in analog_variants(_seed_1(EXPERIMENTS[VARIANTS_OF]), {}) if label != "as built"}


def main(argv=None) -> int:
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--experiments", default=",".join(EXPERIMENTS), help="comma-separated experiment names")
    p.add_argument("--variants", action="store_true", help=f"{VARIANTS_OF}'s analog budget variants instead")
    p.add_argument("--jobs", type=int, default=2)
    from piezo_smc.circuits.closed_loop import STEP_SAFETY
    p.add_argument("--step-safety", type=float, default=STEP_SAFETY, help=f"the ladder's (default {STEP_SAFETY:g})")
    args = p.parse_args(argv)
    if not 0.5 < args.step_safety <= 1:
        p.error(f"--step-safety {args.step_safety:g}: must be in (0.5, 1]")
    if args.jobs < 1:
        p.error(f"--jobs {args.jobs}: must be at least 1")
    names = list(_variants()) if args.variants else [n.strip() for n in args.experiments.split(",") if n.strip()]
    for n in names:
        if n not in EXPERIMENTS and not args.variants:
            p.error(f"unknown experiment {n!r}; choose from {', '.join(EXPERIMENTS)}")
    from piezo_smc.circuits.closed_loop import tran_options
    jobs = [(n, None, 1.0) for n in names] + [(n, tran_options(r), args.step_safety) for n in names for r in LADDER]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; rule: |pp - pp_conv| <= "
          f"{PP_BOUND * 1e9:g} nm (measured and true), max |dx| <= {DX_BOUND * 1e9:g} nm on the window; the ladder at "
          f"step safety {args.step_safety:g}", flush=True)
    with ProcessPoolExecutor(args.jobs) as pool:
        done = list(pool.map(_run, jobs))
    by = {(d["experiment"], d["options"]): d for d in done}
    print(f"{'experiment':14s} {'options':44s} {'points':>9s} {'CPU-s':>6s} {'pp [nm]':>8s} {'true pp':>8s} "
          f"{'dpp':>6s} {'dtrue':>6s} {'max|dx|':>7s} {'solved':>8s} {'Newton':>8s}")
    verdicts = {}
    for n in names:
        conv = next(d for d in done if d["experiment"] == n and d["options"].startswith("converged"))
        print(f"{n:14s} {conv['options']:44s} {conv['points']:9d} {conv['cpu_s']:6.1f} {conv['pp'] * 1e9:8.2f} "
              f"{conv['true_pp'] * 1e9:8.2f}")
        chosen = None
        for r in LADDER:
            d = by[(n, tran_options(r))]
            dpp, dtrue = abs(d["pp"] - conv["pp"]), abs(d["true_pp"] - conv["true_pp"])
            dx = float(np.max(np.abs(d["x"] - conv["x"])))
            ok = dpp <= PP_BOUND and dtrue <= PP_BOUND and dx <= DX_BOUND
            chosen = chosen or (r if ok else None)
            print(f"{'':14s} {d['options']:44s} {d['points']:9d} {d['cpu_s']:6.1f} {d['pp'] * 1e9:8.2f} "
                  f"{d['true_pp'] * 1e9:8.2f} {dpp * 1e9:6.2f} {dtrue * 1e9:6.2f} {dx * 1e9:7.2f} {d['solved']:8d} "
                  f"{d['iterations']:8d} {'meets' if ok else 'misses'}  [{d['stages']}]")
        verdicts[n] = chosen or FALLBACK
        print(f"{'':14s} -> reltol {verdicts[n]:g}" + ("" if chosen else " (no rung meets the rule: the fallback)"),
              flush=True)
    print("rule's tolerances: " + ", ".join(f"{n} {r:g}" for n, r in verdicts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
