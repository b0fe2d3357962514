"""The generated C law against the Python law in the loop: differing DAC codes and the pp of each.

A DSP run with a C law (`run --dsp-law c` or `c-float32`, and the budget's "C float32" row)
also runs the Python law on the same noise and reference (`discrete.loop.simulate_dsp`);
its row carries ``law_check``: the DAC codes that differ in closed loop (once one differs,
the two loops part ways) and on a replay of the Python run's ADC codes (the arithmetic
alone), and the pp error of each law over the experiment's window.
"""

from __future__ import annotations

import numpy as np

from piezo_smc.compare.cases.rows import BudgetRow, CodeDifferences, LawCheck, RunRow
from piezo_smc.compare.cases.variants import C_LAWS
from piezo_smc.compare.report.tables import md_table


def combine(rows: list[RunRow]) -> LawCheck | None:
    """One ensemble's law checks summed (codes) and averaged (pp) over its runs; None without a C law."""
    checks = [r.law_check for r in rows if r.law_check]
    if not checks:
        return None

    def summed(parts: list[CodeDifferences]) -> CodeDifferences:
        return CodeDifferences(sum(p.samples for p in parts), sum(p.differing for p in parts),
                               max(p.max_difference for p in parts))
    return LawCheck(checks[0].law, summed([c.closed_loop for c in checks]), summed([c.replay for c in checks]),
                    float(np.mean([c.error_pp_m for c in checks])),
                    float(np.mean([c.python_error_pp_m for c in checks])), runs=len(checks))


def _cells(experiment: str, what: str, c: LawCheck) -> list[str]:
    closed, replay = c.closed_loop, c.replay
    return [experiment, what, c.law, str(c.runs), f"{closed.differing} of {closed.samples}",
            f"{replay.differing} of {replay.samples}", str(max(closed.max_difference, replay.max_difference)),
            f"{c.error_pp_m * 1e9:.2f}", f"{c.python_error_pp_m * 1e9:.2f}",
            f"{(c.error_pp_m - c.python_error_pp_m) * 1e9:+.2f}"]


_HEAD = ["experiment", "run", "C law", "runs", "differing DAC codes (closed loop)", "differing (replay)",
         "largest [codes]", "pp C [nm]", "pp Python [nm]", "C - Python [nm]"]


def _checks(main: list[RunRow], budget: list[BudgetRow]) -> list[tuple[str, str, LawCheck]]:
    """(experiment, run, combined law check) per checked run: the main rows' ensembles (by realization: the
    paper's DSP and the best 10 kHz code), then the budget's C rows (seed 1)."""
    out = [(r.experiment, f"{r.name} (all seeds)", r.law_check) for r in main if r.law_check]
    out += [(r.experiment, f"budget: {r.variant}", combine([r.run])) for r in budget if r.run and r.run.law_check]
    return out


def table_rows(main: list[RunRow], budget: list[BudgetRow]) -> list[list[str]]:
    """Cells per checked run: the main rows' ensembles, then the budget's C rows (seed 1)."""
    return [_cells(*check) for check in _checks(main, budget)]


def markdown(main: list[RunRow], budget: list[BudgetRow]) -> str:
    """The report's section, or "" when no run used a C law."""
    cells = table_rows(main, budget)
    if not cells:
        return ""
    return ("## The generated C law in the loop\n\n"
            "`piezo-smc codegen` writes the DSP law as C (`docs/dsp.md`); these runs computed the DAC codes with "
            "it, compiled by cffi, and ran the Python law beside it on the same noise. *Closed loop*: codes "
            "that differ sample for sample (after a first difference the two loops part ways); *replay*: the C "
            "law fed the Python run's ADC codes, the arithmetic alone. `c` is double (0 expected: the same "
            "float64 arithmetic in another order), `c-float32` IEEE single precision as a stand-in for the "
            "DS1102's TMS320C31 (24-bit mantissa), `c-q15`/`c-q31` fixed point with saturation (the law's PI "
            "integrator sums the roundings, so a replay without the loop's correction drifts: there the closed "
            "loop's pp is the measure).\n\n" + md_table(_HEAD, cells))


def terminal(main: list[RunRow], budget: list[BudgetRow]) -> str:
    """Lines for the end of `run` (the main rows and the budget's C-law rows; the report has
    every checked run), or "" when no run used a C law. Each says what is expected: a double C law
    equal to the Python law code for code; another arithmetic (float32, fixed point) parting from it
    after its first differing code, so that there the pp error is the comparison."""
    lines = []
    for experiment, what, c in _checks(main, budget):
        cells = _cells(experiment, what, c)
        counts = f"{cells[4]} DAC codes differ in closed loop, {cells[5]} on replay (largest {cells[6]})"
        head = f"C law {c.law} vs Python, {experiment} {what}"
        if c.law == "c":
            same = c.closed_loop.differing == 0 and c.replay.differing == 0
            verdict = ("as expected of the same float64 arithmetic" if same
                       else "NOT expected of the same float64 arithmetic: see docs/dsp.md")
            lines.append(f"{head}: {counts}, {verdict}")
        else:
            lines.append(f"{head}: pp {cells[7]} nm (C) vs {cells[8]} nm (Python); another arithmetic, so the "
                         f"two loops part after the first differing code, as expected: {counts}")
    return "\n".join(lines) + "\n" if lines else ""
