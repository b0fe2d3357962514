"""Symbolic cross-check: each block's netlist, solved by nodal analysis with an ideal op-amp (sympy),
has the transfer function of the law's block with the sized values (`Block.realize`), and that is the
ideal block within the E-series rounding (`circuits.verify.TOL_MAG`)."""

import math

import pytest
import sympy as sp

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.verify import BAND_HZ, TOL_MAG
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams

s = sp.symbols("s")
BLOCKS = controller_blocks(PlantParams(), design(PlantParams()))


def nodal_tf(block, driven: str) -> sp.Expr:
    """v(out)/v(driven) of the block's subcircuit lines: KCL at every node but the inputs, ground and
    the op-amp output; the ideal op-amp forces v(+) = v(-) and draws no input current."""
    values = block.values()
    parts, opamp = [], None
    for line in block.lines:
        ref, *nodes = line.split()
        if ref.startswith("X"):
            opamp = nodes[:3]
        else:
            v = sp.nsimplify(values[ref], rational=True)
            parts.append((nodes[0], nodes[1], 1 / v if ref.startswith("R") else s * v))
    plus, minus, out = opamp
    fixed = {"0": 0, **{i: (1 if i == driven else 0) for i in block.inputs}}
    nodes = sorted({n for a, b, _ in parts for n in (a, b)} | {plus, minus, out})
    V = {n: fixed[n] if n in fixed else sp.Symbol(f"v_{n}") for n in nodes}
    eqs = [sp.Eq(V[plus], V[minus])]
    for n in nodes:
        if n in fixed or n == out:
            continue
        eqs.append(sp.Eq(sum(y * (V[a] - V[b]) if a == n else y * (V[b] - V[a])
                             for a, b, y in parts if n in (a, b)), 0))
    unknowns = [V[n] for n in nodes if n not in fixed]
    sol = sp.solve(eqs, unknowns, dict=True)[0]
    return sp.simplify(sol[V[out]])


@pytest.mark.parametrize("block", BLOCKS, ids=[b.name for b in BLOCKS])
def test_netlist_equals_the_laws_block(block):
    realized = block.realize(block.values())
    for inp in block.inputs:
        h = sp.lambdify(s, nodal_tf(block, inp))
        for f in (BAND_HZ[0], 100.0, BAND_HZ[1], 50e3):
            w = 2j * math.pi * f
            assert complex(h(w)) == pytest.approx(complex(realized[inp](w)), rel=1e-9), (block.name, inp, f)
            if f <= BAND_HZ[1]:     # and the law's ideal block within the E-series rounding
                assert abs(complex(h(w)) / complex(block.ideal[inp](w)) - 1) <= TOL_MAG, (block.name, inp, f)


def test_a_swapped_part_is_caught():
    b = next(b for b in BLOCKS if b.name == "diff_e1")
    swapped = type(b)(**{**b.__dict__, "lines": tuple(ln.replace("Rf n out", "Rf a out") for ln in b.lines)})
    w = 2j * math.pi * 100.0
    h = complex(sp.lambdify(s, nodal_tf(swapped, "in"))(w))
    assert abs(h / complex(b.realize(b.values())["in"](w)) - 1) > 0.1
