"""Experiments of Liu et al. (2005), the piezo-VCM dual-stage positioner, and their audit.

They are scripted experiments of the registry (`compare.run.registry`: ``SYSTEMS['liu']``,
its scripted ``liu-fig11`` .. ``liu-fig15``): each ``run_figNN(out_dir, parameter_set=PAPER_SETS[0],
quick=False) -> compare.cases.experiments.Outcome``; ``audit_markdown(parameter_set, rows)`` closes the
report's Liu section; ``PAPER_SETS`` names the selectable parameter sets (first = default).

Modules: `sets` (parameter sets and Fig. 15 variants), `fig11` (with Fig. 12), `fig13`,
`fig14`, `fig15`, `fig15_moves` (its two moves, simulated) and `fig15_sensitivity`, `audit`,
`common` (rows, verdicts, figures).
SI units inside, um/nm only in text and plots.
"""

from __future__ import annotations

from piezo_smc.compare.liu.audit import audit_markdown, audit_rows
from piezo_smc.compare.liu.fig11 import run_fig11
from piezo_smc.compare.liu.fig13 import run_fig13
from piezo_smc.compare.liu.fig14 import run_fig14
from piezo_smc.compare.liu.fig15 import run_fig15
from piezo_smc.compare.liu.sets import PAPER_SETS, get_set

__all__ = ["PAPER_SETS", "audit_markdown", "audit_rows", "get_set", "run_fig11", "run_fig13", "run_fig14",
           "run_fig15"]
