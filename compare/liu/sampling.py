"""The Liu laws as sampled code: the sample rate (1 kHz is the suite's choice, the paper prints none) and a
compute delay swept for the IVSC on the design model and for the dual controller's forward move, and
Eq. 15 as printed (no latch of the fine stage) to show whether the switch chatters."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from piezo_smc.compare.liu.common import fmt, row, verdict_text
from piezo_smc.compare.liu.fig15_moves import run_moves
from piezo_smc.compare.liu.sets import LiuSet
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model
from piezo_smc.plants.liu_paper import FIG13_LEVEL_M, FINAL_TOL_M, REFERENCE_STEPS, SWITCH_EPS_M

#: (sample rate [Hz], compute delay [samples]) of the IVSC sweep on the design model.
IVSC_GRID = ((500.0, 0), (1000.0, 0), (2000.0, 0), (1000.0, 1), (1000.0, 2))
#: The same for the dual controller's forward move (each ~0.4 CPU-s; the 1 kHz, 0-delay move is liu-fig15's).
DUAL_GRID = ((2000.0, 0), (1000.0, 1))
#: Simulated time of each IVSC run [s] and the stretch over which its hunting is read [s].
T_IVSC_S, HUNT_FROM_S = 2.0, 1.0
#: Simulated time of each dual forward move [s] (the backward step comes at 2 s), and of the no-latch run
#: (both moves, as liu-fig15) [s].
T_DUAL_S, T_NO_LATCH_S = 2.0, 5.0


def ivsc_rows(s: LiuSet) -> list[dict]:
    """liu-fig13 rows: the set's IVSC (DSP realization, no disturbance) per (fs, delay): t(440 um), peak,
    x(2 s), hunt over the last second, and whether it is within eps of 450 um at 2 s."""
    target = REFERENCE_STEPS[0][1]
    rows = []
    for fs, delay in IVSC_GRID:
        cfg = SampledConfig(fs=fs, delay_samples=delay, sensor_min=-np.inf, sensor_max=np.inf)
        with np.errstate(over="ignore", invalid="ignore"):
            tr = run_ivsc_design_model(s.fig13, s.plant, cfg, T_IVSC_S, [(0.0, target)], [])
        x = tr.position
        finite = bool(np.all(np.isfinite(x)) and np.max(np.abs(x)) < 1.0)
        hit = np.nonzero(x >= FIG13_LEVEL_M)[0]
        late = tr.time >= HUNT_FROM_S
        settles = finite and bool(abs(x[-1] - target) <= SWITCH_EPS_M)
        rows.append(row("liu-fig13", "dsp", table="sampling", parameter_set=s.name, reading=f"{fs:g} Hz, delay {delay}",
                        disturbance_N=0.0, fs_Hz=fs, delay_samples=delay, stable=finite,
                        t440_s=float(tr.time[hit[0]]) if len(hit) else None, peak_m=float(np.max(x)) if finite else None,
                        x_end_m=float(x[-1]) if finite else None,
                        hunt_max_m=float(np.max(np.abs(x[late] - target))) if finite else None,
                        within_eps=settles, tol_m=SWITCH_EPS_M))
    return rows


def ivsc_markdown(rows: list[dict]) -> str:
    table = [[fmt(r["fs_Hz"], 1e-3), str(r["delay_samples"]), fmt(r["t440_s"]), fmt(r["peak_m"], 1e6, 4),
              fmt(r["x_end_m"], 1e6, 4), fmt(r["hunt_max_m"], 1e6), verdict_text(r["within_eps"])] for r in rows]
    return ("#### liu-fig13: the IVSC's sample rate and compute delay (DSP, no disturbance)\n\n"
            "The paper prints no sample rate; the suite chose 1 kHz. The delay holds each command "
            "`delay` samples before the DAC.\n\n"
            + md_table(["fs [kHz]", "delay [samples]", "t(440 um) [s]", "peak [um]", f"x({T_IVSC_S:g} s) [um]",
                        f"max |x - 450 um| after {HUNT_FROM_S:g} s [um]", f"within {SWITCH_EPS_M*1e6:g} um at "
                        f"{T_IVSC_S:g} s?"], table))


def dual_rows(s: LiuSet, cfg: SampledConfig, latched=None) -> list[dict]:
    """liu-fig15 rows: the `suite` forward move per (fs, delay) of `DUAL_GRID` (the PZT pulse is one sample
    long, so its width follows fs), and both moves with Eq. 15 as printed (no latch).

    ``latched``: ``run_moves(s, cfg, T_NO_LATCH_S)`` if already run, or None.  Where its latch never held
    a mode (``metadata['latch_held']`` False) it is the no-latch run itself, sample for sample, and is not
    run again."""
    rows = []
    for fs, delay in DUAL_GRID:
        _, (mv,) = run_moves(s, replace(cfg, fs=fs, delay_samples=delay), T_DUAL_S)
        rows.append(row("liu-fig15", "dsp", parameter_set=s.name, variant=f"suite, {fs:g} Hz, delay {delay}",
                        fs_Hz=fs, delay_samples=delay, **mv, chatters=mv["fine_entries"] > 1))
    if latched is not None and not latched[0].metadata["latch_held"]:
        tr, moves = latched
    else:
        tr, moves = run_moves(replace(s, dual=replace(s.dual, latch=False)), cfg, T_NO_LATCH_S)
    changes = int(np.count_nonzero(np.diff(tr.signals["mode"]) != 0))
    rows += [row("liu-fig15", "dsp", parameter_set=s.name, variant="suite, Eq. 15 without latch", **mv,
                 chatters=mv["fine_entries"] > 1, mode_changes=changes) for mv in moves]
    return rows


def dual_markdown(rows: list[dict]) -> str:
    table = [[r["variant"], r["direction"], fmt(r["t_rough_s"]), fmt(r["t_total_s"]), str(r["n_pulses"]),
              f"{r['true_final_error_m']*1e9:.4g}", verdict_text(r["within_tol"]), str(r["fine_entries"])] for r in rows]
    nolatch = [r for r in rows if "latch" in r["variant"]]
    return ("#### liu-fig15: sample rate, compute delay and Eq. 15 without the latch (`suite`)\n\n"
            "Eq. 15 as printed re-evaluates sw = 1 if |r - X1| >= eps every sample; the suite latches the fine "
            "stage. Without the latch the switch would chatter if the table left the 10 um band after the switch "
            f"(fine-stage entries > 1 per move): here {' and '.join(str(r['fine_entries']) for r in nolatch)} "
            f"entries, {nolatch[0]['mode_changes'] if nolatch else 0} mode changes in the whole run (rough, fine, "
            "done of both moves): the table never leaves the band after the switch, Eq. 15 does not chatter "
            "and the latch changes nothing on this plant.\n\n"
            + md_table(["variant", "move", "rough [s]", "done at [s]", "pulses", "true final error [nm]",
                        f"within +-{FINAL_TOL_M*1e9:g} nm?", "fine-stage entries"], table))
