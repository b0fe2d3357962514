"""What `piezo-smc verify` accepts a drawn board on, and the results it hands the report.

The experiments a draw is judged on and how (`MC_EXPERIMENTS`, `MC_MAX_STEP`), its tracking spec
(`ERROR_SPEC`), the yield target (`YIELD_TARGET`) and the exact lower bound held to it
(`yield_lower_bound`); `compare.run.verification` computes the
`MonteCarlo` and the `StaticError`, `compare.report.verification` writes them as text and figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from piezo_smc.circuits.montecarlo import Draw

#: The experiments every draw is tracked on (noise-free ngspice transients).
MC_EXPERIMENTS = ("yannier-fig8", "yannier-fig10")
#: Transient max step of the Monte Carlo [s]: noise-free, 100 us gives the 20 us errors (docs/analog.md).
MC_MAX_STEP = 100e-6
#: Tracking spec of a draw [m]: its noise-free pp true error may exceed the nominal circuit's by at most a
#: fifth of the paper's 50 nm analog error (Fig. 8), small beside the sensor's noise floor.
ERROR_SPEC = 10e-9
#: Share of draws that must meet the spec for `verify` to pass: the yield's exact one-sided lower confidence
#: bound (Clopper-Pearson, `yield_lower_bound`) at `YIELD_CONFIDENCE` must reach it.
YIELD_TARGET = 0.95
YIELD_CONFIDENCE = 0.95
#: The two hysteresis brackets of the margins, as row-key suffixes (a = 0, a = Bouc-Wen A).
BRACKET_KEYS = ("a0", "aA")
#: A worst draw's parts are named by their tracking gain error when its |1 - T| at 1 Hz is at least this [1]
#: (1e-4: 3.6 nm on Fig. 8's 35.69 um, a third of the spec); below it the excess is dynamic.
GAIN_NAMED = 1e-4
#: Rows before the random draws: the nominal board, the M_s corner and the two tracking corners.
FIXED_ROWS = 4
#: The rows of the two tracking corners (their causes are named in the summary).
TRACKING_CORNERS = (2, 3)


def yield_lower_bound(passed: int, n: int, confidence: float = YIELD_CONFIDENCE) -> float:
    """[1] The exact (Clopper-Pearson) one-sided lower confidence bound of a yield with `passed` of `n` draws:
    the beta(passed, n - passed + 1) quantile at 1 - `confidence` (0 when none passed)."""
    from scipy.stats import beta
    return 0.0 if passed == 0 else float(beta.ppf(1.0 - confidence, passed, n - passed + 1))


def draws_needed(target: float = YIELD_TARGET, confidence: float = YIELD_CONFIDENCE) -> int:
    """The fewest draws whose bound can reach `target` (all passing: target^n <= 1 - confidence)."""
    return math.ceil(math.log(1.0 - confidence) / math.log(target))


@dataclass(frozen=True)
class Culprit:
    """One part's share of a draw's 1 Hz tracking gain error."""

    designator: str
    block: str
    part: str
    deviation: float               # drawn / nominal - 1 [1]
    move: float                    # its move of |1 - T| at 1 Hz [1]


@dataclass(frozen=True)
class Cause:
    """Why a draw tracks worse: its realized loop's |1 - T| at 1 Hz (a = 0) [1] and the parts behind it."""

    gain_error: float
    culprits: tuple[Culprit, ...]


@dataclass(frozen=True)
class MonteCarlo:
    """The judged draws: `rows` (one dict per draw: label, stable, margins, pp errors [m], ok) in the order
    of `draws` (nominal, corners, then the seeded draws), the sized `blocks` (`circuits.blocks.Block`), and
    the `causes` of the tracking corners and of the worst draw (by row index)."""

    rows: list[dict]
    draws: list[Draw]
    wall_s: float
    blocks: list
    causes: dict[int, Cause]

    @property
    def sample(self) -> list[dict]:
        return self.rows[FIXED_ROWS:]

    @property
    def yield_(self) -> float:
        return sum(r["ok"] for r in self.sample) / max(1, len(self.sample))

    @property
    def yield_bound(self) -> float:
        """The yield's one-sided lower bound at `YIELD_CONFIDENCE` (`yield_lower_bound`)."""
        return yield_lower_bound(sum(r["ok"] for r in self.sample), len(self.sample))

    def worst(self) -> int:
        """Index (into `rows`) of the worst random draw: unstable first, then the largest pp error."""
        def badness(k):
            r = self.rows[k]
            return (not r["stable"], max(r[f"pp_{n}"] for n in MC_EXPERIMENTS if f"pp_{n}" in r))
        return max(range(FIXED_ROWS, len(self.rows)), key=badness)


@dataclass(frozen=True)
class StaticError:
    """The stage's static position error at rest from the op-amps' stated input offsets and bias currents.

    offset_sigma, offset_max [V], bias_max [A]: the model's spreads; rss, worst [m]: 1 sigma (root sum of
    squares) and every op-amp at its max with the worst sign; top: (unit, block, sensitivity [m/V]) of the
    three largest contributors."""

    opamp: str
    offset_sigma: float
    offset_max: float
    bias_max: float
    rss: float
    worst: float
    top: tuple[tuple[str, str, float], ...]
