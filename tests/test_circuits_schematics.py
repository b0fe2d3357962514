"""Schematics are drawn from the blocks' netlist data: the sized values and the nets appear in them."""

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import eng, netlist_names
from piezo_smc.circuits.schematics import _chains, _parts, draw_block, draw_controller
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams

BLOCKS = {b.name: b for b in controller_blocks(PlantParams(), design(PlantParams()))}
NAMES = netlist_names(list(BLOCKS.values()))


def test_topology_is_read_from_the_netlist_lines():
    (plus, minus, out), parts = _parts(BLOCKS["diff_e1"], NAMES["diff_e1"])
    assert (plus, minus, out) == ("0", "n", "out")
    chains = _chains(parts, {"in"}, minus)
    assert [[ref for ref, _ in chain] for _, chain in chains] == [["Rin", "Cin"]]
    assert [lab.split()[0] for *_, lab in parts] == ["R5", "C1", "R6", "C2"]        # the BOM's designators
    (plus, minus, _), parts = _parts(BLOCKS["subtractor"], NAMES["subtractor"])
    assert [src for src, _ in _chains(parts, {"xd", "xm"}, plus)] == ["xd"]


def test_block_drawing_carries_the_sized_values(tmp_path):
    b = BLOCKS["diff_e1"]
    paths = draw_block(b, tmp_path / "diff_e1", NAMES["diff_e1"])
    assert [p.suffix for p in paths] == [".svg", ".png"] and all(p.stat().st_size > 1000 for p in paths)
    svg = paths[0].read_text()
    for p in b.parts:
        assert eng(p.value, "ohm" if p.kind == "R" else "F").split()[0] in svg, p.ref
    assert ">R6<" in svg and ">U1B<" in svg


def test_the_controller_sheet_wires_every_net(tmp_path):
    svg = draw_controller(list(BLOCKS.values()), tmp_path / "controller", NAMES)[0].read_text()
    for net in ("e", "e1n", "phin", "kphi", "ut", "usmcn", "x1n", "x2", "mx", "uhn"):
        assert f">{net}<" in svg, net
    assert svg.count("<path") > 60                 # the wires: five segments per connection, 20 connections


def test_block_sheets_show_the_tl074_pins_and_the_supply(tmp_path):
    """U1B (diff_e1) is the quad's second section: IN+ 5, IN- 6, OUT 7 (TI SLOS080), powered from pins 4 and 11;
    a vendor model's single (U3, no section) gets its rails without numbers."""
    svg = draw_block(BLOCKS["diff_e1"], tmp_path / "diff_e1", NAMES["diff_e1"])[0].read_text()
    assert all(f">{pin}<" in svg for pin in (5, 6, 7))
    assert ">+15V (pin 4)<" in svg and ">-15V (pin 11)<" in svg
    single = dict(NAMES["diff_e1"], X1="XU3")
    svg = draw_block(BLOCKS["diff_e1"], tmp_path / "single", single)[0].read_text()
    assert ">+15V<" in svg and ">-15V<" in svg and ">6<" not in svg
