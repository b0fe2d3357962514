"""The board as data: the BOM written and read back, bad rows refused one line each, matched draws,
the error taken apart, the loop-gain decks under plain `ngspice -b`."""

import csv
import re

import numpy as np
import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import bom_lines, differences, netlist_names, read_bom, write_bom_csv
from piezo_smc.circuits.parts import SUBTRACTOR_NETWORK, Board, PartSpec, draw_values, shipped_board
from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.design import analog_design
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

PLANT = PlantParams()
SPEC = analog_design(PLANT, DesignSpec(), DesignRule()).spec          # the frozen circuit, as verify uses it
BLOCKS = controller_blocks(PLANT, design(PLANT, SPEC))
BOARD = shipped_board(BLOCKS)


def _rows(tmp_path, board=BOARD):
    path = write_bom_csv(tmp_path / "bom.csv", bom_lines(BLOCKS, board))
    return path, list(csv.reader(path.open()))


def _write(path, rows):
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


def test_the_bom_reads_back_as_the_same_board(tmp_path):
    path, rows = _rows(tmp_path)
    again = read_bom(path, BLOCKS)
    assert again.values == BOARD.values and again.specs == BOARD.specs and differences(BLOCKS, again) == []
    designators = [r[0] for r in rows[1:]]
    assert "U4B, U4C, U4D" in designators                     # 13 op-amps in four quads: three sections tied off
    supply = [r for r in rows[1:] if r[7] == "supply"]
    assert len(supply) == 2 * 4 + 2 and {r[1] for r in supply} == {"100 nF", "10 uF"}
    network = [r for r in rows[1:] if r[5] == SUBTRACTOR_NETWORK[2]]
    assert [r[8] for r in network] == list(SUBTRACTOR_NETWORK[1]) and {r[6] for r in network} == {"0.01 %"}


def test_an_edited_value_and_tolerance_are_read(tmp_path):
    path, rows = _rows(tmp_path)
    r6 = next(r for r in rows if r[0] == "R6")
    r6[1], r6[3], r6[4] = "37.5k", "0.1%", "gauss 3 sigma"                # 35.7 k + 5 %, another notation
    board = read_bom(_write(path, rows), BLOCKS)
    assert differences(BLOCKS, board) == [("R6", "diff_e1", "Rf", 35.7e3, 37.5e3)]
    assert board.specs[("diff_e1", "Rf")] == PartSpec(0.001, "E96 1 % metal film", "gauss", 3.0)


def _edit(rows, designator, column, value):
    return [[value if (r[0] == designator and k == column) else c for k, c in enumerate(r)] for r in rows]


@pytest.mark.parametrize("change, words", [
    (lambda rows: _edit(rows, "R6", 0, "R99"), "line 8: unknown designator 'R99'"),
    (lambda rows: [r for r in rows if r[0] != "R7"], "no row for R7"),
    (lambda rows: _edit(rows, "R6", 1, "0 kohm"), "R6.*value must be > 0"),
    (lambda rows: _edit(rows, "R6", 1, "-35.7 kohm"), "R6.*not a value"),
    (lambda rows: _edit(rows, "R6", 1, "35.7 ohm"), r"R6.*0\.001x the designed"),
    (lambda rows: _edit(rows, "R6", 1, "5.6 nF"), "R6.*is a capacitance"),
    (lambda rows: _edit(rows, "R6", 3, "50 %"), "R6.*tolerance '50 %'"),
    (lambda rows: _edit(rows, "R6", 4, "lognormal"), "R6.*distribution 'lognormal'"),
    (lambda rows: _edit(rows, "R1", 6, "0.1 %"), "matched group 'N1' lists match tolerances 0.01 %, 0.1 %"),
    (lambda rows: [r + ["x"] if r[0] == "R6" else r for r in rows], "line 8: 11 fields"),
    (lambda rows: rows + [rows[7]], "R6 is also on line 8"),
    (lambda rows: [["part", "value"]] + rows[1:], "no column 'designator'"),
])
def test_a_bad_row_is_one_line_naming_it(tmp_path, change, words):
    path, rows = _rows(tmp_path)
    with pytest.raises(ParameterError, match=words):
        read_bom(_write(path, change(rows)), BLOCKS)


def test_a_malformed_csv_is_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text('designator,value,tolerance\n"R1,20k\n')               # a quote never closed
    with pytest.raises(ParameterError, match="not a CSV file"):
        read_bom(bad, BLOCKS)


def test_verify_refuses_a_bad_parts_file_in_one_line_exit_2(tmp_path, capsys):
    path, rows = _rows(tmp_path)
    bad = _write(tmp_path / "bad.csv", _edit(rows, "R6", 3, "50 %"))
    assert main(["verify", "--parts", str(bad), "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "R6" in err and not (tmp_path / "v").exists()
    assert main(["verify", "--parts", str(tmp_path / "none.csv"), "--out", str(tmp_path / "v")]) == 2
    assert "cannot read it" in capsys.readouterr().err


def test_a_matched_network_keeps_its_ratios_and_draws_are_seeded():
    rng = np.random.default_rng(3)
    block, members, _, absolute, ratio, _ = SUBTRACTOR_NETWORK
    gauss = Board(BOARD.values, {k: (PartSpec(0.01, "", "gauss", 2.0) if not s.match else s)
                                 for k, s in BOARD.specs.items()}, "test")
    for _ in range(200):
        v = draw_values(gauss, rng)
        sub = [v[block][m] / BOARD.values[block][m] for m in members]
        assert abs(sub[0] - 1) <= absolute + 1e-12 and max(sub) / min(sub) - 1 <= ratio * (1 + 1e-9)
        assert all(abs(v[b][r] / BOARD.values[b][r] - 1) <= 0.01 + 1e-12 for b, r in BOARD.specs if b != block)
    assert draw_values(BOARD, np.random.default_rng(5)) == draw_values(BOARD, np.random.default_rng(5))


def test_the_error_is_taken_apart_into_static_gain_and_dynamic():
    from piezo_smc.compare.run.verification import error_parts
    t = np.arange(0, 1.5, 1e-5)
    xd = 17.8e-6 * (1 - np.cos(2 * np.pi * t))
    wiggle = 2e-9 * np.sin(2 * np.pi * 7 * t)
    static, gain, dynamic = error_parts(t, xd, -150e-9 + 1e-3 * (xd - xd[t >= 0.5].mean()) + wiggle, 0.5)
    assert static == pytest.approx(-150e-9, abs=0.1e-9) and gain == pytest.approx(1e-3, rel=1e-3)
    assert dynamic == pytest.approx(4e-9, rel=0.01)


def test_the_netlists_name_parts_by_their_designators():
    from piezo_smc.circuits.closed_loop import controller_netlist
    text = controller_netlist(BLOCKS, "tl07x")
    names = netlist_names(BLOCKS)
    assert names["diff_e1"] == {"Rin": "R5", "Cin": "C1", "Rf": "R6", "Cf": "C2", "X1": "XU1B"}
    assert "\nR5 in a 1430\n" in text and "\nXU4A 0 n out oa_tl07x\n" in text and "\nRin in " not in text


@pytest.mark.ngspice
def test_the_loop_gain_decks_measure_verifys_margins(tmp_path):
    from piezo_smc.circuits.loop_gain import brackets, circuit_loop_gain, margins
    from piezo_smc.circuits.netlist_files import MARK, decks
    from piezo_smc.circuits.ngspice import run_batch
    from piezo_smc.compare.run.output import replace_files
    replace_files(tmp_path, decks(PLANT, SPEC), MARK)
    gains = design(PLANT, SPEC)
    for (name, pl), stem in zip(brackets(PLANT).items(), ("loop_gain_a0", "loop_gain_aA")):
        out = run_batch(tmp_path / f"{stem}.cir", timeout=120)
        got = {k: float(v) for k, v in re.findall(r"^(pm_deg|gm|ms) = (\S+)$", out, re.MULTILINE)}
        m = margins(*circuit_loop_gain(pl, gains, "tl07x"))
        # both read the same 40-per-decade sweep; .meas interpolates linearly in f, margins() in log f:
        # over one 6 % step of a smooth phase that is below 0.01 deg and 0.1 % of the gain
        assert got["pm_deg"] == pytest.approx(m.pm, abs=0.01), name
        assert got["gm"] == pytest.approx(m.gm_up, rel=1e-3) and got["ms"] == pytest.approx(m.ms, rel=1e-3), name


def test_exactly_ten_times_off_is_at_the_bound_not_beyond():
    """56 nF for the designed 5.6 nF is exactly 10x (10.000000000000002 in floating point): accepted; a hair
    beyond, and a tenth below the tenth, refused."""
    from piezo_smc.circuits.parts import check_value, parse_value
    designed = 5.6e-9
    check_value(parse_value("56 nF", "C"), designed, "C")
    check_value(parse_value("560 pF", "C"), designed, "C")
    for beyond in ("56.1 nF", "559 pF"):
        with pytest.raises(ValueError, match="more than 10x off"):
            check_value(parse_value(beyond, "C"), designed, "C")


def test_a_value_off_its_e_series_is_a_warning_with_its_neighbours():
    """7.0 k and 18.8 k are in no E96 (nor the shipped board's E12 for C): one warning each, naming the part and
    the nearest values; the shipped board has none."""
    from dataclasses import replace
    from piezo_smc.circuits.verify import off_series
    assert off_series(BLOCKS, BOARD) == []
    values = {b: dict(v) for b, v in BOARD.values.items()}
    values["phi_summer"]["R1"], values["gain_k"]["Rf"] = 7.0e3, 18.8e3
    lines = off_series(BLOCKS, replace(BOARD, values=values))
    assert lines == ["warning: R11 (phi_summer.R1) 7 kohm is not an E96 value (nearest 6.98 kohm, 7.15 kohm): a part "
                     "you can order?",
                     "warning: R16 (gain_k.Rf) 18.8 kohm is not an E96 value (nearest 18.7 kohm, 19.1 kohm): a part "
                     "you can order?"]


def test_a_quantitys_tolerance_is_what_the_loop_sees():
    """A gain moves the response by its own error (1 %); a pole at f_p by e x/sqrt(1 + x^2), x = 20 kHz/f_p:
    the differentiators' f_f at 200 kHz may move 10 %, their f_d at 20 kHz 1.41 %."""
    from piezo_smc.circuits.verify import TOL_MAG, quantity_tolerance
    assert quantity_tolerance("weight e", -1.5, "V/V") == TOL_MAG
    assert quantity_tolerance("Td = Rf Cin", 2e-4, "s") == TOL_MAG
    assert quantity_tolerance("f_f = 1/(2 pi Rf Cf)", 2e5, "Hz") == pytest.approx(0.1005, rel=1e-3)
    assert quantity_tolerance("f_d = 1/(2 pi Rin Cin)", 2e4, "Hz") == pytest.approx(0.01414, rel=1e-3)
    tau = 1 / (2 * np.pi * 2e4)
    assert quantity_tolerance("time constant Rf Cf", tau, "s") == pytest.approx(0.01414, rel=1e-3)


def test_formula_cells_are_quoted_and_round_trip():
    from piezo_smc.circuits.bom import from_spreadsheet, spreadsheet_safe
    for cell in ("=HYPERLINK(\"x\")", "+1+2", "-2+3", "@SUM(A1)", "=cmd|' /C calc'!A0"):
        assert spreadsheet_safe(cell) == "'" + cell and from_spreadsheet(spreadsheet_safe(cell)) == cell
    for cell in ("E96 1 % metal film", "-", "'quoted by the user", ""):
        assert spreadsheet_safe(cell) == cell and from_spreadsheet(cell) == cell
