"""Component sizing and netlist text, without simulating."""

import math

import pytest

from piezo_smc.circuits.blocks import CircuitSpec, controller_blocks
from piezo_smc.circuits.opamps import OPAMPS
from piezo_smc.circuits.sizing import E96, Part, check_part, pick_rc, pick_ratio, RESISTORS, CAPACITORS
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.smc_dob import design
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams


def test_e96_table_is_the_standard_one():
    assert len(E96) == 96 and E96[0] == 1.0 and E96[-1] == 9.76
    assert all(b > a for a, b in zip(E96, E96[1:]))
    assert 4.87 in E96 and 9.09 in E96


def test_parts_in_practical_ranges():
    blocks = controller_blocks(PlantParams(), design(PlantParams()))
    for b in blocks:
        for p in b.parts:
            if p.kind == "R":
                assert p.value in RESISTORS and 1e3 <= p.value <= 1e6, (b.name, p)
            else:
                assert p.value in CAPACITORS and 10e-12 <= p.value <= 1e-6, (b.name, p)


def test_bom_gains_within_rounding():
    # E96 steps are 2.4 %: a nearest value is within 1.2 %; searching the feedback resistor
    # brings summer weights within 0.6 %. Pole frequencies (RC products) within 1.5 %.
    for b in controller_blocks(PlantParams(), design(PlantParams())):
        for g in b.bom():
            assert abs(g.error) < 0.015, (b.name, g)
            if g.unit == "V/V":
                assert abs(g.error) < 0.006, (b.name, g)


def test_pick_rc_and_ratio():
    r, c = pick_rc(0.5e-3)
    assert abs(r * c / 0.5e-3 - 1) < 0.012
    rf, rins = pick_ratio([1.65])
    assert abs(rf / rins[0] / 1.65 - 1) < 0.006


@pytest.mark.parametrize("value", [0.0, -1e3, math.nan, math.inf])
def test_bad_part_value_is_a_parameter_error(value):
    with pytest.raises(ParameterError, match=r"^diff_e1\.Rf: R value must be finite and > 0"):
        check_part("diff_e1", Part("Rf", "R", value))


def test_bad_gain_is_a_parameter_error():
    with pytest.raises(ParameterError, match="weight"):
        pick_ratio([-1.0])


def test_netlist_text_plain_floats_and_signs():
    blocks = {b.name: b for b in controller_blocks(PlantParams(), design(PlantParams()))}
    text = blocks["diff_e1"].subckt("oa_tl07x")
    lines = text.splitlines()
    assert lines[0] == ".subckt diff_e1 in out"
    assert lines[-2] == "X1 0 n out oa_tl07x"          # inverting: + input grounded
    for line in lines[2:-2]:
        value = line.split()[-1]
        float(value)                                       # plain float, no SPICE suffix (M = milli!)
    assert blocks["diff_e1"].ideal["in"].dcgain() == 0
    assert blocks["phi_summer"].ideal["e2"].dcgain() == pytest.approx(-1.0)


def test_opamp_models():
    assert set(OPAMPS) >= {"ideal", "tl07x", "op27"}
    tl = resolve_opamp("tl07x").subckt()
    assert "tanh" in tl and tl.startswith(".subckt oa_tl07x inp inn out")
    with pytest.raises(ValueError, match="choose from"):
        resolve_opamp("lm741")


def test_circuit_spec_defaults_sane():
    cs = CircuitSpec()
    assert cs.diff_time_scale * design(PlantParams()).w_d == pytest.approx(25.1, rel=0.01)


def test_nearest_is_the_closest_value_on_a_log_scale():
    """The bisection picks what a scan of every value picks: off the ends, on a value, and on the log
    midpoint between two (the smaller of the two, as min() over the ascending table)."""
    import random

    from piezo_smc.circuits.sizing import nearest
    rng = random.Random(7)
    for values in (RESISTORS, CAPACITORS):
        targets = [10 ** rng.uniform(-14, 8) for _ in range(2000)] + list(values)
        targets += [math.sqrt(a * b) for a, b in zip(values, values[1:])] + [values[0] / 3, values[-1] * 3]
        for t in targets:
            assert nearest(values, t) == min(values, key=lambda v: abs(math.log(v / t))), t
    assert nearest([1.0, 4.0], 2.0) == 1.0 and nearest([1.0, 4.0], 2.0 * (1 + 1e-12)) == 4.0   # an exact tie
