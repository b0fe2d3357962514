"""The board as data: every part's value, tolerance, distribution and matched group.

A `Board` is what `verify` checks and `run` simulates: the values (block -> part -> [ohm] or
[F]) and, per part, a `PartSpec`. `shipped_board` is the design's own BOM: E96 1 % metal film,
E12 5 % C0G/film, the error subtractor's four resistors as **one ratio-matched network**
(`SUBTRACTOR_NETWORK`): the loop drives e = g1 x_d - g2 x_m to zero, so the subtractor's
ratio mismatch is a tracking gain error (1 % resistors: up to 1.4 %, 500 nm on Fig. 8's
35.69 um; docs/analog.md), while the network's absolute tolerance cancels in its ratios; and
the eight resistors of the two integrator loops at 0.1 % (`INTEGRATOR_PARTS`).

Draws (`draw_value`): an unmatched part is ``v (1 + t u)``; a matched group's members are
``v (1 + t u_c)(1 + r/2 u_i)``, one common ``u_c`` per group and one ``u_i`` per member, so any
two members' ratio stays within about +-r (the network's matching figure). ``u`` is uniform
on [-1, 1] or, for a Gaussian at k sigma, normal with sigma 1/k truncated at +-1.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from piezo_smc.circuits.blocks import Block
from piezo_smc.support.config import ParameterError

#: Tolerances of the loose parts (uniform within +-): E96 1 % metal film, E12 5 % C0G/film.
DEFAULT_TOLERANCE = {"R": 0.01, "C": 0.05}
SERIES = {"R": "E96 1 % metal film", "C": "E12 5 % C0G/film"}
#: The error subtractor's network: (blocks' parts, group name, absolute tolerance [1], matching [1], series).
#: Analog Devices LT5400 quad matched resistor network, A grade: 0.01 % matching (B 0.025 %, C 0.05 %),
#: absolute tolerance up to 7.5 % (ADI design note "Matched Resistor Networks for Precision Amplifier
#: Applications"; ADI EngineerZone "LT5400 Resistor Network Matching"). The catalogue's values were not
#: checked for the design's 20 kohm: the subtractor's gains depend on the ratios only.
SUBTRACTOR_NETWORK = ("subtractor", ("R1", "R2", "R3", "R4"), "N1", 0.075, 1e-4,
                      "LT5400A-class matched quad (0.01 % matching, 7.5 % absolute)")
#: The resistors of the two unity-gain positive-feedback loops that make the law's integrators (the PI on
#: phi: smc_summer's u_tilde input and feedback, tau_filter's input and feedback; the observer: dob_filter's
#: u input and feedback, output_summer's u_hat input and feedback). A loop gain 1 + d leaks the integrator;
#: with both leaking the loop is no longer type 2 and a slow reference sees a gain error ~ d_PI d_DOB
#: (1 % parts: up to 0.06 %, 21 nm on Fig. 8; `verify --monte-carlo`). At 0.1 % it is ~100x smaller.
#: Vishay TNPW e3 thin film: tolerance 0.1 %, TCR 25 ppm/K (Vishay datasheet "TNPW e3 High Stability Thin
#: Film Flat Chip Resistor").
INTEGRATOR_PARTS = {"smc_summer": ("R2", "Rf"), "tau_filter": ("R1", "Rf"), "dob_filter": ("R1", "Rf"),
                    "output_summer": ("R2", "Rf")}
INTEGRATOR_SPEC = (0.001, "TNPW e3-class thin film 0.1 %, 25 ppm/K (integrator loop)")
#: A tolerance at or above this is refused [1] (a typo, not a part).
MAX_TOLERANCE = 0.5
#: A value this many times off the designed one (either way) is refused as a typo (a missing prefix).
MAX_FACTOR = 10.0
#: Relative slack of that bound [1]: a value typed exactly 10x off (56 nF for 5.6 nF: 10.000000000000002 in
#: floating point) is at the bound, not beyond it; far below any real part's spread.
FACTOR_SLACK = 1e-9


@dataclass(frozen=True)
class PartSpec:
    """One part's spread: tolerance [1] (the +- bound), distribution 'uniform' or 'gauss' (at
    `sigmas` sigma = tolerance), matched group `match` ('' if none) with ratio tolerance `ratio` [1]."""

    tolerance: float
    series: str
    distribution: str = "uniform"
    sigmas: float = 3.0
    match: str = ""
    ratio: float = 0.0

    def distribution_text(self) -> str:
        return "uniform" if self.distribution == "uniform" else f"gauss {self.sigmas:g} sigma"


@dataclass(frozen=True)
class Board:
    """Values (block -> part -> [ohm] or [F]) and each part's `PartSpec` ((block, part) -> spec);
    `source` says where it came from ('shipped design' or the file)."""

    values: dict[str, dict[str, float]]
    specs: dict[tuple[str, str], PartSpec]
    source: str

    def groups(self) -> dict[str, list[tuple[str, str]]]:
        """Matched group -> its (block, part) members."""
        out: dict[str, list[tuple[str, str]]] = {}
        for key, s in self.specs.items():
            if s.match:
                out.setdefault(s.match, []).append(key)
        return out

    def with_tolerance(self, tolerance: dict[str, float]) -> "Board":
        """Every unmatched part of a kind in `tolerance` ({'R': 0.01}) at that tolerance."""
        specs = {k: s if s.match or k[1][0] not in tolerance else replace(s, tolerance=tolerance[k[1][0]])
                 for k, s in self.specs.items()}
        return replace(self, specs=specs)

    def blocks(self, blocks: list[Block]) -> list[Block]:
        """`blocks` with this board's values as their parts (the sized ones replaced)."""
        return [replace(b, parts=tuple(replace(p, value=self.values[b.name][p.ref]) for p in b.parts))
                for b in blocks]


def shipped_board(blocks: list[Block]) -> Board:
    """The design's BOM: the sized values, loose parts at `DEFAULT_TOLERANCE`, the subtractor as
    `SUBTRACTOR_NETWORK`, the integrator loops' resistors (`INTEGRATOR_PARTS`) at 0.1 %."""
    block, members, group, absolute, ratio, series = SUBTRACTOR_NETWORK
    specs = {}
    for b in blocks:
        for p in b.parts:
            if b.name == block and p.ref in members:
                specs[(b.name, p.ref)] = PartSpec(absolute, series, match=group, ratio=ratio)
            elif p.ref in INTEGRATOR_PARTS.get(b.name, ()):
                specs[(b.name, p.ref)] = PartSpec(*INTEGRATOR_SPEC)
            else:
                specs[(b.name, p.ref)] = PartSpec(DEFAULT_TOLERANCE[p.kind], SERIES[p.kind])
    return Board({b.name: b.values() for b in blocks}, specs, "shipped design")


def unit_draw(rng: np.random.Generator, spec: PartSpec) -> float:
    """One draw u in [-1, 1] of `spec`'s distribution (uniform; Gaussian sigma 1/k truncated at +-1)."""
    if spec.distribution == "uniform":
        return float(rng.uniform(-1, 1))
    while True:
        u = float(rng.normal(0, 1 / spec.sigmas))
        if abs(u) <= 1:
            return u


def draw_values(board: Board, rng: np.random.Generator) -> dict[str, dict[str, float]]:
    """One drawn board (module docstring): block -> part -> value."""
    common = {g: unit_draw(rng, board.specs[members[0]]) for g, members in sorted(board.groups().items())}
    out: dict[str, dict[str, float]] = {}
    for b, parts in board.values.items():
        out[b] = {}
        for ref, v in parts.items():
            s = board.specs[(b, ref)]
            if s.match:
                out[b][ref] = v * (1 + s.tolerance * common[s.match]) * (1 + 0.5 * s.ratio * unit_draw(rng, s))
            else:
                out[b][ref] = v * (1 + s.tolerance * unit_draw(rng, s))
    return out


# ---- reading the values a user types -----------------------------------------------------------

_PREFIX = {"p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "m": 1e-3, "": 1.0, "k": 1e3, "K": 1e3, "M": 1e6,
           "meg": 1e6, "G": 1e9}
_VALUE = re.compile(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*(meg|[pnuµmkKMG]?)\s*(ohms?|Ω|F)?\s*")


def parse_value(text: str, kind: str) -> float:
    """``20 kohm``, ``20k``, ``4.7 nF``, ``4.7e-9`` -> [ohm] or [F] (SI prefixes: m milli, M mega)."""
    m = _VALUE.fullmatch(text)
    if not m:
        raise ValueError(f"{text!r} is not a value (write e.g. 20 kohm, 4.7 nF)")
    unit = m.group(3)
    if unit is not None and (unit == "F") != (kind == "C"):
        raise ValueError(f"{text!r} is a {'capacitance' if unit == 'F' else 'resistance'}; "
                         f"the part is a {'capacitor' if kind == 'C' else 'resistor'}")
    return float(m.group(1)) * _PREFIX[m.group(2)]


def parse_percent(text: str, what: str) -> float:
    """``1 %``, ``0.05%`` or a fraction ``0.01`` -> [1], within 0 .. `MAX_TOLERANCE`."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*(%?)\s*", text)
    value = float(m.group(1)) / (100 if m.group(2) else 1) if m else math.nan
    if not 0 <= value < MAX_TOLERANCE:
        raise ValueError(f"{what} {text!r}: write e.g. 1 % (at least 0, below {100 * MAX_TOLERANCE:g} %)")
    return value


def parse_distribution(text: str) -> tuple[str, float]:
    """``uniform`` or ``gauss 3 sigma`` (k sigma = the tolerance) -> (distribution, k)."""
    t = text.strip().lower()
    if t in ("", "uniform"):
        return "uniform", 3.0
    m = re.fullmatch(r"gauss(?:ian)?\s*(?:at\s*)?([0-9]*\.?[0-9]+)\s*sigma", t)
    if not m or not float(m.group(1)) > 0:
        raise ValueError(f"distribution {text!r}: write uniform or gauss 3 sigma")
    return "gauss", float(m.group(1))


def check_value(value: float, designed: float, kind: str) -> None:
    """Refuse a non-positive value or one `MAX_FACTOR` off the design (ValueError)."""
    unit = "ohm" if kind == "R" else "F"
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"value must be > 0, got {value:g} {unit}")
    ratio = value / designed
    if not 1 / (MAX_FACTOR * (1 + FACTOR_SLACK)) <= ratio <= MAX_FACTOR * (1 + FACTOR_SLACK):
        raise ValueError(f"{value:g} {unit} is {ratio:.3g}x the designed {designed:g} {unit} "
                         f"(more than {MAX_FACTOR:g}x off: a missing or wrong prefix?)")


def parse_tolerance(text: str) -> dict[str, float]:
    """``R=1%,C=5%`` (or fractions ``R=0.01``) -> {'R': 0.01, 'C': 0.05}: the kinds named only
    (`Board.with_tolerance` puts every unmatched part of a kind at its figure)."""
    tol = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        m = re.fullmatch(r"([RCrc])\s*=\s*([0-9.eE+-]+)\s*(%?)", item)
        value = float(m.group(2)) / (100 if m.group(3) else 1) if m else math.nan
        if not m or not 0 <= value < MAX_TOLERANCE:
            raise ParameterError(f"tolerance {item!r}: write R=1%,C=5% (each between 0 and 50 %)")
        tol[m.group(1).upper()] = value
    return tol
