"""The words and pictures of `piezo-smc verify` (and of the report's verification section): the Monte
Carlo's summary and histograms, the loop gain's lines and Bode plot, the static error line and the BOM
table, from what `compare.run.verification` computed (`compare.cases.acceptance`'s types).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.acceptance import (BRACKET_KEYS, ERROR_SPEC, FIXED_ROWS, GAIN_NAMED, MC_EXPERIMENTS,
                                                MC_MAX_STEP, TRACKING_CORNERS, YIELD_CONFIDENCE, YIELD_TARGET,
                                                Cause, MonteCarlo, StaticError, draws_needed)
from piezo_smc.compare.report.tables import md_table
from piezo_smc.laws.design_rule import DesignRule


def _short(e: str) -> str:
    return e.split("-")[-1]


def board_note(board) -> str:
    """One line on where the board's parts (`circuits.parts.Board`) and spreads come from."""
    groups = "; ".join(f"matched {g}: {', '.join(f'{b}.{r}' for b, r in m)} at "
                       f"{100 * board.specs[m[0]].ratio:g} % ratio" for g, m in sorted(board.groups().items()))
    kinds = {}
    for (_, ref), sp in board.specs.items():
        if not sp.match:
            kinds.setdefault(ref[0], set()).add((sp.tolerance, sp.distribution_text()))
    loose = ", ".join(f"{k} " + "/".join(f"+-{100 * t:g} % {d}" for t, d in sorted(v))
                      for k, v in sorted(kinds.items()))
    return f"parts: {board.source} ({loose}{'; ' + groups if groups else ''})"


def _culprits(cause: Cause) -> str:
    return ", ".join(f"{c.designator} ({c.block}.{c.part} {100 * c.deviation:+.3f} %: {100 * c.move:+.3f} %)"
                     for c in cause.culprits)


def summary(mc: MonteCarlo, n: int, seed: int, board, opamp: str, ms_bound: float) -> str:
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
    for k in TRACKING_CORNERS:
        lines.append(f"  {mc.draws[k].label}: its realized loop's 1 Hz tracking error |1 - T| "
                     f"{100 * mc.causes[k].gain_error:.3f} % (a = 0), mostly from " + _culprits(mc.causes[k]))
    k = mc.worst()
    worst, cause = mc.rows[k], mc.causes[k]
    because = (f"mostly from {_culprits(cause)}" if cause.gain_error >= GAIN_NAMED else
               "no gain error to name: its excess is dynamic (" + ", ".join(
                   f"dyn {_short(e)} {fmt(worst[f'dyn_{e}'], 'nm')} nm, nominal {fmt(mc.rows[0][f'dyn_{e}'], 'nm')}"
                   for e in MC_EXPERIMENTS) + ")")
    lines.append(f"  worst draw: {worst['label']} ("
                 + ", ".join(f"{_short(e)} {fmt(worst[f'pp_{e}'], 'nm')} nm" for e in MC_EXPERIMENTS)
                 + f"): its realized loop's 1 Hz tracking error |1 - T| {100 * cause.gain_error:.3f} % (a = 0), "
                 f"{because}; all its parts: worst_draw.csv")
    ok = sum(r["ok"] for r in sample)
    corners_text = ", ".join(f"{mc.rows[k]['label']} " + ("within" if mc.rows[k]["ok"] else "MISSES") + " the spec"
                             for k in TRACKING_CORNERS)
    lines.append(f"  tracking corners (the worst the parts allow, part of the verdict): {corners_text}")
    lines.append(f"  yield: {ok}/{len(sample)} = {100 * mc.yield_:.1f} % stable and within nominal + "
                 f"{ERROR_SPEC * 1e9:g} nm; its exact one-sided {100 * YIELD_CONFIDENCE:g} % lower bound "
                 f"(Clopper-Pearson) {100 * mc.yield_bound:.1f} % against the target {100 * YIELD_TARGET:g} %: "
                 + _yield_word(mc) + f"; {len(mc.rows)} judged in {mc.wall_s:.0f} s wall")
    return "\n".join(lines)


def _yield_word(mc: MonteCarlo) -> str:
    n = len(mc.sample)
    if mc.yield_bound >= YIELD_TARGET:
        return "PASS"
    if n < draws_needed():
        return (f"FAIL, too few draws ({n}: even {n}/{n} bounds it below {100 * YIELD_TARGET:g} %; give "
                f"--monte-carlo {draws_needed()} or more)")
    return "FAIL"


def monte_carlo_failures(mc: MonteCarlo) -> list[str]:
    """What fails the Monte Carlo's part of the verdict: a tracking corner past the spec, a yield whose lower
    bound misses `YIELD_TARGET` (or too few draws to show it)."""
    out = [f"{mc.rows[k]['label']} misses the tracking spec" for k in TRACKING_CORNERS if not mc.rows[k]["ok"]]
    if mc.yield_bound < YIELD_TARGET:
        out.append("yield " + ("not shown: too few draws" if len(mc.sample) < draws_needed() else
                               f"bound {100 * mc.yield_bound:.1f} % below the target {100 * YIELD_TARGET:g} %"))
    return out


#: Bins across a histogram's axis (from the lowest draw, nominal or spec to the highest): a bar is at least
#: 1/HISTOGRAM_BINS of the axis wide, so three draws near the nominal show as bars beside the spec line.
HISTOGRAM_BINS = 40


def _bins(values: np.ndarray, marks: tuple[float, ...] = ()) -> np.ndarray:
    """`HISTOGRAM_BINS` equal bins spanning `values` and the vertical `marks` drawn beside them."""
    span = np.concatenate([values[np.isfinite(values)], np.asarray(marks, float)])
    lo, hi = (float(span.min()), float(span.max())) if span.size else (0.0, 1.0)
    pad = 0.05 * (hi - lo) or 0.5 * abs(lo) or 1.0
    return np.linspace(lo - pad, hi + pad, HISTOGRAM_BINS + 1)


def montecarlo_figure(path: Path, mc: MonteCarlo) -> Path:
    """Histograms of the draws' pp errors (spec and nominal marked) and phase margins into `path` (PNG)."""
    from piezo_smc.compare.report.figures import _pyplot, _save
    plt = _pyplot()
    rows, sample = mc.rows, mc.sample
    fig, axes = plt.subplots(1, len(MC_EXPERIMENTS) + 1, figsize=(4.2 * (len(MC_EXPERIMENTS) + 1), 3.4))
    for ax, e in zip(axes, MC_EXPERIMENTS):
        pp = np.array([r[f"pp_{e}"] for r in sample]) * 1e9
        nominal, spec = rows[0][f"pp_{e}"] * 1e9, (rows[0][f"pp_{e}"] + ERROR_SPEC) * 1e9
        ax.hist(pp[np.isfinite(pp)], bins=_bins(pp, (nominal, spec)), color="tab:blue")
        ax.axvline(spec, color="tab:red", ls="--", label=f"spec: nominal + {ERROR_SPEC * 1e9:g} nm")
        ax.axvline(nominal, color="k", lw=1, label="nominal")
        ax.set(xlabel=f"{e}: noise-free pp true error [nm]", ylabel="draws")
        ax.legend(fontsize=7)
    ax = axes[-1]
    pms = {key: np.array([r[f"pm_deg_{key}"] for r in sample], float) for key in BRACKET_KEYS}
    bins = _bins(np.concatenate(list(pms.values())))
    for key, colour in zip(BRACKET_KEYS, ("tab:blue", "tab:orange")):
        ax.hist(pms[key][np.isfinite(pms[key])], bins=bins, alpha=0.6, color=colour, label=f"bracket {key}")
    ax.set(xlabel="phase margin (ngspice .ac) [deg]", ylabel="draws")
    ax.legend(fontsize=7)
    fig.suptitle(f"{len(sample)} drawn circuits: {sum(r['ok'] for r in sample)} within the spec, yield's one-sided "
                 f"{100 * YIELD_CONFIDENCE:g} % lower bound {100 * mc.yield_bound:.0f} % (target "
                 f"{100 * YIELD_TARGET:g} %)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def bom_markdown(lines: list) -> str:
    """The BOM as a Markdown table (`circuits.bom.BomLine`s under `circuits.bom.HEADERS`)."""
    from piezo_smc.circuits.bom import HEADERS
    return md_table(HEADERS, [ln.row() for ln in lines])


#: Frequency range of the Bode plot [Hz] and its magnitude floor [dB]: both crossovers (1.5-4 kHz) and the
#: phase crossovers (5-20 kHz) inside, the 1 MHz end of the sweep (|L| near -200 dB) left out.
BODE_HZ = (1.0, 1.0e5)
BODE_FLOOR_DB = -60.0


def _phase_crossing(f: np.ndarray, L: np.ndarray, gm_db: float) -> float:
    """The frequency [Hz] where |L| is `gm_db` below 0 dB past the -180 deg crossing (nan without one)."""
    phase = np.degrees(np.unwrap(np.angle(L)))
    past = phase < -180
    if not np.any(past):
        return math.nan
    return float(np.exp(np.interp(-gm_db, -20 * np.log10(np.abs(L[past])), np.log(f[past]))))


def bode_figure(path: Path, curves: dict, opamp: str, ms_bound: float,
                headroom: float = DesignRule().gain_headroom) -> Path:
    """Bode plot of the circuit's L(jw) beside the ideal law's, both brackets, and |S| = |1/(1 + L)| beside it
    with the rule's M_s bound, into `path` (PNG, `compare.report.figures._save`). Marked: each crossover's phase
    margin (a dot), each gain margin (an arrow from |L| up to 0 dB at the phase crossover), each M_s peak at the
    nominal gain and, for the circuit, at the gain x `headroom` the rule holds its bound at (its worst case, as
    the designs table's "worst M_s"); the numbers are listed in a box, not on the curves.

    curves : {bracket name: (f [Hz], L circuit, L ideal, `Margins` of the circuit)}"""
    from piezo_smc.compare.report.figures import _save
    return _save(_bode(curves, opamp, ms_bound, headroom), path)


#: The Bode figure's layout (`Figure.subplots_adjust`): what `Figure.tight_layout` gave the run's curves when the
#: figure was laid out at matplotlib's 100 dpi (the same frames as before, a little wider than its layout at
#: `compare.report.figures.DPI`, which rounds the texts narrower); its axes' limits and texts are fixed but for the
#: top of |L| and the listed numbers, and tight_layout measured them on every draw (a third of the figure's cost).
#: `tests/test_report_verification_figures.py` holds it to tight_layout's.
BODE_LAYOUT = {"left": 0.076, "right": 0.9864, "bottom": 0.1051, "top": 0.8994, "wspace": 0.25, "hspace": 0.2236}


def _bode(curves: dict, opamp: str, ms_bound: float, headroom: float):
    """`bode_figure`'s figure, laid out (`BODE_LAYOUT`), not written."""
    from piezo_smc.compare.report.figures import DPI, _light_minor_ticks, _pyplot
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 5.8), dpi=DPI)
    grid = fig.add_gridspec(2, 2, width_ratios=(3, 2))
    ax_m, ax_s = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[:, 1])
    ax_p = fig.add_subplot(grid[1, 0], sharex=ax_m)
    notes = []
    for (name, (f, L, Li, m)), colour in zip(curves.items(), ("tab:blue", "tab:orange")):
        show = (f >= BODE_HZ[0]) & (f <= BODE_HZ[1])
        for resp, style, what in ((L, "-", f"circuit ({opamp})"), (Li, ":", "ideal law")):
            ax_m.semilogx(f[show], 20 * np.log10(np.abs(resp[show])), style, color=colour, label=f"{what}, {name}")
            ax_p.semilogx(f[show], np.degrees(np.unwrap(np.angle(resp)))[show], style, color=colour)
            ax_s.semilogx(f[show], 20 * np.log10(np.abs(1 / (1 + resp[show]))), style, color=colour,
                          label=f"{what}, {name}, gain x1")
        worst = np.abs(1 / (1 + headroom * L))
        ax_s.semilogx(f[show], 20 * np.log10(worst[show]), "-.", color=colour, lw=0.9,
                      label=f"circuit, {name}, gain x{headroom:g}")
        ax_p.plot([m.crossover], [m.pm - 180], "o", color=colour, ms=5)
        ax_s.plot([f[np.argmax(np.abs(1 / (1 + L)))]], [20 * np.log10(m.ms)], "o", color=colour, ms=4)
        ax_s.plot([f[np.argmax(worst)]], [20 * np.log10(worst.max())], "D", color=colour, ms=4)
        gm = ""
        fg = _phase_crossing(f, L, m.gm_up_db) if math.isfinite(m.gm_up) else math.nan
        if math.isfinite(fg):
            ax_m.annotate("", xy=(fg, 0), xytext=(fg, -m.gm_up_db),
                          arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.4})
            ax_m.plot([fg], [-m.gm_up_db], "o", color=colour, ms=4)
            gm = f", GM {m.gm_up:.2f} ({m.gm_up_db:.1f} dB) at {fg:.0f} Hz"
        notes.append(f"{name}: PM {m.pm:.1f} deg at {m.crossover:.0f} Hz{gm}; "
                     f"M_s {m.ms:.2f} at gain x1, {worst.max():.2f} at x{headroom:g}")
    ax_s.axhline(20 * np.log10(ms_bound), color="tab:red", ls="--", lw=0.8, label=f"rule's bound M_s = {ms_bound:g}")
    ax_m.axhline(0, color="k", lw=0.6)
    ax_p.axhline(-180, color="k", lw=0.6)
    ax_m.set(ylabel="|L| [dB]", ylim=(BODE_FLOOR_DB, None),
             title="loop gain L, broken at the HV-amplifier input (ngspice .ac)")
    ax_p.set(xlabel="frequency [Hz]", ylabel="arg L [deg]", ylim=(-400, 0))
    ax_s.set(xlabel="frequency [Hz]", ylabel="|S| = |1/(1 + L)| [dB]", ylim=(-40, 12),
             title=f"sensitivity (M_s: dot at gain x1,\ndiamond at x{headroom:g})")
    ax_m.legend(fontsize=6.5, loc="lower left")
    ax_s.legend(fontsize=6.5, loc="lower left")
    ax_p.text(0.01, 0.03, f"circuit (dot: the crossover's PM; arrow on |L|: the GM; gain x{headroom:g}: the top of the "
              f"rule's range\nx1/{headroom:g}..x{headroom:g}, over which the designs' worst M_s (model) is taken)\n"
              + "\n".join(notes),
              transform=ax_p.transAxes, fontsize=7, va="bottom",
              bbox={"facecolor": "white", "edgecolor": "#bbbbbb", "alpha": 0.9})
    for ax in (ax_m, ax_p, ax_s):
        ax.grid(True, which="both", linewidth=0.3)      # not lw: _light_minor_ticks reads grid_linewidth
    _light_minor_ticks(fig)
    fig.subplots_adjust(**BODE_LAYOUT)
    return fig


def static_text(static: StaticError | str) -> str:
    """The static error line `verify` prints (`static`: the computed error, or why there is none)."""
    if isinstance(static, str):
        return f"\nStatic error: {static}"
    s = static
    return (f"\nStatic error at rest (x_d = 0; ngspice .op of the closed loop, one op-amp's input offset at a time; "
            f"{s.opamp}: VIO sigma {s.offset_sigma * 1e3:g} mV, max {s.offset_max * 1e3:g} mV, bias "
            f"{s.bias_max * 1e12:g} pA x R_f): {s.rss * 1e9:.0f} nm (1 sigma, rss), "
            f"{s.worst * 1e9:.0f} nm worst case (every op-amp at its max, worst sign); most from "
            + ", ".join(f"{unit} {block} ({sens * 1e-3 * 1e9:+.0f} nm/mV)" for unit, block, sens in s.top)
            + ". A static offset: an offset calibration (or trim) removes it, the pp error does not see it")


def static_markdown(static: StaticError | str) -> str:
    """The findings' paragraph on the circuit's static offset at rest (`static`: as `static_text`'s)."""
    if isinstance(static, str):
        return f"**Static offset at rest** (the analog circuit): not computed: {static}."
    return (f"**Static offset at rest** (the analog circuit, from its op-amps' stated input offsets and bias "
            f"currents, ngspice .op; {static.opamp}): {static.rss * 1e9:.0f} nm at 1 sigma (rss), "
            f"{static.worst * 1e9:.0f} nm worst case, beside the pp errors above, which do not see it (a pp is "
            "offset-free); an offset calibration or trim removes it (`piezo-smc verify` lists its sources).")


def margins_text(found: dict) -> str:
    """The loop-gain lines `verify` prints (`found`: {bracket: {'circuit': Margins, 'ideal': Margins}})."""
    out = ["\nLoop gain broken at the HV-amplifier input (ngspice .ac, 1 Hz - 1 MHz) vs the ideal law:"]
    for name, both in found.items():
        for what, m in both.items():
            out.append(f"  {name:10s} {what:8s} PM {m.pm:6.1f} deg at {m.crossover:7.0f} Hz, GM {m.gm_up:5.2f} "
                       f"({m.gm_up_db:4.1f} dB), Ms {m.ms:4.2f}")
    return "\n".join(out)


def sensitivity_table(rows: list, refs: dict, pp: float, spec: float, headroom: float, rss_pp: float,
                      rss_ms: float) -> str:
    """The per-part sensitivity lines of `verify` (`rows`: (`circuits.montecarlo.PartSensitivity`, pp error per %
    [m], the range it needs [1], its range on the board [1]); `refs`: (block, part) -> designator; `spec` [m]
    and `headroom` [1]: the budgets; `rss_pp` [m], `rss_ms` [1]: the board's own rss of the parts' changes)."""
    out = [f"\nSensitivity per part (realized loop, ideal op-amps; no Monte Carlo): per +1 % of the part, M_s and the "
           f"pp error on {MC_EXPERIMENTS[0]}'s {pp * 1e6:.4g} um (1 Hz: |d(1 - T)| x pp, at the board's values or at "
           f"its first-order tracking corner, whichever is larger). Every part at its range on the board: rss "
           f"{rss_pp * 1e9:.2f} nm of the {spec * 1e9:g} nm spec, M_s {rss_ms:.3f} of its {headroom:.3f} headroom "
           "to the rule's bound; 'needs': the range that brings both within budget, the largest share tightened "
           "10x at a time",
           f"  {'part':6s} {'block.part':22s} {'dM_s/%':>8s} {'pp nm/%':>9s} {'board':>8s} {'needs':>8s}"]
    tight = []
    for s, per_pct, needs, board_range in rows:
        ref = refs[(s.block, s.part)]
        flag = needs < board_range
        if flag:
            tight.append(f"{ref} {100 * needs:.3g} %")
        out.append(f"  {ref:6s} {s.block + '.' + s.part:22s} {s.ms_per_pct:+8.4f} {per_pct * 1e9:9.3f} "
                   f"{100 * board_range:7.3g}% {100 * needs:7.3g}%" + ("  <- tighter than the board's" if flag else ""))
    out.append("  parts that need a tighter tolerance than the board gives them: " + (", ".join(tight) or "none"))
    return "\n".join(out)
