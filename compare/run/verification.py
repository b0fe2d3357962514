"""What `piezo-smc verify` adds to the per-block checks: the closed loop built from drawn parts
(Monte Carlo and a worst-case corner), the analog loop gain, the BOM files and the schematics.

The board (`circuits.parts.Board`: the shipped BOM or the user's ``--parts`` file) is the nominal
draw; the corners and the seeded draws spread its parts by its own tolerances, distributions and
matched groups. Each draw (`circuits.montecarlo`) is judged three ways:

- **stable**: every closed-loop pole of the loop built from the drawn parts' realized block
  transfer functions (ideal op-amps) around the linear plant has Re < 0, on both hysteresis
  brackets (a = 0, a = Bouc-Wen A);
- **margins**: gain/phase margins and M_s from ngspice `.ac` of the *circuit* with the drawn
  parts and op-amp GBWs, broken at the HV-amplifier input (`circuits.loop_gain`), both brackets;
- **tracking**: the pp true error (x_d - x, after the experiment's start-up) of a NOISE-FREE
  ngspice transient of each of `MC_EXPERIMENTS` at a `MC_MAX_STEP` max step (docs/analog.md:
  noise-free runs keep their error at 100 us), drawn parts, GBWs and offsets; beside it the
  measured error channel x_d - x_m (the sensor's view, what the paper's scope showed) and the true
  error taken apart (`error_parts`): its static part (the op-amps' offsets), the gain
  (scale-factor) error that a one-point calibration removes, and the dynamic pp that remains.

Yield: stable and every pp error within `ERROR_SPEC` of the nominal circuit's (the nominal
triangle of Fig. 10 alone has ~77 nm noise-free: its corners, not the parts). The verdict holds the yield's
exact lower bound to `YIELD_TARGET` and both tracking corners to the spec (the spec and the result types:
`compare.cases.acceptance`; the words and figures: `compare.report.verification`). Every verify, Monte Carlo
or not, judges the board's closed loop (`closed_loop_verdict`: realized poles, M_s against the rule's bound)
and each part's sensitivity (`sensitivity_text`: which parts need a tighter range); `design_text` says
which design is checked (the frozen board, or a vendor model's redesign). Functions for the lead's `run` and report: `write_bom`,
`loop_gain_figure`, `circuits.schematics.write_schematics`.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from piezo_smc.circuits.blocks import CircuitSpec, controller_blocks
from piezo_smc.circuits.bom import bom_lines, designators, write_bom_csv
from piezo_smc.circuits.closed_loop import simulate_analog
from piezo_smc.circuits.loop_gain import brackets, circuit_loop_gain, ideal_loop_gain, margins
from piezo_smc.circuits.montecarlo import (Draw, corners, draw_parts, gain_error_parts, nominal, realized_poles,
                                           tracking_error)
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.circuits.parts import Board
from piezo_smc.compare.cases import experiments as ex
from piezo_smc.compare.cases.acceptance import (BRACKET_KEYS, ERROR_SPEC, MC_EXPERIMENTS, MC_MAX_STEP,
                                                TRACKING_CORNERS, Cause, Culprit, MonteCarlo, StaticError)
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.report import verification as words
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams


@dataclass(frozen=True)
class Job:
    """One draw to judge; picklable for a worker process or a Dask task."""

    draw: Draw
    plant: PlantParams
    spec: DesignSpec
    opamp: str
    experiments: tuple[str, ...] = MC_EXPERIMENTS
    max_step: float = MC_MAX_STEP


def judge(job: Job) -> dict:
    """The row of one draw: stability, margins per bracket, pp errors [m], verdict."""
    gains = design(job.plant, job.spec)
    blocks = controller_blocks(job.plant, gains)
    d = job.draw
    row: dict = {"label": d.label}
    stable = True
    for key, (name, pl) in zip(BRACKET_KEYS, brackets(job.plant).items()):
        re_max = float(np.max(realized_poles(job.plant, blocks, d.values, pl.stage.bw_alpha).real))
        stable &= re_max < 0
        f, L = circuit_loop_gain(pl, gains, job.opamp, values=d.values, opamps=d.opamps(job.opamp))
        m = margins(f, L)
        row.update({f"pole_re_{key}": re_max, f"pm_deg_{key}": m.pm, f"gm_{key}": m.gm_up, f"ms_{key}": m.ms,
                    f"crossover_hz_{key}": m.crossover})
    quiet = replace(job.plant, sensor=replace(job.plant.sensor, noise_rms=0.0))
    for name in job.experiments:
        e = ex.EXPERIMENTS[name]
        try:
            r = simulate_analog(e.reference, e.duration, quiet, job.spec, opamp=job.opamp, max_step=job.max_step,
                                values=d.values, opamps=d.opamps(job.opamp))
            pp = tracking_metrics(r.time, r.reference, r.true_error, e.startup).error_pp
            pp_meas = tracking_metrics(r.time, r.reference, r.error, e.startup).error_pp
            static, gain, dynamic = error_parts(r.time, r.reference, r.true_error, e.startup)
        except (RuntimeError, ValueError):            # ngspice gave up: the draw does not work
            pp = pp_meas = static = gain = dynamic = math.inf
        row.update({f"pp_{name}": pp, f"pp_meas_{name}": pp_meas, f"mean_{name}": static, f"gain_{name}": gain,
                    f"dyn_{name}": dynamic})
    row["stable"] = bool(stable)
    return row


def error_parts(t: np.ndarray, xd: np.ndarray, e: np.ndarray, startup: float) -> tuple[float, float, float]:
    """(static [m], gain [1], dynamic pp [m]) of an error e(t) after `startup` [s]: the least-squares
    e = static + gain (x_d - mean x_d) + rest; a one-point scale calibration removes `gain`, the
    offset calibration `static`, and the pp of the rest is the dynamic error."""
    w = t >= startup
    x = xd[w] - np.mean(xd[w])
    static = float(np.mean(e[w]))
    gain = float(np.dot(x, e[w] - static) / np.dot(x, x)) if np.dot(x, x) > 0 else 0.0
    return static, gain, float(np.ptp(e[w] - static - gain * x))


def within_spec(row: dict, nominal_row: dict) -> bool:
    """Stable, and every pp error within `ERROR_SPEC` of the nominal circuit's."""
    return row["stable"] and all(row[f"pp_{e}"] <= nominal_row[f"pp_{e}"] + ERROR_SPEC for e in MC_EXPERIMENTS)


def run_monte_carlo(plant: PlantParams, spec: DesignSpec, opamp: str, n: int, seed: int, board: Board,
                    executor) -> MonteCarlo:
    """The board, its corners and `n` seeded draws, judged on `executor` (local or Dask)."""
    blocks = board.blocks(controller_blocks(plant, design(plant, spec)))
    draws = [nominal(blocks)] + corners(plant, blocks, board, opamp) + draw_parts(blocks, n, seed, board, opamp)
    start = time.perf_counter()
    rows = executor.map(judge, [Job(d, plant, spec, opamp) for d in draws], label=lambda j: j.draw.label)
    for r in rows:
        r["ok"] = within_spec(r, rows[0])
    mc = MonteCarlo(rows, draws, time.perf_counter() - start, blocks, {})
    groups = list(board.groups().values())
    return replace(mc, causes={k: _cause(plant, blocks, draws[0], draws[k], groups)
                               for k in (*TRACKING_CORNERS, mc.worst())})


def _cause(plant: PlantParams, blocks: list, nominal_draw: Draw, draw: Draw, groups: list) -> Cause:
    """The draw's 1 Hz tracking gain error and the parts that move it most (`gain_error_parts`)."""
    refs, nom = designators(blocks), nominal_draw.values
    return Cause(abs(tracking_error(plant, blocks, draw.values)),
                 tuple(Culprit(refs[(b, p)], b, p, draw.values[b][p] / nom[b][p] - 1, move)
                       for b, p, move in gain_error_parts(plant, blocks, draw.values, groups)))


def closed_loop_verdict(plant: PlantParams, spec: DesignSpec, board: Board, found: dict, ms_bound: float
                        ) -> tuple[str, list[str]]:
    """The stability and M_s lines of every `verify` and its failures (empty: none): the closed-loop poles of
    `board`'s realized block TFs (ideal op-amps) around the linear plant on both hysteresis brackets
    (`circuits.montecarlo.realized_poles`: stable iff every Re < 0), and the circuit's M_s (ngspice .ac,
    `found` of `loop_gain_figure`) against the rule's bound `ms_bound`."""
    blocks = board.blocks(controller_blocks(plant, design(plant, spec)))
    worst = {name: float(np.max(realized_poles(plant, blocks, board.values, pl.stage.bw_alpha).real))
             for name, pl in brackets(plant).items()}
    stable = all(re < 0 for re in worst.values())
    poles = ", ".join(f"{re:+.0f} 1/s at {name}" for name, re in worst.items())
    ms = {name: both["circuit"].ms for name, both in found.items()}
    within = all(m <= ms_bound for m in ms.values())
    lines = [f"\nClosed loop of this board (realized block TFs, ideal op-amps, linear plant): "
             + (f"stable, rightmost pole {poles}" if stable else f"UNSTABLE: rightmost pole {poles} (Re >= 0)"),
             "Peak sensitivity of the circuit (ngspice .ac): "
             + ", ".join(f"M_s {m:.2f} at {name}" for name, m in ms.items())
             + (f", within the rule's bound {ms_bound:g}" if within else f": PAST the rule's bound {ms_bound:g}")]
    return "\n".join(lines), (([] if stable else ["closed loop UNSTABLE"])
                              + ([] if within else [f"M_s past the rule's bound {ms_bound:g}"]))


#: How much `sensitivity_text` tightens a part at a time [1] (1 % -> 0.1 %), and its most steps.
TIGHTEN_FACTOR = 10.0
TIGHTEN_STEPS = 200


def sensitivity_text(plant: PlantParams, spec: DesignSpec, board: Board, ms_bound: float) -> tuple[str, list[str]]:
    """The per-part sensitivity table of `verify` (`circuits.montecarlo.part_sensitivities`) and the parts that
    need a tighter range: the root sum of squares of every part's change (per % times its range) is held to the
    tracking spec `ERROR_SPEC` on Fig. 8's reference and to the M_s headroom to `ms_bound`; while either is
    exceeded, the part with the largest share (of its budget) is tightened `TIGHTEN_FACTOR`x (first order: the
    slopes stay those of the board). Returns the text and the failure (empty: none) when a part needs a tighter
    range than the board gives it."""
    from piezo_smc.circuits.montecarlo import part_range, part_sensitivities, realized_ms
    blocks = board.blocks(controller_blocks(plant, design(plant, spec)))
    found = part_sensitivities(plant, blocks, board)
    ms = realized_ms(plant, blocks, board.values, (0.0, plant.stage.bw_alpha))
    pp = _reference_pp(MC_EXPERIMENTS[0])
    ranges = np.array([100 * part_range(board, s.block, s.part) for s in found])                    # [%]
    slopes = np.array([[max(s.tracking_per_pct, s.tracking_per_pct_at_corner) * pp / ERROR_SPEC,
                        abs(s.ms_per_pct) / (ms_bound - ms)] for s in found])                       # [1/%] of budget
    needs = ranges.copy()
    for _ in range(TIGHTEN_STEPS):
        share = slopes * needs[:, None]
        if np.all(np.sqrt(np.sum(share ** 2, axis=0)) <= 1.0):
            break
        needs[int(np.argmax(np.max(share, axis=1)))] /= TIGHTEN_FACTOR
    rss = np.sqrt(np.sum((slopes * ranges[:, None]) ** 2, axis=0))
    rows = [(s, slopes[k, 0] * ERROR_SPEC, needs[k] / 100, ranges[k] / 100) for k, s in enumerate(found)]
    text = words.sensitivity_table(rows, designators(blocks), pp, ERROR_SPEC, ms_bound - ms,
                                   rss[0] * ERROR_SPEC, rss[1] * (ms_bound - ms))
    tight = [designators(blocks)[(s.block, s.part)] for s, _, need, have in rows if need < have]
    return text, ([f"parts need tighter tolerances ({', '.join(tight)})"] if tight else [])


def _reference_pp(experiment: str) -> float:
    """[m] the pp of an experiment's reference over its run (Fig. 8: 35.69 um)."""
    e = ex.EXPERIMENTS[experiment]
    t = np.linspace(0.0, e.duration, 20001)
    return float(np.ptp(e.reference(t)))


def design_text(plant: PlantParams, chosen, frozen, opamp: str) -> str:
    """The line that says which design `verify` checks (`laws.design_rule.Design`s): the frozen board with a
    vendor model in each op-amp section, or a redesign named as not the frozen one, with the GBW it used
    and every part value it changes."""
    if ":" not in opamp:
        return f"design: {chosen.source}, {chosen.model}"
    name = opamp.split(":")[1]
    board = (f"the frozen board {frozen.source.removeprefix('frozen (').rstrip(')')}" if frozen.source.startswith("frozen")
             else f"the TL07x board ({frozen.source})")
    if chosen is frozen:
        return (f"design: {board}, {frozen.model}; each op-amp section simulated by the vendor model {name} "
                f"(--redesign: the rule on {name}'s own loop instead)")
    from piezo_smc.circuits.bom import eng
    from piezo_smc.circuits.loop_model import opamp_gbw
    old = controller_blocks(plant, design(plant, frozen.spec))
    new = {b.name: b.values() for b in controller_blocks(plant, design(plant, chosen.spec))}
    refs = designators(old)
    moved = [f"{refs[(b.name, p.ref)]} {eng(p.value, 'ohm' if p.kind == 'R' else 'F')} -> "
             f"{eng(new[b.name][p.ref], 'ohm' if p.kind == 'R' else 'F')}"
             for b in old for p in b.parts if new[b.name][p.ref] != p.value]
    from piezo_smc.circuits.vendor import given_gbw
    where = "given with --gbw" if given_gbw(opamp)[1] else "its open-loop unity-gain crossover, ngspice .ac"
    return (f"design: NOT {board}: redesigned by the rule for {name}, GBW {opamp_gbw(opamp) / 1e6:.3g} MHz "
            f"({where}); {len(moved)} part value(s) differ from it"
            + (": " + ", ".join(moved) if moved else ""))


def write_monte_carlo(folder: Path, mc: MonteCarlo) -> list[Path]:
    """``montecarlo.csv`` (one row per draw), ``worst_draw.csv`` (its parts) and ``montecarlo.png``."""
    folder = Path(folder)
    rows = mc.rows
    keys = list(rows[0])
    with (folder / "montecarlo.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)
    k = mc.worst()
    nom, draw = mc.draws[0].values, mc.draws[k].values
    refs = designators(mc.blocks)
    with (folder / "worst_draw.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["designator", "block", "part", "nominal", "drawn", "deviation_pct"])
        for b in nom:
            for p in nom[b]:
                w.writerow([refs[(b, p)], b, p, f"{nom[b][p]:.6g}", f"{draw[b][p]:.6g}",
                            f"{100 * (draw[b][p] / nom[b][p] - 1):+.3f}"])
    words.montecarlo_figure(folder / "montecarlo.png", mc)
    return [folder / "montecarlo.csv", folder / "worst_draw.csv", folder / "montecarlo.png"]


def write_bom(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
              opamp: str = BOARD_OPAMP, board: Board | None = None) -> tuple[Path, str]:
    """Write ``folder/bom.csv`` and ``folder/bom.md`` of `board` (default: the shipped one); return the
    CSV path and the markdown table (for the report: ``path, table = write_bom(results, plant, spec)``)."""
    from piezo_smc.circuits.parts import shipped_board
    blocks = controller_blocks(plant, design(plant, spec), CircuitSpec())
    lines = bom_lines(blocks, board or shipped_board(blocks), opamp)
    path = write_bom_csv(Path(folder) / "bom.csv", lines)
    table = words.bom_markdown(lines)
    (Path(folder) / "bom.md").write_text(table)
    return path, table


def loop_gain_figure(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
                     opamp: str = BOARD_OPAMP, values: dict | None = None) -> tuple[dict, Path]:
    """The circuit's L(jw) (ngspice .ac) and the ideal law's on both brackets, their margins, and the Bode
    plot ``folder/loop_gain.png`` (`compare.report.verification.bode_figure`); `values`: the board's parts
    (block -> part -> value; default as sized). Returns ({bracket: {'circuit': Margins, 'ideal': Margins}},
    path)."""
    from piezo_smc.laws.design_rule import DesignRule
    gains = design(plant, spec)
    found, curves = {}, {}
    for name, pl in brackets(plant).items():
        f, L = circuit_loop_gain(pl, gains, opamp, values=values)
        Li = ideal_loop_gain(pl, gains, f)
        found[name] = {"circuit": margins(f, L), "ideal": margins(f, Li)}
        curves[name] = (f, L, Li, found[name]["circuit"])
    path = words.bode_figure(Path(folder) / "loop_gain.png", curves, opamp, DesignRule().max_sensitivity)
    return found, path


def static_error(plant: PlantParams, spec: DesignSpec, opamp: str, values: dict | None = None) -> StaticError | str:
    """The stage's static position error at rest from the op-amps' stated input offsets and bias currents
    (`circuits.opamps.SPREADS`), by the closed loop's per-op-amp sensitivity
    (`circuits.loop_gain.offset_sensitivity`, ngspice .op); the reason when the model states none."""
    from piezo_smc.circuits.bom import PACKAGES, opamp_designators
    from piezo_smc.circuits.loop_gain import offset_sensitivity
    from piezo_smc.circuits.opamps import SPREADS
    spread = SPREADS.get(opamp)
    if spread is None:
        return f"the {opamp} model states no offset or bias spread (circuits/opamps.py SPREADS)"
    gains = design(plant, spec)
    blocks = controller_blocks(plant, gains)
    vals = values or {b.name: b.values() for b in blocks}
    sens = offset_sensitivity(plant, gains, opamp, values)
    units = opamp_designators(blocks, PACKAGES[opamp][1])
    # bias current through the feedback resistance, referred to the input (conservative: noise gain >= 1)
    worst_v = {b: spread.offset_max + spread.bias_max * vals[b].get("Rf", vals[b].get("R4", 0.0)) for b in sens}
    rss = math.sqrt(sum((s * spread.offset_sigma) ** 2 for s in sens.values()))
    worst = sum(abs(s) * worst_v[b] for b, s in sens.items())
    top = sorted(sens, key=lambda b: -abs(sens[b]) * worst_v[b])[:3]
    return StaticError(opamp, spread.offset_sigma, spread.offset_max, spread.bias_max, rss, worst,
                       tuple((units[b], b, sens[b]) for b in top))
