"""`piezo-smc board`: the board a builder holds - its KiCad netlist, schematics, and its own noise and
drift (`circuits.pcb`, `circuits.noise`, `circuits.drift`), written into a staging folder."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.drift import drift
from piezo_smc.circuits.loop_gain import brackets
from piezo_smc.circuits.noise import position_noise
from piezo_smc.circuits.parts import Board
from piezo_smc.circuits.pcb import write_kicad_netlist
from piezo_smc.circuits.schematics import write_schematics
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.report import board as words
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

#: The experiment whose largest x_d the static error holds (the paper's largest analog sine).
DRIFT_EXPERIMENT = "yannier-fig8"
#: Files `write_board` writes.
FILES = ("board.net", "noise.csv", "noise.png", "drift.csv", "board.md", "schematics/")


def drift_reference() -> float:
    """[m] The largest |x_d| of `DRIFT_EXPERIMENT`'s reference."""
    e = EXPERIMENTS[DRIFT_EXPERIMENT]
    return float(np.max(np.abs(e.reference(np.linspace(0.0, e.duration, 20001)))))


def write_board(stage: Path, plant: PlantParams, spec: DesignSpec, board: Board, noise_opamps: tuple[str, ...],
                range_c: tuple[float, float]) -> str:
    """Write `FILES` into `stage`; return the summary text."""
    gains = design(plant, spec)
    blocks = controller_blocks(plant, gains)
    write_kicad_netlist(stage / "board.net", blocks, board)
    write_schematics(stage / "schematics", plant, spec)
    pl = brackets(plant)["a=0"]
    results = [position_noise(pl, gains, oa, board.values, "a=0") for oa in noise_opamps]
    with (stage / "noise.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["opamp", "frequency_hz"] + [f"{g}_m_per_rthz" for g in words.GROUPS])
        for r in results:
            for k, f in enumerate(r.frequency):
                w.writerow([r.opamp, f"{f:.6g}"] + [f"{r.density[g][k]:.6g}" for g in words.GROUPS])
    words.noise_figure(stage / "noise.png", results)
    d = drift(plant, gains, board, drift_reference(), range_c)
    with (stage / "drift.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows(words.drift_rows(d))
    text = "\n\n".join([f"Board: {board.source}; KiCad netlist board.net (4 TL074, their supply and decoupling, "
                        "connectors J1-J4, test points)", words.noise_text(results), words.drift_text(d)])
    (stage / "board.md").write_text(text + "\n")
    return text
