"""Component sizing: from the law's numbers to standard E-series R and C values.

Resistors come from E96 (1 %) between `R_MIN` and `R_MAX`, capacitors from E12
between `C_MIN` and `C_MAX` (film/C0G ranges an analog designer would use).
Every part is a `Part`; a bad value (zero, negative, NaN) raises
`support.config.ParameterError` naming the part.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from piezo_smc.support.config import ParameterError

E12 = (1.0, 1.2, 1.5, 1.8, 2.2, 2.7, 3.3, 3.9, 4.7, 5.6, 6.8, 8.2)
E96 = (1.00, 1.02, 1.05, 1.07, 1.10, 1.13, 1.15, 1.18, 1.21, 1.24, 1.27, 1.30, 1.33, 1.37, 1.40, 1.43,
       1.47, 1.50, 1.54, 1.58, 1.62, 1.65, 1.69, 1.74, 1.78, 1.82, 1.87, 1.91, 1.96, 2.00, 2.05, 2.10,
       2.15, 2.21, 2.26, 2.32, 2.37, 2.43, 2.49, 2.55, 2.61, 2.67, 2.74, 2.80, 2.87, 2.94, 3.01, 3.09,
       3.16, 3.24, 3.32, 3.40, 3.48, 3.57, 3.65, 3.74, 3.83, 3.92, 4.02, 4.12, 4.22, 4.32, 4.42, 4.53,
       4.64, 4.75, 4.87, 4.99, 5.11, 5.23, 5.36, 5.49, 5.62, 5.76, 5.90, 6.04, 6.19, 6.34, 6.49, 6.65,
       6.81, 6.98, 7.15, 7.32, 7.50, 7.68, 7.87, 8.06, 8.25, 8.45, 8.66, 8.87, 9.09, 9.31, 9.53, 9.76)

R_MIN, R_MAX = 1.0e3, 1.0e6          # [ohm] op-amp friendly: above output-load limits, below bias-current trouble
C_MIN, C_MAX = 10e-12, 1.0e-6        # [F] C0G (>= 10 pF) to film


@dataclass(frozen=True)
class Part:
    """One component: reference (e.g. 'Rf'), kind 'R' or 'C', value [ohm] or [F]."""

    ref: str
    kind: str
    value: float

    def spice(self) -> str:
        return f"{self.value:.6g}"


def check_part(block: str, part: Part) -> Part:
    """Raise `ParameterError` unless `part` has a finite positive value."""
    v = part.value
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ParameterError(f"{block}.{part.ref}: {part.kind} value must be finite and > 0, got {v!r}")
    return part


def series_values(series: tuple[float, ...], lo: float, hi: float) -> list[float]:
    """All values of an E-series decade table between `lo` and `hi` (inclusive)."""
    out = []
    for dec in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        for m in series:
            v = float(f"{m * 10 ** dec:.4g}")
            if lo * (1 - 1e-9) <= v <= hi * (1 + 1e-9):
                out.append(v)
    return sorted(set(out))


RESISTORS = series_values(E96, R_MIN, R_MAX)
CAPACITORS = series_values(E12, C_MIN, C_MAX)


def nearest(values: list[float], target: float) -> float:
    """The value of `values` (ascending) closest to `target` on a log scale; of two equally close, the
    smaller. One of the two values around `target` (bisection), not a scan of the ~600: sizing the
    controller asks ~750 times (35 ms instead of 108 ms here)."""
    if not (target > 0 and math.isfinite(target)):
        raise ParameterError(f"sizing: target value must be finite and > 0, got {target!r}")
    i = bisect.bisect_left(values, target)
    around = values[max(0, i - 1):i + 1]
    return min(around, key=lambda v: abs(math.log(v / target)))


def pick_rc(tau: float, r_range: tuple[float, float] = (R_MIN, R_MAX)) -> tuple[float, float]:
    """(R, C) from E96 x E12 whose product is closest to `tau` [s]."""
    best = None
    for c in CAPACITORS:
        r = tau / c
        if not (r_range[0] <= r <= r_range[1]):
            continue
        rr = nearest([v for v in RESISTORS if r_range[0] <= v <= r_range[1]], r)
        err = abs(rr * c / tau - 1)
        # prefer smaller error, then mid-range resistors (10k-100k)
        key = (round(err, 5), abs(math.log10(rr) - 4.5))
        if best is None or key < best[0]:
            best = (key, rr, c)
    if best is None:
        raise ParameterError(f"sizing: no E96 R x E12 C in range realizes tau = {tau!r} s")
    return best[1], best[2]


def pick_ratio(gains: list[float], r_f_choices: list[float] | None = None) -> tuple[float, list[float]]:
    """Feedback R and input Rs (E96) of an inverting summer with |weights| `gains`.

    Searches the feedback resistor over 10k..100k and rounds each input
    resistor; returns the choice with the smallest worst relative weight error.
    """
    for g in gains:
        if not (g > 0 and math.isfinite(g)):
            raise ParameterError(f"sizing: summer weight must be finite and > 0, got {g!r}")
    best = None
    for rf in r_f_choices or [v for v in RESISTORS if 10e3 <= v <= 100e3]:
        rins = []
        for g in gains:
            r = rf / g
            if not (R_MIN <= r <= R_MAX):
                break
            rins.append(nearest(RESISTORS, r))
        else:
            err = max(abs(rf / ri / g - 1) for ri, g in zip(rins, gains))
            if best is None or err < best[0] - 1e-12:
                best = (err, rf, rins)
    if best is None:
        raise ParameterError(f"sizing: weights {gains} need resistors outside {R_MIN:g}..{R_MAX:g} ohm")
    return best[1], best[2]
