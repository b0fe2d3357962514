"""Settling of the dual controller over step sizes and targets: one forward move from rest at 0 to each
target (the step size is the target) and the backward move of Fig. 15, each with its times and the true
final error against the paper's +-10 nm."""

from __future__ import annotations

from piezo_smc.compare.liu.common import fmt, fragile_exact, row, verdict, verdict_text
from piezo_smc.compare.liu.sets import LiuSet
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_dual
from piezo_smc.plants.liu_paper import FINAL_TOL_M

#: Forward targets of the default run [m] (from rest at 0; Fig. 15's 450 um is in its own table).
TARGETS_M = (50e-6, 150e-6, 300e-6)
#: Simulated time of each forward move [s] (the noise-free moves are done by 1.2 s).
T_MOVE_S = 1.5


def settling_rows(s: LiuSet, cfg: SampledConfig, targets=TARGETS_M, t_move: float = T_MOVE_S) -> list[dict]:
    """One liu-fig15 row per target: rough time (to eps), done time, pulses, true final error, verdict."""
    rows = []
    for target in targets:
        tr = run_dual(s.plant, s.fig15, s.ifc, cfg, [(0.0, target)], t_move, s.dual)
        mv = tr.metadata["moves"][0]
        err = float(tr.position[-1] - target)
        passes = abs(err) <= FINAL_TOL_M
        fragile = fragile_exact(err, 0.0, FINAL_TOL_M)
        rows.append(row("liu-fig15", "dsp", parameter_set=s.name, variant="suite, settling", direction="forward",
                        reference_m=target, reference_pp_m=target, t_rough_s=mv["t_fine"], t_total_s=mv["t_done"],
                        true_final_error_m=err, final_error_m=float(tr.measured[-1] - target), within_tol=passes,
                        fragile=fragile, verdict=verdict(passes, fragile)))
    return rows


def settling_markdown(rows: list[dict], fig15_rows: list[dict]) -> str:
    """The settling table: step size, rough and done times, true final error, verdict (with Fig. 15's two moves)."""
    moves = [r for r in fig15_rows if r.get("variant") == "suite"] + rows
    table = [[f"{r['direction']} {r['reference_pp_m']*1e6:.0f} um to {r['reference_m']*1e6:.0f} um", fmt(r["t_rough_s"]),
              fmt(r["t_total_s"]), f"{r['true_final_error_m']*1e9:.3g}",
              verdict_text(r["within_tol"], r.get("fragile", r.get("true_fragile")))] for r in moves]
    return ("#### liu-fig15 settling over step sizes (`suite`, noise-free)\n\n"
            "Each forward move starts at rest at 0 (the first two rows are Fig. 15's moves). 'done': within +-10 nm "
            "read *and* at rest (n/a: not within the simulated time).\n\n"
            + md_table(["move", "rough (to 10 um) [s]", "done at [s]", "true final error [nm]",
                        f"within +-{FINAL_TOL_M*1e9:g} nm?"], table))
