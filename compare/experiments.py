"""The paper's experiments as named specs (Yannier & Sabanovic, Fig. 6-11).

Each runs on every realization; the paper's printed figure is attached to the
realization the paper measured (Fig. 6-7 DSP, Fig. 8-11 analog).
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from typing import Callable

from piezo_smc.compare.references import Heartbeat, Pulse, Sine, Triangle, run_length, startup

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
    """

    name: str
    figure: str
    description: str
    reference: Callable
    paper_realization: str
    paper_error_pp: float | None
    paper_error_pct: float | None
    duration: float = DURATION
    startup: float = STARTUP

    def paper_figures(self, realization: str) -> tuple[float | None, float | None]:
        """(pp error [m], error [%]) the paper printed for `realization`, else (None, None)."""
        if realization == self.paper_realization:
            return self.paper_error_pp, self.paper_error_pct
        return None, None


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("yannier-fig6", "Fig. 6", "DSP, 4.5 um pp 1 Hz sine", Sine(4.5e-6, 1.0),
               "dsp", 110e-9, 2.5),
    Experiment("yannier-fig7", "Fig. 7", "DSP, 10.8 um pp 1 Hz sine", Sine(10.8e-6, 1.0),
               "dsp", 200e-9, 1.9),
    Experiment("yannier-fig8", "Fig. 8", "analog, 35.69 um pp 1 Hz sine", Sine(35.69e-6, 1.0),
               "analog", 50e-9, 0.14),
    Experiment("yannier-fig9", "Fig. 9", "analog, single sinusoidal pulse 35.60 um pp, period 1 s",
               Pulse(35.60e-6, 1.0, start=0.5), "analog", 54e-9, 0.15),
    Experiment("yannier-fig10", "Fig. 10", "analog, 35.60 um pp 1 Hz triangle", Triangle(35.60e-6, 1.0),
               "analog", 54e-9, 0.15),
    Experiment("yannier-fig11", "Fig. 11", "analog, human heartbeat 21.70 um pp", Heartbeat(21.70e-6, 1.0),
               "analog", 46e-9, 0.21),
)}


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
    """An experiment from a user's `--reference` (timing: `compare.references.run_length`)."""
    return Experiment("custom", "-", f"user reference {reference!r}", reference, "none", None, None,
                      duration=run_length(reference), startup=startup(reference))
