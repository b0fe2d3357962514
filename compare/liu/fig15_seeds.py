"""liu-fig15 over noise seeds: the `suite` controller's two moves with position noise, one row per move
holding the mean over the seeds and an ``ensemble`` entry (n, seeds, method, spread and per quantity
mean, std, se = std/sqrt(n), min, max) as the Yannier part's rows carry it."""

from __future__ import annotations

from dataclasses import replace

from piezo_smc.compare.liu.common import SPREAD, fmt, fragile_seeds, row, seed_stats, verdict, verdict_text
from piezo_smc.compare.liu.fig15_moves import run_moves
from piezo_smc.compare.liu.sets import LiuSet
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SENSOR_NOISE_RMS_M, SampledConfig
from piezo_smc.plants.liu_paper import FINAL_TOL_M

#: Noise seeds of the default run, forward move only (0.16 CPU-s each; `scripts/liu_statistics.py` runs both
#: moves on more seeds) [-].
SEEDS = 4
#: Simulated time of the default run's seeds [s]: the forward move only (the backward step comes at 2 s).
T_END_FORWARD_S = 2.0
#: Per-move quantities summarized over the seeds.
QUANTITIES = ("true_final_error_m", "final_error_m", "t_total_s", "n_pulses", "max_overshoot_m")


def seed_rows(s: LiuSet, cfg: SampledConfig, t_end: float, seeds: range, noise_x: float = SENSOR_NOISE_RMS_M
              ) -> list[dict]:
    """One row per move: the means over ``seeds`` with ``noise_x`` [m] RMS position noise, the verdicts
    of both readings on the mean and fragile by rule 1 of docs/liu.md."""
    per: dict[str, list[dict]] = {}
    for seed in seeds:
        _, moves = run_moves(s, replace(cfg, noise_x=noise_x, noise_seed=seed), t_end)
        for mv in moves:
            per.setdefault(mv["direction"], []).append(mv)
    rows = []
    for direction, mvs in per.items():
        stats = {q: seed_stats([m[q] for m in mvs if m[q] is not None]) if any(m[q] is not None for m in mvs) else None
                 for q in QUANTITIES}
        true = [m["true_final_error_m"] for m in mvs]
        mean = stats["true_final_error_m"]["mean"]
        n_pass = sum(bool(m["within_tol"]) for m in mvs)
        n_read = sum(bool(m["reading_within"]) for m in mvs)
        passes, fragile = abs(mean) <= FINAL_TOL_M, fragile_seeds(true, 0.0, FINAL_TOL_M)
        ens = {"n": len(mvs), "seeds": list(seeds), "method": f"{len(mvs)} noisy runs, {noise_x*1e9:.3g} nm RMS",
               "spread": SPREAD, "n_done": sum(m["t_total_s"] is not None for m in mvs), **stats}
        rows.append(row("liu-fig15", "dsp", parameter_set=s.name, variant="suite, noise seeds", direction=direction,
                        reference_m=mvs[0]["reference_m"], noise_x_m=noise_x,
                        **{q: None if stats[q] is None else stats[q]["mean"] for q in QUANTITIES},
                        true_final_error_se_m=stats["true_final_error_m"]["se"], within_tol=passes,
                        seeds_within_tol=n_pass, seeds_reading_within=n_read, true_fragile=fragile,
                        verdict=verdict(passes, fragile), ensemble=ens))
    return rows


def seeds_markdown(rows: list[dict]) -> str:
    """The ensemble table: per move the mean +- se and the spread of the true error, the reading verdicts per seed."""
    table = []
    for r in rows:
        e = r["ensemble"]
        te, tt = e["true_final_error_m"], e["t_total_s"]
        table.append([r["direction"], str(e["n"]), f"{te['mean']*1e9:.3g} +- {te['se']*1e9:.2g}",
                      f"{te['std']*1e9:.3g} ({te['min']*1e9:.3g}..{te['max']*1e9:.3g})",
                      "n/a" if tt is None else f"{tt['mean']:.3g} +- {tt['se']:.2g} ({e['n_done']} done)",
                      f"{r['seeds_reading_within']}/{e['n']}", f"{r['seeds_within_tol']}/{e['n']}",
                      verdict_text(r["within_tol"], r["true_fragile"])])
    r0 = rows[0] if rows else {"noise_x_m": SENSOR_NOISE_RMS_M}
    return ("#### liu-fig15 over noise seeds (`suite`)\n\n"
            f"Position noise {fmt(r0['noise_x_m'], 1e9)} nm RMS before the 10 nm quantization (LSB/sqrt(12), chosen: "
            f"the paper prints none). Mean +- standard error (se = sigma/sqrt(n)); spread {SPREAD}. The verdict is the "
            f"mean true error against +-{FINAL_TOL_M*1e9:g} nm, fragile when the seeds disagree or an edge lies within "
            "2 se of the mean (docs/liu.md).\n\n"
            + md_table(["move", "seeds", "true final error [nm], mean +- se", "sigma (min..max) [nm]",
                        "done at [s], mean +- se", "reading in the band", f"true within +-{FINAL_TOL_M*1e9:g} nm",
                        "verdict (mean)"], table))
