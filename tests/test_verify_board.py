"""`piezo-smc verify` as a builder runs it, through the command line in a subprocess: vendor model files as
they come check the frozen board; verdicts that a fault, an unstable loop or a value off its series cannot
turn into PASS; model files and parts files as data."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
#: A Parts-4.01-style file (CR LF, a tab, 0x1A after .ends) and a PSpice-syntax file (VSWITCH, if()): both
#: piezo-smc's own Boyle model of the TL07x (circuits/vendor.py boyle_model), written as those files are.
PARTS401 = f"{DATA / 'tl07x_parts401.mod'}:TL07X_P401"
PSPICE = f"{DATA / 'tl07x_pspice.lib'}:TL07X_PSPICE"
#: The wall time allowed to one verify in these tests [s]: not a timing test, the bound of a hang (a FIFO
#: opened for reading blocks until a writer comes; none comes).
HANG_S = 600


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=HANG_S)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """A default verify: its stdout and the folder (bom.csv of the shipped board)."""
    out = tmp_path_factory.mktemp("default") / "v"
    done = _cli("verify", "--out", str(out))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    return done.stdout, out


def _edited(bom: Path, folder: Path, designator: str, value: str) -> Path:
    rows = [[value if r[0] == designator and k == 1 else c for k, c in enumerate(r)] for r in csv.reader(bom.open())]
    assert any(r[0] == designator for r in rows)
    mine = folder / f"bom_{designator}.csv"
    with mine.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return mine


@pytest.mark.ngspice
@pytest.mark.slow
def test_the_shipped_board_passes_with_stability_and_ms_lines(default_run):
    """The shipped board: stable (its realized poles in the left half-plane), M_s within the rule's bound, the
    differentiators' f_f (+1.32 % by the E-series) within its own 10 % tolerance: no block at fault."""
    text, _ = default_run
    assert "Closed loop of this board (realized block TFs, ideal op-amps, linear plant): stable" in text
    assert "within the rule's bound 2" in text and "f_f = 1/(2 pi Rf Cf)" not in text.split("Realized vs")[1]
    assert "at fault" not in text and "warning:" not in text and text.rstrip().endswith("verify: PASS")


@pytest.mark.ngspice
@pytest.mark.slow
def test_a_parts_401_file_checks_the_frozen_board_with_bom_csv(default_run, tmp_path):
    """TI's Parts-4.01 layout with its 0x1A: dropped with one warning; the frozen board (designs/analog-tl07x.toml,
    the designators of the quads U1A..U4A kept) with bom.csv of a default run passes."""
    _, folder = default_run
    out = tmp_path / "v"
    done = _cli("verify", "--opamp", PARTS401, "--parts", str(folder / "bom.csv"), "--out", str(out))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    assert done.stderr.count("\n") == 1 and "control byte 0x1a dropped" in done.stderr
    assert "design: the frozen board designs/analog-tl07x.toml, analog circuit (tl07x); each op-amp section " \
        "simulated by the vendor model TL07X_P401" in done.stdout
    assert done.stdout.rstrip().endswith("verify: PASS")
    opamps = [r for r in csv.DictReader((out / "bom.csv").open()) if r["series"] == "op-amp"]
    assert [r["designator"].split(",")[0] for r in opamps] == ["U1A", "U2A", "U3A", "U4A"]
    assert all(r["value"].endswith("vendor model TL07X_P401") for r in opamps)


@pytest.mark.ngspice
@pytest.mark.slow
def test_a_pspice_syntax_model_checks_the_frozen_board(tmp_path):
    """VSWITCH and if() load (ngspice's psa mode: ps translates only included files, the cards are inlined)."""
    done = _cli("verify", "--opamp", PSPICE, "--out", str(tmp_path / "v"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    assert "design: the frozen board" in done.stdout and done.stdout.rstrip().endswith("verify: PASS")


@pytest.mark.ngspice
@pytest.mark.slow
def test_a_redesign_is_named_and_prints_its_gbw(tmp_path):
    """--redesign: the rule on the model's loop, with the GBW measured as the open-loop unity-gain crossover
    (the Boyle model is built for 3 MHz: within 1 %), named as not the frozen board."""
    done = _cli("verify", "--opamp", PARTS401, "--redesign", "--out", str(tmp_path / "v"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    line = next(ln for ln in done.stdout.splitlines() if ln.startswith("design: "))
    assert line.startswith("design: NOT the frozen board designs/analog-tl07x.toml: redesigned by the rule for "
                           "TL07X_P401, GBW 2.98 MHz (its open-loop unity-gain crossover"), line
    assert "Bill of materials (shipped design, redesigned for TL07X_P401: not the frozen board" in done.stdout


@pytest.mark.ngspice
@pytest.mark.slow
def test_c5_a_decade_low_is_unstable_and_fails(default_run, tmp_path):
    """C5 (tau_filter's Cf) at 1 nF instead of 10 nF: the realized loop's poles in the right half-plane."""
    _, folder = default_run
    done = _cli("verify", "--parts", str(_edited(folder / "bom.csv", tmp_path, "C5", "1 nF")), "--out",
                str(tmp_path / "v"))
    assert done.returncode == 1
    assert "linear plant): UNSTABLE: rightmost pole +" in done.stdout and "PASS" not in done.stdout.split("blocks:")[1]
    assert done.stdout.rstrip().splitlines()[-1].startswith("verify: FAIL (") and "closed loop UNSTABLE" in done.stdout


@pytest.mark.ngspice
@pytest.mark.slow
def test_a_differentiator_edit_beyond_its_tolerance_never_passes(default_run, tmp_path):
    """C2 (diff_e1's Cf) x10: f_f -90 %, beyond its 10 % tolerance: a fault, and a failure; on the same board
    R16 (gain_k's feedback resistor 18.7 k) + 5 %: that block named at fault too, from the part read."""
    _, folder = default_run
    mine = _edited(_edited(folder / "bom.csv", tmp_path, "C2", "220 pF"), tmp_path, "R16", "19.64 kohm")
    done = _cli("verify", "--parts", str(mine), "--out", str(tmp_path / "v"))
    assert done.returncode == 1
    assert "-89.868 % (tolerance 10 %)  <- FAULT" in done.stdout
    assert "block at fault (a failure): diff_e1, from C2 (Cf +900.00 %)" in done.stdout
    assert "verify: PASS" not in done.stdout and "blocks: FAIL" in done.stdout
    assert "R16    gain_k.Rf" in done.stdout and "+5.027 %" in done.stdout
    assert "block at fault (a failure): gain_k, from R16 (Rf +5.03 %)" in done.stdout
    assert "verify: FAIL (a block at fault" in done.stdout
    assert "Loop gain broken at the HV-amplifier input" in done.stdout and "Static error at rest" in done.stdout
    rows = {r["designator"]: r for r in csv.DictReader((tmp_path / "v" / "bom.csv").open())}
    assert rows["R16"]["value"] == "19.64 kohm" and rows["C2"]["value"] == "220 pF"     # the board's BOM, as read


def _model(tmp_path: Path, extra: str) -> str:
    """The Parts-4.01 fixture with `extra` card lines inside its subcircuit."""
    head, tail = (DATA / "tl07x_parts401.mod").read_bytes().rsplit(b"\n.ends", 1)
    text = head + b"\n" + extra.encode() + b"\r\n.ends" + tail
    lib = tmp_path / "hostile.mod"
    lib.write_bytes(text)
    return f"{lib}:TL07X_P401"


@pytest.mark.parametrize("card, words", [
    (".model SRC filesource (file=\"{fifo}\" amploffset=[0] amplscale=[1])", "model type 'filesource' is not a "
                                                                             "SPICE primitive"),
    ("A1 %v([1]) src", "'A1' is an XSPICE code-model instance"),
    ("V9 98 0 PWL file=\"{fifo}\"", "names a file (file)"),
    (".model DX2 D(IS=1e-15 input_file=\"{fifo}\")", "names a file (input_file)"),
])
def test_code_models_and_file_cards_are_refused_unopened(tmp_path, card, words):
    """A card that would make ngspice open a file (here a FIFO: an open for reading would hang until the
    test's bound) or run a code model: exit 2 naming the file, line and card, nothing written."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    spec = _model(tmp_path, card.format(fifo=fifo))
    done = _cli("verify", "--opamp", spec, "--out", str(tmp_path / "v"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "hostile.mod:" in done.stderr and words in done.stderr
    assert not (tmp_path / "v").exists()


def test_a_control_byte_inside_a_card_is_refused(tmp_path):
    spec = _model(tmp_path, "R99 98 0 1k\x1a")
    done = _cli("verify", "--opamp", spec, "--out", str(tmp_path / "v"))
    assert done.returncode == 2 and "control byte 0x1a inside a card" in done.stderr


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_parts_that_is_no_regular_file_is_refused_at_once(tmp_path, kind):
    """--parts /dev/zero or a FIFO: exit 2 with one line (read whole, /dev/zero exhausted memory; a FIFO hung)."""
    path = Path("/dev/zero")
    if kind == "fifo":
        path = tmp_path / "parts.csv"
        os.mkfifo(path)
    done = _cli("verify", "--parts", str(path), "--out", str(tmp_path / "v"))
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert f"--parts {path}: not a regular file" in done.stderr and not (tmp_path / "v").exists()


def test_parts_over_the_size_limit_is_refused(tmp_path):
    from piezo_smc.circuits.bom import MAX_BOM_BYTES
    big = tmp_path / "big.csv"
    big.write_text("designator,value,tolerance\n" + "#" * MAX_BOM_BYTES)
    done = _cli("verify", "--parts", str(big), "--out", str(tmp_path / "v"))
    assert done.returncode == 2 and f"over the {MAX_BOM_BYTES} bytes" in done.stderr


@pytest.mark.ngspice
@pytest.mark.slow
def test_formula_cells_are_quoted_and_read_back(default_run, tmp_path):
    """A series cell '=HYPERLINK(...)' and a match group '@SUM(A1)': quoted with an apostrophe in bom.csv and
    bom.md, and that bom.csv fed back gives the same board (the same cells written again: read and written by
    the functions `verify --parts` reads and writes it with, without a second ngspice verify)."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.bom import check_parts_file, read_bom
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.compare.run.verification import write_bom
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec, design
    from piezo_smc.plants.pea import PlantParams
    _, folder = default_run
    rows = list(csv.reader((folder / "bom.csv").open()))
    head = rows[0]
    for r in rows[1:]:
        if r[0] == "R5":
            r[head.index("series")] = '=HYPERLINK("http://x","E96")'
        if r[0] in ("R1", "R2", "R3", "R4"):
            r[head.index("match")] = "@SUM(A1)"
    mine = tmp_path / "formula.csv"
    with mine.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    first, second = tmp_path / "a", tmp_path / "b"
    assert _cli("verify", "--parts", str(mine), "--out", str(first)).returncode == 0
    written = {r["designator"]: r for r in csv.DictReader((first / "bom.csv").open())}
    assert written["R5"]["series"] == '\'=HYPERLINK("http://x","E96")' and written["R1"]["match"] == "'@SUM(A1)"
    md = (first / "bom.md").read_text()
    assert "'=HYPERLINK" in md and "| =" not in md and "'@SUM(A1)" in md
    plant = PlantParams()
    spec = analog_design(plant, DesignSpec(), DesignRule()).spec
    check_parts_file(first / "bom.csv")
    board = read_bom(first / "bom.csv", controller_blocks(plant, design(plant, spec)), "tl07x")
    second.mkdir()
    write_bom(second, plant, spec, "tl07x", board)
    assert (second / "bom.csv").read_text() == (first / "bom.csv").read_text()


@pytest.mark.ngspice
@pytest.mark.slow
def test_the_sensitivity_table_names_the_parts_that_need_0_1_percent(default_run, tmp_path):
    """Every unmatched R at 1 %: the table (no Monte Carlo) names exactly the eight resistors of the PI's and
    the observer's unity positive-feedback pairs (circuits.parts.INTEGRATOR_PARTS) at 0.1 %, and verify fails;
    the shipped board (those at 0.1 %) needs nothing tighter."""
    from piezo_smc.circuits.bom import designators
    from piezo_smc.circuits.parts import INTEGRATOR_PARTS
    from piezo_smc.compare.run.design import analog_design
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec, design
    from piezo_smc.plants.pea import PlantParams
    from piezo_smc.circuits.blocks import controller_blocks
    shipped, _ = default_run
    assert "parts that need a tighter tolerance than the board gives them: none" in shipped
    done = _cli("verify", "--tolerance", "R=1%", "--out", str(tmp_path / "v"))
    assert done.returncode == 1
    plant = PlantParams()
    refs = designators(controller_blocks(plant, design(plant, analog_design(plant, DesignSpec(), DesignRule()).spec)))
    wanted = sorted((refs[(b, r)] for b, parts in INTEGRATOR_PARTS.items() for r in parts), key=lambda d: int(d[1:]))
    line = next(ln for ln in done.stdout.splitlines() if "need a tighter tolerance than the board" in ln)
    assert line.split(": ", 1)[1] == ", ".join(f"{d} 0.1 %" for d in wanted)
    assert f"parts need tighter tolerances ({', '.join(wanted)})" in done.stdout.splitlines()[-1]


@pytest.mark.ngspice
@pytest.mark.slow
def test_a_redesign_on_a_given_gbw_of_3_mhz_is_the_frozen_boards_values(tmp_path):
    """--gbw 3e6 (the TL07x datasheet's): the rule's loop model is then the built-in TL07x's, and its answer
    has the frozen board's every value; the line says the GBW was given, and the design is still named."""
    done = _cli("verify", "--opamp", PARTS401, "--redesign", "--gbw", "3e6", "--out", str(tmp_path / "v"))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    assert ("design: NOT the frozen board designs/analog-tl07x.toml: redesigned by the rule for TL07X_P401, GBW 3 MHz "
            "(given with --gbw); 0 part value(s) differ from it\n") in done.stdout


@pytest.mark.parametrize("argv, words", [
    (["--opamp", PARTS401, "--gbw", "3e6"], "--gbw is the GBW of a redesign's loop model: give it with --redesign"),
    (["--redesign"], "--redesign: the built-in tl07x has its own design already"),
])
def test_redesign_options_out_of_place_are_one_line(tmp_path, argv, words):
    done = _cli("verify", *argv, "--out", str(tmp_path / "v"))
    errors = [ln for ln in done.stderr.splitlines() if not ln.startswith("piezo-smc: warning: ")]
    assert done.returncode == 2 and len(errors) == 1 and words in errors[0]
