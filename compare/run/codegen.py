"""`piezo-smc codegen`: the design `run` uses, written as a C module with its replay check.

The design comes from `compare.run.design.dsp_design` (the rule on the sampled loop); the
recording is the Python law's run of `RECORDED` on noise seed 1 (`discrete.loop.law_io`);
the generator is `discrete.codegen`. The law is the firmware law of `discrete.firmware` by default
(anti-windup, latched fault, bumpless start), or the paper's (`LAWS`); `run` simulates the paper's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.report.build import package_version
from piezo_smc.compare.run.design import dsp_design
from piezo_smc.compare.run.output import atomic_dir, check_replaceable
from piezo_smc.discrete import codegen as cg
from piezo_smc.discrete.converters import ADC, DAC
from piezo_smc.discrete.law import check_rate
from piezo_smc.discrete.loop import law_io
from piezo_smc.discrete.platform import DEFAULT_DELAY
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

#: The experiment whose ADC codes the generated check replays.
RECORDED = "yannier-fig6"
#: The laws codegen writes: the firmware law (default) and the paper's.
LAWS = ("firmware", "paper")


def write_law(out: Path, plant: PlantParams, spec: DesignSpec, rule: DesignRule, *, precision: str = "double",
              method: str = "euler", sample_rate: float = 10e3, delay: float | None = None,
              law: str = "firmware") -> str:
    """Write the module into `out` [folder]; return what `codegen` prints. `law`: one of `LAWS`, the firmware
    law of `discrete.firmware` or the paper's.

    `out` is written as `run` writes its results (`compare.run.output.atomic_dir`): refused when it
    holds anything codegen did not write (its manifest lists what it did), is a link, the current folder
    or not this user's alone; built in a staging folder and swapped in whole, so a failure leaves the
    old folder as it was. Everything is computed before anything is written."""
    check_replaceable(out)
    if law not in LAWS:
        raise ParameterError(f"law: must be one of {', '.join(LAWS)}, got {law!r}")
    firmware = law == "firmware"
    delay = DEFAULT_DELAY if delay is None else delay
    T = check_rate(sample_rate)
    d = dsp_design(plant, spec, rule, sample_rate, method, delay)
    gains = design(plant, d.spec)
    s = d.spec
    describe = cg.describe_gains(gains, T, method) + (
        f"design: the rule on the sampled loop at {sample_rate:g} Hz, compute delay {delay:g} samples "
        f"(piezo-smc design --realization dsp): surface/reaching {s.surface_hz:.5g} Hz, tau {s.tau:.5g} s, "
        f"observer {s.observer_hz:.5g} Hz, gain_scale {s.gain_scale:.5g}",)
    target = cg.LawTarget(gains, T, method, precision, ADC(), DAC(), plant.sensor.sensitivity, describe, firmware)
    exp = EXPERIMENTS[RECORDED]
    seeded = dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_seed=1))
    io = law_io(exp.reference, exp.duration, seeded, s, sample_rate=sample_rate, method=method, delay=delay,
                firmware=firmware)
    version = package_version()
    measured = None
    if precision != "double":                     # the law's own codes, which the check must reproduce
        from piezo_smc.discrete.cbuild import compiled
        files = cg.law_sources(target, version)
        io["own"] = compiled(files["piezo_law.h"], files["piezo_law.c"]).replay(io["adc"], io["x_ref"])
        measured = cg.dac_code_stats(io["own"], io["dac"])
    recorded = f"{RECORDED} ({exp.figure}), noise seed 1, {io['adc'].size} samples"
    files = cg.module_files(target, version, io, delay, recorded)
    with atomic_dir(out) as stage:
        for name, text in files.items():
            (stage / name).write_text(text)
    lines = [f"wrote {out}: {', '.join(files)}",
             f"law: {law} ({method}, {precision}, {sample_rate:g} Hz), designed for a compute delay of {delay:g} samples",
             f"recorded.txt: {recorded}, with the Python law's DAC codes"]
    if measured is not None:
        lines.append(f"{precision} vs the float64 Python law on that replay: {measured['differing']} of "
                     f"{measured['samples']} DAC codes differ (largest {measured['max_difference']}); "
                     "the check compares with this law's own codes, recorded beside them")
    lines.append(f"check it: make -C {out} check")
    return "\n".join(lines) + "\n"
