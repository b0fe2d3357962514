"""Checks made before any simulation: can these inputs be built, and can the loop work at all?

Each check raises `Unworkable` (exit 2, one line naming the parameter at fault and the
fix) or prints a warning line. The loop checks are on the given design's linearized poles
(hysteresis bracketed by a = 0 and a = Bouc-Wen A: `laws.smc_dob.loop_poles` for the
continuous loops, `discrete.law.closed_loop_poles` for the DSP at its rate and compute
delay); they apply to designs run as given (`--gains fixed`, `sweep`), since the design
rule (`compare.run.design`) only returns stable designs or says it cannot. The reach is
checked on `plants.pea.stroke`. `SIMULATE_ANYWAY` skips both, for those who want to see
the divergence or the saturation.
"""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np

from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support.config import ParameterError, describe
from piezo_smc.plants.pea import PlantParams

#: the command-line flag that skips the loop and reach checks (named in their messages)
SIMULATE_ANYWAY = "--simulate-anyway"
#: what skips them in `piezo_smc.run` (the same checks; its messages name both ways)
RUN_ANYWAY = f"run(..., check=False) ({SIMULATE_ANYWAY} on the command line)"
#: the DSP's law discretization (`discrete.loop.simulate_dsp`'s default; its delay: `discrete.platform`)
DSP_METHOD = "euler"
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


def check_buildable(plant: PlantParams, spec: DesignSpec) -> None:
    """Size the analog circuit's blocks now, so that a part no E-series value realizes stops the run here."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.laws.smc_dob import design
    try:
        controller_blocks(plant, design(plant, spec))
    except ParameterError as exc:
        raise Unworkable(f"the analog circuit cannot be built: {exc}{_suspects(plant, spec)}") from None


def check_loop(plant: PlantParams, spec: DesignSpec, realizations: list[str], sample_rate: float | None,
               anyway: str = SIMULATE_ANYWAY) -> None:
    """Refuse a loop whose linearized poles with `spec` as given are unstable, for each realization asked
    (with the design rule, `compare.run.design` chooses stable gains itself or says it cannot); the message
    names `anyway`, the way to run it all the same."""
    from piezo_smc.laws.smc_dob import design, loop_poles
    continuous = [r for r in realizations if r in ("ideal", "analog")]
    if continuous:
        gains = design(plant, spec)
        worst = max(float(np.max(loop_poles(plant, gains, a).real)) for a in (0.0, plant.stage.bw_alpha))
        if not worst < 0:
            raise Unworkable(
                f"the {'/'.join(continuous)} loop is unstable with these parameters: a linearized pole at "
                f"Re s = {worst:+.4g} 1/s (hysteresis slope 0 and {plant.stage.bw_alpha:g}){_suspects(plant, spec)}; "
                f"change them, or give {anyway} to watch it diverge")
    if "dsp" in realizations:
        check_dsp(plant, spec, sample_rate, anyway)


def check_rate(spec: DesignSpec, sample_rate: float | None, name: str = "--sample-rate") -> float:
    """The DSP's sample rate [Hz] (default the paper's, `discrete.platform.PAPER_SAMPLE_RATE`); refused outside
    2 x design.surface_hz .. `MAX_SAMPLE_RATE`, the message naming it `name` (the option, or a script's field)."""
    from piezo_smc.discrete.law import MAX_SAMPLE_RATE
    from piezo_smc.discrete.platform import PAPER_SAMPLE_RATE
    fs = PAPER_SAMPLE_RATE if sample_rate is None else sample_rate
    floor = 2 * spec.surface_hz
    if not floor <= fs <= MAX_SAMPLE_RATE:
        raise Unworkable(f"{name} {fs:g}: the DSP needs {floor:g}..{MAX_SAMPLE_RATE:g} Hz (at least twice "
                         f"design.surface_hz = {spec.surface_hz:g} Hz, the sliding surface's bandwidth)")
    return fs


def check_dsp(plant: PlantParams, spec: DesignSpec, sample_rate: float | None,
              anyway: str = SIMULATE_ANYWAY) -> None:
    """Refuse a DSP loop whose sampled, linearized poles leave the unit circle (a = 0 and a = A)."""
    from piezo_smc.discrete.law import closed_loop_poles
    from piezo_smc.discrete.platform import DEFAULT_DELAY
    from piezo_smc.laws.smc_dob import design
    fs = check_rate(spec, sample_rate)
    rate = "the default 10000 Hz" if sample_rate is None else f"--sample-rate {fs:g}"
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        gains = design(plant, spec)
        radius = max(float(np.max(np.abs(closed_loop_poles(plant, gains, fs, DSP_METHOD, DEFAULT_DELAY, a))))
                     for a in (0.0, plant.stage.bw_alpha))
    if not radius < 1.0:
        raise Unworkable(f"the DSP loop is unstable at {rate}: a linearized pole at |z| = {radius:.4g}"
                         f"{_suspects(plant, spec)}; change them, raise --sample-rate, or give {anyway}")


def warn_code_noise(plant: PlantParams, spec: DesignSpec, realizations: list[str], sample_rate: float | None) -> None:
    """A warning line when the ADC's code step through the Euler second difference swamps the DSP loop."""
    if "dsp" not in realizations:
        return
    from piezo_smc.discrete.converters import ADC, DAC
    from piezo_smc.laws.smc_dob import design
    fs = check_rate(spec, sample_rate)
    adc, dac = ADC(), DAC()
    lsb = (adc.v_max - adc.v_min) / 2 ** adc.bits / plant.sensor.sensitivity
    k = design(plant, spec).K
    step = k * lsb * fs ** 2
    limit = CODE_NOISE_SHARE * (dac.v_max - dac.v_min)
    if step > limit:
        print(f"piezo-smc: warning: at {fs:g} Hz the ADC's code step ({lsb * 1e9:.2f} nm) through the Euler second "
              f"difference moves u by K LSB fs^2 = {step:.3g} V (K of design.gain_scale = {spec.gain_scale:g}), over "
              f"{limit:g} V ({CODE_NOISE_SHARE:.0%} of the DAC span): expect the loop to lose tracking; below "
              f"{math.sqrt(limit / (k * lsb)):.3g} Hz it does not", file=sys.stderr)


def warn_python_callbacks(realizations: list[str]) -> None:
    """Build (or load) ngspice's C source callbacks once here, before the workers start; a warning line when
    the analog runs will have the Python ones instead (the same traces, ~1.6x the CPU)."""
    if "analog" not in realizations:
        return
    from piezo_smc.circuits import native_sources
    try:
        native_sources.built()
    except native_sources.Unavailable as exc:
        print(f"piezo-smc: warning: ngspice's source callbacks will run in Python (the same results, ~1.6x the "
              f"CPU of the analog runs): {exc}", file=sys.stderr)


def check_reach(experiments, plant: PlantParams, anyway: str = SIMULATE_ANYWAY) -> None:
    """Refuse a reference that leaves the positions the stage reaches at the amplifier rails, naming the end
    of the stroke it passes and the fix: a span wider than the stroke needs a smaller pp; one past the upper
    end a lower offset (or pp), one past the lower end a higher offset (the papers' experiments have none:
    for those the stroke, i.e. the rails, is the fix); `anyway` is the way to run it all the same."""
    from piezo_smc.plants.pea import stroke
    lo, hi = stroke(plant)
    stroke_text = f"the {lo * 1e6:.4g}..{hi * 1e6:.4g} um the stage reaches at the amplifier rails (hysteresis included)"
    anyway = f"or give {anyway} to see the saturation"
    for e in experiments:
        x = e.reference(np.linspace(0, e.duration, 20001))
        low, high = float(x.min()), float(x.max())
        if low >= lo and high <= hi:
            continue
        own = e.name == "custom"                   # a --reference has an offset to move it by
        if high - low > hi - lo:
            fix = (f"lower its pp to at most {(hi - lo) * 1e6:.4g} um, centred with offset" if own else
                   f"widen the rails (amplifier.rail_low {plant.amplifier.rail_low:g} V .. rail_high "
                   f"{plant.amplifier.rail_high:g} V)")
            raise Unworkable(f"{e.name} spans {low * 1e6:.4g}..{high * 1e6:.4g} um ({(high - low) * 1e6:.4g} um), "
                             f"wider than {stroke_text}: {fix}, {anyway}")
        if high > hi:
            fix = (f"lower its offset by at least {(high - hi) * 1e6:.4g} um" if own else
                   f"raise amplifier.rail_high (now {plant.amplifier.rail_high:g} V)")
            raise Unworkable(f"{e.name} reaches {high * 1e6:.4g} um, above the upper end of {stroke_text}: {fix}, "
                             f"{anyway}")
        fix = (f"raise its offset by at least {(lo - low) * 1e6:.4g} um" if own else
               f"lower amplifier.rail_low (now {plant.amplifier.rail_low:g} V)")
        raise Unworkable(f"{e.name} goes down to {low * 1e6:.4g} um, below the lower end of {stroke_text}: {fix}, "
                         f"{anyway}")


def check_run(runs, realizations: list[str], plant: PlantParams, spec: DesignSpec, sample_rate: float | None,
              *, fixed_gains: bool, check: bool = True, c_law: bool = False, anyway: str = SIMULATE_ANYWAY) -> None:
    """Every check before a run (`piezo_smc.run`, ``piezo-smc run``): the circuit can be built (when the analog
    realization is asked), the ngspice callbacks and the ADC's code noise (warnings), a C compiler for a
    generated C law (`c_law`); then, unless not `check`, the loop's poles when the design runs as given
    (`fixed_gains`) and every reference run's reach. `runs` are the reference experiments of the run."""
    if "analog" in realizations:
        check_buildable(plant, spec)
    if not runs:
        return
    warn_python_callbacks(realizations)
    warn_code_noise(plant, spec, realizations, sample_rate)
    if c_law and "dsp" in realizations:
        from piezo_smc.support.native import compiler
        compiler()
    if not check:
        return
    if fixed_gains:                    # the rule's own designs are stable, or it says why not
        check_loop(plant, spec, realizations, sample_rate, anyway)
    check_reach(runs, plant, anyway)
