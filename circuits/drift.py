"""The static error over temperature: each part's temperature coefficient times the closed loop's
sensitivity to it (ngspice ``.op``), summed worst case over a stated range.

The loop holds x_d at DC (`reference`, given by the caller, e.g. Fig. 8's amplitude); the static
error is x_d - x of the loop-gain deck's circuit closed at rest (`circuits.loop_gain`), and its
sensitivity to each resistor is ngspice's ``.sens`` (one run). Over a range the worst
case is sum |S_i| |TCR_i| dT with dT the range's largest distance from `REFERENCE_C`. A matched
network's members share its absolute TCR (the group moves together: |sum S_i| TCR) and differ by its
tracking TCR (each member +-tracking/2). The op-amps add their input offset drift through the loop's
offset sensitivity (`circuits.loop_gain.offset_sensitivity`). Capacitors have no DC path here: their
TCR moves the loop's corners (dynamics), not the static error.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import designators
from piezo_smc.circuits.loop_gain import loop_netlist, offset_sensitivity
from piezo_smc.circuits.ngspice import run_batch
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.circuits.parts import Board
from piezo_smc.laws.smc_dob import SmcDobGains
from piezo_smc.plants.pea import PlantParams

#: Temperature coefficients [1/K] by the BOM's series (`circuits.parts`): (absolute, tracking within a
#: matched network, source). One place for every figure.
TCR = {
    "E96 1 % metal film": (50e-6, None, "Vishay MRS25 metal film: TC +-50 ppm/K"),
    "TNPW e3-class thin film 0.1 %, 25 ppm/K (integrator loop)":
        (25e-6, None, "Vishay TNPW e3 thin film: TCR +-25 ppm/K"),
    "LT5400A-class matched quad (0.01 % matching, 7.5 % absolute)":
        (25e-6, 0.2e-6, "ADI LT5400: matching drift +-0.2 ppm/K; the absolute 25 ppm/K is assumed (a thin-film "
               "figure, not checked): it cancels in the network's ratios"),
    "E12 5 % C0G/film": (30e-6, None, "EIA class 1 C0G (NP0): 0 +-30 ppm/K (no DC path: not in the static error)"),
}
#: Input offset drift of the op-amps [V/K] (typical) and its source.
OFFSET_DRIFT = {"tl07x": (18e-6, "TI SLOS080: alpha_VIO typ 18 uV/degC")}
#: Temperature the board's values hold at [degC] and the default range [degC].
REFERENCE_C = 25.0
RANGE_C = (0.0, 50.0)


@dataclass(frozen=True)
class DriftRow:
    """One part: designator, block, part, series, TCR [1/K], sensitivity d(x_d - x)/d(ln value) [m],
    its worst-case share over the range [m]."""

    designator: str
    block: str
    part: str
    series: str
    tcr: float
    sensitivity: float
    worst: float


@dataclass(frozen=True)
class Drift:
    """The static error's worst case over `range_c` [degC] at x_d = `reference` [m]: from the resistors
    (`rows`), the op-amps' offset drift, and their sum [m]."""

    reference: float
    range_c: tuple[float, float]
    rows: tuple[DriftRow, ...]
    offsets: float
    offset_source: str

    @property
    def span(self) -> float:
        """[K] the range's largest distance from `REFERENCE_C`."""
        return max(abs(t - REFERENCE_C) for t in self.range_c)

    @property
    def parts(self) -> float:
        return sum(r.worst for r in self.rows)

    @property
    def total(self) -> float:
        return self.parts + self.offsets


def sensitivities(plant: PlantParams, gains: SmcDobGains, values: dict, reference: float,
                  opamp: str = BOARD_OPAMP) -> dict[tuple[str, str], float]:
    """(block, part) -> d(x_d - x)/d(ln R) [m] of every resistor: ngspice ``.sens v(xum)`` (its ``_scale``
    entries, d x / d(scale) with R = scale R) of the closed loop at rest holding x_d = `reference` [m]."""
    deck = loop_netlist(plant, gains, opamp, values=values).rsplit("\n", 1)[0]
    source = "Vxd xd 0 dc 0"
    if source not in deck:
        raise ValueError(f"the loop-gain deck has no line {source!r}: circuits/loop_gain.py changed")
    deck = deck.replace(source, f"Vxd xd 0 dc {plant.sensor.sensitivity * reference:.12g}")
    by_designator = {d.lower(): key for key, d in designators(controller_blocks(plant, gains)).items()}
    with tempfile.TemporaryDirectory(prefix="piezo-smc-sens-") as tmp:
        path = Path(tmp) / "static_error.cir"
        path.write_text(deck + "\n.control\nsens v(xum)\nprint all\nquit\n.endc\n.end\n")
        out = run_batch(path)
    um = 1e-6
    found = {by_designator[m[2]]: -float(m[3]) * um
             for m in re.finditer(r"^r\.xctl\.x(\w+)\.(r\d+)_scale = (\S+)$", out, re.M) if m[2] in by_designator}
    missing = [d for d, key in by_designator.items() if d.startswith("r") and key not in found]
    if missing:
        raise ngspice.NgspiceError(f"static_error.cir: ngspice .sens gave no sensitivity of {', '.join(missing[:4])}")
    return found


def drift(plant: PlantParams, gains: SmcDobGains, board: Board, reference: float,
          range_c: tuple[float, float] = RANGE_C, opamp: str = BOARD_OPAMP) -> Drift:
    """`Drift` of `board` (module docstring); the op-amps' offset drift only for a model in `OFFSET_DRIFT`."""
    blocks = controller_blocks(plant, gains)
    refs = designators(blocks)
    span = max(abs(t - REFERENCE_C) for t in range_c)
    sens = sensitivities(plant, gains, board.values, reference, opamp)
    rows = []
    for group, members in board.groups().items():
        series = board.specs[members[0]].series
        absolute, tracking, _ = TCR[series]
        common = abs(sum(sens[m] for m in members if m in sens)) * absolute * span
        for m in members:
            share = common / len(members) + abs(sens[m]) * tracking / 2 * span
            rows.append(DriftRow(refs[m], m[0], m[1], series, tracking, sens[m], share))
    for key, s in sens.items():
        spec = board.specs[key]
        if spec.match:
            continue
        tcr = TCR[spec.series][0]
        rows.append(DriftRow(refs[key], key[0], key[1], spec.series, tcr, s, abs(s) * tcr * span))
    offsets, source = 0.0, f"the {opamp} model states no offset drift (circuits/drift.py OFFSET_DRIFT)"
    if opamp in OFFSET_DRIFT:
        alpha, source = OFFSET_DRIFT[opamp]
        offsets = sum(abs(s) for s in offset_sensitivity(plant, gains, opamp, board.values).values()) * alpha * span
    rows.sort(key=lambda r: -r.worst)
    return Drift(reference, range_c, tuple(rows), offsets, source)
