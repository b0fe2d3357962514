"""The ngspice behavioural plant against the numeric plant of plants.pea on the same open-loop input."""

import numpy as np
import pytest

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.closed_loop import TRAN_OPTIONS
from piezo_smc.circuits.plant_circuit import plant_subckt
from piezo_smc.plants.pea import PlantParams, simulate_open_loop

pytestmark = pytest.mark.ngspice

DURATION = 0.5
# Input [V]: a 2 Hz swing (drives the Bouc-Wen loop) plus 300 Hz that excites the stage dynamics.
U_EXPR = "4*(1-cos(2*pi*2*time))+0.5*sin(2*pi*300*time)"


def u_of(t):
    return 4 * (1 - np.cos(2 * np.pi * 2 * t)) + 0.5 * np.sin(2 * np.pi * 300 * t)


def test_plant_matches_numeric():
    plant = PlantParams()
    text = "\n".join(["* plant vs numeric", plant_subckt(plant), f"Bu u 0 V={U_EXPR}",
                      "Xplant u xs xum pea_plant", TRAN_OPTIONS, f".tran 1e-6 {DURATION} 0 5e-6 uic"])
    vec = ngspice.run(text, ["time", "v(xum)", "v(xs)"], deck="plant_vs_numeric.cir")
    dt = 1e-6
    t = np.arange(round(DURATION / dt)) * dt
    states = simulate_open_loop(plant, u_of(t + dt / 2), dt, step=dt)   # midpoint hold: 2nd-order accurate
    x_num = states[:, 0]
    x_ng = np.interp(t, vec["time"], vec["v(xum)"]) * 1e-6
    pp = np.ptp(x_num)
    # Tolerance from the solvers: ngspice reltol 1e-3 on a ~7 um swing; RK4 at 1 us is exact to < 1 pm.
    # 0.1 % of the pp (7 nm) is the reltol scale; the hysteresis makes a pure linear check meaningless,
    # so the check is on the full nonlinear plant.
    assert pp > 5e-6
    err = np.max(np.abs(x_ng - x_num))
    assert err < 1e-3 * pp, f"max |x_ngspice - x_numeric| = {err * 1e9:.2f} nm of {pp * 1e6:.2f} um pp"
    xs_num = states[:, 4] * plant.sensor.sensitivity
    xs_ng = np.interp(t, vec["time"], vec["v(xs)"])
    assert np.max(np.abs(xs_ng - xs_num)) < 1e-3 * np.ptp(xs_num)
