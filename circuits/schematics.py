"""Schematics of every block and of the whole controller (Fig. 2 + Fig. 4), drawn with schemdraw from
the data that writes the netlists: each block's subcircuit lines (`Block.lines`) with its sized
parts, and `circuits.blocks.WIRING` for the controller. Nothing is placed by hand per block, so a
changed topology or value shows up in the drawing and the deck alike.

A block is read as its op-amp ``X1 plus minus out`` and two-terminal parts: chains of parts from a
block input to the inverting node (input branches), parts between the inverting node and the
output (feedback, in parallel), and the non-inverting node's network (to an input and to ground).
The controller sheet shows each block as a box whose pins carry their net names: pins with the
same name are one net (the netlist's node).
"""

from __future__ import annotations

from pathlib import Path

from piezo_smc.circuits.blocks import WIRING, Block, CircuitSpec, controller_blocks
from piezo_smc.circuits.bom import eng
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

#: Grid of the drawings (schemdraw units) and the output formats.
STEP = 3.0
FORMATS = ("svg", "png")


def _parts(block: Block) -> tuple[tuple[str, str, str], list[tuple[str, str, str, str]]]:
    """((plus, minus, out) of the op-amp, [(ref, node a, node b, label)] of the two-terminal parts)."""
    values = block.values()
    opamp, parts = None, []
    for line in block.lines:
        ref, *nodes = line.split()
        if ref.startswith("X"):
            opamp = tuple(nodes[:3])
        else:
            name = ref
            unit = "ohm" if ref.startswith("R") else "F"
            parts.append((name, nodes[0], nodes[1], f"{name}\n{eng(values[name], unit)}"))
    return opamp, parts


def _chains(parts, start_nodes: set[str], end: str):
    """Series chains of parts from any node in `start_nodes` to `end` (through 2-part inner nodes)."""
    chains = []
    for ref, a, b, lab in parts:
        for src, dst in ((a, b), (b, a)):
            if src in start_nodes:
                chain, node = [(ref, lab)], dst
                while node != end:
                    nxt = [p for p in parts if node in p[1:3] and p[0] not in {c[0] for c in chain}]
                    if len(nxt) != 1:
                        break
                    r2, a2, b2, l2 = nxt[0]
                    chain.append((r2, l2))
                    node = b2 if a2 == node else a2
                if node == end:
                    chains.append((src, chain))
    return chains


def draw_block(block: Block, path_stem: Path) -> list[Path]:
    """One block's schematic as ``path_stem.svg`` and ``.png``."""
    import matplotlib
    matplotlib.use("Agg")
    matplotlib.rcParams["svg.fonttype"] = "none"         # labels stay text in the SVG (searchable)
    import schemdraw
    import schemdraw.elements as elm

    (plus, minus, out), parts = _parts(block)
    inputs = set(block.inputs)
    with schemdraw.Drawing(show=False) as d:
        d.config(fontsize=9)
        op = elm.Opamp(leads=True).at((0, 0)).anchor("out").right()
        n_node = (op.in1[0] - 0.5, op.in1[1])
        elm.Line().endpoints(op.in1, n_node)
        elm.Dot().at(n_node)
        for k, (src, chain) in enumerate(_chains(parts, inputs, minus)):
            y = n_node[1] + k * STEP * 0.6
            x0 = n_node[0] - STEP * len(chain)
            elm.Dot(open=True).at((x0, y)).label(src, "left")
            for j, (ref, lab) in enumerate(chain):
                kind = elm.Resistor if ref.startswith("R") else elm.Capacitor
                kind().endpoints((x0 + j * STEP, y), (x0 + (j + 1) * STEP, y)).label(lab, fontsize=8)
            if k:
                elm.Line().endpoints((n_node[0], y), n_node)
        feedback = [p for p in parts if {p[1], p[2]} == {minus, out}]
        top = n_node[1] + max(1, len(_chains(parts, inputs, minus))) * STEP * 0.6 + 0.4
        for k, (ref, _, _, lab) in enumerate(feedback):
            y = top + k * STEP * 0.6
            elm.Line().endpoints(n_node, (n_node[0], y))
            kind = elm.Resistor if ref.startswith("R") else elm.Capacitor
            kind().endpoints((n_node[0], y), (op.out[0], y)).label(lab, fontsize=8)
            elm.Line().endpoints((op.out[0], y), op.out)
        elm.Dot(open=True).at(op.out).label(block.output, "right")
        if plus == "0":
            elm.Ground().at(op.in2)
        else:
            p_node = (op.in2[0] - 0.5, op.in2[1])
            elm.Line().endpoints(op.in2, p_node)
            for k, (src, chain) in enumerate(_chains(parts, inputs, plus)):
                x0 = p_node[0] - STEP * len(chain)
                elm.Dot(open=True).at((x0, p_node[1])).label(src, "left")
                for j, (ref, lab) in enumerate(chain):
                    elm.Resistor().endpoints((x0 + j * STEP, p_node[1]),
                                             (x0 + (j + 1) * STEP, p_node[1])).label(lab, fontsize=8)
            for ref, a, b, lab in parts:
                if {a, b} == {plus, "0"}:
                    elm.Resistor().endpoints(p_node, (p_node[0], p_node[1] - STEP)).label(lab, "right", fontsize=8)
                    elm.Ground().at((p_node[0], p_node[1] - STEP))
        elm.Label().at((op.out[0] - STEP, n_node[1] - STEP - 2.4)).label(f"{block.name}: {block.title}", fontsize=8)
    return _saved(d, path_stem)


def draw_controller(blocks: list[Block], path_stem: Path) -> list[Path]:
    """The whole controller: one box per block, pins named by their nets (`WIRING`)."""
    import matplotlib
    matplotlib.use("Agg")
    matplotlib.rcParams["svg.fonttype"] = "none"         # labels stay text in the SVG (searchable)
    import schemdraw
    import schemdraw.elements as elm

    rows = [blocks[k:k + 5] for k in range(0, len(blocks), 5)]       # signal order, five per row
    with schemdraw.Drawing(show=False) as d:
        d.config(fontsize=8)
        for r, row in enumerate(rows):
            for c, b in enumerate(row):
                conn, out = WIRING[b.name]
                pins = [elm.IcPin(name=i, side="left", anchorname=f"in_{i}") for i in b.inputs]
                pins.append(elm.IcPin(name="out", side="right", anchorname="out"))
                ic = elm.Ic(pins=pins, size=(2.6, 0.9 + 0.6 * len(b.inputs))).at((c * 7.0, -r * 5.0))
                ic.label(f"{b.name}", loc="top", fontsize=9)
                for i in b.inputs:
                    elm.Line().left(1.0).at(getattr(ic, f"in_{i}")).label(conn[i], "left", fontsize=8)
                elm.Line().right(1.0).at(ic.out).label(out, "right", fontsize=8)
        elm.Label().at((0, 2.5)).label("Fig. 2 controller + Fig. 4 observer, 13 op-amp blocks in signal order: pins with the "
                                      "same net name are connected (circuits/blocks.py WIRING)", fontsize=9)
    return _saved(d, path_stem)


def _saved(d, path_stem: Path) -> list[Path]:
    """Drawing `d` written beside `path_stem` in every format; its matplotlib figure closed
    (schemdraw leaves it open: a run drawing 14 sheets would hold 14 figures)."""
    import matplotlib.pyplot as plt
    paths = [path_stem.with_suffix(f".{fmt}") for fmt in FORMATS]
    for path in paths:
        d.save(str(path), dpi=150) if path.suffix == ".png" else d.save(str(path))
    plt.close(d.fig.fig)
    return paths


def write_schematics(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec()) -> list[Path]:
    """Every block's schematic and the controller sheet into `folder` (SVG and PNG); returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    blocks = controller_blocks(plant, design(plant, spec), CircuitSpec())
    paths = draw_controller(blocks, folder / "controller")
    for b in blocks:
        paths += draw_block(b, folder / f"block_{b.name}")
    return paths
