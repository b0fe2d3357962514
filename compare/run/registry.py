"""Every experiment of both papers by name (`REGISTRY`), assembled where both systems are seen.

The Yannier reference runs are `compare.cases.experiments.EXPERIMENTS`; the Liu experiments, their
closing audit, parameters and parameter sets are `compare.liu`'s functions, imported here directly
(never named by string), so the layer test sees the dependency. Importing `compare.liu` adds ~0.07 s
to the command line's ~2 s of imports (measured 2026-12-22; it loads no PySpice), so the help,
which lists the registry, stays as light as it was.
"""

from __future__ import annotations

from piezo_smc.compare.cases.experiments import EXPERIMENTS, Experiment, Scripted, System, SystemOption
from piezo_smc.compare.liu import PAPER_SETS, audit_markdown, run_fig11, run_fig13, run_fig14, run_fig15
from piezo_smc.compare.liu.sets import liu_parameters

SYSTEMS: dict[str, System] = {s.name: s for s in (
    System("liu", "Liu et al. (2005)", "piezo + voice-coil dual-stage positioner",
           closing=audit_markdown, parameters=liu_parameters,
           options=(SystemOption("--liu-set", "parameter_set", PAPER_SETS, "parameter set",
                                 "named parameter set (interpretation of the paper) for the liu-* experiments; "
                                 "default 'stated' (see docs/liu.md)"),)),
)}

#: (system, option) of every system's run options, in declaration order.
SYSTEM_OPTIONS: tuple[tuple[System, SystemOption], ...] = tuple((s, o) for s in SYSTEMS.values() for o in s.options)

SCRIPTED: dict[str, Scripted] = {e.name: e for e in (
    Scripted("liu-fig11", "liu", run_fig11), Scripted("liu-fig13", "liu", run_fig13),
    Scripted("liu-fig14", "liu", run_fig14), Scripted("liu-fig15", "liu", run_fig15))}

#: Every experiment of both papers, by name: what `piezo-smc run --experiments` selects from.
REGISTRY: dict[str, Experiment | Scripted] = {**EXPERIMENTS, **SCRIPTED}
