"""Checks made before any simulation: can these inputs be built, and can the loop work at all?

Each check raises `Unworkable` (exit 2, one line naming the parameter at fault and the
fix) or prints a warning line. The loop checks are on the design's own linearized poles
(hysteresis bracketed by a = 0 and a = Bouc-Wen A, as `laws.smc_dob.loop_poles` and
`discrete.law.max_pole_radius` define them) and the reach on `plants.pea.stroke`; both
can be skipped with `SIMULATE_ANYWAY` for those who want to see the saturation.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np

from laws.smc_dob import DesignSpec
from plants.config import ParameterError, describe
from plants.pea import PlantParams

#: the command-line flag that skips the loop and reach checks (named in their messages)
SIMULATE_ANYWAY = "--simulate-anyway"
#: the DSP's linearization method and compute delay [samples] (`discrete.loop.simulate_dsp`'s defaults)
DSP_METHOD, DSP_DELAY = "euler", 1.0
#: share of the DAC span that the ADC's code step may move u through the Euler second difference
#: (K LSB fs^2) before the loop is driven by code noise: yannier-fig6 tracks at 200 kHz (0.8 V of
#: 20 V, 45 nm) and is lost at 500 kHz (5.0 V, 2.6 um; docs/dsp.md)
CODE_NOISE_SHARE = 0.1


class Unworkable(ParameterError):
    """These inputs cannot work (exit 2); the message names the parameter and the fix."""


def changed_parameters(plant: PlantParams, spec: DesignSpec) -> list[str]:
    """'name = value' of every plant and design parameter that differs from its default."""
    rows = describe(plant) + [("design." + n, v, u, s) for n, v, u, s in describe(spec)]
    defaults = {n: v for n, v, _, _ in describe(PlantParams()) + [("design." + n, v, u, s)
                                                                   for n, v, u, s in describe(DesignSpec())]}
    return [f"{n} = {v:g}" for n, v, _, _ in rows if v != defaults[n]]


def _suspects(plant: PlantParams, spec: DesignSpec) -> str:
    changed = changed_parameters(plant, spec)
    return f" (changed from the defaults: {', '.join(changed)})" if changed else ""


def dsp_design(plant: PlantParams, spec: DesignSpec, sample_rate: float) -> DesignSpec:
    """The design the DSP runs at `sample_rate` [Hz]: the analog one if stable there, else its retune."""
    from discrete.loop import resolve_gains
    return resolve_gains(plant, spec, sample_rate, DSP_METHOD, DSP_DELAY, None)[1]


def check_buildable(plant: PlantParams, spec: DesignSpec) -> None:
    """Size the analog circuit's blocks now, so that a part no E-series value realizes stops the run here."""
    from circuits.blocks import controller_blocks
    from laws.smc_dob import design
    try:
        controller_blocks(plant, design(plant, spec))
    except ParameterError as exc:
        raise Unworkable(f"the analog circuit cannot be built: {exc}{_suspects(plant, spec)}") from None


def check_loop(plant: PlantParams, spec: DesignSpec, realizations: list[str], sample_rate: float | None) -> None:
    """Refuse a loop whose linearized poles are unstable, for each realization asked."""
    from laws.smc_dob import design, loop_poles
    continuous = [r for r in realizations if r in ("ideal", "analog")]
    if continuous:
        gains = design(plant, spec)
        worst = max(float(np.max(loop_poles(plant, gains, a).real)) for a in (0.0, plant.stage.bw_alpha))
        if not worst < 0:
            raise Unworkable(
                f"the {'/'.join(continuous)} loop is unstable with these parameters: a linearized pole at "
                f"Re s = {worst:+.4g} 1/s (hysteresis slope 0 and {plant.stage.bw_alpha:g}){_suspects(plant, spec)}; "
                f"change them, or give {SIMULATE_ANYWAY} to watch it diverge")
    if "dsp" in realizations:
        check_dsp(plant, spec, sample_rate)


def check_dsp(plant: PlantParams, spec: DesignSpec, sample_rate: float | None) -> None:
    """Refuse a DSP loop with no stable design at its rate; warn when the ADC's code noise swamps it."""
    from discrete.law import MAX_SAMPLE_RATE, max_pole_radius
    from laws.smc_dob import design
    fs = 10e3 if sample_rate is None else sample_rate
    rate = "the default 10000 Hz" if sample_rate is None else f"--sample-rate {fs:g}"
    floor = 2 * spec.surface_hz
    if not floor <= fs <= MAX_SAMPLE_RATE:
        raise Unworkable(f"--sample-rate {fs:g}: the DSP needs {floor:g}..{MAX_SAMPLE_RATE:g} Hz (at least twice "
                         f"design.surface_hz = {spec.surface_hz:g} Hz, the sliding surface's bandwidth)")
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            used = dsp_design(plant, spec, fs)
        except ParameterError:
            raise Unworkable(f"the DSP loop has no stable design at {rate}{_suspects(plant, spec)}: neither the "
                             f"analog gains nor any retune of them is stable; raise --sample-rate or change those "
                             f"parameters, or give {SIMULATE_ANYWAY}") from None
        radius = max_pole_radius(plant, used, fs, DSP_METHOD, DSP_DELAY)
    if not radius < 1.0:
        raise Unworkable(f"the DSP loop is unstable at {rate}: a linearized pole at |z| = {radius:.4g}"
                         f"{_suspects(plant, spec)}; change them, or give {SIMULATE_ANYWAY}")
    from discrete.converters import ADC, DAC
    adc, dac = ADC(), DAC()
    lsb = (adc.v_max - adc.v_min) / 2 ** adc.bits / plant.sensor.sensitivity
    step = design(plant, used).K * lsb * fs ** 2
    limit = CODE_NOISE_SHARE * (dac.v_max - dac.v_min)
    if step > limit:
        print(f"piezo-smc: warning: at {rate} the ADC's code step ({lsb * 1e9:.2f} nm) through the Euler second "
              f"difference moves u by {step:.3g} V, over {limit:g} V ({CODE_NOISE_SHARE:.0%} of the DAC span): "
              f"expect the loop to lose tracking; below {math.sqrt(limit / (step / fs ** 2)):.3g} Hz it does not",
              file=sys.stderr)


def check_reach(experiments, plant: PlantParams) -> None:
    """Refuse a reference that leaves the positions the stage reaches at the amplifier rails."""
    from plants.pea import stroke
    lo, hi = stroke(plant)
    for e in experiments:
        x = e.reference(np.linspace(0, e.duration, 20001))
        if x.min() < lo or x.max() > hi:
            raise Unworkable(f"{e.name} spans {x.min() * 1e6:.4g}..{x.max() * 1e6:.4g} um, beyond the "
                             f"{lo * 1e6:.1f}..{hi * 1e6:.1f} um the stage reaches at the amplifier rails (hysteresis "
                             f"included); lower the reference, or give {SIMULATE_ANYWAY} to see the saturation")

