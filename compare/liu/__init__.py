"""Experiments of Liu et al. (2005), the piezo-VCM dual-stage positioner, and their audit.

Interface used by the runner:

* ``PAPER_SETS`` -- names of the selectable parameter sets (first = default);
* ``EXPERIMENTS`` -- ``{'liu-fig11', 'liu-fig13', 'liu-fig14', 'liu-fig15'}`` ->
  ``fn(out_dir, parameter_set=PAPER_SETS[0], quick=False) -> LiuOutcome``;
* ``audit_markdown(parameter_set)`` -- the audit section (printed number vs suite).

Modules: `sets` (parameter sets and Fig. 15 variants), `fig11` (with Fig. 12), `fig13`,
`fig14`, `fig15` and `fig15_sensitivity`, `audit`, `common` (outcome, rows, verdicts, figures).
SI units inside, um/nm only in text and plots.
"""

from __future__ import annotations

from typing import Callable

from piezo_smc.compare.liu.audit import audit_markdown, audit_rows
from piezo_smc.compare.liu.common import LiuOutcome
from piezo_smc.compare.liu.fig11 import run_fig11
from piezo_smc.compare.liu.fig13 import run_fig13
from piezo_smc.compare.liu.fig14 import run_fig14
from piezo_smc.compare.liu.fig15 import run_fig15
from piezo_smc.compare.liu.sets import PAPER_SETS, get_set

EXPERIMENTS: dict[str, Callable[..., LiuOutcome]] = {
    "liu-fig11": run_fig11, "liu-fig13": run_fig13, "liu-fig14": run_fig14, "liu-fig15": run_fig15}

__all__ = ["EXPERIMENTS", "PAPER_SETS", "LiuOutcome", "audit_markdown", "audit_rows", "get_set",
           "run_fig11", "run_fig13", "run_fig14", "run_fig15"]
