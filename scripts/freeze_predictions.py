"""Freeze the predictions of a full run for `tests/test_predictions.py`.

    .venv/bin/python scripts/freeze_predictions.py results/summary.json > tests/data/predictions.json

Keeps, per predicted (experiment, realization) pair (fig9-11 analog, fig6-7 DSP; and fig8 analog,
the calibrated case), the ensemble's mean, sigma, standard error and n of the pp error, and the
analog control variate's ngspice offset. For the DSP pairs it also measures how far the means move
when the plant is perturbed by 1e-12 (relative, on the stage stiffness): the spread that another
machine's floating point could add at the same frozen design and seeds (`perturbation_spread_m`).
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace

PAIRS = [("yannier-fig6", "dsp"), ("yannier-fig7", "dsp"), ("yannier-fig8", "analog"),
         ("yannier-fig9", "analog"), ("yannier-fig10", "analog"), ("yannier-fig11", "analog")]
#: Relative perturbation of the stage stiffness for the spread (another CPU's rounding is ~1e-16 per operation).
PERTURBATION = 1e-12


def perturbed_means(names: list[str]) -> dict[str, float]:
    """The DSP means of `names` with the stage stiffness x (1 + PERTURBATION), same seeds and design."""
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.run.comparison import Plan, _simulate
    from piezo_smc.compare.run.design import dsp_design
    from piezo_smc.compare.run.executors import LocalExecutor
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.pea import PlantParams
    plant = PlantParams()
    spec = dsp_design(plant, DesignSpec(), DesignRule()).spec          # the frozen design, kept
    moved = replace(plant, stage=replace(plant.stage, stiffness=plant.stage.stiffness * (1 + PERTURBATION)))
    plan = Plan([EXPERIMENTS[n] for n in names], ["dsp"], moved, spec, budget=False, fixed_gains=True)
    rows = _simulate(plan, LocalExecutor(progress=False))[0]
    return {r.experiment: r.error_pp_m for r in rows if r.name == "dsp"}   # not another DSP row


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    summary = json.loads(open(argv[0]).read())
    rows = {(r["experiment"], r["realization"]): r for r in summary["rows"]}
    moved = perturbed_means([e for e, r in PAIRS if r == "dsp"])
    out = {"source": f"piezo-smc {summary.get('version')} `run` with the defaults; regenerate with "
                      "scripts/freeze_predictions.py results/summary.json > tests/data/predictions.json",
           "perturbation": PERTURBATION, "pairs": []}
    for exp, real in PAIRS:
        e = rows[(exp, real)]["ensemble"]["error_pp_m"]
        out["pairs"].append({"experiment": exp, "realization": real, "mean_m": e["mean"], "std_m": e["std"],
                             "se_m": e["se"], "n": rows[(exp, real)]["ensemble"]["n"],
                             "ngspice_offset_m": e.get("offset"),
                             "perturbation_spread_m": abs(moved[exp] - e["mean"]) if exp in moved else None})
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
