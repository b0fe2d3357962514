"""The analog loop gain L(jw), broken at the HV-amplifier input, from ngspice `.ac` on the circuit.

The loop is cut between the controller's output ``uc`` and the amplifier's input ``u`` by a
series ac source (``Vinj u uc dc 0 ac 1``, Middlebrook's voltage injection): the operating point
is that of the *closed* loop at rest, so the PI's integrators (tau filter, observer summation)
and any op-amp offsets settle as in the circuit, and with the amplifier's input drawing no
current the return ratio is exactly ``L = -v(uc) / v(u)`` (L > 0: negative feedback; xd = 0,
no noise). ngspice linearizes the op-amps (A0, GBW, Rout) and the plant's B-sources there, where
Bouc-Wen's h' = A v' makes h = A v: the ``bw_alpha`` plant is the a = A hysteresis bracket and the
same plant with ``bw_alpha = 0`` the a = 0 bracket (`laws.smc_dob.loop_poles`). (Breaking the
loop open instead put a vendor model's small output offset through those integrators onto the
rails, and L read ~0.)

Margins (`margins`) read the sampled response: the phase margin at every gain crossover
|L| = 1 (the smallest), the gain margins at every phase crossover arg L = -180 deg (the
smallest factor above 1 the gain may rise by, and the largest below 1 it may fall by: the PI
makes the loop conditionally stable, L ~ 1/s^2 at low frequency), and the peak sensitivity
M_s = max |1/(1 + L)|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.blocks import CircuitSpec, controller_blocks
from piezo_smc.circuits.bom import named_failure
from piezo_smc.circuits.closed_loop import controller_netlist
from piezo_smc.circuits.plant_circuit import plant_subckt
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.smc_dob import SmcDobGains, controller, linear_plant
from piezo_smc.plants.pea import PlantParams

#: Frequency sweep of the loop gain [Hz] and its density (points per decade).
SWEEP_HZ = (1.0, 1.0e6)
SWEEP_POINTS = 40


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop gain. gm_up, gm_down [1] (inf / 0 when absent), pm [deg],
    crossover [Hz] (where the phase margin is read), ms [1]."""

    gm_up: float
    gm_down: float
    pm: float
    crossover: float
    ms: float

    @property
    def gm_up_db(self) -> float:
        return 20 * math.log10(self.gm_up) if math.isfinite(self.gm_up) else math.inf


def brackets(plant: PlantParams) -> dict[str, PlantParams]:
    """The two hysteresis brackets: label -> plant (a = 0 and a = Bouc-Wen A)."""
    return {"a=0": replace(plant, stage=replace(plant.stage, bw_alpha=0.0)),
            f"a={plant.stage.bw_alpha:g}": plant}


def loop_netlist(plant: PlantParams, gains: SmcDobGains, opamp: str, cs: CircuitSpec = CircuitSpec(),
                 values: dict | None = None, opamps: dict | None = None) -> str:
    """The `.ac` deck of the loop broken at the HV-amplifier input by series injection (module docstring)."""
    blocks = controller_blocks(plant, gains, cs)
    return "\n".join([
        "* analog loop gain at the HV-amplifier input (series injection): L = -v(uc)/v(u)",
        controller_netlist(blocks, opamp, values, opamps), plant_subckt(plant),
        "Vxd xd 0 dc 0", "Vinj u uc dc 0 ac 1",
        "Xplant u xs xum pea_plant", "Exm xm xs 0 0 1", "Xctl xd xm uc smc_dob",
        f".ac dec {SWEEP_POINTS} {SWEEP_HZ[0]:g} {SWEEP_HZ[1]:g}"])


def circuit_loop_gain(plant: PlantParams, gains: SmcDobGains, opamp: str, cs: CircuitSpec = CircuitSpec(),
                      values: dict | None = None, opamps: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(f [Hz], L(j 2 pi f) [1]) of the circuit from ngspice `.ac`."""
    try:
        vec = ngspice.run(loop_netlist(plant, gains, opamp, cs, values, opamps), ["frequency", "v(uc)", "v(u)"],
                          deck="loop_gain.ac")
    except ngspice.OperatingPointError as exc:
        raise named_failure(exc, controller_blocks(plant, gains, cs), opamp, "the loop-gain deck") from None
    return vec["frequency"].real, -vec["v(uc)"] / vec["v(u)"]


def ideal_loop_gain(plant: PlantParams, gains: SmcDobGains, f: np.ndarray) -> np.ndarray:
    """L(j 2 pi f) of the law's continuous controller on the linear plant (same cut, same signs)."""
    law = controller(gains)
    c_xm = control.ss(law.A, law.B[:, 1:2], law.C, law.D[:, 1:2])
    loop = -c_xm * linear_plant(plant, plant.stage.bw_alpha)
    return np.asarray(loop(2j * math.pi * np.asarray(f)), complex).ravel()


def _crossings(x: np.ndarray) -> np.ndarray:
    """Fractional indices where the sampled `x` changes sign."""
    i = np.nonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)[0]
    return i + x[i] / (x[i] - x[i + 1])


def _at(f: np.ndarray, y: np.ndarray, k: float) -> tuple[float, float]:
    i = int(k)
    w = k - i
    return float(np.exp((1 - w) * np.log(f[i]) + w * np.log(f[i + 1]))), float((1 - w) * y[i] + w * y[i + 1])


def margins(f: np.ndarray, L: np.ndarray) -> Margins:
    """Margins of a sampled loop gain (module docstring); interpolated between the points."""
    mag_db = 20 * np.log10(np.abs(L))
    phase = np.degrees(np.unwrap(np.angle(L)))
    pm, fc = math.inf, math.nan
    for k in _crossings(mag_db):
        fk, ph = _at(f, phase, k)
        m = (ph + 180.0) % 360.0
        m = m - 360.0 if m > 180.0 else m
        if m < pm:
            pm, fc = m, fk
    up, down = math.inf, 0.0
    for turn in range(int(np.floor(phase.min() / 360)) - 1, int(np.ceil(phase.max() / 360)) + 1):
        for k in _crossings(phase - (-180.0 + 360.0 * turn)):
            _, db = _at(f, mag_db, k)
            g = 10 ** (-db / 20)
            if g > 1:
                up = min(up, g)
            else:
                down = max(down, g)
    return Margins(up, down, pm, fc, float(np.max(1 / np.abs(1 + L))))


#: Input offset [V] of the one op-amp that `offset_sensitivity` moves (small: the loop stays linear).
PROBE_OFFSET = 1e-3


def offset_sensitivity(plant: PlantParams, gains: SmcDobGains, opamp: str, values: dict | None = None
                       ) -> dict[str, float]:
    """block -> d x / d V_os [m/V]: the closed loop's static stage position at rest (x_d = 0, ngspice
    ``.op`` of the loop-gain deck) per volt of input offset of that block's op-amp, one at a time."""
    base = resolve_opamp(opamp)
    blocks = controller_blocks(plant, gains)

    def x_at(opamps):
        text = loop_netlist(plant, gains, opamp, values=values, opamps=opamps).rsplit("\n", 1)[0] + "\n.op"
        try:
            return float(ngspice.run(text, ["v(xum)"], deck="loop_gain.op")["v(xum)"].real[0]) * 1e-6
        except ngspice.OperatingPointError as exc:
            raise named_failure(exc, blocks, opamp, "the loop-gain deck's .op") from None

    x0 = x_at(None)
    return {b.name: (x_at({b.name: base.variant(b.name, base.gbw, PROBE_OFFSET)}) - x0) / PROBE_OFFSET
            for b in blocks}
