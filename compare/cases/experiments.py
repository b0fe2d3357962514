"""The experiments of both papers: their two kinds, how each runs, and the Yannier experiments by name.

Two kinds, one protocol: each experiment has a ``name`` and a ``system`` (the paper's
device it belongs to) and the runner (`compare.run.comparison.run_plan`) dispatches on the kind:

* `Experiment` -- a reference run on the Yannier & Sabanovic piezo stage (Fig. 6-11): one
  simulation per realization and noise seed, which the runner ensembles, budgets and reports;
  the paper's printed figure is attached to the realization the paper measured (Fig. 6-7 DSP,
  Fig. 8-11 analog);
* `Scripted` -- an experiment that runs itself in one job (Liu et al. 2005): it simulates,
  writes its figures and returns an `Outcome` (rows, figures, its report section).

A `System` with scripted experiments names its report section, the section closing it
(Liu: the audit), its parameters for `piezo-smc params` and its own run options
(`SystemOption`, e.g. ``--liu-set``).  This module holds the Yannier experiments (`EXPERIMENTS`)
and the types; the registry of both papers, `compare.run.registry.REGISTRY`, is assembled by
direct imports in the room that sees both systems (this room never imports `compare.liu`).
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ClassVar

from piezo_smc.compare.cases.references import Heartbeat, Pulse, Sine, Triangle, describe, run_length, startup

#: Evaluation starts at 0.5 s, after the first reversal of each 1 Hz reference: from there
#: the hysteresis is on its major loop (noise-free, the [0.5, 1.5] s window gives the pp of
#: [1, 2] s within 0.1 nm on the sine and triangle, 1 nm true error on the heartbeat,
#: docs/design.md), and the heartbeat's baseline ramp has ended (0.2 s). The pulse (Fig. 9)
#: starts at rest at 0.5 s, so its window is the pulse itself.
STARTUP = 0.5
#: Run length [s]: the start-up plus one evaluated period; every window is 1 s long.
DURATION = 1.5


@dataclass(frozen=True)
class Experiment:
    """One named experiment: reference, timing and what the paper printed.

    paper_error_pp : float | None  [m], the paper's pp error (None: not measured)
    paper_error_pct : float | None  [%], as printed
    paper_realization : str  which realization the paper's figure belongs to
    reltol : float | None  ngspice reltol (= chgtol) of its analog transients, set by the rule of
        scripts/bench_reltol.py (None: the circuit's default, `circuits.closed_loop.TRAN_OPTIONS`)
    """

    #: Every reference run is on the Yannier & Sabanovic stage (its realizations: ideal, analog, dsp).
    system: ClassVar[str] = "yannier"
    name: str
    figure: str
    description: str
    reference: Callable
    paper_realization: str
    paper_error_pp: float | None
    paper_error_pct: float | None
    duration: float = DURATION
    startup: float = STARTUP
    reltol: float | None = None

    def paper_figures(self, realization: str) -> tuple[float | None, float | None]:
        """(pp error [m], error [%]) the paper printed for `realization`, else (None, None)."""
        if realization == self.paper_realization:
            return self.paper_error_pp, self.paper_error_pct
        return None, None


#: ngspice reltol of Fig. 6, 7, 9 and 10 by the rule of scripts/bench_reltol.py (2026-12-17, each experiment's
#: seed-1 run against reltol 1e-5 at 1 us: both pp within 0.38 nm, max |x - x_conv| <= 1.26 nm on the window;
#: 0.70x the points of 5e-4). Fig. 8 (true pp 1.04 nm off at 1e-3) and the heartbeat (5.86 nm; at 5e-4 max
#: |dx| 2.06 nm, the fallback) keep the default 5e-4.
RELTOL_BY_RULE = 1e-3

#: The reference runs (Yannier & Sabanovic, Fig. 6-11).
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("yannier-fig6", "Fig. 6", "DSP, 4.5 um pp 1 Hz sine", Sine(4.5e-6, 1.0),
               "dsp", 110e-9, 2.5, reltol=RELTOL_BY_RULE),
    Experiment("yannier-fig7", "Fig. 7", "DSP, 10.8 um pp 1 Hz sine", Sine(10.8e-6, 1.0),
               "dsp", 200e-9, 1.9, reltol=RELTOL_BY_RULE),
    Experiment("yannier-fig8", "Fig. 8", "analog, 35.69 um pp 1 Hz sine", Sine(35.69e-6, 1.0),
               "analog", 50e-9, 0.14),
    Experiment("yannier-fig9", "Fig. 9", "analog, single sinusoidal pulse 35.60 um pp, period 1 s",
               Pulse(35.60e-6, 1.0, start=0.5), "analog", 54e-9, 0.15, reltol=RELTOL_BY_RULE),
    Experiment("yannier-fig10", "Fig. 10", "analog, 35.60 um pp 1 Hz triangle", Triangle(35.60e-6, 1.0),
               "analog", 54e-9, 0.15, reltol=RELTOL_BY_RULE),
    Experiment("yannier-fig11", "Fig. 11", "analog, human heartbeat 21.70 um pp", Heartbeat(21.70e-6, 1.0),
               "analog", 46e-9, 0.21),
)}


#: The one experiment whose paper figure is fitted (the sensor noise, `compare.run.calibration`), and on
#: which realization; the other experiments are predictions.
CALIBRATION_EXPERIMENT = "yannier-fig8"
CALIBRATION_REALIZATION = "analog"


@dataclass(frozen=True)
class Outcome:
    """What a scripted experiment returns to the runner.

    experiment : str  e.g. ``'liu-fig15'``
    rows : list of dict  summary.json rows (SI values, ``experiment`` and ``realization`` keys; the system's own
        records, whose fields differ per experiment: the reference runs' rows are `compare.cases.rows.RunRow`)
    figures : list of Path  PNG files written
    markdown : str  its report section (with its own h3)
    """

    experiment: str
    rows: list[dict]
    figures: list[Path]
    markdown: str

    @property
    def seeds(self) -> list[int]:
        """The noise seeds of its rows' ensembles (a row's ``ensemble["seeds"]``), for the run's provenance."""
        return [s for r in self.rows for s in (r.get("ensemble") or {}).get("seeds", []) if s is not None]


@dataclass(frozen=True)
class Scripted:
    """An experiment that runs itself: ``target(out_dir, **options) -> Outcome``, once per run
    (no realizations, no seeds); ``options`` are its system's (`SystemOption`).

    name : str;  system : str  the `System.name` it belongs to;  target : a module-level function (or a
    `functools.partial` of one: picklable, since a run sends it to a worker process)
    """

    name: str
    system: str
    target: Callable[..., Outcome]

    def run(self, out_dir: Path, options: dict[str, Any]) -> Outcome:
        """Run into `out_dir` (created) with the system's options."""
        out_dir.mkdir(parents=True, exist_ok=True)
        return self.target(out_dir, **options)


@dataclass(frozen=True)
class SystemOption:
    """A `run` option of one system, passed to each of its scripted experiments and its closing section.

    flag : str  e.g. ``'--liu-set'``;  keyword : str  the keyword it is passed as;
    choices : ``fn() -> names`` of the allowed values (called when a value is checked: the system's code is
        imported then, not when the help lists the option);  noun : str  what a value is;
    help : str  the flag's help text
    """

    flag: str
    keyword: str
    choices: Callable[[], tuple[str, ...]]
    noun: str
    help: str

    @property
    def dest(self) -> str:
        """The argparse attribute of `flag`."""
        return self.flag.lstrip("-").replace("-", "_")


@dataclass(frozen=True)
class System:
    """A paper's system with scripted experiments.

    name : str  its key (each `Scripted.system`);  title : str  e.g. ``'Liu et al. (2005)'``;
    subject : str  what it is (the report's h2: ``title: subject``);
    closing : ``fn(**options, rows=[...]) -> markdown`` after its experiments (rows: their summary rows);
    parameters : ``fn() -> [(name, value, unit, source)]`` for `piezo-smc params`;
    options : its `SystemOption`s
    """

    name: str
    title: str
    subject: str
    closing: Callable[..., str]
    parameters: Callable[[], list[tuple]]
    options: tuple[SystemOption, ...] = ()


class UnknownExperiment(ValueError):
    """No experiment matches a name or glob."""


def select(patterns: list[str] | None, known: list[str]) -> list[str]:
    """Names in `known` matching any of `patterns` (names or globs, any case), in `known` order."""
    if not patterns:
        return list(known)
    chosen = []
    for pattern in patterns:
        hits = [k for k in known if fnmatch.fnmatchcase(k.lower(), pattern.strip().lower())]
        if not hits:
            raise UnknownExperiment(
                f"unknown experiment {pattern!r}; known: {', '.join(known)} (globs like 'yannier-*' work)")
        chosen += [h for h in hits if h not in chosen]
    return [k for k in known if k in chosen]


def custom(reference) -> Experiment:
    """An experiment from a user's `--reference` (timing: `compare.cases.references.run_length`)."""
    return Experiment("custom", "-", describe(reference), reference, "none", None, None,
                      duration=run_length(reference), startup=startup(reference))
