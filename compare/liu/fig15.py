"""liu-fig15: the dual switching controller, IVSC rough stage and IFC fine stage (Fig. 15).

The set's controller (``suite``), the paper's parts in its place (``paper-IFC``,
``paper-IVSC``, see `compare.liu.sets.fig15_variants`), and in the full run a sensitivity
table of the suite's controller (`compare.liu.fig15_sensitivity`), its noise-seed ensemble
(`fig15_seeds`), a settling table over step sizes (`fig15_settling`) and its sample rate, compute
delay and Eq. 15 without the latch (`compare.liu.sampling`).  Each move has two verdicts, for the
two readings of the paper's "449.99-450.01 um": the sensor reading in the printed band, and the
*true* final error against +-10 nm; the `suite` ones are labelled fragile (docs/liu.md).
"""

from __future__ import annotations

import time
from pathlib import Path

from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.compare.liu.common import fmt, pyplot, row, save, start, verdict_text
from piezo_smc.compare.liu.fig15_moves import run_moves
from piezo_smc.compare.liu.fig15_seeds import SEEDS, T_END_FORWARD_S, seed_rows, seeds_markdown
from piezo_smc.compare.liu.fig15_sensitivity import flips, sensitivity_markdown, sensitivity_rows
from piezo_smc.compare.liu.fig15_settling import settling_markdown, settling_rows
from piezo_smc.compare.liu.sampling import T_NO_LATCH_S, dual_markdown, dual_rows
from piezo_smc.compare.liu.sets import PAPER_SETS, LiuSet, fig15_variants
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.laws.vcm_switch import Mode
from piezo_smc.plants.liu_paper import ADJUSTED_SENTENCE, FIG15_FORWARD_S, FINAL_TOL_M

#: Integrator step of the Fig. 15 runs [s] (2e-7: within 0.1 nm of 1e-7 s for single steps, liu-fig14).
DT_FIG15 = 2e-7
#: Half-height of the enlarged final approach, the paper's Fig. 15 zoom [nm].
ZOOM_NM = 60
#: Simulated time, full and quick run [s].
T_END, T_END_QUICK = 5.0, 2.0


def design_text(s: LiuSet) -> str:
    """The Fig. 15 design of a set in one paragraph (numbers from the set's objects)."""
    d, ifc, p = s.fig15, s.ifc, s.plant
    m = p.Kv / (d.b * p.L1)
    ifc_txt = ("the paper's IFC as printed (fixed c of Eq. 35, Eq. 36 for the whole error)" if not ifc.adapt else
               f"IFC step law of Eq. 34 with a breakaway threshold V0 = {ifc.v0:.3g} V, re-learned after each pulse, "
               f"aim {ifc.aim:g} of the error, at most {ifc.step_max*1e6:g} um per pulse, {ifc.ratchet:g} V ratchet")
    return (f"rough IVSC with a2 = {d.a2:.4g}, a3 = {d.a3:.4g}, b = {d.b:.4g} (b = Kv/(m L1): m = {m*1e3:.3g} g), friction "
            f"feed-forward {d.u_ff:.3g} V, phi1-3 = {', '.join(f'{v:g}' for v in d.phi[:3])}, phi4 = {d.phi[3]:.3g} V, "
            f"delta0 = {d.delta0:g} m/s^2 (M_delta of Eq. 25 is then nearly a sign), delta1 = {d.delta1:g}; "
            f"switch at {s.dual.eps*1e6:g} um; fine stage: VCM at {s.dual.brake_v:g} V until the table rests, "
            f"hold {ifc.v_hold:g} V ramped in over {s.dual.hold_ramp*1e3:g} ms, {ifc_txt}; opposite-actuator "
            f"correction {'on' if s.dual.correct_overshoot else 'off'}")


def mark_fragility(r: dict, sens: list[dict], seeds: list[dict]) -> None:
    """Fragility of the move's two verdicts (reading in the printed band, true error within +-10 nm) by
    rules 1-2 of docs/liu.md: the noise seeds disagree with it, or a sensitivity case flips it.  Without
    the table and the seeds (quick run): not judged (None)."""
    if not sens:
        r.update(reading_fragile=None, true_fragile=None, fragile_note="sensitivity table and seeds not run (quick)")
        return
    fr, ft = flips(r, sens, "reading_within"), flips(r, sens, "within_tol")
    note = (f"flipped by {len(ft)} of {sum(x['direction'] == r['direction'] for x in sens)} sensitivity cases "
            f"({', '.join(ft) or 'none'}), the reading by {', '.join(fr) or 'none'}")
    seeds_true = seeds_read = False
    for e in (x for x in seeds if x["direction"] == r["direction"]):
        n, k_true, k_read = e["ensemble"]["n"], e["seeds_within_tol"], e["seeds_reading_within"]
        seeds_true = k_true != (n if r["within_tol"] else 0)
        seeds_read = k_read != (n if r["reading_within"] else 0)
        note += f"; with noise {k_true} of {n} seeds within +-{FINAL_TOL_M*1e9:g} nm, {k_read} read in the band"
    r.update(reading_fragile=bool(fr) or seeds_read, true_fragile=bool(ft) or seeds_true, fragile_note=note)


def run_fig15(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> Outcome:
    """Dual switching controller: IVSC rough stage, switch at 10 um, IFC to +-10 nm (Fig. 15)."""
    t0, s, out_dir = start(out_dir, parameter_set)
    cfg = SampledConfig(dt_plant=DT_FIG15)
    t_end = T_END_QUICK if quick else T_END
    rows, traces, runs = [], {}, {}
    for variant, vs in fig15_variants(s).items():
        tr, moves = runs[variant] = run_moves(vs, cfg, t_end)
        traces[variant] = tr
        rows += [row("liu-fig15", "dsp", parameter_set=s.name, variant=variant, **mv,
                     **({f"paper_{k}_s": v for k, v in FIG15_FORWARD_S.items()} if mv["direction"] == "forward" else {}))
                 for mv in moves]
    sens = [] if quick else sensitivity_rows(s, cfg, t_end)
    seeds = [] if quick else seed_rows(s, cfg, T_END_FORWARD_S, range(1, SEEDS + 1))
    settling = [] if quick else settling_rows(s, cfg)
    sampled = [] if quick else dual_rows(s, cfg, runs["suite"] if t_end == T_NO_LATCH_S else None)
    for r in rows:
        if r["variant"] == "suite":
            mark_fragility(r, sens, seeds)
    wall = time.perf_counter() - t0
    for r in rows + sens + seeds + settling + sampled:
        r["wall_s"] = wall
    suite = [r for r in rows if r["variant"] == "suite"]
    table = [["paper, forward", "", *(f"{FIG15_FORWARD_S[k]}" for k in ("contact", "rough", "fine", "total")),
              "", "", "+-10", "", "yes", "yes"]]
    table += [[r["variant"], f"{r['direction']} to {r['reference_m']*1e6:.0f} um", fmt(r["t_contact_s"]),
               fmt(r["t_rough_s"]), fmt(r["t_fine_s"]), fmt(r["t_total_s"]), str(r["n_pulses"]), str(r["handovers"]),
               f"{r['final_error_m']*1e9:.4g} ({r['true_final_error_m']*1e9:.4g})",
               f"{r['max_overshoot_m']*1e6:.3g}", verdict_text(r["reading_within"], r.get("reading_fragile")),
               verdict_text(r["within_tol"], r.get("true_fragile"))] for r in rows]
    chatter = "; ".join(f"{r['direction']}: dU changes sign {r['du_sign_flips']} times in {r['rough_samples']} "
                        f"rough-stage samples, table stuck in {fmt(r['rough_stuck_fraction'], 100, 2)} % of them"
                        for r in suite)
    md = ["### liu-fig15 -- dual switching controller (IVSC + IFC)", "",
          f"Set `{s.name}`, `suite` design: {design_text(s)}.", "",
          md_table(["variant", "move", "contact [s]", f"rough (to {s.dual.eps*1e6:g} um) [s]", "fine [s]", "total [s]", "pulses",
                    "handovers", "final error, measured (true) [nm]", "overshoot [um]",
                    "reading within the printed band?", f"true error within +-{FINAL_TOL_M*1e9:g} nm?"], table),
          f"Two readings of the paper's \"449.99-450.01 um\": the *sensor reading* at the end of the move in the "
          f"printed band (counted in 10 nm codes: the paper's measured criterion) and the *true* final error against "
          f"+-{FINAL_TOL_M*1e9:g} nm (a reading of -10 nm is a true error anywhere in -15..-5 nm). `suite` verdicts "
          "are *fragile* where a case of the sensitivity table below flips them or the noise seeds disagree with them "
          "(docs/liu.md). "
          + "".join(f"`suite` {r['direction']}: {r['fragile_note']}. " for r in suite) +
          f"Where the moves differ from the paper's, note that its {ADJUSTED_SENTENCE}. "
          "'total' is the time at which the move is done: within the band *and* at rest (n/a: never). "
          "`paper-IFC`: the suite's rough stage and fine-stage entry with the paper's IFC as printed (fixed c of "
          "Eq. 35, Eq. 36 for the whole error, no threshold, no re-learning); `paper-IVSC`: Table-1 (63 g) model, "
          "no feed-forward, phi4 of "
          "Eq. 24 for the whole static friction, the suite's IFC.", "",
          f"Rough stage of `suite`: {chatter}. The paper's Fig. 15(b) dU is smooth.", ""]
    if sens:
        md += [sensitivity_markdown(sens), "", seeds_markdown(seeds), "", settling_markdown(settling, rows), "",
               dual_markdown(sampled), ""]
    md += [f"Wall time {wall:.1f} s.", ""]
    return Outcome("liu-fig15", rows + sens + seeds + settling + sampled, [_fig15(out_dir, traces, s.name)], "\n".join(md))


def _fig15(out_dir, traces, set_name):
    plt = pyplot()
    tr = traces["suite"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 12))
    for variant, t in traces.items():
        ax[0].plot(t.time, t.position * 1e6, lw=0.9, label=f"x, {variant}")
    ax[0].plot(tr.time, tr.reference * 1e6, "k:", lw=0.8, label="r")
    ax[0].set_ylabel("x [um]")
    ax[0].set_title("(a) displacement")
    ax[1].set_ylabel("voltage [V]")
    ax[2].set_ylabel("voltage [V]")
    ax[1].plot(tr.time, tr.signals["V_vcm_f"], label="VCM forward [V]")
    ax[1].plot(tr.time, tr.signals["V_vcm_b"], label="VCM backward [V]")
    ax[1].plot(tr.time, tr.signals["V_pzt"], label="PZT pulse [V]")
    ax[1].set_title("(b) voltage commands, suite")
    ax[2].plot(tr.time, tr.signals["du"], lw=0.7, label="dU [V]")
    ax[2].plot(tr.time, tr.signals["ueq"], "--", lw=0.8, label="Ueq [V]")
    ax[2].set_title("(c) IVSC: dU and Ueq, suite")
    err = (tr.position - tr.reference) * 1e9
    ax[3].plot(tr.time, err, lw=0.8, label="true error, suite")
    ax[3].step(tr.time, (tr.measured - tr.reference) * 1e9, where="post", lw=0.6, label="sensor reading - r")
    ax[3].axhspan(-FINAL_TOL_M * 1e9, FINAL_TOL_M * 1e9, color="g", alpha=0.15, label=f"+-{FINAL_TOL_M*1e9:g} nm")
    ax[3].set_ylim(-ZOOM_NM, ZOOM_NM)
    fine = tr.signals["mode"] != Mode.ROUGH.value
    if fine.any():
        ax[3].set_xlim(tr.time[fine][0], tr.time[-1])
    ax[3].set_ylabel("error [nm]")
    ax[3].set_title(f"(d) enlarged final approach (+-{ZOOM_NM} nm)")
    for a in ax:
        a.set_xlabel("t [s]")
        a.legend(fontsize=9, loc="upper right")
    return save(fig, out_dir, "liu-fig15", f"liu-fig15: dual switching controller, set '{set_name}' (cf. paper Fig. 15)")
