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
triangle of Fig. 10 alone has ~77 nm noise-free: its corners, not the parts). The verdict holds the yield to
`YIELD_TARGET`. Functions for the lead's `run` and report: `write_bom`, `loop_gain_figure`,
`circuits.schematics.write_schematics`.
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
from piezo_smc.circuits.parts import Board
from piezo_smc.compare.cases import experiments as ex
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.report.tables import md_table
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

MC_EXPERIMENTS = ("yannier-fig8", "yannier-fig10")
#: Transient max step of the Monte Carlo [s]: noise-free, 100 us gives the 20 us errors (docs/analog.md).
MC_MAX_STEP = 100e-6
#: Tracking spec of a draw [m]: its noise-free pp true error may exceed the nominal circuit's by at most a
#: fifth of the paper's 50 nm analog error (Fig. 8), small beside the sensor's noise floor.
ERROR_SPEC = 10e-9
#: Share of draws that must meet the spec for `verify` to pass.
YIELD_TARGET = 0.95
BRACKET_KEYS = ("a0", "aA")
#: A worst draw's parts are named by their tracking gain error when its |1 - T| at 1 Hz is at least this [1]
#: (1e-4: 3.6 nm on Fig. 8's 35.69 um, a third of the spec); below it the excess is dynamic.
GAIN_NAMED = 1e-4
#: Rows before the random draws: the nominal board, the M_s corner and the two tracking corners.
FIXED_ROWS = 4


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


@dataclass(frozen=True)
class MonteCarlo:
    rows: list[dict]               # nominal, corner, then the draws
    draws: list[Draw]              # same order
    wall_s: float
    blocks: list                   # the sized blocks (nominal parts)
    plant: PlantParams

    @property
    def sample(self) -> list[dict]:
        return self.rows[FIXED_ROWS:]

    @property
    def yield_(self) -> float:
        return sum(r["ok"] for r in self.sample) / max(1, len(self.sample))

    def worst(self) -> int:
        """Index (into `rows`) of the worst random draw: unstable first, then the largest pp / spec."""
        def badness(k):
            r = self.rows[k]
            return (not r["stable"], max(r[f"pp_{n}"] for n in MC_EXPERIMENTS if f"pp_{n}" in r))
        return max(range(FIXED_ROWS, len(self.rows)), key=badness)


def run_monte_carlo(plant: PlantParams, spec: DesignSpec, opamp: str, n: int, seed: int, board: Board,
                    executor) -> MonteCarlo:
    """The board, its corners and `n` seeded draws, judged on `executor` (local or Dask)."""
    blocks = board.blocks(controller_blocks(plant, design(plant, spec)))
    draws = [nominal(blocks)] + corners(plant, blocks, board, opamp) + draw_parts(blocks, n, seed, board, opamp)
    start = time.perf_counter()
    rows = executor.map(judge, [Job(d, plant, spec, opamp) for d in draws], label=lambda j: j.draw.label)
    for r in rows:
        r["ok"] = within_spec(r, rows[0])
    return MonteCarlo(rows, draws, time.perf_counter() - start, blocks, plant)


def _nm(v: float) -> str:
    return f"{v * 1e9:.2f}" if math.isfinite(v) else "failed"


def _short(e: str) -> str:
    return e.split("-")[-1]


def board_note(board: Board) -> str:
    """One line on where the board's parts and spreads come from."""
    groups = "; ".join(f"matched {g}: {', '.join(f'{b}.{r}' for b, r in m)} at "
                       f"{100 * board.specs[m[0]].ratio:g} % ratio" for g, m in sorted(board.groups().items()))
    kinds = {}
    for (_, ref), sp in board.specs.items():
        if not sp.match:
            kinds.setdefault(ref[0], set()).add((sp.tolerance, sp.distribution_text()))
    loose = ", ".join(f"{k} " + "/".join(f"+-{100 * t:g} % {d}" for t, d in sorted(v)) for k, v in sorted(kinds.items()))
    return f"parts: {board.source} ({loose}{'; ' + groups if groups else ''})"


def summary(mc: MonteCarlo, n: int, seed: int, board: Board, opamp: str, ms_bound: float) -> str:
    """The text `verify` prints: yield, spreads, corners, the cases past the rule's M_s bound, the worst
    draw's parts."""
    lines = [f"\nClosed-loop Monte Carlo: {n} draws, seed {seed}, op-amp {opamp} (GBW/offset spreads: "
             f"circuits/opamps.py SPREADS); {board_note(board)}",
             f"  stable: realized block TFs' closed-loop poles, both hysteresis brackets; margins: ngspice .ac "
             f"broken at the HV-amplifier input; tracking: noise-free ngspice transients, max step "
             f"{MC_MAX_STEP * 1e6:g} us; spec: pp true error <= nominal + {ERROR_SPEC * 1e9:g} nm",
             "  pp = true error x_d - x, meas = measured channel x_d - x_m, gain = scale-factor error (a one-point "
             "calibration removes it), dyn = pp after removing offset and gain, static = mean error [nm]"]
    cols = []
    for e in MC_EXPERIMENTS:
        k = _short(e)
        cols += [(f"pp {k}", f"pp_{e}", "nm"), (f"meas {k}", f"pp_meas_{e}", "nm"), (f"gain% {k}", f"gain_{e}", "%"),
                 (f"dyn {k}", f"dyn_{e}", "nm")]
    cols.append((f"static {_short(MC_EXPERIMENTS[0])}", f"mean_{MC_EXPERIMENTS[0]}", "nm"))
    margins_cols = [("PM a=0", "pm_deg_a0", "1"), ("PM a=A", "pm_deg_aA", "1"), ("GM a=0", "gm_a0", "2"),
                    ("Ms a=0", "ms_a0", "2"), ("Ms a=A", "ms_aA", "2")]
    lines.append(f"  {'':18s} {'stable':>6s} " + " ".join(f"{h:>9s}" for h, _, _ in cols + margins_cols))

    def fmt(v, how):
        if not math.isfinite(v):
            return "failed"
        return {"nm": f"{v * 1e9:.2f}", "%": f"{100 * v:+.3f}", "1": f"{v:.1f}", "2": f"{v:.2f}"}[how]

    def line(label, r):
        return (f"  {label:18s} {'yes' if r['stable'] else 'NO':>6s} "
                + " ".join(f"{fmt(r[key], how):>9s}" for _, key, how in cols + margins_cols))

    lines += [line(r["label"], r) for r in mc.rows[:FIXED_ROWS]]
    sample = mc.sample
    for stat, fn in (("draws: min", np.min), ("draws: mean", np.mean), ("draws: max", np.max)):
        agg = {k: float(fn([r[k] for r in sample])) for k in sample[0] if k not in ("label", "stable", "ok")}
        agg["stable"] = all(r["stable"] for r in sample) if stat.endswith("min") else True
        lines.append(line(stat, agg))
    past = [f"{r['label']} (" + ", ".join(f"M_s {r[f'ms_{k}']:.2f} at {b}" for k, b in zip(BRACKET_KEYS, ("a=0", "a=A"))
                                        if r[f"ms_{k}"] > ms_bound) + ")"
            for r in mc.rows if max(r["ms_a0"], r["ms_aA"]) > ms_bound]
    lines.append(f"  past the rule's M_s bound {ms_bound:g}: " + ("; ".join(past) if past else "none"))
    refs = designators(mc.blocks)
    nom = mc.draws[0].values

    def culprits(draw):
        return ", ".join(f"{refs[(b, p)]} ({b}.{p} {100 * (draw.values[b][p] / nom[b][p] - 1):+.3f} %: "
                         f"{100 * move:+.3f} %)" for b, p, move in gain_error_parts(mc.plant, mc.blocks, draw.values,
                                                                                   list(board.groups().values())))

    for k in (2, 3):
        corner = mc.draws[k]
        lines.append(f"  {corner.label}: its realized loop's 1 Hz tracking error |1 - T| "
                     f"{100 * abs(tracking_error(mc.plant, mc.blocks, corner.values)):.3f} % (a = 0), mostly from "
                     + culprits(corner))
    k = mc.worst()
    worst, draw = mc.rows[k], mc.draws[k]
    gain = abs(tracking_error(mc.plant, mc.blocks, draw.values))
    cause = (f"mostly from {culprits(draw)}" if gain >= GAIN_NAMED else
             "no gain error to name: its excess is dynamic (" + ", ".join(
                 f"dyn {_short(e)} {fmt(worst[f'dyn_{e}'], 'nm')} nm, nominal {fmt(mc.rows[0][f'dyn_{e}'], 'nm')}"
                 for e in MC_EXPERIMENTS) + ")")
    lines.append(f"  worst draw: {worst['label']} ("
                 + ", ".join(f"{_short(e)} {fmt(worst[f'pp_{e}'], 'nm')} nm" for e in MC_EXPERIMENTS)
                 + f"): its realized loop's 1 Hz tracking error |1 - T| {100 * gain:.3f} % (a = 0), {cause}; "
                 "all its parts: worst_draw.csv")
    ok = sum(r["ok"] for r in sample)
    lines.append(f"  yield: {ok}/{len(sample)} = {100 * mc.yield_:.1f} % stable and within nominal + "
                 f"{ERROR_SPEC * 1e9:g} nm (target {100 * YIELD_TARGET:g} %: "
                 f"{'PASS' if mc.yield_ >= YIELD_TARGET else 'FAIL'}); {len(mc.rows)} judged in {mc.wall_s:.0f} s wall")
    return "\n".join(lines)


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
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sample = mc.sample
    fig, axes = plt.subplots(1, len(MC_EXPERIMENTS) + 1, figsize=(4.2 * (len(MC_EXPERIMENTS) + 1), 3.4))
    for ax, e in zip(axes, MC_EXPERIMENTS):
        pp = np.array([r[f"pp_{e}"] for r in sample]) * 1e9
        ax.hist(pp[np.isfinite(pp)], bins=20, color="tab:blue")
        ax.axvline((rows[0][f"pp_{e}"] + ERROR_SPEC) * 1e9, color="tab:red", ls="--",
                   label=f"spec: nominal + {ERROR_SPEC * 1e9:g} nm")
        ax.axvline(rows[0][f"pp_{e}"] * 1e9, color="k", lw=1, label="nominal")
        ax.set(xlabel=f"{e}: noise-free pp true error [nm]", ylabel="draws")
        ax.legend(fontsize=7)
    ax = axes[-1]
    for key, colour in zip(BRACKET_KEYS, ("tab:blue", "tab:orange")):
        ax.hist([r[f"pm_deg_{key}"] for r in sample], bins=20, alpha=0.6, color=colour, label=f"bracket {key}")
    ax.set(xlabel="phase margin (ngspice .ac) [deg]", ylabel="draws")
    ax.legend(fontsize=7)
    fig.suptitle(f"{len(sample)} drawn circuits: yield {100 * mc.yield_:.0f} %", fontsize=10)
    fig.tight_layout()
    fig.savefig(folder / "montecarlo.png", dpi=120)
    plt.close(fig)
    return [folder / "montecarlo.csv", folder / "worst_draw.csv", folder / "montecarlo.png"]


def write_bom(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
              opamp: str = "tl07x", board: Board | None = None) -> tuple[Path, str]:
    """Write ``folder/bom.csv`` and ``folder/bom.md`` of `board` (default: the shipped one); return the
    CSV path and the markdown table (for the report: ``path, table = write_bom(results, plant, spec)``)."""
    from piezo_smc.circuits.bom import HEADERS
    from piezo_smc.circuits.parts import shipped_board
    blocks = controller_blocks(plant, design(plant, spec), CircuitSpec())
    lines = bom_lines(blocks, board or shipped_board(blocks), opamp)
    path = write_bom_csv(Path(folder) / "bom.csv", lines)
    table = md_table(HEADERS, [ln.row() for ln in lines])
    (Path(folder) / "bom.md").write_text(table)
    return path, table


#: Frequency range of the Bode plot [Hz] and its magnitude floor [dB]: both crossovers (1.5-4 kHz) and the
#: phase crossovers (5-20 kHz) inside, the 1 MHz end of the sweep (|L| near -200 dB) left out.
BODE_HZ = (1.0, 1.0e5)
BODE_FLOOR_DB = -60.0


def loop_gain_figure(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
                     opamp: str = "tl07x", values: dict | None = None) -> tuple[dict, Path]:
    """Bode plot ``folder/loop_gain.png`` of the circuit's L(jw) (ngspice .ac) beside the ideal law's, both
    brackets, the phase and gain margins marked, and |S| = |1/(1 + L)| beside it with the rule's M_s bound;
    `values`: the board's parts (block -> part -> value; default as sized). Returns
    ({bracket: {'circuit': Margins, 'ideal': Margins}}, path)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from piezo_smc.laws.design_rule import DesignRule
    gains = design(plant, spec)
    fig = plt.figure(figsize=(11, 5.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(3, 2))
    ax_m, ax_s = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[:, 1])
    ax_p = fig.add_subplot(grid[1, 0], sharex=ax_m)
    found = {}
    for k, ((name, pl), colour) in enumerate(zip(brackets(plant).items(), ("tab:blue", "tab:orange"))):
        f, L = circuit_loop_gain(pl, gains, opamp, values=values)
        Li = ideal_loop_gain(pl, gains, f)
        found[name] = {"circuit": margins(f, L), "ideal": margins(f, Li)}
        m = found[name]["circuit"]
        show = (f >= BODE_HZ[0]) & (f <= BODE_HZ[1])
        for resp, style, what in ((L, "-", f"circuit ({opamp})"), (Li, ":", "ideal law")):
            ax_m.semilogx(f[show], 20 * np.log10(np.abs(resp[show])), style, color=colour, label=f"{what}, {name}")
            ax_p.semilogx(f[show], np.degrees(np.unwrap(np.angle(resp)))[show], style, color=colour)
            ax_s.semilogx(f[show], 20 * np.log10(np.abs(1 / (1 + resp[show]))), style, color=colour,
                          label=f"{what}, {name}")
        ax_p.plot([m.crossover], [m.pm - 180], "o", color=colour)
        ax_p.annotate(f"PM {m.pm:.1f} deg at {m.crossover:.0f} Hz ({name})", (m.crossover, m.pm - 180), fontsize=7,
                      xytext=(8, 10 - 14 * k), textcoords="offset points")
        phase = np.degrees(np.unwrap(np.angle(L)))
        if math.isfinite(m.gm_up):
            fg = float(np.exp(np.interp(-m.gm_up_db, -20 * np.log10(np.abs(L[phase < -180])),
                                        np.log(f[phase < -180])))) if np.any(phase < -180) else math.nan
            if math.isfinite(fg):
                ax_m.vlines(fg, -m.gm_up_db, 0, color=colour, lw=2)
                ax_m.annotate(f"GM {m.gm_up:.2f} ({m.gm_up_db:.1f} dB, {name})", (fg, -m.gm_up_db), fontsize=7,
                              xytext=(6, -12 - 10 * k), textcoords="offset points")
        ax_s.plot([f[np.argmax(np.abs(1 / (1 + L)))]], [20 * np.log10(m.ms)], "o", color=colour)
        ax_s.annotate(f"M_s {m.ms:.2f} ({name})", (f[np.argmax(np.abs(1 / (1 + L)))], 20 * np.log10(m.ms)),
                      fontsize=7, xytext=(-70, 8 + 10 * k), textcoords="offset points")
    bound = DesignRule().max_sensitivity
    ax_s.axhline(20 * np.log10(bound), color="tab:red", ls="--", lw=0.8, label=f"rule's bound M_s = {bound:g}")
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.axhline(-180, color="k", lw=0.6)
    ax_m.set(ylabel="|L| [dB]", ylim=(BODE_FLOOR_DB, None),
             title="loop gain L, broken at the HV-amplifier input (ngspice .ac)")
    ax_p.set(xlabel="frequency [Hz]", ylabel="arg L [deg]", ylim=(-400, 0))
    ax_s.set(xlabel="frequency [Hz]", ylabel="|S| = |1/(1 + L)| [dB]", ylim=(-40, 12), title="sensitivity")
    ax_m.legend(fontsize=6)
    ax_s.legend(fontsize=6, loc="lower right")
    for ax in (ax_m, ax_p, ax_s):
        ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    path = Path(folder) / "loop_gain.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return found, path


def static_text(plant: PlantParams, spec: DesignSpec, opamp: str, values: dict | None = None) -> str:
    """The static error line `verify` prints: the stage's static position error at rest from the op-amps'
    stated input offsets and bias currents (`circuits.opamps.SPREADS`), by the closed loop's per-op-amp
    sensitivity (`circuits.loop_gain.offset_sensitivity`, ngspice .op)."""
    from piezo_smc.circuits.bom import PACKAGES, opamp_designators
    from piezo_smc.circuits.loop_gain import offset_sensitivity
    from piezo_smc.circuits.opamps import SPREADS
    spread = SPREADS.get(opamp)
    if spread is None:
        return f"\nStatic error: the {opamp} model states no offset or bias spread (circuits/opamps.py SPREADS)"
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
    return (f"\nStatic error at rest (x_d = 0; ngspice .op of the closed loop, one op-amp's input offset at a time; "
            f"{opamp}: VIO sigma {spread.offset_sigma * 1e3:g} mV, max {spread.offset_max * 1e3:g} mV, bias "
            f"{spread.bias_max * 1e12:g} pA x R_f): {rss * 1e9:.0f} nm (1 sigma, rss), "
            f"{worst * 1e9:.0f} nm worst case (every op-amp at its max, worst sign); most from "
            + ", ".join(f"{units[b]} {b} ({sens[b] * 1e-3 * 1e9:+.0f} nm/mV)" for b in top)
            + ". A static offset: an offset calibration (or trim) removes it, the pp error does not see it")


def margins_text(found: dict) -> str:
    """The loop-gain lines `verify` prints."""
    out = ["\nLoop gain broken at the HV-amplifier input (ngspice .ac, 1 Hz - 1 MHz) vs the ideal law:"]
    for name, both in found.items():
        for what, m in both.items():
            out.append(f"  {name:10s} {what:8s} PM {m.pm:6.1f} deg at {m.crossover:7.0f} Hz, GM {m.gm_up:5.2f} "
                       f"({m.gm_up_db:4.1f} dB), Ms {m.ms:4.2f}")
    return "\n".join(out)
