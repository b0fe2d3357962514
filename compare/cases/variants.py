"""What the error budget and the gap's decomposition vary: one impairment or one property at a time.

DSP (on the paper's DSP experiments): ideal ADC, ideal DAC, no compute delay and
100 kHz instead of 10 kHz (for both, the design rule re-designs the loop, as it
would for that platform), a noise-free sensor, the circuit's design run as DSP
code, the generated C law, and the DAC step's two chosen factors. Analog (on yannier-fig8):
ideal op-amps instead of the macromodel, a 10x faster HV amplifier, a noise-free sensor, all
with the circuit as designed. The gap's decomposition (`STEPS`) adds one property of the 10 kHz
code at a time to the circuit. `compare.run.budget` runs them, `compare.report.sections` writes them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from piezo_smc.plants.pea import PlantParams

DSP_EXPERIMENTS = ("yannier-fig6", "yannier-fig7")
ANALOG_EXPERIMENTS = ("yannier-fig8",)
#: The budget's variant every other is measured against: the realization as built.
AS_BUILT = "as built"


def _amp(plant: PlantParams, factor: float) -> PlantParams:
    amp = plant.amplifier
    return dataclasses.replace(plant, amplifier=dataclasses.replace(amp, bandwidth_hz=amp.bandwidth_hz * factor))


def _quiet(plant: PlantParams) -> PlantParams:
    return dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_rms=0.0))


def dsp_variants(plant: PlantParams, options: dict[str, Any],
                 c_law: bool = True) -> list[tuple[str, PlantParams, dict]]:
    """(label, plant, options) for the DSP budget; `options` are the run's DSP options; `c_law` False leaves
    out the generated C law's rows (no C compiler here).

    Every variant but "the circuit's gains" is designed by the rule for its own loop
    (`compare.run.design`): "re-designed" says the rule's answer moved with the change. The ideal
    converters run the Python law (a C law needs codes); "C float32" and "C Q15" run the
    generated C law in single precision and in 16-bit fixed point (`compare.report.lawcheck`)."""
    python = {**options, "law": "python"} if options.get("law", "python") != "python" else dict(options)
    c_rows = [(label, plant, {**options, "law": law}) for label, law in C_LAWS.items()
              if options.get("law") != law and c_law]
    return [
        (AS_BUILT, plant, dict(options)),
        *c_rows,
        ("ideal ADC", plant, {**python, "adc": None}),
        ("ideal DAC", plant, {**python, "dac": None}),
        ("no compute delay (re-designed)", plant, {**options, "delay": 0.0}),
        ("100 kHz sampling (re-designed)", plant, {**options, "sample_rate": 100e3}),
        ("noise-free sensor", _quiet(plant), dict(options)),
        ("the circuit's gains (not designed for 10 kHz)", plant, {**options, "gains": CIRCUIT_GAINS}),
        *((f"{what} (DAC step {dac_step(p, options) * 1e9:.1f} nm, re-designed)", p, dict(options))
          for what, p in _dac_step_plants(plant)),
    ]


def dac_of(options: dict[str, Any]):
    """The run's DAC (the default when the options give none or an ideal one)."""
    from piezo_smc.discrete.converters import DAC
    return options.get("dac", DAC()) or DAC()


def dac_step(plant: PlantParams, options: dict[str, Any]) -> float:
    """One DAC code in stage position at rest [m]: LSB [V] x HV amplifier gain x the stage's d_p [m/V]."""
    return dac_of(options).lsb * plant.amplifier.gain * plant.stage.gain


def _dac_step_plants(plant: PlantParams) -> list[tuple[str, PlantParams]]:
    """The DAC step's two chosen factors halved and doubled: the HV amplifier gain (10, chosen) and the
    stage gain d_p (1.0773 um/V, Flores & Rakotondrabe 2023: another actuator's). The law's K = m/(T G)
    follows both, so the loop is the same and only the step in position (and the drive in volts) moves."""
    amp, st = plant.amplifier, plant.stage
    return [(f"HV amplifier gain x{f:g}", dataclasses.replace(plant, amplifier=dataclasses.replace(amp, gain=amp.gain * f)))
            for f in (0.5, 2.0)] + \
           [(f"stage gain d_p x{f:g}", dataclasses.replace(plant, stage=dataclasses.replace(st, gain=st.gain * f)))
            for f in (0.5, 2.0)]


#: Option value of the DSP variant that runs the circuit's design as given.
CIRCUIT_GAINS = "circuit"


#: Label of the DSP variant that runs the generated C law in single precision (the C31's arithmetic).
C_FLOAT32 = "C float32 (the C31's arithmetic; generated C law)"


#: The DSP variants that run a generated C law: label -> `simulate_dsp` law.
C_LAWS = {C_FLOAT32: "c-float32", "C Q15 (16-bit fixed point; generated C law)": "c-q15"}


def analog_variants(plant: PlantParams, options: dict[str, Any]) -> list[tuple[str, PlantParams, dict]]:
    """(label, plant, options) for the analog budget (the circuit's design kept for every variant; each runs at
    its experiment's ngspice tolerance, which meets the rule of scripts/bench_reltol.py for it, ``--variants``). The
    noise-free one steps at the noisy runs' quiet start-up step (a given max step wins): noise-free the max step
    sets the points, and fig8 at 100 us lies 0.001 nm from a converged run at a quarter of the CPU (docs/analog.md)."""
    from piezo_smc.circuits.closed_loop import QUIET_MAX_STEP         # an analog run loads the circuit anyway
    return [
        (AS_BUILT, plant, dict(options)),
        ("ideal op-amps", plant, {**options, "opamp": "ideal", "gains": CIRCUIT_GAINS}),
        ("HV amplifier 10x bandwidth", _amp(plant, 10.0), {**options, "gains": CIRCUIT_GAINS}),
        ("noise-free sensor", _quiet(plant), {"max_step": QUIET_MAX_STEP, **options, "gains": CIRCUIT_GAINS}),
    ]


#: The steps from the circuit to the paper's DSP: each adds one property of the code, and each step's
#: loop is designed by the rule for itself (`compare.run.design`: the continuous law behind the hold and
#: compute delay, the DSP with Tustin blocks, the DSP's own law); the converters do not enter a design.
STEPS = ("hold + compute delay", "sampling (the law as Tustin code)", "the law's own discretization",
         "16-bit ADC", "12-bit DAC")
#: The steps through loops the DSP does not run (a continuous law behind the hold and delay, the law as
#: Tustin code with the circuit's 20 kHz differentiator pole): a detour on the way to the paper's law,
#: which splits the law's cost but is no part of the DSP as built.
DETOURS = STEPS[:2]
#: The direct path from the circuit to the DSP as built: the paper's law with ideal converters (the
#: detours and the law's own discretization in one step), then the two converters.
DIRECT = ("the paper's law (ideal converters)",) + STEPS[3:]


#: The as-built DSP without sensor noise (one run: deterministic), the noise's share apart from the chain.
NOISE_FREE = "as built, noise-free sensor"


def decomposition_variants(plant: PlantParams, options: dict[str, Any]) -> list[tuple[str, str, PlantParams, dict]]:
    """(step, realization, plant, options) of the decomposition; `options` are the run's DSP options."""
    from piezo_smc.discrete.platform import DEFAULT_DELAY, PAPER_SAMPLE_RATE, hold_and_delay
    lag = hold_and_delay(float(options.get("sample_rate", PAPER_SAMPLE_RATE)), float(options.get("delay", DEFAULT_DELAY)))
    ideal_converters = {**options, "adc": None, "dac": None}
    return [(STEPS[0], "ideal", plant, {"loop_delay": lag}),
            (STEPS[1], "dsp", plant, {**ideal_converters, "method": "tustin"}),
            (STEPS[2], "dsp", plant, ideal_converters),
            (STEPS[3], "dsp", plant, {**options, "dac": None}),
            (STEPS[4], "dsp", plant, dict(options)),
            (NOISE_FREE, "dsp", _quiet(plant), dict(options))]
