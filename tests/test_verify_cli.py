"""`piezo-smc verify`: one-line errors for vendor models and tolerances; the output folder (BOM, loop gain,
schematics) with a vendor model given by path."""

import csv

import pytest

from piezo_smc.circuits.netlist_files import BOYLE_LIB
from piezo_smc.circuits.vendor import write_boyle_lib
from piezo_smc.compare.cli.main import main


def _one_line_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("piezo-smc: error: "), err
    return code, err


@pytest.mark.parametrize("argv, words", [
    (["verify", "--opamp", "/nonexistent/x.lib:X"], "does not exist"),
    (["verify", "--opamp", "tests/conftest.py:X"], "starts no SPICE card"),
    (["verify", "--opamp", "nope"], "unknown op-amp model"),
    (["verify", "--tolerance", "R=5"], "write R=1%,C=5%"),
    (["run", "--opamp", "/nonexistent/x.lib:X", "--realizations", "analog"], "does not exist"),
])
def test_bad_verify_input_is_one_line_exit_2(capsys, tmp_path, argv, words):
    code, err = _one_line_error(capsys, argv + ["--out", str(tmp_path / "o")])
    assert code == 2 and words in err and not (tmp_path / "o").exists()


def test_wrong_pin_count_is_one_line(capsys, tmp_path):
    lib = write_boyle_lib(tmp_path / BOYLE_LIB)
    code, err = _one_line_error(capsys, ["verify", "--opamp", f"{lib}:TL07X_BOYLE", "--pins", "in+,in-,out"])
    assert code == 2 and "has 5 ports" in err and "--pins" in err


@pytest.mark.ngspice
@pytest.mark.slow
def test_verify_with_a_vendor_model_writes_its_folder(capsys, tmp_path):
    lib = write_boyle_lib(tmp_path / BOYLE_LIB)
    out = tmp_path / "v"
    assert main(["verify", "--opamp", f"{lib}:TL07X_BOYLE", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "blocks: PASS" in text and "Loop gain broken at the HV-amplifier input" in text
    rows = list(csv.DictReader((out / "bom.csv").open()))
    opamps = [r for r in rows if r["series"] == "op-amp"]
    assert len(opamps) == 4 and opamps[-1]["value"].endswith("vendor model TL07X_BOYLE")     # in the quads' sections
    assert (out / "loop_gain.png").stat().st_size > 10_000
    assert (out / "schematics" / "controller.svg").is_file() and (out / "bom.md").read_text().startswith("| designator")


def _edited_bom(tmp_path, designator, value):
    """verify's own bom.csv (the shipped board) with one value changed."""
    from piezo_smc.compare.run import verification as vf
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.pea import PlantParams
    plant = PlantParams()
    path, _ = vf.write_bom(tmp_path, plant, analog_design(plant, DesignSpec(), DesignRule()).spec)
    rows = [[value if r[0] == designator and k == 1 else c for k, c in enumerate(r)] for r in csv.reader(path.open())]
    mine = tmp_path / "my_bom.csv"
    with mine.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return mine


def test_run_parts_needs_the_analog_realization(capsys, tmp_path):
    mine = _edited_bom(tmp_path, "R16", "19.64 kohm")
    code, err = _one_line_error(capsys, ["run", "--parts", str(mine), "--realizations", "ideal",
                                         "--experiments", "yannier-fig8", "--out", str(tmp_path / "o")])
    assert code == 2 and "--parts" in err and not (tmp_path / "o").exists()
