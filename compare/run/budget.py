"""Error budget: the error with one impairment removed at a time — *why* a realization is worse.

The variants are `compare.cases.variants`'; each is a `Task` with a label, and the first of each group
is the realization as built. The budget is paired: every variant runs on noise seed
`sensor.noise_seed` (1), so the changes are not blurred by different noise draws (the main table has
the ensembles). The gap's decomposition runs `STEPS` on the main table's seeds. The report's
tables are `compare.report.sections`'.
"""

from __future__ import annotations

import sys
from functools import lru_cache
from typing import Any

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.rows import BudgetRow, GapRow, GapStep, RunRow, Variant
from piezo_smc.compare.cases.variants import (ANALOG_EXPERIMENTS, AS_BUILT, CIRCUIT_GAINS, DSP_EXPERIMENTS,
                                              NOISE_FREE, STEPS, analog_variants, decomposition_variants,
                                              dsp_variants)
from piezo_smc.compare.run.runner import Task
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


@lru_cache(maxsize=1)
def c_compiler() -> bool:
    """Whether the C law can be built here; prints one warning line when it cannot."""
    from piezo_smc.support.native import CompilerMissing, compiler
    try:
        compiler()
        return True
    except CompilerMissing as exc:
        print(f"piezo-smc: warning: the budget's C float32 row is left out: {exc}", file=sys.stderr)
        return False


def budget_tasks(plant: PlantParams, spec: DesignSpec, realizations: list[str],
                 options: dict[str, dict[str, Any]], experiments: list[str]) -> list[Task]:
    """The budget runs of the realizations and budget experiments (by name) being run.

    The variants marked `CIRCUIT_GAINS` carry ``"gains": "fixed"``: the runner gives them the
    circuit's design (`compare.run.design.analog_design`) as is; the others it designs by the rule."""
    from piezo_smc.compare.run.design import FIXED
    tasks = []
    groups = {"dsp": (DSP_EXPERIMENTS, lambda p, o: dsp_variants(p, o, c_compiler())),
              "analog": (ANALOG_EXPERIMENTS, analog_variants)}
    for real, (names, variants) in groups.items():
        if real not in realizations:
            continue
        for name in (n for n in names if n in experiments):
            for label, p, opts in variants(plant, options.get(real, {})):
                fixed = opts.get("gains") == CIRCUIT_GAINS
                opts = {**opts, "gains": FIXED} if fixed else opts
                tasks.append(Task(EXPERIMENTS[name], real, p, spec, opts, variant=Variant(budget=label)))
    return tasks


def budget_rows(runs: list[tuple[Task, RunRow | str]]) -> list[BudgetRow]:
    """The budget's rows from its tasks and, for each, its run's row or why it has no design, with the change
    against its experiment's and realization's 'as built' [m]."""
    base = {(t.experiment.name, t.realization): r.error_pp_m for t, r in runs
            if isinstance(r, RunRow) and t.variant.budget == AS_BUILT}
    out = []
    for t, r in runs:
        ref = base.get((t.experiment.name, t.realization))
        run = r if isinstance(r, RunRow) else None
        change = None if ref is None or run is None or run.error_pp_m is None else run.error_pp_m - ref
        out.append(BudgetRow(t.experiment.name, t.realization, t.variant.budget, run, change,
                             None if run is not None else r))
    return out


def decomposition_tasks(plant: PlantParams, spec: DesignSpec, options: dict[str, Any],
                        experiments: list) -> list[Task]:
    """The decomposition's runs (unseeded) for the reference experiments being run."""
    return [Task(e, real, p, spec, opts, variant=Variant(gap_step=step))
            for e in experiments for step, real, p, opts in decomposition_variants(plant, options.get("dsp", {}))]


def decomposition_rows(circuit: dict[str, RunRow], steps: dict[tuple[str, str], RunRow | None],
                       coefficients: dict[str, float], at_bound: dict[str, list[str]] | None = None
                       ) -> list[GapRow]:
    """One row per experiment: the circuit's mean (`circuit`: experiment -> main row), each step's mean
    (`steps`: (experiment, step) -> aggregated row), the increments [m], and the rule's coefficients by loop,
    a loop whose design has searched figures at a search bound (`at_bound`: loop -> names, e.g. ["gain_scale"])
    flagged in its name (all but the "circuit", the key the ratios are taken against; its design is flagged in
    the frozen designs' table)."""
    coefficients = {k if k == "circuit" or not (at_bound or {}).get(k) else
                    f"{k} (design with {', '.join(at_bound[k])} at its search bound)": v for k, v in coefficients.items()}
    out = []
    for exp, base in circuit.items():
        done = {s: steps[(exp, s)] for s in STEPS + (NOISE_FREE,)}      # None: no design for that step
        chain = [base.error_pp_m] + [None if done[s] is None else done[s].error_pp_m for s in STEPS]
        out.append(GapRow(
            experiment=exp, circuit_m=chain[0], circuit_realization=base.name,
            steps={s: None if done[s] is None else GapStep(v, done[s].ensemble.error_pp_m.std, done[s].ensemble.n)
                   for s, v in zip(STEPS, chain[1:])},
            increments_m={s: (None if a is None or b is None else b - a) for s, a, b in zip(STEPS, chain, chain[1:])},
            noise_free_m=None if done[NOISE_FREE] is None else done[NOISE_FREE].error_pp_m,
            coefficients_s2=coefficients))
    return out
