"""Vendor op-amp models by path: one-line errors, pin orders, and the generated Boyle model against the
built-in macromodel it was made from."""

import numpy as np
import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.loop_gain import circuit_loop_gain, margins
from piezo_smc.circuits.netlist_files import BOYLE_LIB
from piezo_smc.circuits.vendor import VendorModelError, boyle_model, check_loads, vendor_opamp, write_boyle_lib
from piezo_smc.circuits.verify import ac_check
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams

#: Agreement asked of the Boyle model with the built-in TL07x macromodel: both are built from the same
#: A0, GBW, SR, rails and Rout, and differ only in structure (JFET pair, Miller stage, Rout -> RO1 at HF).
MATCH_BLOCK = 1e-4       # |H| relative, per block in the control band
MATCH_LOOP = 5e-3        # |L_boyle / L - 1| up to 10 kHz (above the 2.5-3.6 kHz crossovers)


@pytest.fixture(scope="module")
def boyle(tmp_path_factory):
    return write_boyle_lib(tmp_path_factory.mktemp("lib") / BOYLE_LIB)


def test_spec_errors_are_one_line(tmp_path, boyle):
    with pytest.raises(VendorModelError, match="does not exist"):
        vendor_opamp(f"{tmp_path}/none.lib:X")
    with pytest.raises(VendorModelError, match=r"has no subcircuit 'LM358' \(it defines: TL07X_BOYLE\)"):
        vendor_opamp(f"{boyle}:LM358")
    with pytest.raises(VendorModelError, match="has 5 ports .* names 3"):
        vendor_opamp(f"{boyle}:TL07X_BOYLE", pins="in+,in-,out")
    with pytest.raises(VendorModelError, match="give each of"):
        vendor_opamp(f"{boyle}:TL07X_BOYLE:in+,in+,v+,v-,out")
    for err in (str(e) for e in [VendorModelError("x")]):
        assert "\n" not in err


def test_pspice_syntax_asks_for_compatibility_mode(tmp_path):
    lib = tmp_path / "ps.lib"
    lib.write_text(".subckt PS 1 2 3\nE1 3 0 VALUE={1e5*V(1,2)}\n.ends\n")
    oa = vendor_opamp(f"{lib}:ps:in+,in-,out")
    assert oa.compat == "psa" and oa.subckt().splitlines()[0] == "* ngbehavior=psa"
    assert vendor_opamp(f"{lib}:PS:in+,in-,out").subckt_model == "PS"          # names match in any case


@pytest.mark.ngspice
def test_ngspice_parse_failure_and_wrong_pins(tmp_path, boyle):
    bad = tmp_path / "bad.lib"
    bad.write_text(".subckt BAD 1 2 3 4 5\nQ1 1 2 nomodel\n.ends\n")
    with pytest.raises(VendorModelError, match="ngspice cannot use .*BAD: .*ngspice"):
        check_loads(vendor_opamp(f"{bad}:BAD"))
    # wrong pin orders: test_wrong_pin_order_names_the_pins
    # a vendor order out,in-,in+,v+,v- (a wrapper around the same model) works with its mapping
    other = tmp_path / "other.lib"
    other.write_text(boyle.read_text() + ".subckt OTHER o m p vp vn\nX1 p m vp vn o TL07X_BOYLE\n.ends\n")
    assert check_loads(vendor_opamp(f"{other}:OTHER", pins="out,in-,in+,v+,v-")).pins[0] == "out"


@pytest.mark.ngspice
def test_boyle_model_matches_the_builtin_macromodel(boyle):
    plant = PlantParams()
    gains = design(plant)
    spec = f"{boyle}:TL07X_BOYLE"
    b = next(b for b in controller_blocks(plant, gains) if b.name == "diff_e1")
    assert abs(ac_check(b, spec)[0].mag_err - ac_check(b, "tl07x")[0].mag_err) < MATCH_BLOCK
    f, L = circuit_loop_gain(plant, gains, "tl07x")
    _, Lb = circuit_loop_gain(plant, gains, spec)
    band = f <= 1e4
    assert np.max(np.abs(Lb[band] / L[band] - 1)) < MATCH_LOOP
    assert margins(f, Lb).pm == pytest.approx(margins(f, L).pm, abs=0.5)


def test_boyle_design_equations():
    text = boyle_model("X", 2e5, 3e6, 13e6, -13.5, 13.5, 100.0)
    lines = {ln.split()[0]: ln.split() for ln in text.splitlines() if ln and not ln.startswith(("*", "."))}
    iss, c2 = float(lines["ISS"][-1]), float(lines["C2"][-1])
    assert iss / c2 == pytest.approx(13e6, rel=1e-5)                         # slew = ISS / C2
    assert float(lines["GA"][-1]) / (2 * np.pi * c2) == pytest.approx(3e6, rel=1e-5)   # GBW = GA / (2 pi C2)


def test_a_vendor_model_is_designed_once_with_its_measured_gbw(boyle):
    """ngspice measures the model's GBW (the follower's -3 dB point: 3 MHz for the TL07x Boyle file, within
    1 %), the design rule's loop takes it, and run, design and verify share that one design: the TL07x's
    to within the rounding of its last digit (the same part), not the ideal op-amp's (C = D = 1006 Hz)."""
    from piezo_smc.circuits.loop_model import opamp_gbw
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.pea import PlantParams
    spec = f"{boyle}:TL07X_BOYLE"
    assert opamp_gbw(spec) == pytest.approx(3e6, rel=0.01)
    vendor = analog_design(PlantParams(), DesignSpec(), DesignRule(), spec)
    tl07x = analog_design(PlantParams(), DesignSpec(), DesignRule())
    assert "GBW 2.98 MHz measured" in vendor.model
    assert vendor.spec.surface_hz == pytest.approx(tl07x.spec.surface_hz, rel=2e-3)
    assert vendor.spec.tau == pytest.approx(tl07x.spec.tau, rel=2e-3)


def _variant(boyle, folder, name: str, extra: str) -> str:
    """The Boyle model renamed `name`, with `extra` element lines inside its subcircuit."""
    lib = folder / f"{name.lower()}.lib"
    lib.write_text(boyle.read_text().replace(".subckt TL07X_BOYLE", f".subckt {name}").replace(".ends", f"{extra}\n.ends"))
    return f"{lib}:{name}"


@pytest.mark.ngspice
@pytest.mark.parametrize("pins, words", [
    ("in-,in+,v+,v-,out", r"pins in\+,in- look swapped \(gain -1\.3\de\+04 V/V .*give --pins in\+,in-,v\+,v-,out$"),
    ("in+,in-,v-,v+,out", r"pins v\+,v- look swapped \(no operating point as wired.*give --pins in\+,in-,v\+,v-,out$"),
    ("out,in-,v+,v-,in+", r"pins out,in\+ look swapped \(the in\+ pin drives .* A .*give --pins in\+,in-,v\+,v-,out$"),
    ("in+,out,v+,v-,in-", r"pins out,in- look swapped .*give --pins in\+,in-,v\+,v-,out$"),
    ("in+,in-,out,v-,v+", r"pin out does not move"),
])
def test_wrong_pin_order_names_the_pins(boyle, pins, words):
    """The Boyle model wired in a wrong order: the line names the pins that look wrong, from the check deck's
    measured gain sign, input currents and supply orientation, and the order that fixes it: that order
    passes the check (the advice never leads back to the start)."""
    with pytest.raises(VendorModelError, match=words) as err:
        check_loads(vendor_opamp(f"{boyle}:TL07X_BOYLE:{pins}"))
    assert "\n" not in str(err.value)
    advice = str(err.value).rpartition("give --pins ")[2] if "give --pins " in str(err.value) else None
    if advice is not None:
        assert check_loads(vendor_opamp(f"{boyle}:TL07X_BOYLE:{advice}")).pins == tuple(advice.split(","))


@pytest.mark.ngspice
def test_floating_node_needs_the_op_aids_and_then_measures(tmp_path, boyle):
    """A model with a node without DC path (RNC between two otherwise unconnected nodes): plain ngspice
    finds a singular matrix, the retry with OP_AIDS ties it down; the checked model carries the aids and its
    loop gain equals the plain Boyle model's to 1e-4 up to 10 kHz (rshunt 1e12 ohm beside the model's 1e9 ohm RSS)."""
    from piezo_smc.circuits import ngspice
    spec = _variant(boyle, tmp_path, "FLOATING", "RNC 97 96 1k")
    oa = vendor_opamp(spec)
    deck = "\n".join([oa.subckt(), "Vin in 0 dc 1", f"X1 in out out {oa.subckt_name}", "Rl out 0 10k", ".op"])
    with pytest.raises(ngspice.OperatingPointError, match="singular matrix"):
        ngspice.run(deck, ["v(out)"], aids=False)
    assert ngspice.run(deck, ["v(out)"])["v(out)"][0].real == pytest.approx(1.0, abs=1e-4)
    checked = check_loads(oa)
    assert checked.aids and "* piezo-smc: op aids" in checked.subckt()
    plant = PlantParams()
    gains = design(plant)
    f, L = circuit_loop_gain(plant, gains, spec)
    _, L0 = circuit_loop_gain(plant, gains, f"{boyle}:TL07X_BOYLE")
    band = f <= 1e4                                  # through the 2.5-3.6 kHz crossovers (MATCH_LOOP's band)
    assert np.max(np.abs(L[band] / L0[band] - 1)) < 1e-4         # measured 1.6e-5: 1e12 ohm beside RSS's 1e9
    assert margins(f, L).pm == pytest.approx(margins(f, L0).pm, abs=0.01)


@pytest.mark.ngspice
def test_no_operating_point_is_one_line_exit_2(tmp_path, boyle, capsys):
    """A model with no DC solution at all (a node where 1 + v^2 = -v/10): the load check fails after the
    retry with one line naming the deck; `verify` exits 2 and writes no output folder."""
    from piezo_smc.compare.cli.main import main
    spec = _variant(boyle, tmp_path, "NOSOL", "R97 97 0 10\nB97 97 0 I=1+v(97)*v(97)")
    with pytest.raises(VendorModelError, match=r"NOSOL \(load-check deck\): operating point failed after gmin and "
                                               r"source stepping .*Transient op failed"):
        check_loads(vendor_opamp(spec))
    out = tmp_path / "out"
    assert main(["verify", "--opamp", spec, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "NOSOL (load-check deck): operating point failed" in err[0]
    assert not out.exists()


@pytest.mark.ngspice
def test_an_operating_point_failure_names_the_block(tmp_path, boyle):
    """A section without an operating point (two voltage sources across one of its nodes: singular with the
    aids too) as one block's op-amp in the loop-gain deck: the one line names that block, its op-amp's
    designator and package, and the deck (ngspice's node ``v.xctl.xtau_filter.xu2d.vla#branch``). (The
    per-block checks run a vendor model only after its load check, which such a model fails first.)"""
    from piezo_smc.circuits import ngspice
    from piezo_smc.circuits.bom import block_label
    looped = _variant(boyle, tmp_path, "LOOPED", "VLA 97 0 dc 1\nVLB 97 0 dc 2")
    plant = PlantParams()
    gains = design(plant)
    blocks = controller_blocks(plant, gains)
    for block in ("tau_filter", blocks[0].name):
        with pytest.raises(ngspice.OperatingPointError) as err:
            circuit_loop_gain(plant, gains, "tl07x", opamps={block: vendor_opamp(looped)})
        assert str(err.value).startswith(f"{block_label(block, blocks, 'tl07x')} in the loop-gain deck: "
                                         "operating point failed"), str(err.value)
        assert "singular matrix" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.ngspice
def test_ngspice_error_is_shown_whole(tmp_path):
    """ngspice's "Error on line:" comes with the card it names and its reason (it was cut at the colon)."""
    bad = tmp_path / "bad.lib"
    bad.write_text(".subckt BAD 1 2 3 4 5\nR1 1 5 1k\nS1 5 0 1 2 NOSUCH\n.ends\n")
    with pytest.raises(VendorModelError, match=r"ngspice: Error on line: s\.x1\.x1\.s1 \S+ 0 \S+ \S+ nosuch "
                                               r"Unable to find definition of model nosuch$"):
        check_loads(vendor_opamp(f"{bad}:BAD"))


@pytest.mark.ngspice
@pytest.mark.parametrize("mode, loads", [("", False), ("ps", False), ("psa", True)])
def test_pspice_syntax_loads_in_psa_mode_only(mode, loads):
    """The PSpice fixture (VSWITCH, if()) inlined into the deck: ngspice 39's ps mode translates only included
    files ('no such function if'), psa the cards too; the model's GBW is the Boyle model's 3 MHz (within 1 %)."""
    from dataclasses import replace
    from pathlib import Path
    from piezo_smc.circuits.vendor import _load_checks
    oa = vendor_opamp(f"{Path(__file__).parent / 'data' / 'tl07x_pspice.lib'}:TL07X_PSPICE")
    assert oa.compat == "psa"
    if loads:
        assert _load_checks(replace(oa, compat=mode))[0] == pytest.approx(3e6, rel=0.01)
    else:
        with pytest.raises(VendorModelError, match="no such function 'if'"):
            _load_checks(replace(oa, compat=mode))


def test_a_parts_401_file_drops_its_eof_byte_with_a_note():
    from pathlib import Path
    path = Path(__file__).parent / "data" / "tl07x_parts401.mod"
    assert path.read_bytes().endswith(b".ends\r\n\x1a")
    oa = vendor_opamp(f"{path}:TL07X_P401")
    assert oa.notes == (f"{path}:35: control byte 0x1a dropped (a DOS end-of-file mark is one)",)
    assert "\x1a" not in oa.cards and oa.cards.endswith(".ends")
