"""The analog closed loop against the ideal loop (same law, same plant)."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.circuits.closed_loop import simulate_analog
from piezo_smc.compare.references import Sine
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.result import OUTPUT_STEP
from piezo_smc.plants.pea import PlantParams

pytestmark = pytest.mark.ngspice


@pytest.mark.slow
def test_noise_free_sine_tracks_like_the_ideal_loop():
    plant = PlantParams()
    plant = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
    ref = Sine(35.69e-6, 1.0)
    dur = 0.3
    a = simulate_analog(ref, dur, plant, opamp="ideal")
    i = simulate_ideal(ref, dur, plant)
    assert a.time[1] - a.time[0] == pytest.approx(OUTPUT_STEP)
    assert a.time[-1] == pytest.approx(dur)
    sel = a.time >= 0.1
    # Same law; the circuit differs by E96 rounding (<= 0.6 %) and the differentiators' 200 kHz
    # feedback pole. The noise-free error is ~1 nm, so positions agree within 2 nm.
    assert np.max(np.abs(a.position[sel] - i.position[sel])) < 2e-9
    assert np.ptp(a.error[sel]) < 5e-9
    md = a.metadata
    assert md["realization"] == "analog" and md["opamp"] == "ideal" and md["ngspice"]
    assert md["max_step_s"] > 0 and "C" in md["gains"] and "ngspice" in md["solver"]


def test_bad_options_are_clear():
    with pytest.raises(ValueError, match="unknown op-amp"):
        simulate_analog(Sine(1e-6), 0.01, opamp="lm741")
    with pytest.raises(ValueError, match="duration"):
        simulate_analog(Sine(1e-6), -1.0)
