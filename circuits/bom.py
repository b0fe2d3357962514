"""The bill of materials of the sized controller: reference designators, values, series,
tolerances, per block; op-amps packed into packages (13 op-amps = four quads for the TL07x).

Designators are numbered in block order (`circuits.blocks.controller_blocks`): R1.., C1..;
op-amp k sits in package U(k // per + 1), section A-D. The tolerances are the Monte Carlo's
(`circuits.montecarlo.DEFAULT_TOLERANCE`): the parts the draws assume are the parts to buy.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from piezo_smc.circuits.blocks import Block
from piezo_smc.circuits.montecarlo import DEFAULT_TOLERANCE

#: Series and dielectric of each kind of part (`circuits.sizing`).
SERIES = {"R": "E96 (metal film)", "C": "E12 (C0G/film)"}
#: op-amp model -> (orderable package, op-amps per package). OP27 is a single; a vendor model is
#: counted as singles under its subcircuit's name.
PACKAGES = {"tl07x": ("TL074 quad (TL07x)", 4), "ideal": ("TL074 quad (for the ideal model)", 4),
            "op27": ("OP27 single", 1)}
HEADERS = ("designator", "value", "series", "tolerance", "block", "count")


@dataclass(frozen=True)
class BomLine:
    designator: str
    value: str
    series: str
    tolerance: str
    block: str
    count: int

    def row(self) -> tuple:
        return (self.designator, self.value, self.series, self.tolerance, self.block, self.count)


def eng(value: float, unit: str) -> str:
    """A value with an SI prefix, e.g. 20.5 kohm, 4.7 nF."""
    for exp, pre in ((1e6, "M"), (1e3, "k"), (1, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"), (1e-12, "p")):
        if abs(value) >= exp * 0.9999:
            return f"{value / exp:.4g} {pre}{unit}"
    return f"{value:.4g} {unit}"


def designators(blocks: list[Block]) -> dict[tuple[str, str], str]:
    """(block, part ref) -> reference designator (R1.., C1..; op-amps under ref 'X1' -> U1A..)."""
    counters = {"R": 0, "C": 0}
    out = {}
    for b in blocks:
        for p in b.parts:
            counters[p.kind] += 1
            out[(b.name, p.ref)] = f"{p.kind}{counters[p.kind]}"
    return out


def opamp_designators(blocks: list[Block], per_package: int) -> dict[str, str]:
    """block -> op-amp designator, e.g. U1A (sections A-D of a quad; U1, U2.. for singles)."""
    out = {}
    for k, b in enumerate(blocks):
        pkg, section = divmod(k, per_package)
        out[b.name] = f"U{pkg + 1}" + ("ABCD"[section] if per_package > 1 else "")
    return out


def bom_lines(blocks: list[Block], opamp: str = "tl07x",
              tolerance: dict[str, float] = DEFAULT_TOLERANCE) -> list[BomLine]:
    """One line per value per block (designators joined), then one line per op-amp package."""
    refs = designators(blocks)
    lines = []
    for b in blocks:
        groups: dict[tuple[str, float], list[str]] = {}
        for p in b.parts:
            groups.setdefault((p.kind, p.value), []).append(refs[(b.name, p.ref)])
        for (kind, value), names in groups.items():
            lines.append(BomLine(", ".join(names), eng(value, "ohm" if kind == "R" else "F"), SERIES[kind],
                                 f"{100 * tolerance[kind]:g} %", b.name, len(names)))
    if opamp in PACKAGES:
        package, per = PACKAGES[opamp]
    else:
        from piezo_smc.circuits.vendor import vendor_opamp
        package, per = f"{vendor_opamp(opamp).subckt_model} (vendor model, single)", 1
    units = opamp_designators(blocks, per)
    n_pkg = -(-len(blocks) // per)
    for k in range(n_pkg):
        members = [b.name for b in blocks if units[b.name].rstrip("ABCD") == f"U{k + 1}"]
        lines.append(BomLine(", ".join(units[m] for m in members), package, "op-amp", "-",
                             ", ".join(members), 1))
    return lines


def write_bom_csv(path: Path, lines: list[BomLine]) -> Path:
    """Write `lines` as CSV with `HEADERS`; return `path`."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADERS)
        w.writerows(line.row() for line in lines)
    return path
