"""The analog controller's own loop model for the design rule: the law's blocks as the circuit realizes them.

Besides the law's practical differentiator s/(1 + s/w_d), each op-amp differentiator has
the feedback pole R_f C_f at w_f = `CircuitSpec.feedback_pole_ratio` w_d and, from the
op-amp's finite gain-bandwidth, a closed-loop pole at GBW / (1 + T_d w_d) (its noise gain
at high frequency; TL07x: 3 MHz / 26 = 115 kHz). The summers' and filters' own op-amp
poles sit above 1 MHz (noise gains <= 3) and are left out: at the loop's crossover
(a few kHz) they lag by < 0.3 deg. The HV amplifier and sensor are in the plant.
"""

from __future__ import annotations

import math

import numpy as np

from piezo_smc.circuits.blocks import CircuitSpec
from piezo_smc.circuits.opamps import BOARD_OPAMP, OPAMP_MODELS
from piezo_smc.laws.design_rule import ContinuousLoop
from piezo_smc.laws.smc_dob import SmcDobGains, block_polynomials
from piezo_smc.plants.pea import PlantParams


def circuit_blocks(gains: SmcDobGains, cs: CircuitSpec = CircuitSpec(), opamp: str = BOARD_OPAMP
                   ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The law's dynamic blocks, (num, den) in s, with the circuit's extra differentiator poles."""
    b = block_polynomials(gains)
    num, den = b["differentiator"]
    den = np.convolve(den, [1.0 / (cs.feedback_pole_ratio * gains.w_d), 1.0])
    gbw = opamp_gbw(opamp)
    if math.isfinite(gbw):
        den = np.convolve(den, [(1.0 + cs.diff_time_scale * gains.w_d) / (2 * math.pi * gbw), 1.0])
    b["differentiator"] = (num, den)
    return b


def opamp_gbw(opamp: str) -> float:
    """[Hz] the GBW of a built-in model, or of a vendor model ``FILE:SUBCKT[:PINS]`` as ngspice measures it
    (`circuits.vendor.measured_gbw`) or as its spec gives it (`circuits.vendor.GBW_TAG`); inf for the ideal
    op-amp."""
    if opamp in OPAMP_MODELS:
        return OPAMP_MODELS[opamp].gbw
    from piezo_smc.circuits.vendor import measured_gbw
    return measured_gbw(opamp)


def analog_loop(plant: PlantParams, cs: CircuitSpec = CircuitSpec(), opamp: str = BOARD_OPAMP) -> ContinuousLoop:
    """The analog realization's loop model (the design rule's input for `analog` and `ideal`); a vendor
    model's loop takes its measured GBW, and its name says so."""
    from piezo_smc.circuits.vendor import given_gbw
    name = opamp if opamp in OPAMP_MODELS else (f"{opamp.split(':')[1]}, GBW {opamp_gbw(opamp) / 1e6:.3g} MHz "
                                                + ("given" if given_gbw(opamp)[1] else "measured"))
    return ContinuousLoop(plant, lambda g: circuit_blocks(g, cs, opamp), name=f"analog circuit ({name})")
