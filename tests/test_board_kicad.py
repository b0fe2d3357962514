"""The KiCad netlist (circuits/pcb.py), read back by kinparse (not ours), is the SPICE deck's circuit net
for net, on the TL074's datasheet pins, with its supply, decoupling, connectors and test points."""

import os
import re
from pathlib import Path

import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.parts import shipped_board
from piezo_smc.circuits.pcb import write_kicad_netlist
from piezo_smc.compare.run.design import analog_design
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

DECK = Path(__file__).resolve().parents[1] / "netlists" / "closed_loop_fig8.cir"
#: TI SLOS080, TL074 D (SOIC-14) / N (PDIP-14): pin -> function, as the datasheet's pin table prints it.
DATASHEET = {1: "1OUT", 2: "1IN-", 3: "1IN+", 4: "VCC+", 5: "2IN+", 6: "2IN-", 7: "2OUT", 8: "3OUT", 9: "3IN-",
             10: "3IN+", 11: "VCC-", 12: "4IN+", 13: "4IN-", 14: "4OUT"}


def _pin(section: str, function: str) -> int:
    """The TL074 pin of section A-D's IN+, IN- or OUT by the datasheet table."""
    name = f"{'ABCD'.index(section) + 1}{function}"
    return next(p for p, f in DATASHEET.items() if f == name)


def spice_nets(text: str) -> dict[str, set[tuple[str, int]]]:
    """net -> {(designator, pin)} of the controller in a closed-loop deck: ``.subckt smc_dob``'s block
    instances flattened; R/C pins 1, 2 are the element's two nodes; an op-amp ``XU1B p n out`` is U1's
    section B by the datasheet; inner nodes are named ``block.node``, ground ``GND``."""
    subckts, current = {}, None
    for line in text.splitlines():
        words = line.split()
        if not words or words[0][0] in "*+":
            continue
        if words[0].lower() == ".subckt":
            current = (words[2:], [])
            subckts[words[1]] = current
        elif words[0].lower() == ".ends":
            current = None
        elif current is not None:
            current[1].append(words)
    out: dict[str, set] = {}
    for words in subckts["smc_dob"][1]:
        block, ports = words[-1], words[1:-1]
        inner_ports, elements = subckts[block]
        where = dict(zip(inner_ports, ports))

        def net(node):
            return "GND" if node == "0" else where.get(node, f"{block}.{node}")

        for el in elements:
            if el[0].startswith("XU"):
                unit = el[0][1:]
                for function, node in zip(("IN+", "IN-", "OUT"), el[1:4]):
                    out.setdefault(net(node), set()).add((unit[:-1], _pin(unit[-1], function)))
            else:
                for pin, node in ((1, el[1]), (2, el[2])):
                    out.setdefault(net(node), set()).add((el[0], pin))
    return out


@pytest.fixture(scope="module")
def kicad(tmp_path_factory):
    """(kinparse's netlist object, {net: {(ref, pin)}}) of the shipped board as `piezo-smc board` writes it."""
    import kinparse
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule()).spec
    blocks = controller_blocks(PlantParams(), design(PlantParams(), spec))
    path = write_kicad_netlist(tmp_path_factory.mktemp("board") / "board.net", blocks, shipped_board(blocks))
    parsed = kinparse.parse_netlist(str(path))
    nets = {n.name: {(p.ref, int(p.num)) for p in n.pins} for n in parsed.nets}
    return parsed, nets


def test_every_net_of_the_spice_deck_is_a_net_of_the_kicad_netlist(kicad):
    _, nets = kicad
    deck = spice_nets(DECK.read_text())
    assert len(deck) == 34             # xd, xm, 13 block outputs, 18 inner nodes, GND
    in_deck = {m for ms in deck.values() for m in ms}
    for name, members in deck.items():
        assert name in nets, name
        assert nets[name] & in_deck == members, name
    for name, members in nets.items():           # and no circuit pin of the deck sits on another net
        assert not (members & in_deck) or name in deck, name


def test_the_tl074s_take_their_supply_and_decoupling_on_their_pins(kicad):
    parsed, nets = kicad
    quads = sorted(p.ref for p in parsed.parts if p.value == "TL074")
    assert quads == ["U1", "U2", "U3", "U4"]
    assert all(p.footprint == "Package_SO:SOIC-14_3.9x8.7mm_P1.27mm" for p in parsed.parts if p.value == "TL074")
    for u in quads:
        assert (u, 4) in nets["+15V"] and (u, 11) in nets["-15V"], u
    fields = {p.ref: {f.name: f.value for f in p.fields} for p in parsed.parts}
    bypass = [p.ref for p in parsed.parts if p.value == "100 nF"]
    assert len(bypass) == 2 * len(quads)
    for ref in bypass:
        rail = "+15V" if (ref, 1) in nets["+15V"] else "-15V"
        assert (ref, 1) in nets[rail] and (ref, 2) in nets["GND"], ref
        at = re.fullmatch(r"(U\d) pin (\d+) \((VCC[+-])\)", fields[ref]["at"])
        assert (at[1], int(at[2])) in nets[rail] and DATASHEET[int(at[2])] == at[3], ref
    assert len({fields[r]["at"] for r in bypass}) == len(bypass)          # one at each supply pin
    bulk = [p.ref for p in parsed.parts if p.value == "10 uF"]
    assert sorted((r, 1) in nets["+15V"] for r in bulk) == [False, True] and all((r, 2) in nets["GND"] for r in bulk)


def test_the_unused_sections_are_followers_with_their_input_grounded(kicad):
    _, nets = kicad
    for section in "BCD":
        plus, minus, out = (_pin(section, f) for f in ("IN+", "IN-", "OUT"))
        assert ("U4", plus) in nets["GND"]
        tie = nets[f"U4{section}.tie"]
        assert tie == {("U4", minus), ("U4", out)}


def test_connectors_test_points_and_footprints(kicad):
    parsed, nets = kicad
    for ref, names in (("J1", ("xd", "GND")), ("J2", ("xm", "GND")), ("J3", ("u", "GND")),
                       ("J4", ("+15V", "GND", "-15V"))):
        for pin, name in enumerate(names, start=1):
            assert (ref, pin) in nets[name], (ref, pin)
    probes = {next(n for n, ms in nets.items() if (p.ref, 1) in ms) for p in parsed.parts if p.ref.startswith("TP")}
    assert probes >= {"e", "e1n", "e2", "e1", "phin", "kphi", "usmcn", "ut", "x1n", "x2", "mx", "uhn", "u", "GND"}
    assert all(":" in p.footprint for p in parsed.parts)
    counts = {k: sum(p.ref.rstrip("0123456789") == k for p in parsed.parts) for k in ("R", "C", "U", "J", "TP")}
    assert counts == {"R": 33, "C": 20, "U": 4, "J": 4, "TP": 14}


def test_writing_the_netlist_leaves_the_current_folder_alone(tmp_path, monkeypatch):
    """SKiDL opens ``<script>.log`` / ``.erc`` in the current folder at import: circuits.pcb imports it elsewhere."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pytest.log").write_text("mine")
    blocks = controller_blocks(PlantParams(), design(PlantParams()))
    os.mkdir("out")
    write_kicad_netlist(tmp_path / "out" / "board.net", blocks, shipped_board(blocks))
    assert sorted(os.listdir(tmp_path)) == ["out", "pytest.log"] and (tmp_path / "pytest.log").read_text() == "mine"
    assert os.listdir(tmp_path / "out") == ["board.net"]
