"""What `piezo-smc verify` adds to the per-block checks: the closed loop built from drawn parts
(Monte Carlo and a worst-case corner), the analog loop gain, the BOM files and the schematics.

Each draw (`circuits.montecarlo`) is judged three ways:

- **stable**: every closed-loop pole of the loop built from the drawn parts' realized block
  transfer functions (ideal op-amps) around the linear plant has Re < 0, on both hysteresis
  brackets (a = 0, a = Bouc-Wen A);
- **margins**: gain/phase margins and M_s from ngspice `.ac` of the *circuit* with the drawn
  parts and op-amp GBWs, broken at the HV-amplifier input (`circuits.loop_gain`), both brackets;
- **tracking**: the pp true error (x_d - x, after the experiment's start-up) of a NOISE-FREE
  ngspice transient of each of `MC_EXPERIMENTS` at a `MC_MAX_STEP` max step (docs/analog.md:
  noise-free runs keep their error at 100 us), drawn parts, GBWs and offsets.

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
from piezo_smc.circuits.montecarlo import (Draw, draw_parts, gain_error_parts, nominal, realized_poles, tracking_gain_error,
                                 worst_corner)
from piezo_smc.compare import experiments as ex
from piezo_smc.compare.metrics import tracking_metrics
from piezo_smc.compare.tables import md_table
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
            true_m = tracking_metrics(r.time, r.reference, r.true_error, e.startup)
            pp, mean = true_m.error_pp, float(np.mean(r.true_error[r.time >= e.startup]))
        except (RuntimeError, ValueError):            # ngspice gave up: the draw does not work
            pp = mean = math.inf
        row[f"pp_{name}"], row[f"mean_{name}"] = pp, mean
    row["stable"] = bool(stable)
    return row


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
        return self.rows[2:]

    @property
    def yield_(self) -> float:
        return sum(r["ok"] for r in self.sample) / max(1, len(self.sample))

    def worst(self) -> int:
        """Index (into `rows`) of the worst random draw: unstable first, then the largest pp / spec."""
        def badness(k):
            r = self.rows[k]
            return (not r["stable"], max(r[f"pp_{n}"] for n in MC_EXPERIMENTS if f"pp_{n}" in r))
        return max(range(2, len(self.rows)), key=badness)


def run_monte_carlo(plant: PlantParams, spec: DesignSpec, opamp: str, n: int, seed: int,
                    tolerance: dict[str, float], executor) -> MonteCarlo:
    """Nominal, worst-case corner and `n` seeded draws, judged on `executor` (local or Dask)."""
    blocks = controller_blocks(plant, design(plant, spec))
    draws = [nominal(blocks), worst_corner(plant, blocks, tolerance, opamp)] + draw_parts(blocks, n, seed,
                                                                                          tolerance, opamp)
    start = time.perf_counter()
    rows = executor.map(judge, [Job(d, plant, spec, opamp) for d in draws], label=lambda j: j.draw.label)
    for r in rows:
        r["ok"] = within_spec(r, rows[0])
    return MonteCarlo(rows, draws, time.perf_counter() - start, blocks, plant)


def _nm(v: float) -> str:
    return f"{v * 1e9:.2f}" if math.isfinite(v) else "failed"


def summary(mc: MonteCarlo, n: int, seed: int, tolerance: dict[str, float], opamp: str) -> str:
    """The text `verify` prints: yield, spreads, corner, worst draw's parts."""
    blocks_note = f"R +-{100 * tolerance['R']:g} %, C +-{100 * tolerance['C']:g} % uniform"
    lines = [f"\nClosed-loop Monte Carlo: {n} draws, seed {seed}, {blocks_note}, op-amp {opamp} "
             "(GBW/offset spreads: circuits/opamps.py SPREADS)",
             f"  stable: realized block TFs' closed-loop poles, both hysteresis brackets; margins: ngspice .ac "
             f"broken at the HV-amplifier input; tracking: noise-free ngspice transients, max step "
             f"{MC_MAX_STEP * 1e6:g} us; spec: pp true error <= nominal + {ERROR_SPEC * 1e9:g} nm"]
    head = f"  {'':18s} {'stable':>6s} " + " ".join(f"{'pp ' + e.split('-')[-1] + ' nm':>10s}"
                                                      for e in MC_EXPERIMENTS)
    head += f" {'PM a=0':>7s} {'PM a=A':>7s} {'GM a=0':>7s} {'Ms a=0':>7s}"
    lines.append(head)

    def line(label, r):
        return (f"  {label:18s} {'yes' if r['stable'] else 'NO':>6s} "
                + " ".join(f"{_nm(r[f'pp_{e}']):>10s}" for e in MC_EXPERIMENTS)
                + f" {r['pm_deg_a0']:7.1f} {r['pm_deg_aA']:7.1f} {r['gm_a0']:7.2f} {r['ms_a0']:7.2f}")

    lines += [line("nominal", mc.rows[0]), line("worst-case corner", mc.rows[1])]
    sample = mc.sample
    for stat, fn in (("draws: min", np.min), ("draws: mean", np.mean), ("draws: max", np.max)):
        agg = {k: float(fn([r[k] for r in sample])) for k in sample[0] if k not in ("label", "stable", "ok")}
        agg["stable"] = all(r["stable"] for r in sample) if stat.endswith("min") else True
        lines.append(line(stat, agg))
    k = mc.worst()
    worst, draw = mc.rows[k], mc.draws[k]
    nom = mc.draws[0].values
    refs = designators(mc.blocks)
    gain = tracking_gain_error(mc.plant, mc.blocks, draw.values)
    lines.append(f"  worst draw: {worst['label']} ("
                 + ", ".join(f"{e.split('-')[-1]} {_nm(worst[f'pp_{e}'])} nm" for e in MC_EXPERIMENTS)
                 + f"): tracking gain error of its realized loop at 1 Hz {100 * gain:+.2f} %, mostly from "
                 + ", ".join(f"{refs[(b, p)]} ({b}.{p} {100 * (draw.values[b][p] / nom[b][p] - 1):+.2f} %: "
                             f"{100 * move:+.2f} %)" for b, p, move in gain_error_parts(mc.plant, mc.blocks,
                                                                                       draw.values))
                 + "; all its parts: worst_draw.csv")
    ok = sum(r["ok"] for r in sample)
    lines.append(f"  yield: {ok}/{len(sample)} = {100 * mc.yield_:.1f} % stable and within nominal + {ERROR_SPEC * 1e9:g} nm "
                 f"(target {100 * YIELD_TARGET:g} %: {'PASS' if mc.yield_ >= YIELD_TARGET else 'FAIL'}); "
                 f"{len(mc.rows)} judged in {mc.wall_s:.0f} s wall")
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
              opamp: str = "tl07x") -> tuple[Path, str]:
    """Write ``folder/bom.csv`` and ``folder/bom.md``; return the CSV path and the markdown table
    (for the report: ``path, table = write_bom(results, plant, spec)``)."""
    lines = bom_lines(controller_blocks(plant, design(plant, spec), CircuitSpec()), opamp)
    path = write_bom_csv(Path(folder) / "bom.csv", lines)
    table = md_table(("designator", "value", "series", "tolerance", "block", "count"), [ln.row() for ln in lines])
    (Path(folder) / "bom.md").write_text(table)
    return path, table


def loop_gain_figure(folder: Path, plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(),
                     opamp: str = "tl07x") -> tuple[dict, Path]:
    """Bode plot ``folder/loop_gain.png`` of the circuit's L(jw) (ngspice .ac) beside the ideal law's,
    both brackets; returns ({bracket: {'circuit': Margins, 'ideal': Margins}}, path)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    gains = design(plant, spec)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
    found = {}
    for k, ((name, pl), colour) in enumerate(zip(brackets(plant).items(), ("tab:blue", "tab:orange"))):
        f, L = circuit_loop_gain(pl, gains, opamp)
        Li = ideal_loop_gain(pl, gains, f)
        found[name] = {"circuit": margins(f, L), "ideal": margins(f, Li)}
        m = found[name]["circuit"]
        for resp, style, what in ((L, "-", f"circuit ({opamp})"), (Li, ":", "ideal law")):
            ax_m.semilogx(f, 20 * np.log10(np.abs(resp)), style, color=colour, label=f"{what}, {name}")
            ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(resp))), style, color=colour)
        ax_p.plot([m.crossover], [m.pm - 180], "o", color=colour)
        ax_p.annotate(f"PM {m.pm:.1f} deg ({name})", (m.crossover, m.pm - 180), fontsize=7, xytext=(8, 10 - 14 * k),
                      textcoords="offset points")
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.axhline(-180, color="k", lw=0.6)
    ax_m.set(ylabel="|L| [dB]", title="analog loop gain, broken at the HV-amplifier input (ngspice .ac)")
    ax_p.set(xlabel="frequency [Hz]", ylabel="arg L [deg]")
    ax_m.legend(fontsize=7)
    ax_m.grid(True, which="both", lw=0.3)
    ax_p.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    path = Path(folder) / "loop_gain.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return found, path


def margins_text(found: dict) -> str:
    """The loop-gain lines `verify` prints."""
    out = ["\nLoop gain broken at the HV-amplifier input (ngspice .ac, 1 Hz - 1 MHz) vs the ideal law:"]
    for name, both in found.items():
        for what, m in both.items():
            out.append(f"  {name:10s} {what:8s} PM {m.pm:6.1f} deg at {m.crossover:7.0f} Hz, GM {m.gm_up:5.2f} "
                       f"({m.gm_up_db:4.1f} dB), Ms {m.ms:4.2f}")
    return "\n".join(out)
