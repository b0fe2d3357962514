"""`.ac` of every block against its ideal transfer function (band and tolerance in circuits/verify.py)."""

import io
from dataclasses import replace

import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.verify import TOL_DEG, TOL_MAG, ac_check, verify
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams

pytestmark = pytest.mark.ngspice


@pytest.mark.parametrize("opamp", ["tl07x", "op27"])
def test_every_block_within_tolerance(opamp):
    out = io.StringIO()
    assert verify(opamp=opamp, monte_carlo=50, out=out), out.getvalue()
    text = out.getvalue()
    assert "Bill of materials" in text and "Monte Carlo of the parts: 50 samples, seed 1" in text


def test_a_mis_sized_block_fails():
    # 3 % off in Rf of the K stage: outside the 1 % tolerance, so the check must fail.
    b = next(b for b in controller_blocks(PlantParams(), design(PlantParams())) if b.name == "gain_k")
    parts = tuple(replace(p, value=p.value * 1.03) if p.ref == "Rf" else p for p in b.parts)
    bad = replace(b, parts=parts)
    r = ac_check(bad, "ideal")[0]
    assert r.mag_err > TOL_MAG and not r.ok
    assert ac_check(b, "ideal")[0].ok and r.phase_err < TOL_DEG
