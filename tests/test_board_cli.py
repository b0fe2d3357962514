"""`piezo-smc board`: what it writes, and what it refuses before simulating anything."""

import re

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.board import FILES


@pytest.mark.ngspice
def test_board_writes_the_netlist_noise_and_drift(tmp_path, capsys):
    out = tmp_path / "board"
    assert main(["board", "--out", str(out), "--temperature", "0..50"]) == 0
    for name in FILES:
        assert (out / name.rstrip("/")).exists(), name
    text = capsys.readouterr().out
    noise = re.search(r"tl07x, bracket a=0: circuit ([\d.]+) nm .* beside the sensor's ([\d.]+) nm", text)
    assert noise and 0 < float(noise[1]) < float(noise[2])
    assert "rms over 1 Hz - 100 kHz" in text and "Static error over 0..50 C" in text
    assert (out / "board.md").read_text().strip() in text
    assert (out / "board.net").read_text().startswith("(export")
    assert len((out / "drift.csv").read_text().splitlines()) == 1 + 33            # a row per resistor


def test_board_refuses_a_folder_of_someone_elses_before_simulating(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    assert main(["board", "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    assert "piezo-smc did not write" in capsys.readouterr().err


@pytest.mark.parametrize("args, words", [(["--temperature", "50..0"], "LOW < HIGH"),
                                         (["--noise-opamp", "nosuch"], "unknown op-amp model")])
def test_board_refuses_bad_options(tmp_path, capsys, args, words):
    with pytest.raises(SystemExit) as exc:
        exit_code = main(["board", *args, "--out", str(tmp_path / "b")])
        raise SystemExit(exit_code)
    assert exc.value.code == 2 and words in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
