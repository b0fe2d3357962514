"""Error budget: the error with one impairment removed at a time — *why* a realization is worse.

DSP (on the paper's DSP experiments): ideal ADC, ideal DAC, no compute delay and
100 kHz instead of 10 kHz (for both, the design rule re-designs the loop, as it
would for that platform), a noise-free sensor, and the circuit's design run as DSP
code. Analog (on yannier-fig8): ideal op-amps instead of the macromodel, a 10x
faster HV amplifier, a noise-free sensor, all with the circuit as designed. Each
variant is a `Task` with a label; the first of each group is the realization as
built. The budget is paired: every variant runs on noise seed `sensor.noise_seed` (1), so the changes
are not blurred by different noise draws (the main table has the ensembles).
"""

from __future__ import annotations

import dataclasses
import sys
from functools import lru_cache
from typing import Any

from piezo_smc.compare.experiments import EXPERIMENTS
from piezo_smc.compare.metrics import tracking_lost
from piezo_smc.compare.runner import Task
from piezo_smc.compare.tables import md_table, pct
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

DSP_EXPERIMENTS = ("yannier-fig6", "yannier-fig7")
ANALOG_EXPERIMENTS = ("yannier-fig8",)


def _amp(plant: PlantParams, factor: float) -> PlantParams:
    amp = plant.amplifier
    return dataclasses.replace(plant, amplifier=dataclasses.replace(amp, bandwidth_hz=amp.bandwidth_hz * factor))


def _quiet(plant: PlantParams) -> PlantParams:
    return dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_rms=0.0))


def dsp_variants(plant: PlantParams, options: dict[str, Any]) -> list[tuple[str, PlantParams, dict]]:
    """(label, plant, options) for the DSP budget; `options` are the run's DSP options.

    Every variant but "the circuit's gains" is designed by the rule for its own loop
    (`compare.design`): "re-designed" says the rule's answer moved with the change. The ideal
    converters run the Python law (a C law needs codes); "C float32" and "C Q15" run the
    generated C law in single precision and in 16-bit fixed point (`compare.lawcheck`), when
    there is a C compiler to build it."""
    python = {**options, "law": "python"} if options.get("law", "python") != "python" else dict(options)
    c_rows = [(label, plant, {**options, "law": law}) for label, law in C_LAWS.items()
              if options.get("law") != law and c_compiler()]
    return [
        ("as built", plant, dict(options)),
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


def _dac(options: dict[str, Any]):
    """The run's DAC (the default when the options give none or an ideal one)."""
    from piezo_smc.discrete.converters import DAC
    return options.get("dac", DAC()) or DAC()


def dac_step(plant: PlantParams, options: dict[str, Any]) -> float:
    """One DAC code in stage position at rest [m]: LSB [V] x HV amplifier gain x the stage's d_p [m/V]."""
    return _dac(options).lsb * plant.amplifier.gain * plant.stage.gain


def dac_step_note(plant: PlantParams, options: dict[str, Any]) -> str:
    """The sentence that states the DAC step in position and where its two factors come from."""
    dac = _dac(options)
    return (f"The DSP's DAC step in position is {dac_step(plant, options) * 1e9:.1f} nm per code: "
            f"{dac.v_max - dac.v_min:g} V / 2^{dac.bits} x the HV amplifier gain {plant.amplifier.gain:g} "
            f"(a choice: +-10 V to the piezo's range) x the stage gain d_p {plant.stage.gain * 1e6:.5g} um/V "
            "(Flores & Rakotondrabe 2023, another actuator's Bouc-Wen fit; the paper gives neither). The last four "
            "DSP variants halve and double each factor (the law's K = m/(T G) follows both, so only the step moves).")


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


@lru_cache(maxsize=1)
def c_compiler() -> bool:
    """Whether the C law can be built here; prints one warning line when it cannot."""
    from piezo_smc.discrete.cbuild import CompilerMissing, compiler
    try:
        compiler()
        return True
    except CompilerMissing as exc:
        print(f"piezo-smc: warning: the budget's C float32 row is left out: {exc}", file=sys.stderr)
        return False


def analog_variants(plant: PlantParams, options: dict[str, Any]) -> list[tuple[str, PlantParams, dict]]:
    """(label, plant, options) for the analog budget (the circuit's design kept for every variant)."""
    return [
        ("as built", plant, dict(options)),
        ("ideal op-amps", plant, {**options, "opamp": "ideal", "gains": CIRCUIT_GAINS}),
        ("HV amplifier 10x bandwidth", _amp(plant, 10.0), {**options, "gains": CIRCUIT_GAINS}),
        ("noise-free sensor", _quiet(plant), {**options, "gains": CIRCUIT_GAINS}),
    ]


def budget_tasks(plant: PlantParams, spec: DesignSpec, realizations: list[str],
                 options: dict[str, dict[str, Any]], experiments: list[str]) -> list[Task]:
    """The budget runs of the realizations and budget experiments (by name) being run.

    The variants marked `CIRCUIT_GAINS` carry ``"gains": "fixed"``: the runner gives them the
    circuit's design (`compare.design.analog_design`) as is; the others it designs by the rule."""
    from piezo_smc.compare.design import FIXED
    tasks = []
    groups = {"dsp": (DSP_EXPERIMENTS, dsp_variants), "analog": (ANALOG_EXPERIMENTS, analog_variants)}
    for real, (names, variants) in groups.items():
        if real not in realizations:
            continue
        for name in (n for n in names if n in experiments):
            for label, p, opts in variants(plant, options.get(real, {})):
                fixed = opts.get("gains") == CIRCUIT_GAINS
                opts = {**opts, "gains": FIXED} if fixed else opts
                tasks.append(Task(EXPERIMENTS[name], real, p, spec, opts, label=f" [{label}]"))
    return tasks


def budget_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Budget rows annotated with the change against 'as built' [m]."""
    base = {(r["experiment"], r["realization"].split(" [")[0]): r["error_pp_m"]
            for r in rows if r["realization"].endswith("[as built]")}
    out = []
    for r in rows:
        real, _, label = r["realization"].partition(" [")
        ref = base.get((r["experiment"], real))
        out.append({**r, "realization": real, "variant": label.rstrip("]"),
                    "change_vs_built_m": None if ref is None or r["error_pp_m"] is None else r["error_pp_m"] - ref})
    return out


def budget_markdown(rows: list[dict[str, Any]]) -> str:
    """One table: experiment, realization, variant, pp error [nm], change [nm]."""
    body = []
    for r in rows:
        change = r["change_vs_built_m"]
        if r.get("no_design"):
            body.append([r["experiment"], r["realization"], r["variant"] + " (**no design**: the rule holds M_s on "
                         "no gains here)", "-", "-", "-"])
            continue
        variant = r["variant"] + (" (**no tracking: loop unstable or saturated**)" if tracking_lost(r) else "")
        body.append([r["experiment"], r["realization"], variant, f"{r['error_pp_m'] * 1e9:.1f}", pct(r["error_pct"]),
                     "-" if change is None else f"{change * 1e9:+.1f}"])
    return md_table(["experiment", "realization", "variant", "pp error [nm]", "error [%]",
                     "change vs as built [nm]"], body)


# --- the DSP/analog gap taken apart ----------------------------------------------------------------

#: The steps from the circuit to the paper's DSP: each adds one property of the code, and each step's
#: loop is designed by the rule for itself (`compare.design`: the continuous law behind the hold and
#: compute delay, the DSP with Tustin blocks, the DSP's own law); the converters do not enter a design.
STEPS = ("hold + compute delay", "sampling (the law as Tustin code)", "the law's own discretization",
         "16-bit ADC", "12-bit DAC")
#: The as-built DSP without sensor noise (one run: deterministic), the noise's share apart from the chain.
NOISE_FREE = "as built, noise-free sensor"
#: The decomposition's label prefix of a task (its rows are told apart from the budget's by it).
DECOMPOSITION = " {gap: "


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


def decomposition_tasks(plant: PlantParams, spec: DesignSpec, options: dict[str, Any],
                        experiments: list) -> list[Task]:
    """The decomposition's runs (unseeded) for the reference experiments being run."""
    return [Task(e, real, p, spec, opts, label=f"{DECOMPOSITION}{step}}}")
            for e in experiments for step, real, p, opts in decomposition_variants(plant, options.get("dsp", {}))]


def decomposition_rows(circuit: dict[str, dict], steps: dict[tuple[str, str], dict],
                       coefficients: dict[str, float]) -> list[dict[str, Any]]:
    """One row per experiment: the circuit's mean (`circuit`: experiment -> main row), each step's mean
    (`steps`: (experiment, step) -> aggregated row), the increments [m], and the rule's coefficients."""
    out = []
    for exp, base in circuit.items():
        done = {s: steps[(exp, s)] for s in STEPS + (NOISE_FREE,)}      # None: no design for that step
        chain = [base["error_pp_m"]] + [None if done[s] is None else done[s]["error_pp_m"] for s in STEPS]
        out.append({"experiment": exp, "circuit_m": chain[0], "circuit_realization": base["realization"],
                    "steps": {s: None if done[s] is None else
                              {"error_pp_m": v, "std_m": done[s]["ensemble"]["error_pp_m"]["std"],
                               "n": done[s]["ensemble"]["n"]} for s, v in zip(STEPS, chain[1:])},
                    "increments_m": {s: (None if a is None or b is None else b - a)
                                     for s, a, b in zip(STEPS, chain, chain[1:])},
                    "noise_free_m": None if done[NOISE_FREE] is None else done[NOISE_FREE]["error_pp_m"],
                    "coefficients_s2": coefficients})
    return out


def decomposition_markdown(rows: list[dict[str, Any]]) -> str:
    """The section: the chain's pp errors, its increments, the rule's coefficients and the headline."""
    if not rows:
        return ""
    nmv = lambda v: "no design" if v is None else f"{v * 1e9:.1f}"      # noqa: E731 - one table's format
    n = max((r["steps"][s] or {}).get("n", 1) for r in rows for s in STEPS)
    chain = md_table(["experiment", f"circuit ({rows[0]['circuit_realization']})"] + [f"+ {s}" for s in STEPS]
                     + [NOISE_FREE],
                     [[r["experiment"], nmv(r["circuit_m"])] + [nmv((r["steps"][s] or {}).get("error_pp_m"))
                                                                for s in STEPS]
                      + [nmv(r["noise_free_m"])] for r in rows])
    steps = md_table(["experiment", "DSP - circuit [nm]"] + list(STEPS),
                     [[r["experiment"], nmv(_gap(r))]
                      + [(lambda v: "-" if v is None else f"{v * 1e9:+.1f}")(r["increments_m"][s]) for s in STEPS]
                      for r in rows])
    c = rows[0]["coefficients_s2"]
    coeffs = md_table(["loop, each designed by the rule", "error coefficient [s^2]", "x circuit"],
                      [[k, "no design" if v is None else f"{v:.4g}",
                        "-" if v is None or not c["circuit"] else f"{v / c['circuit']:.3g}"] for k, v in c.items()])
    return ("## Why the DSP is worse, taken apart\n\n" + headline(rows) + "\n\n"
            f"Each column adds one property of the 10 kHz code to the one before (pp error [nm], mean over {n} "
            "noise seeds, the same seeds in every column, so the steps are paired; the circuit's column is the main "
            "table's). Every step's loop is designed by the same rule for itself; the converters change no "
            "design. The last column is the as-built DSP without sensor noise (one run).\n\n" + chain
            + "\n\nThe increments (each column minus the one before) [nm]; pp errors of noisy runs are extreme "
              "values, so the increments need not add up exactly:\n\n" + steps
            + "\n\nWhat the rule allows each loop (the frozen designs, `designs/`):\n\n" + coeffs)


def _gap(row: dict[str, Any]) -> float | None:
    """The as-built DSP's pp error minus the circuit's [m] (None when a step had no design)."""
    last = row["steps"][STEPS[-1]]
    return None if last is None or row["circuit_m"] is None else last["error_pp_m"] - row["circuit_m"]


def headline(rows: list[dict[str, Any]]) -> str:
    """The sentences the numbers say: the coefficients' split, and per experiment its largest step."""
    c = rows[0]["coefficients_s2"]
    names = list(c)
    text = ""
    if all(v for v in c.values()):
        delay, tustin, own = (c[k] / c["circuit"] for k in names[1:4])
        text = (f"The same rule gives the continuous law behind the hold and compute delay {delay:.0f}x the "
                f"circuit's error coefficient, the law as Tustin code at the same rate {tustin:.0f}x, and the "
                f"law as built {own:.0f}x: about {tustin:.0f}x is the cost of sampling (hold + delay) and "
                f"{own / tustin:.0f}x that of the law's own discretization. ")
    parts = []
    for r in rows:
        inc = {s: v for s, v in r["increments_m"].items() if v is not None}
        if inc and _gap(r) is not None:
            big = max(inc, key=inc.get)
            parts.append(f"{r['experiment']}: {big}, {inc[big] * 1e9:+.0f} nm (whole gap {_gap(r) * 1e9:+.0f} nm)")
    return text + ("The largest step of each experiment's gap (steps can be negative, so one can exceed the "
                   "whole): " + "; ".join(parts) + "." if parts else "")
