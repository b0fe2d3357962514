"""The circuit's own noise and drift (circuits/noise.py, circuits/drift.py): the numbers' physics."""

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.drift import TCR, drift, sensitivities
from piezo_smc.circuits.loop_gain import brackets
from piezo_smc.circuits.noise import (BOLTZMANN, SPICE_KELVIN, noise_deck, noise_resistance, position_noise,
                                      sensor_density)
from piezo_smc.circuits.parts import shipped_board
from piezo_smc.compare.run.design import analog_design
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

PLANT = PlantParams()
GAINS = design(PLANT, analog_design(PLANT, DesignSpec(), DesignRule()).spec)
BLOCKS = controller_blocks(PLANT, GAINS)


def _noise_total(tmp_path: Path, lines: list[str], node: str, band: tuple[float, float]) -> float:
    """[V] ngspice's integrated output noise (onoise_total) at `node` of a deck of `lines` over `band`."""
    deck = tmp_path / "n.cir"
    deck.write_text("\n".join(["* noise check", "V1 in 0 dc 0 ac 1", "Rdrive in 0 1 noisy=0", *lines,
                               f".noise v({node}) V1 dec 50 {band[0]:g} {band[1]:g} 1",
                               ".control", "run", "setplot noise2", "print onoise_total", "quit", ".endc", ".end", ""]))
    out = subprocess.run(["ngspice", "-b", deck.name], cwd=tmp_path, capture_output=True, text=True, timeout=60).stdout
    return float(re.search(r"^onoise_total = (\S+)$", out, re.M)[1])


@pytest.mark.ngspice
def test_a_lone_resistor_is_4kTR_and_the_equivalent_of_a_density_gives_it_back(tmp_path):
    """ngspice's thermal noise of a lone 10 kohm over 1 Hz..10 kHz is sqrt(4 k T R B) at the constants noise.py
    uses (27 C); the resistor `noise_resistance` makes for 18 nV/rtHz gives 18 nV/rtHz."""
    assert shutil.which("ngspice")
    band = (1.0, 1e4)
    r = 10e3
    got = _noise_total(tmp_path, [f"R1 out 0 {r:g}"], "out", band)
    assert got == pytest.approx(math.sqrt(4 * BOLTZMANN * SPICE_KELVIN * r * (band[1] - band[0])), rel=1e-3)
    en = 18e-9
    got = _noise_total(tmp_path, [f"R1 out 0 {noise_resistance(en):.9g}"], "out", band)
    assert got == pytest.approx(en * math.sqrt(band[1] - band[0]), rel=1e-3)


@pytest.mark.ngspice
def test_the_decks_sensor_noise_has_the_sensors_rms(tmp_path):
    """The noise deck's own sensor lines (white density through the RC at the sensor bandwidth f_c): over
    1 Hz..100 f_c the rms is S sigma sqrt(2/pi atan(100)), 0.3 % short of S sigma."""
    lines = [ln for ln in noise_deck(PLANT, GAINS).splitlines() if ln.split(" ")[0] in ("Rsensor", "Ensensor", "Rnz", "Cnz")]
    assert len(lines) == 4
    n = PLANT.sensor
    got = _noise_total(tmp_path, lines, "nz", (1.0, 100 * n.bandwidth_hz))
    expected = n.sensitivity * n.noise_rms * math.sqrt(2 / math.pi * (math.atan(100) - math.atan(1 / n.bandwidth_hz)))
    assert got == pytest.approx(expected, rel=2e-3)
    assert sensor_density(PLANT) ** 2 * math.pi * n.bandwidth_hz / 2 == pytest.approx((n.sensitivity * n.noise_rms) ** 2)


@pytest.mark.ngspice
def test_the_position_noise_follows_the_sensor_at_low_frequency_and_the_circuit_sits_far_below():
    """At 1 Hz the loop makes x follow the measured position, so the sensor's share of the stage's noise is
    its own density over S (T(0) = 1, within 1 %); an ideal op-amp adds no noise; the TL07x's datasheet
    input noise does, and the whole circuit stays more than 10x below the sensor."""
    pl = brackets(PLANT)["a=0"]
    tl = position_noise(pl, GAINS, "tl07x")
    ideal = position_noise(pl, GAINS, "ideal")
    assert tl.density["sensor"][0] == pytest.approx(sensor_density(PLANT) / PLANT.sensor.sensitivity, rel=1e-2)
    assert np.all(ideal.density["op-amps"] == 0) and tl.rms("op-amps") > 0
    assert tl.rms("resistors") == pytest.approx(ideal.rms("resistors"), rel=0.05)
    assert tl.rms("controller") == pytest.approx(math.hypot(tl.rms("resistors"), tl.rms("op-amps")), rel=1e-9)
    assert 10 * tl.rms("controller") < tl.rms("sensor") < PLANT.sensor.noise_rms


@pytest.mark.ngspice
def test_sens_gives_the_subtractors_ratio_sensitivity():
    """x = x_d (1 + d/2) / (1 + d) when R4 (or R1) moves by d: d(x_d - x)/d(ln R4) = x_d / 2, R3 and R2 the
    opposite; the network's four sum to zero (its common drift cancels)."""
    x_d = 20e-6
    sens = sensitivities(PLANT, GAINS, shipped_board(BLOCKS).values, x_d)
    sub = {p: sens[("subtractor", p)] for p in ("R1", "R2", "R3", "R4")}
    for p, sign in (("R1", 1), ("R4", 1), ("R2", -1), ("R3", -1)):
        assert sub[p] == pytest.approx(sign * x_d / 2, rel=1e-2), p
    assert abs(sum(sub.values())) < 1e-3 * x_d
    assert len(sens) == sum(p.kind == "R" for b in BLOCKS for p in b.parts)


@pytest.mark.ngspice
def test_drift_is_tcr_times_sensitivity_over_the_span():
    board = shipped_board(BLOCKS)
    assert {s.series for s in board.specs.values()} <= set(TCR)          # every part's series has its figures
    d = drift(PLANT, GAINS, board, 20e-6, (0.0, 50.0))
    assert d.span == 25.0
    loose = [r for r in d.rows if r.block != "subtractor"]
    assert all(r.worst == pytest.approx(abs(r.sensitivity) * r.tcr * 25.0) for r in loose)
    wider = drift(PLANT, GAINS, board, 20e-6, (-25.0, 75.0))
    assert wider.parts == pytest.approx(2 * d.parts, rel=1e-9) and wider.offsets == pytest.approx(2 * d.offsets)
