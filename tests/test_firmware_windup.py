"""Windup: the saturation experiment of the firmware law (discrete/firmware.py) against the paper's.

The stage holds 60 um; the reference then jumps beyond the stroke (110 um; `plants.pea.stroke` tops
out below it) for a spell, the loop sits at the DAC's +10 V rail, and the reference comes back to
60 um. Recovery time: from the reference's return to the last instant the error exceeds
`RECOVERED` (1 um, 1.7 % of the step back). The rule's 10 kHz designs, noise seed 1, exact plant;
measured 2026-12-22 (recovery paper / firmware [ms]): a 20 ms spell, euler 130 / 74, tustin 112 / 15;
a 100 ms spell: the paper's law never recovers (rail to rail to the end of the run), the
firmware law in 74 / 15 ms, as after the short spell.
"""

import numpy as np
import pytest

from piezo_smc.discrete.converters import DAC
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.plants.pea import PlantParams, stroke
from test_codegen import _spec

PLANT = PlantParams()
HOLD, BEYOND, START = 60e-6, 110e-6, 0.05          # [m], [m], [s]
RECOVERED = 1e-6                                   # [m] error band that counts as recovered
DURATION = 0.6                                     # [s]


def _run(method, spell, firmware):
    """(recovery time [s] or None when the error never settles, share of the spell at the top DAC code)."""
    def reference(t):
        t = np.asarray(t)
        return np.where((t >= START) & (t < START + spell), BEYOND, HOLD)
    r = simulate_dsp(reference, DURATION, PLANT, _spec(method), method=method, firmware=firmware)
    back = START + spell
    after = r.time >= back
    late = np.flatnonzero(after & (np.abs(r.reference - r.position) > RECOVERED))
    recovery = None if late.size == 0 or r.time[late[-1]] > DURATION - 0.1 else r.time[late[-1]] - back
    at_rail = np.mean(r.control[(r.time >= START) & (r.time < back)] >= DAC().top)
    return (0.0 if late.size == 0 else recovery), at_rail


def test_the_reference_is_beyond_the_stroke():
    assert BEYOND > stroke(PLANT)[1] > HOLD


@pytest.mark.parametrize("method", ["euler", "tustin"])
def test_anti_windup_recovers_faster_after_a_spell_at_the_rail(method):
    paper, paper_rail = _run(method, 0.02, False)
    fw, fw_rail = _run(method, 0.02, True)
    assert paper_rail > 0.5 and fw_rail > 0.5                    # both saturated most of the spell
    assert paper is not None and fw is not None
    assert fw < 0.7 * paper                                      # measured 0.57 (euler), 0.13 (tustin)


def test_after_a_long_spell_only_the_firmware_law_recovers():
    """100 ms at the rail: the paper's integrator and observer wind up until the loop goes rail to rail."""
    paper, _ = _run("euler", 0.1, False)
    fw, _ = _run("euler", 0.1, True)
    assert paper is None
    assert fw is not None and fw < 0.15
