"""Loop gain: the margin reader on a loop with known margins, and the circuit's loop against the law's."""

import math

import numpy as np
import pytest

from piezo_smc.circuits.loop_gain import brackets, circuit_loop_gain, ideal_loop_gain, margins
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams


def test_margins_of_a_known_loop():
    # L = 2 / (s (s + 1)^2): phase crossover at w = 1 where |L| = 1 -> GM 1.0 ... use k = 0.5: GM = 4
    f = np.logspace(-3, 2, 2000)
    s = 2j * math.pi * f
    L = 0.5 / (s * (s + 1) ** 2)
    m = margins(f, L)
    assert m.gm_up == pytest.approx(4.0, rel=1e-3)
    wc = 0.4239                                       # |L(j wc)| = 1 for k = 0.5
    assert m.crossover == pytest.approx(wc / (2 * math.pi), rel=2e-3)
    assert m.pm == pytest.approx(180 - 90 - 2 * math.degrees(math.atan(wc)), abs=0.1)
    assert m.ms == pytest.approx(np.max(1 / np.abs(1 + L)))


@pytest.mark.ngspice
def test_circuit_loop_is_the_laws_loop_in_band():
    plant = PlantParams()
    gains = design(plant)
    for name, pl in brackets(plant).items():
        f, L = circuit_loop_gain(pl, gains, "tl07x")
        Li = ideal_loop_gain(pl, gains, f)
        band = (f >= 1) & (f <= 2e3)
        # in the control band the circuit is the law within the blocks' 1 % / 1 deg tolerance, compounded
        # over the five stages of the longest path (5 % / 5 deg)
        ratio = L[band] / Li[band]
        assert np.max(np.abs(np.abs(ratio) - 1)) < 0.05, name
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0, name
        mc, mi = margins(f, L), margins(f, Li)
        assert mc.crossover == pytest.approx(mi.crossover, rel=0.02) and mc.pm > 0, name
