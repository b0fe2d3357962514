"""Schematics of every block and of the whole controller (Fig. 2 + Fig. 4), drawn with schemdraw from
the data that writes the netlists: each block's subcircuit lines (`Block.lines`) with its sized
parts, and `circuits.blocks.WIRING` for the controller. Nothing is placed by hand per block, so a
changed topology or value shows up in the drawing and the deck alike.

Each block's op-amp carries its TL074 section's pin numbers and its supply pins to the rails
(`circuits.pcb`, the KiCad netlist's pinout). A block is read as its op-amp ``X1 plus minus out`` and
two-terminal parts: chains of parts from a
block input to the inverting node (input branches), parts between the inverting node and the
output (feedback, in parallel), and the non-inverting node's network (to an input and to ground).
The controller sheet shows each block as a box whose pins carry their net names: pins with the
same name are one net (the netlist's node).

The sheets are kept in the cache (`support.cache_entries`, under the build cache's rule) by the SHA-256 of
all they are drawn from: every block's lines, values and designators, `WIRING`, the source of the modules
that draw and label them, and schemdraw's and matplotlib's versions. A run whose circuit is unchanged
copies them instead of drawing them again (~2.3 CPU-s, docs/speed.md); an entry that fails a check of
`support.cache_entries` is drawn again.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from piezo_smc.circuits.blocks import WIRING, Block, CircuitSpec, controller_blocks
from piezo_smc.circuits.bom import eng, netlist_names
from piezo_smc.circuits.pcb import TL074_SECTIONS, TL074_SUPPLY, VNEG, VPOS
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams
from piezo_smc.support import cache_entries

#: Grid of the drawings (schemdraw units) and the output formats.
STEP = 3.0
FORMATS = ("svg", "png")


def _parts(block: Block, names: dict[str, str]) -> tuple[tuple[str, str, str], list[tuple[str, str, str, str]]]:
    """((plus, minus, out) of the op-amp, [(ref, node a, node b, label)] of the two-terminal parts);
    labels carry the BOM's designators (`names`: part ref -> designator) and values."""
    values = block.values()
    opamp, parts = None, []
    for line in block.lines:
        ref, *nodes = line.split()
        if ref.startswith("X"):
            opamp = tuple(nodes[:3])
        else:
            unit = "ohm" if ref.startswith("R") else "F"
            parts.append((ref, nodes[0], nodes[1], f"{names.get(ref, ref)}\n{eng(values[ref], unit)}"))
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


def _pins_and_power(op, unit: str) -> None:
    """The TL074 pin numbers of section `unit` (e.g. U1B: IN- 6, IN+ 5, OUT 7; `circuits.pcb.TL074_SECTIONS`) at
    the op-amp's pins and its supply pins to their rails (VCC+ 4 to +15V, VCC- 11 to -15V); a single op-amp
    of a vendor model (``U3``, no section) gets the rails without numbers."""
    import schemdraw.elements as elm
    if unit[-1:] in TL074_SECTIONS and unit[:-1].startswith("U"):
        plus, minus, out = TL074_SECTIONS[unit[-1]]
        for anchor, pin in ((op.in1, minus), (op.in2, plus), (op.out, out)):
            elm.Label().at((anchor[0] + (0.25 if anchor is not op.out else -0.25), anchor[1] + 0.22)).label(
                str(pin), fontsize=7, color="darkred")
        supply = {"VCC+": f" (pin {TL074_SUPPLY['VCC+']})", "VCC-": f" (pin {TL074_SUPPLY['VCC-']})"}
    else:
        supply = {"VCC+": "", "VCC-": ""}
    elm.Line().at(op.vd).up(0.5)
    elm.Vdd().label(f"{VPOS}{supply['VCC+']}", fontsize=7)
    elm.Line().at(op.vs).down(0.5)
    elm.Vss().label(f"{VNEG}{supply['VCC-']}", fontsize=7)


def draw_block(block: Block, path_stem: Path, names: dict[str, str] | None = None) -> list[Path]:
    """One block's schematic as ``path_stem.svg`` and ``.png``; `names`: part ref -> the BOM's designator
    (``X1`` -> the op-amp section, e.g. ``XU1A``)."""
    import matplotlib
    matplotlib.use("Agg")
    matplotlib.rcParams["svg.fonttype"] = "none"         # labels stay text in the SVG (searchable)
    import schemdraw
    import schemdraw.elements as elm

    names = names or {}
    (plus, minus, out), parts = _parts(block, names)
    inputs = set(block.inputs)
    with schemdraw.Drawing(show=False) as d:
        d.config(fontsize=9)
        op = elm.Opamp(leads=True).at((0, 0)).anchor("out").right().label(names.get("X1", "X1")[1:], "center",
                                                                              fontsize=8)
        _pins_and_power(op, names.get("X1", "X1")[1:])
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
                    elm.Dot().at(p_node)
                    elm.Resistor().down().at(p_node).to((p_node[0], p_node[1] - STEP)).label(lab, "bottom", fontsize=8)
                    elm.Ground().at((p_node[0], p_node[1] - STEP))
        elm.Label().at((op.out[0] - STEP, n_node[1] - STEP - 2.4)).label(f"{block.name}: {block.title}", fontsize=8)
    return _saved(d, path_stem)


#: Rows of the controller sheet (signal order): the SMC path, the PI and the output, the observer.
SHEET_ROWS = (("subtractor", "diff_e1", "diff_e2", "inv_e1", "phi_summer"),
              ("gain_k", "smc_summer", "tau_filter", "output_summer"),
              ("diff_x1", "diff_x2", "dob_scale", "dob_filter"))
#: Vertical pitch of its rows and the spacing of the wiring lanes (schemdraw units).
ROW_PITCH = 7.0
LANE = 0.22


def draw_controller(blocks: list[Block], path_stem: Path, names: dict[str, dict[str, str]] | None = None
                    ) -> list[Path]:
    """The whole controller: one box per block (its op-amp section named), every net of `WIRING` drawn as
    a wire from the block that drives it to each pin it feeds; the inputs xd, xm and the output u as terminals."""
    import matplotlib
    matplotlib.use("Agg")
    matplotlib.rcParams["svg.fonttype"] = "none"         # labels stay text in the SVG (searchable)
    import schemdraw
    import schemdraw.elements as elm

    by_name = {b.name: b for b in blocks}
    names = names or {}
    with schemdraw.Drawing(show=False) as d:
        d.config(fontsize=8)
        ics, drivers = {}, {}
        for r, row in enumerate(SHEET_ROWS):
            for c, name in enumerate(row):
                b = by_name[name]
                pins = [elm.IcPin(name=i, side="left", anchorname=f"in_{i}") for i in b.inputs]
                pins.append(elm.IcPin(name="out", side="right", anchorname="out"))
                ic = elm.Ic(pins=pins, size=(2.6, 0.9 + 0.6 * len(b.inputs))).at((2.0 + c * 6.5, -r * ROW_PITCH))
                unit = names.get(name, {}).get("X1", "")[1:]
                ic.label(f"{name}{' (' + unit + ')' if unit else ''}", loc="top", fontsize=8)
                ics[name] = ic
                drivers[WIRING[name][1]] = ic.out
        for net, y in (("xd", 0.9), ("xm", -2 * ROW_PITCH + 0.3)):
            drivers[net] = (-1.0, y)
            elm.Dot(open=True).at(drivers[net]).label(net, "left")
        nets = list(drivers)
        row_of = {name: r for r, row in enumerate(SHEET_ROWS) for name in row}
        for name, ic in ics.items():
            conn, _ = WIRING[name]
            for i in by_name[name].inputs:
                j = nets.index(conn[i])
                start, end = drivers[conn[i]], getattr(ic, f"in_{i}")
                # out to the right, along a channel above the pin's row (one lane per net), down into the pin
                lane = -row_of[name] * ROW_PITCH + 1.9 + LANE * (j % 8)
                x1, x2 = start[0] + 0.3 + LANE * (j % 8), end[0] - 0.3 - LANE * (j % 8)
                points = [start, (x1, start[1]), (x1, lane), (x2, lane), (x2, end[1]), end]
                for a, b in zip(points, points[1:]):
                    elm.Line().at(a).to(b).color("dimgray")
                elm.Label().at((x2, lane)).label(conn[i], "top", fontsize=6)
        elm.Line().right(1.0).at(ics["output_summer"].out)
        elm.Dot(open=True).label("u (to the HV amplifier)", "right")
        elm.Label().at((0, 5.0)).label("Fig. 2 controller + Fig. 4 observer: 13 op-amp blocks, nets as in "
                                      "circuits/blocks.py WIRING (the netlist's nodes)", fontsize=9)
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
    """Every block's schematic and the controller sheet into `folder` (SVG and PNG); returns the paths.
    Copied from the cache when the same circuit was drawn before (module docstring), else drawn and kept."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    blocks = controller_blocks(plant, design(plant, spec), CircuitSpec())
    names = netlist_names(blocks)
    key = drawing_key(blocks, names)
    files = [f"{stem}.{fmt}" for stem in ["controller", *(f"block_{b.name}" for b in blocks)] for fmt in FORMATS]
    kept = cache_entries.kept(CACHE_KIND, key, files)
    if kept is not None:
        return [cache_entries.write_new(folder / name, kept[name]) for name in files]
    paths = draw_controller(blocks, folder / "controller", names)
    for b in blocks:
        paths += draw_block(b, folder / f"block_{b.name}", names[b.name])
    cache_entries.keep(CACHE_KIND, key, {p.name: p.read_bytes() for p in paths})
    return paths


#: The cache folder of the drawings (`support.cache_entries`) and the layout of what they are keyed on.
CACHE_KIND, CACHE_SCHEMA = "schematics", 1
#: The modules whose code shapes a drawing (their source is part of the key).
_DRAWN_BY = ("schematics.py", "bom.py", "pcb.py")


def drawing_key(blocks: list[Block], names: dict[str, dict[str, str]]) -> str:
    """SHA-256 of everything the sheets of `blocks` are drawn from (module docstring)."""
    import matplotlib
    import schemdraw
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(repr((CACHE_SCHEMA, FORMATS, schemdraw.__version__, matplotlib.__version__,
                             sorted(WIRING.items()))).encode())
    for module in _DRAWN_BY:
        h.update(module.encode() + b"\0" + (here / module).read_bytes())
    for b in blocks:
        h.update(repr((b.name, b.title, b.inputs, b.output, b.lines, sorted(b.values().items()),
                       sorted(names[b.name].items()))).encode())
    return h.hexdigest()
