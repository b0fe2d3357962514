"""Schematics are drawn from the blocks' netlist data: the sized values and the nets appear in them."""

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import eng
from piezo_smc.circuits.schematics import _chains, _parts, draw_block
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams

BLOCKS = {b.name: b for b in controller_blocks(PlantParams(), design(PlantParams()))}


def test_topology_is_read_from_the_netlist_lines():
    (plus, minus, out), parts = _parts(BLOCKS["diff_e1"])
    assert (plus, minus, out) == ("0", "n", "out")
    chains = _chains(parts, {"in"}, minus)
    assert [[ref for ref, _ in chain] for _, chain in chains] == [["Rin", "Cin"]]
    (plus, minus, _), parts = _parts(BLOCKS["subtractor"])
    assert [src for src, _ in _chains(parts, {"xd", "xm"}, plus)] == ["xd"]


def test_block_drawing_carries_the_sized_values(tmp_path):
    b = BLOCKS["diff_e1"]
    paths = draw_block(b, tmp_path / "diff_e1")
    assert [p.suffix for p in paths] == [".svg", ".png"] and all(p.stat().st_size > 1000 for p in paths)
    svg = paths[0].read_text()
    for p in b.parts:
        assert eng(p.value, "ohm" if p.kind == "R" else "F").split()[0] in svg, p.ref
