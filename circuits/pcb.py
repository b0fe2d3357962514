"""The board as a PCB tool takes it: a KiCad netlist (SKiDL) of the controller with real pin numbers.

One source: the parts and nets are read from the data the SPICE decks are built from - each block's
subcircuit lines (`circuits.blocks.Block.lines`: ``R5 in a``, ``X1 0 n out``), `circuits.blocks.WIRING`
for the nets between blocks, `circuits.bom`'s designators (R1.., C1.., op-amp k in U(k // 4 + 1)
section A-D, the decoupling C11..C20, the unused sections) and a `circuits.parts.Board`'s values and
series. What the decks do not hold is added here and only here:

- the TL074's pins (`TL074_SECTIONS`, `TL074_SUPPLY`: TI SLOS080, D (SOIC-14) and N (PDIP-14)
  packages: 1OUT 1, 1IN- 2, 1IN+ 3, VCC+ 4, 2IN+ 5, 2IN- 6, 2OUT 7, 3OUT 8, 3IN- 9, 3IN+ 10,
  VCC- 11, 4IN+ 12, 4IN- 13, 4OUT 14);
- the supply: +15 V on every VCC+, -15 V on every VCC-, per package one 100 nF ceramic from each of
  its supply pins to GND (C11 at U1's pin 4, C12 at U1's pin 11, ...; the field ``at`` names the pin
  it sits at), one 10 uF per rail at the supply entry;
- the unused sections tied off (IN+ to GND, OUT to IN-: a follower; TI SBOA204);
- connectors (`CONNECTORS`: x_d in, x_m in from the strain-gauge amplifier, u out to the HV
  amplifier, the supply) and a test point on every block's output and on GND;
- footprints (`FOOTPRINTS`, KiCad's standard libraries).

The subtractor's four resistors are one matched network on the BOM (R1-R4, group N1); here they are
four 0805 footprints carrying the field ``match`` = N1: the network's own package and pinout are left
to the builder's part choice.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from piezo_smc.circuits.blocks import WIRING, Block
from piezo_smc.circuits.bom import decoupling, designators, eng, opamp_designators, unused_sections
from piezo_smc.circuits.parts import Board

#: TL074 section -> (IN+, IN-, OUT) pin numbers (TI SLOS080, D/N packages).
TL074_SECTIONS = {"A": (3, 2, 1), "B": (5, 6, 7), "C": (10, 9, 8), "D": (12, 13, 14)}
#: TL074 supply pins.
TL074_SUPPLY = {"VCC+": 4, "VCC-": 11}
#: Per quad.
SECTIONS_PER_PACKAGE = 4
#: Net names of the supply and ground.
GND, VPOS, VNEG = "GND", "+15V", "-15V"
#: KiCad footprints (standard libraries) by kind.
FOOTPRINTS = {
    "R": "Resistor_SMD:R_0805_2012Metric",
    "C": "Capacitor_SMD:C_0805_2012Metric",
    "bulk": "Capacitor_SMD:C_1206_3216Metric",
    "TL074": "Package_SO:SOIC-14_3.9x8.7mm_P1.27mm",
    "header2": "Connector_PinHeader_2.54mm:PinHeader_1x02_P2.54mm_Vertical",
    "header3": "Connector_PinHeader_2.54mm:PinHeader_1x03_P2.54mm_Vertical",
    "TP": "TestPoint:TestPoint_Pad_D1.0mm",
}
#: Connectors: designator -> (what, nets on pins 1, 2, ...).
CONNECTORS = {
    "J1": ("x_d in: reference, sensor volts", ("xd", GND)),
    "J2": ("x_m in: measured position from the strain-gauge amplifier", ("xm", GND)),
    "J3": ("u out: to the HV amplifier", ("u", GND)),
    "J4": ("supply +-15 V", (VPOS, GND, VNEG)),
}


@dataclass(frozen=True)
class Component:
    """One part of the board: designator, value, footprint, {pin number: net}, extra fields."""

    ref: str
    value: str
    footprint: str
    pins: dict[int, str]
    fields: dict[str, str]


def block_net(block: Block, node: str) -> str:
    """The board's net of `node` inside `block`: its port's net (`WIRING`), GND for "0", else
    ``block.node`` (e.g. ``diff_e1.a``)."""
    conn, out = WIRING[block.name]
    if node == "0":
        return GND
    if node == block.output:
        return out
    if node in block.inputs:
        return conn[node]
    return f"{block.name}.{node}"


def components(blocks: list[Block], board: Board) -> list[Component]:
    """Every part of the board with its pins' nets (module docstring)."""
    refs = designators(blocks)
    units = opamp_designators(blocks, SECTIONS_PER_PACKAGE)
    packages: dict[str, dict[int, str]] = {}
    out = []
    for b in blocks:
        for line in b.lines:
            ref, *nodes = line.split()
            if ref == "X1":                              # X1 plus minus out OPAMP
                unit = units[b.name]
                pins = packages.setdefault(unit[:-1], {})
                for pin, node in zip(TL074_SECTIONS[unit[-1]], nodes[:3]):
                    pins[pin] = block_net(b, node)
                continue
            spec = board.specs[(b.name, ref)]
            value = eng(board.values[b.name][ref], "ohm" if ref[0] == "R" else "F")
            fields = {"series": spec.series, "tolerance": f"{100 * spec.tolerance:g} %", "block": b.name, "part": ref}
            if spec.match:
                fields.update(match=spec.match, match_tolerance=f"{100 * spec.ratio:g} %")
            out.append(Component(refs[(b.name, ref)], value, FOOTPRINTS[ref[0]],
                                 {1: block_net(b, nodes[0]), 2: block_net(b, nodes[1])}, fields))
    for unit in unused_sections(blocks, SECTIONS_PER_PACKAGE):
        plus, minus, output = TL074_SECTIONS[unit[-1]]
        packages[unit[:-1]].update({plus: GND, minus: f"{unit}.tie", output: f"{unit}.tie"})
    caps = decoupling(blocks, SECTIONS_PER_PACKAGE)
    for k, (package, pins) in enumerate(sorted(packages.items(), key=lambda item: int(item[0][1:]))):
        pins.update({TL074_SUPPLY["VCC+"]: VPOS, TL074_SUPPLY["VCC-"]: VNEG})
        members = [b.name for b in blocks if units[b.name][:-1] == package]
        out.append(Component(package, "TL074", FOOTPRINTS["TL074"], dict(sorted(pins.items())),
                             {"blocks": ", ".join(members)}))
        for (ref, value, series), (supply, pin) in zip(caps[2 * k:2 * k + 2], TL074_SUPPLY.items()):
            out.append(Component(ref, value, FOOTPRINTS["C"], {1: VPOS if supply == "VCC+" else VNEG, 2: GND},
                                 {"series": series, "at": f"{package} pin {pin} ({supply})"}))
    for (ref, value, series), rail in zip(caps[2 * len(packages):], (VPOS, VNEG)):
        out.append(Component(ref, value, FOOTPRINTS["bulk"], {1: rail, 2: GND},
                             {"series": series, "at": f"supply entry J4, {rail}"}))
    for ref, (what, nets) in CONNECTORS.items():
        out.append(Component(ref, what.split(":")[0], FOOTPRINTS[f"header{len(nets)}"],
                             {k + 1: n for k, n in enumerate(nets)}, {"description": what}))
    probes = [WIRING[b.name][1] for b in blocks] + [GND]
    for k, net in enumerate(probes):
        out.append(Component(f"TP{k + 1}", net, FOOTPRINTS["TP"], {1: net}, {"description": f"test point {net}"}))
    return out


def nets(parts: list[Component]) -> dict[str, set[tuple[str, int]]]:
    """net -> {(designator, pin)} of `parts`."""
    out: dict[str, set[tuple[str, int]]] = {}
    for p in parts:
        for pin, net in p.pins.items():
            out.setdefault(net, set()).add((p.ref, pin))
    return out


def _skidl():
    """SKiDL, imported in a private temporary folder: at import it opens ``<script>.log`` and ``.erc`` in
    the current folder (mode "w": a user's file of that name would be emptied) and warns about KiCad's
    symbol and footprint libraries, which are not used here (every part is defined by its pins)."""
    if "skidl" not in sys.modules:
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()):
            os.chdir(tmp)
            try:
                import skidl
                skidl.logger.stop_log_file_output()          # removes the two files it opened there
            finally:
                os.chdir(here)
        for lg in (skidl.logger.rt_logger, skidl.logger.erc_logger):
            for handler in lg.handlers:
                if isinstance(handler, logging.StreamHandler):
                    handler.setStream(sys.stderr)
                    handler.setLevel(logging.ERROR)
    return sys.modules["skidl"]


def kicad_netlist(parts: list[Component]) -> str:
    """The KiCad netlist (``(export (version "D") ...)``, SKiDL's KiCad 8 writer) of `parts`."""
    skidl = _skidl()
    circuit = skidl.Circuit()
    circuit.no_files = True
    made = {}
    for p in parts:
        pins = [skidl.Pin(num=n, name=str(n)) for n in p.pins]
        part = skidl.Part(tool=skidl.SKIDL, name=p.ref.rstrip("0123456789"), ref=p.ref, value=p.value,
                          footprint=p.footprint, pins=pins, tag=p.ref, circuit=circuit)
        part.fields.update(p.fields)
        made[p.ref] = part
    for name, members in sorted(nets(parts).items()):
        net = skidl.Net(name, circuit=circuit)
        for ref, pin in sorted(members):
            net += made[ref][pin]
    return circuit.generate_netlist(tool=skidl.KICAD8, track_src=False)


def write_kicad_netlist(path: Path, blocks: list[Block], board: Board) -> Path:
    """Write the board's KiCad netlist to `path`; return it."""
    path = Path(path)
    path.write_text(kicad_netlist(components(blocks, board)))
    return path
