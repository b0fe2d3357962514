"""The report's sections made from a run's analyses: the error budget (table and bar chart), the
DSP/analog gap taken apart, the heartbeat's sensitivity and the circuit's verification.

Each takes rows that `compare.run` computed (`compare.run.budget.budget_rows`,
`decomposition_rows`, the heartbeat's ensembles, the loop gain and BOM) and returns Markdown or a
figure; nothing here simulates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from piezo_smc.compare.cases.heartbeat import REALIZATIONS, VARIANTS
from piezo_smc.compare.cases.rows import BudgetRow, GapRow, RunRow
from piezo_smc.compare.cases.variants import AS_BUILT, DETOURS, DIRECT, NOISE_FREE, STEPS, dac_of, dac_step
from piezo_smc.compare.report.figures import bar_chart
from piezo_smc.compare.report.findings import bound_note
from piezo_smc.compare.report.tables import md_table, pct, spread
from piezo_smc.plants.pea import PlantParams


def dac_step_note(plant: PlantParams, options: dict[str, Any]) -> str:
    """The sentence that states the DAC step in position and where its two factors come from."""
    dac = dac_of(options)
    return (f"The DSP's DAC step in position is {dac_step(plant, options) * 1e9:.1f} nm per code: "
            f"{dac.v_max - dac.v_min:g} V / 2^{dac.bits} x the HV amplifier gain {plant.amplifier.gain:g} "
            f"(a choice: +-10 V to the piezo's range) x the stage gain d_p {plant.stage.gain * 1e6:.5g} um/V "
            "(Flores & Rakotondrabe 2023, another actuator's Bouc-Wen fit; the paper gives neither). The last four "
            "DSP variants halve and double each factor (the law's K = m/(T G) follows both, so only the step moves).")


def budget_markdown(rows: list[BudgetRow]) -> str:
    """One table: experiment, realization, variant, pp error [nm], change [nm]."""
    body = []
    for r in rows:
        change = r.change_vs_built_m
        if r.run is None:
            body.append([r.experiment, r.realization, r.variant + " (**no design**: the rule holds M_s on "
                         "no gains here)", "-", "-", "-"])
            continue
        variant = r.variant + (" (**no tracking: loop unstable or saturated**)" if r.tracking_lost else "") \
            + "".join(f" ({n})" for n in [bound_note(r.run)] if n)
        body.append([r.experiment, r.realization, variant, f"{r.run.error_pp_m * 1e9:.1f}", pct(r.run.error_pct),
                     "-" if change is None else f"{change * 1e9:+.1f}"])
    return md_table(["experiment", "realization", "variant", "pp error [nm]", "error [%]",
                     "change vs as built [nm]"], body)


def budget_section(rows: list[BudgetRow], plant: PlantParams, dsp_options: dict[str, Any] | None) -> str:
    """The error budget's section (`rows`: `budget_rows`; `dsp_options`: the run's DSP options, None
    without the DSP), or "" without budget rows."""
    if not rows:
        return ""
    return ("## Error budget: one change at a time\n\n"
            "Each variant changes one thing of the realization as built: most remove an impairment (ideal "
            "converters, no delay, 100 kHz sampling, a noise-free sensor), some put one in (the circuit's gains "
            "unretuned, the C law, the DAC step's factors halved or doubled). Every variant runs on noise seed "
            f"{plant.sensor.noise_seed:g}, so the changes are paired "
            "(the same noise draw); the main table has the ensembles. \"re-designed\": the design rule "
            "re-designs the loop for the change, as it would for that platform. "
            + (dac_step_note(plant, dsp_options) if dsp_options is not None else "")
            + "\n\n" + budget_markdown(rows))


def budget_chart(rows: list[BudgetRow], path: Path) -> Path:
    """The budget's bar chart into `path`: one panel per experiment and realization, one bar per variant, the
    as-built bar as the line each is compared with (a variant that lost tracking is named but not drawn)."""
    labels = list(dict.fromkeys(f"{r.experiment} {r.realization}" for r in rows))
    variants = list(dict.fromkeys(r.variant for r in rows))
    lost = {r.variant for r in rows if r.tracking_lost}
    groups = {v + (" (no tracking: not drawn)" if v in lost else ""):
              [next((None if r.tracking_lost else r.run.error_pp_m * 1e9 for r in rows
                     if f"{r.experiment} {r.realization}" == lab and r.variant == v), None)
               for lab in labels] for v in variants}
    baseline = next((v for v in variants if v == AS_BUILT), None)
    return bar_chart(labels, groups, "Error budget: pp error of each variant beside the as-built loop (seed 1)",
                     "pp error [nm]", path, baseline)


def decomposition_markdown(rows: list[GapRow]) -> str:
    """The section: the chain's pp errors, its increments, the rule's coefficients and the headline."""
    if not rows:
        return ""
    nmv = lambda v: "no design" if v is None else f"{v * 1e9:.1f}"      # noqa: E731 - one table's format
    inc = lambda v: "-" if v is None else f"{v * 1e9:+.1f}"             # noqa: E731
    n = max(1 if r.steps[s] is None else r.steps[s].n for r in rows for s in STEPS)
    direct = md_table(["experiment", "DSP - circuit [nm]"] + [f"+ {s}" for s in DIRECT],
                      [[r.experiment, nmv(_gap(r))] + [inc(v) for v in direct_increments(r).values()] for r in rows])
    chain = md_table(["experiment", f"circuit ({rows[0].circuit_realization})"] + [f"+ {_label(s)}" for s in STEPS]
                     + [NOISE_FREE],
                     [[r.experiment, nmv(r.circuit_m)] + [nmv(None if r.steps[s] is None else r.steps[s].error_pp_m)
                                                          for s in STEPS]
                      + [nmv(r.noise_free_m)] for r in rows])
    steps = md_table(["experiment", "DSP - circuit [nm]"] + [_label(s) for s in STEPS],
                     [[r.experiment, nmv(_gap(r))] + [inc(r.increments_m[s]) for s in STEPS] for r in rows])
    c = rows[0].coefficients_s2
    coeffs = md_table(["loop, each designed by the rule", "error coefficient [s^2]", "x circuit"],
                      [[k, "no design" if v is None else f"{v:.4g}",
                        "-" if v is None or not c["circuit"] else f"{v / c['circuit']:.3g}"] for k, v in c.items()])
    return ("## Why the DSP is worse, taken apart\n\n" + headline(rows) + "\n\n"
            "The direct path, from the circuit to the DSP as built through the paper's law (pp error increments "
            f"[nm], mean over {n} noise seeds, paired):\n\n" + direct + "\n\n"
            "The chain in detail: each column adds one property of the 10 kHz code to the one before (pp error "
            f"[nm], mean over {n} noise seeds, the same seeds in every column, so the steps are paired; the "
            "circuit's column is the main table's). The detours are loops the DSP does not run (a continuous law "
            "behind the hold and delay; the law as Tustin code, which keeps the circuit's differentiator "
            "pole); they split the law's cost, and on the noise-dominated sines their steps are large and cancel. "
            "Every step's loop is designed by the same rule for itself; the converters change no "
            "design. The last column is the as-built DSP without sensor noise (one run).\n\n" + chain
            + "\n\nThe increments (each column minus the one before) [nm]; pp errors of noisy runs are extreme "
              "values, so the increments need not add up exactly:\n\n" + steps
            + "\n\nWhat the rule allows each loop (the frozen designs, `designs/`):\n\n" + coeffs)


def _label(step: str) -> str:
    """A step's column heading: detours marked as such."""
    return f"{step} (detour)" if step in DETOURS else step


def direct_increments(row: GapRow) -> dict[str, float | None]:
    """The direct path's steps [m] (`DIRECT`): circuit -> the paper's law with ideal converters, then each
    converter (None where a step had no design)."""
    law = row.steps[STEPS[2]]
    first = None if law is None or row.circuit_m is None else law.error_pp_m - row.circuit_m
    return {DIRECT[0]: first, **{s: row.increments_m[s] for s in DIRECT[1:]}}


def _gap(row: GapRow) -> float | None:
    """The as-built DSP's pp error minus the circuit's [m] (None when a step had no design)."""
    last = row.steps[STEPS[-1]]
    return None if last is None or row.circuit_m is None else last.error_pp_m - row.circuit_m


def headline(rows: list[GapRow]) -> str:
    """The sentences the numbers say: per experiment the largest step of the direct path (circuit -> the
    DSP as built through the paper's law), then the coefficients' split along the detours."""
    parts = []
    for r in rows:
        inc = {s: v for s, v in direct_increments(r).items() if v is not None}
        if inc and _gap(r) is not None:
            big = max(inc, key=inc.get)
            parts.append(f"{r.experiment}: {big}, {inc[big] * 1e9:+.0f} nm (whole gap {_gap(r) * 1e9:+.0f} nm)")
    text = ("The largest step of each experiment's gap on the direct path, circuit -> the paper's law with ideal "
            "converters -> + ADC -> + DAC (steps can be negative, so one can exceed the whole): "
            + "; ".join(parts) + ". " if parts else "")
    c = rows[0].coefficients_s2
    names = list(c)
    if all(v for v in c.values()):
        delay, tustin, own = (c[k] / c["circuit"] for k in names[1:4])
        text += (f"In the rule's terms the circuit's error coefficient becomes {own:.0f}x as the paper's law; "
                 f"through the detours, the continuous law behind the hold and compute delay is {delay:.0f}x and "
                 f"the law as Tustin code at the same rate {tustin:.0f}x. The {own / tustin:.0f}x from Tustin to "
                 "the paper's law is derivative bandwidth, not Euler as such: the Tustin code keeps the circuit's "
                 "differentiator pole (above the Nyquist frequency), whose derivatives barely lag up to ~1 kHz, "
                 "while a backward difference lags wT/2 near the crossover; the rule buys that phase back with "
                 "stiffness. The Tustin code pays in sensor noise (its derivatives' gain at Nyquist is the pole's, "
                 "w_d, against 2/T), which the rule does not see (docs/dsp.md).")
    return text


def heartbeat_markdown(rows: dict[tuple[str, str], RunRow], main: Sequence[RunRow] = ()) -> str:
    """The table from {(variant label, realization): ensemble row}; the first variant's cells are the main
    table's fig11 rows (`main`) where they are given, so that "as in the main table" is that table."""
    experiment = "yannier-fig11"
    mains = {r.name: r for r in main if r.experiment == experiment}
    body, seeds = [], {}
    for k, (label, _, _) in enumerate(VARIANTS):
        cells = [label]
        for r in REALIZATIONS:
            row = mains.get(r) if k == 0 and r in mains else rows.get((label, r))
            if row is None:
                cells.append("-")
                continue
            n = row.ensemble.n if row.ensemble else 1
            seeds.setdefault("main table" if k == 0 and r in mains else "variants", set()).add(f"{r} {n}")
            cells.append(spread(row, "error_pp_m", 1e9, 1))
        body.append(cells)
    counts = "; ".join(f"{where}: {', '.join(sorted(v))}" for where, v in seeds.items())
    return ("## Heartbeat: sensitivity to the assumed beat (fig11)\n\n"
            "The paper gives no waveform or rate; ours is McSharry et al. 2003, Table 1, at 60 beats/min. "
            f"pp error [nm], mean ± 1 sigma over the seeds ({counts}):\n\n"
            + md_table(["beat", "ideal loop [nm]", "DSP [nm]"], body))


_UNIT = {"R": "ohm", "C": "F"}


def verification_sections(opamp: str, bom: str, differences: Sequence[tuple] | None, margins: str, bode: Path,
                          drawn: Sequence[Path]) -> list[tuple[str, str, list]]:
    """The circuit as designed, for the report: its BOM (`bom`, Markdown; `differences`: (designator, block,
    part, sized, board) of `run --parts`' board, None without one), its loop gain (`margins`, `bode`) and its
    schematics (`drawn`: the SVG and PNG files)."""
    from piezo_smc.circuits.bom import eng
    blocks = sorted(p.name for p in drawn if p.suffix == ".svg" and p.stem != "controller")
    board = "" if differences is None else (
        " The analog runs and the loop gain used the board of `--parts`, whose parts differ from the sizing at: "
        + (", ".join(f"{d} ({blk}.{ref} {eng(was, _UNIT[ref[0]])} -> {eng(now, _UNIT[ref[0]])})"
                     for d, blk, ref, was, now in differences) or "none") + ".")
    return [("Bill of materials", f"`bom.csv`: every part of the controller as sized from the design rule's gains "
             f"({opamp} op-amps).{board}\n\n" + bom, []),
            ("Loop gain", "ngspice `.ac` of the circuit with the plant, broken at the HV-amplifier input, beside "
             "the ideal law's:\n\n```" + margins + "\n```", [("analog loop gain", bode)]),
            ("Schematics", "Drawn from the same block data that writes the netlists (`circuits/schematics.py`); "
             "the whole controller here, each block beside the report in `verification/schematics/` (SVG and PNG: "
             + ", ".join(f"`{b}`" for b in blocks) + ").",
             [("the controller (Fig. 2 + Fig. 4) with its sized parts", p) for p in drawn
              if p.suffix == ".png" and p.stem == "controller"])]
