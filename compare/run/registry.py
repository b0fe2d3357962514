"""Every experiment of both papers by name (`REGISTRY`), assembled where both systems are seen.

The Yannier reference runs are `compare.cases.experiments.EXPERIMENTS`; the Liu experiments, their
closing audit, parameters and parameter sets are `compare.liu`'s, reached by import statements (never
by a name in a string, so the layer test sees the dependency) inside the functions below: the command
line lists the registry in its help, and importing `compare.liu` at once would add ~0.3 CPU-s to the
help's ~2.2 (its numba loops and scipy.signal; measured 2026-12-22).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from piezo_smc.compare.cases.disturbance import DISTURBANCES
from piezo_smc.compare.cases.experiments import EXPERIMENTS, Experiment, Outcome, Scripted, System, SystemOption


def liu_figure(number: int, out_dir: Path, **options) -> Outcome:
    """Liu et al.'s Fig. `number` (`compare.liu.run_fig11` ... `run_fig15`) into `out_dir` with the system's
    options (``parameter_set``)."""
    from piezo_smc.compare import liu
    return {11: liu.run_fig11, 13: liu.run_fig13, 14: liu.run_fig14, 15: liu.run_fig15}[number](out_dir, **options)


def liu_audit(**options) -> str:
    """The audit closing the Liu section (`compare.liu.audit_markdown`)."""
    from piezo_smc.compare.liu import audit_markdown
    return audit_markdown(**options)


def liu_parameters() -> list[tuple]:
    """Every Liu parameter for `piezo-smc params` (`compare.liu.sets.liu_parameters`)."""
    from piezo_smc.compare.liu.sets import liu_parameters as parameters
    return parameters()


def liu_sets() -> tuple[str, ...]:
    """The names of the Liu parameter sets, the default first (`compare.liu.PAPER_SETS`)."""
    from piezo_smc.compare.liu import PAPER_SETS
    return PAPER_SETS


def disturbance_experiment(name: str, out_dir: Path, **context) -> Outcome:
    """The disturbance experiment `name` (`compare.run.disturbance.run_experiment`) into `out_dir`, with the run's
    realizations, plant, base spec, rule and fixed-gains flag (`context`)."""
    from piezo_smc.compare.run.disturbance import run_experiment
    return run_experiment(name, out_dir, **context)


def disturbance_closing(rows: list[dict], **context) -> str:
    """The comparison closing the disturbance section (`compare.report.disturbance.closing_markdown`)."""
    from piezo_smc.compare.report.disturbance import closing_markdown
    return closing_markdown(rows)


def disturbance_parameters() -> list[tuple]:
    """The disturbance experiments' settings for `piezo-smc params` (`compare.cases.disturbance`)."""
    from piezo_smc.compare.cases import disturbance as d
    return [("disturbance.force_fraction", d.FORCE_FRACTION, "1", "load force as a fraction of the blocked force "
             "k x stroke (the level in N: the report's disturbance section)"),
            ("disturbance.step_rise", d.STEP_RISE, "s", "rise time of a load step (a linear ramp)"),
            ("disturbance.recovery_fraction", d.RECOVERY_FRACTION, "1", "recovery band: within this fraction of "
             "the peak deviation for good")]


SYSTEMS: dict[str, System] = {s.name: s for s in (
    System("liu", "Liu et al. (2005)", "piezo + voice-coil dual-stage positioner",
           closing=liu_audit, parameters=liu_parameters,
           options=(SystemOption("--liu-set", "parameter_set", liu_sets, "parameter set",
                                 "named parameter set (interpretation of the paper) for the liu-* experiments; "
                                 "default 'stated' (see docs/liu.md)"),)),
    System("disturbance", "Disturbance rejection", "a load force on the stage, the observer on and off",
           closing=disturbance_closing, parameters=disturbance_parameters),
)}

#: The systems whose scripted experiments run on the Yannier stage: they get the run's realizations, plant, base
#: spec, design rule and fixed-gains flag besides their own options (`compare.run.comparison`).
ON_THE_STAGE = frozenset({"disturbance"})

#: (system, option) of every system's run options, in declaration order.
SYSTEM_OPTIONS: tuple[tuple[System, SystemOption], ...] = tuple((s, o) for s in SYSTEMS.values() for o in s.options)

SCRIPTED: dict[str, Scripted] = {e.name: e for e in (
    Scripted(f"liu-fig{n}", "liu", partial(liu_figure, n)) for n in (11, 13, 14, 15))}

#: The disturbance experiments (`compare.cases.disturbance.DISTURBANCES`), scripted on the Yannier stage.
DISTURBANCE_EXPERIMENTS: dict[str, Scripted] = {
    name: Scripted(name, "disturbance", partial(disturbance_experiment, name)) for name in DISTURBANCES}

#: Every experiment of both papers, by name: what `piezo-smc run --experiments` selects from.
REGISTRY: dict[str, Experiment | Scripted] = {**EXPERIMENTS, **SCRIPTED, **DISTURBANCE_EXPERIMENTS}
