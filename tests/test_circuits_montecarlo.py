"""Drawn parts, the loop they build (realized block TFs), the worst-case corners and the BOM."""

import csv

import numpy as np
import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import HEADERS, bom_lines, write_bom_csv
from piezo_smc.circuits.montecarlo import corners, draw_parts, nominal, realized_ms, realized_poles, realized_response
from piezo_smc.circuits.opamps import SPREADS
from piezo_smc.circuits.parts import DEFAULT_TOLERANCE, Board, PartSpec, parse_tolerance, shipped_board
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.smc_dob import controller, design, loop_poles
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

PLANT = PlantParams()
GAINS = design(PLANT)
BLOCKS = controller_blocks(PLANT, GAINS)
BOARD = shipped_board(BLOCKS)
#: every part loose (the subtractor's four resistors too), as before the matched network
LOOSE = Board(BOARD.values, {k: PartSpec(DEFAULT_TOLERANCE[k[1][0]], "") for k in BOARD.specs}, "loose")


def test_parse_tolerance():
    assert parse_tolerance("R=0.1%,C=2%") == {"R": 0.001, "C": 0.02}
    assert parse_tolerance("C=0.1") == {"C": 0.1}
    board = BOARD.with_tolerance({"R": 0.001})
    assert board.specs[("gain_k", "R1")].tolerance == 0.001 and board.specs[("subtractor", "R1")].match == "N1"
    for bad in ("R=1", "L=1%", "R=x%", "R=60%"):
        with pytest.raises(ParameterError, match="R=1%,C=5%"):
            parse_tolerance(bad)


def test_draws_are_seeded_and_within_their_spreads():
    a, b = draw_parts(BLOCKS, 20, 7, BOARD, "tl07x"), draw_parts(BLOCKS, 20, 7, BOARD, "tl07x")
    assert [d.values for d in a] == [d.values for d in b]
    spread, typ = SPREADS["tl07x"], resolve_opamp("tl07x").gbw
    for d in a:
        for blk, part, value, dev in d.deviations(BLOCKS):
            assert abs(dev) <= BOARD.specs[(blk, part)].tolerance * (1 + 1e-9) + BOARD.specs[(blk, part)].ratio
        assert all(spread.gbw_range[0] * typ <= g <= spread.gbw_range[1] * typ for g in d.gbw.values())
        assert all(abs(v) <= spread.offset_max for v in d.offset.values())
    assert draw_parts(BLOCKS, 1, 7, BOARD, "ideal")[0].gbw == {}     # no spread on the ideal model


@pytest.mark.slow
def test_realized_nominal_loop_is_the_laws_loop():
    values = nominal(BLOCKS).values
    f = np.array([10.0, 300.0, 2000.0])
    law = controller(GAINS)
    c_law = np.array([complex(law(2j * np.pi * fk)[0, 1]) for fk in f]) / PLANT.sensor.sensitivity
    # E96/E12 rounding of the weights (<= 0.6 %) and the differentiators' 200 kHz poles, over the path
    assert np.max(np.abs(realized_response(BLOCKS, values, f) / c_law - 1)) < 0.02
    for a in (0.0, PLANT.stage.bw_alpha):
        slowest = np.max(realized_poles(PLANT, BLOCKS, values, a).real)
        assert slowest == pytest.approx(np.max(loop_poles(PLANT, GAINS, a).real), rel=0.01)


@pytest.mark.slow
def test_the_corners_are_worse_than_nominal_and_than_any_draw():
    from piezo_smc.circuits.montecarlo import tracking_error
    slopes = (0.0, PLANT.stage.bw_alpha)
    ms, up, down = corners(PLANT, BLOCKS, LOOSE, "tl07x")
    assert realized_ms(PLANT, BLOCKS, ms.values, slopes) > realized_ms(PLANT, BLOCKS, nominal(BLOCKS).values, slopes)
    assert all(g == pytest.approx(SPREADS["tl07x"].gbw_range[0] * resolve_opamp("tl07x").gbw) for g in ms.gbw.values())
    # the tracking corners' 1 Hz error beats 50 draws of the same parts (first order in ~1 % moves: a few % slack)
    worst = max(abs(tracking_error(PLANT, BLOCKS, d.values)) for d in draw_parts(BLOCKS, 50, 2, LOOSE, "ideal"))
    assert min(abs(tracking_error(PLANT, BLOCKS, c.values)) for c in (up, down)) > worst


def test_bom_counts_every_part_and_packs_quads(tmp_path):
    lines = bom_lines(BLOCKS, LOOSE, "tl07x")
    parts = [ln for ln in lines if ln.part]
    packages = [ln for ln in lines if ln.series == "op-amp"]
    assert sum(ln.count for ln in parts) == sum(len(b.parts) for b in BLOCKS)
    assert len(BLOCKS) == 13 and len(packages) == 4 and packages[0].designator == "U1A, U1B, U1C, U1D"
    op27 = bom_lines(BLOCKS, LOOSE, "op27")
    assert sum(ln.series == "op-amp" for ln in op27) == 13 and not any("unused" in ln.series for ln in op27)
    rows = list(csv.reader(write_bom_csv(tmp_path / "bom.csv", lines).open()))
    assert rows[0] == list(HEADERS) and len(rows) == len(lines) + 1
    assert {r[3] for r in rows[1:len(parts) + 1]} == {"1 %", "5 %"}


@pytest.mark.slow
def test_a_subtractor_mismatch_is_a_tracking_gain_error():
    from piezo_smc.circuits.montecarlo import gain_error_parts, tracking_error
    values = nominal(BLOCKS).values
    assert abs(tracking_error(PLANT, BLOCKS, values)) < 1e-4          # equal E96 resistors: no gain error
    r4 = values["subtractor"]["R4"] * 1.01
    drawn = {**values, "subtractor": {**values["subtractor"], "R4": r4}}
    g1, g2 = 0.5 * (1 + 1.01), 1.01                                          # xd and xm gains of the subtractor
    assert -tracking_error(PLANT, BLOCKS, drawn).real == pytest.approx(g1 / g2 - 1, abs=2e-4)
    assert gain_error_parts(PLANT, BLOCKS, drawn, top=1)[0][:2] == ("subtractor", "R4")
