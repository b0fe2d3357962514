"""The robustness claim of Eq. 28 tested: "the characteristic equation is independent of the plant
parameters, it is robust to the variations of plant parameters" (Section 3.1).

Each IVSC law runs the 450 um step on the rigid design model with m1 x0.5, x1, x2, on the design
model carrying the table (the loaded mass m1 + M, no friction) and on the three-body plant (hammer
gap, contact, Table 2 friction).  The claim holds for a run when its response stays within the
paper's rough-positioning band eps (Eq. 15, 10 um) of the law's own H(s) response (Eq. 27).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from piezo_smc.compare.liu.common import fmt, fragile_exact, row, verdict, verdict_text
from piezo_smc.compare.liu.sets import LiuSet, get_set
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model, run_ivsc_threebody
from piezo_smc.laws.vcm_ivsc import closed_loop_step
from piezo_smc.plants.liu_paper import FIG13_LEVEL_M, REFERENCE_STEPS, SWITCH_EPS_M

#: Simulated time of each run [s].
T_END_S = 2.0
#: Tolerance of "the response does not depend on the plant": max |x - x_H| [m] (the eps of Eq. 15).
ROBUST_TOL_M = SWITCH_EPS_M
#: Shaft-mass factors of the design model (the claim's "variations of plant parameters").
MASS_FACTORS = (0.5, 1.0, 2.0)
#: Integrator step of the three-body runs [s] (as liu-fig15).
DT_THREEBODY = 2e-7


def laws(s: LiuSet) -> dict:
    """The IVSC laws tested: the set's Fig. 13 design (Eq. 20), the `robust` set's, the printed gains
    with sigma_dot = 0 solved with the measured X3 (with Eq. 20 they are unstable even on Table 1), and
    the set's rough IVSC of Fig. 15 (designed for the loaded plant, with a friction feed-forward)."""
    return {f"{s.name} (Eq. 20)": s.fig13, "robust (Eq. 20)": get_set("robust").fig13,
            "printed gains (measured X3)": replace(get_set("printed-gains").fig13, ueq_form="measured-x3"),
            FIG15_LAW: s.fig15}


#: The Fig. 15 rough IVSC (loaded model, friction feed-forward) runs only on the plants that carry the table.
FIG15_LAW = "Fig. 15 rough IVSC (loaded model)"


def plants(s: LiuSet) -> dict:
    """name -> (plant, three-body?) of the plants the claim is tested on."""
    p = s.plant
    out = {f"design model, m1 x{k:g} ({p.m_total*k*1e3:.4g} g)": (replace(p, m_total=p.m_total * k), False)
           for k in MASS_FACTORS}
    out[f"design model, loaded mass m1 + M ({(p.m_total + p.M)*1e3:.4g} g)"] = (replace(p, m_total=p.m_total + p.M), False)
    out["three-body plant with friction (Table 2)"] = (p, True)
    return out


def robustness_rows(s: LiuSet, quick: bool = False) -> list[dict]:
    """One liu-fig13 row per (law, plant): t(440 um), peak, x(2 s), max |x - x_H| and the verdict."""
    r_m = REFERENCE_STEPS[0][1]
    cfg = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf, dt_plant=DT_THREEBODY)
    rows = []
    for law, d in laws(s).items():
        th, yh = closed_loop_step(d.c1, d.c2, d.KI, T_END_S)
        for name, (plant, threebody) in plants(s).items():
            carries_table = threebody or plant.m_total >= s.plant.m_total + s.plant.M
            if (quick and threebody) or (law == FIG15_LAW and not carries_table):
                continue
            with np.errstate(over="ignore", invalid="ignore"):      # a diverging run is judged, not an error
                tr = (run_ivsc_threebody(d, plant, cfg, T_END_S, r_m) if threebody else
                      run_ivsc_design_model(d, plant, cfg, T_END_S, [(0.0, r_m)], [], ideal=True))
            x = tr.position
            finite = bool(np.all(np.isfinite(x)))
            dev = float(np.max(np.abs(x - np.interp(tr.time, th, yh) * r_m))) if finite else np.inf
            hit = np.nonzero(x >= FIG13_LEVEL_M)[0]
            follows = dev <= ROBUST_TOL_M
            fragile = finite and fragile_exact(dev, 0.0, ROBUST_TOL_M)
            rows.append(row("liu-fig13", "dsp" if threebody else "model", table="robustness", parameter_set=s.name,
                            law=law, reading=law, disturbance_N=0.0, plant=name, t440_s=float(tr.time[hit[0]]) if len(hit) else None,
                            t440_H_s=float(th[np.argmax(yh >= FIG13_LEVEL_M / r_m)]),
                            peak_m=float(np.max(x)) if finite else None, x_end_m=float(x[-1]) if finite else None,
                            max_dev_from_H_m=dev, tol_m=ROBUST_TOL_M, follows_H=follows, fragile=fragile,
                            verdict=verdict(follows, fragile)))
    return rows


def robustness_markdown(rows: list[dict]) -> str:
    """The robustness table: law, plant, t(440 um) against H(s)'s, peak, x(2 s), max deviation, verdict."""
    table = [[r["law"], r["plant"], f"{fmt(r['t440_s'])} ({r['t440_H_s']:.3g})", fmt(r["peak_m"], 1e6, 4),
              fmt(r["x_end_m"], 1e6, 4), fmt(r["max_dev_from_H_m"], 1e6), verdict_text(r["follows_H"], r["fragile"])]
             for r in rows]
    return ("#### Eq. 28's robustness claim: each law on other plants\n\n"
            f"The paper: Eq. 28 \"is independent of the plant parameters, it is robust to the variations of plant "
            f"parameters\". Each law runs the {REFERENCE_STEPS[0][1]*1e6:g} um step for {T_END_S:g} s; the claim holds "
            f"for a run when x(t) stays within {ROBUST_TOL_M*1e6:g} um (eps of Eq. 15) of the law's own H(s) response "
            "(Eq. 27). Design model: exact states (the paper's simulation); three-body plant: the 1 kHz DSP, the "
            "hammer starting at its 50 um gap from the stuck table.\n\n"
            + md_table(["law", "plant", "t(440 um) [s] (H(s))", "peak [um]", f"x({T_END_S:g} s) [um]",
                        "max |x - x_H| [um]", f"within {ROBUST_TOL_M*1e6:g} um of H(s)?"], table))
