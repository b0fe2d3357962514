"""The two moves of liu-fig15 simulated and measured: one row per move (true and measured final error,
event times, overshoot, the rough stage's behaviour). `compare.liu.fig15` draws and tables them,
`compare.liu.fig15_sensitivity` reruns them with one value changed.
"""

from __future__ import annotations

import numpy as np

from piezo_smc.compare.liu.sets import LiuSet
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_dual
from piezo_smc.laws.vcm_switch import Mode
from piezo_smc.plants.liu_paper import FINAL_TOL_M, REFERENCE_STEPS


def reading_within(reading_error: float, lsb: float) -> bool:
    """The paper's measured criterion: the reading [m] within "449.99-450.01 um", i.e. at most
    ``FINAL_TOL_M`` from the target counted in whole sensor codes of ``lsb`` [m]."""
    return abs(round(reading_error / lsb)) * lsb <= FINAL_TOL_M * (1 + 1e-9)


def run_moves(s: LiuSet, cfg: SampledConfig, t_end: float):
    """Run the set's dual controller over the reference steps up to ``t_end``; (trace, move rows)."""
    steps = [st for st in REFERENCE_STEPS if st[0] < t_end]
    tr = run_dual(s.plant, s.fig15, s.ifc, cfg, steps, t_end, s.dual)
    out = []
    for j, mv in enumerate(tr.metadata["moves"]):
        t_s = mv["t_start"]
        seg = (tr.time >= t_s) & (tr.time < (steps[j + 1][0] if j + 1 < len(steps) else np.inf))
        ref, sgn = mv["reference"], 1 if j == 0 else -1
        rough = seg & (tr.signals["mode"] == Mode.ROUGH.value)
        du = np.sign(tr.signals["du"][rough])
        x_r = tr.position[rough]
        rel = lambda v: None if v is None else v - t_s       # noqa: E731 - event time within the move
        true_err = float(tr.position[seg][-1] - ref)
        out.append({"direction": "forward" if j == 0 else "backward", "reference_m": ref,
                    "reference_pp_m": abs(ref - (0.0 if j == 0 else steps[j - 1][1])),
                    "final_error_m": float(tr.measured[seg][-1] - ref), "true_final_error_m": true_err,
                    "within_tol": abs(true_err) <= FINAL_TOL_M, "tol_m": FINAL_TOL_M,
                    "reading_within": reading_within(float(tr.measured[seg][-1] - ref), cfg.sensor_lsb),
                    "t_contact_s": rel(mv["t_contact"]), "t_rough_s": rel(mv["t_fine"]),
                    "t_total_s": rel(mv["t_done"]),
                    "t_fine_s": None if mv["t_done"] is None or mv["t_fine"] is None else mv["t_done"] - mv["t_fine"],
                    "handovers": int(mv["handovers"]), "fine_entries": int(mv["fine_entries"]),
                    "n_pulses": int(np.count_nonzero(tr.signals["V_pzt"][seg])),
                    "max_overshoot_m": float(np.max(sgn * (tr.position[seg] - ref))),
                    "rough_samples": int(rough.sum()), "du_sign_flips": int(np.count_nonzero(np.diff(du) != 0)),
                    "rough_stuck_fraction": float(np.mean(np.diff(x_r) == 0.0)) if len(x_r) > 1 else None})
    return tr, out
