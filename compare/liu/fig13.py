"""liu-fig13: the IVSC on the rigid VCM design model (Eq. 16-29, Fig. 13).

450 um at 0 s, 200 um at 2 s, a 10 N load step at 0.5 s.  Besides the set's design, two
readings of the paper's numbers in the `model` realization: no 10 V limit (``unsaturated``)
and the printed gains with phi/delta read for states in um (``printed gains, um states``).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.compare.liu.common import fmt, pyplot, row, save, start, within, yes_no
from piezo_smc.compare.liu.sampling import ivsc_markdown, ivsc_rows
from piezo_smc.compare.liu.robustness import robustness_markdown, robustness_rows
from piezo_smc.compare.liu.sets import PAPER_SETS, get_set
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model
from piezo_smc.laws.vcm_ivsc import IVSCDesign
from piezo_smc.support.kernels import zoh
from piezo_smc.plants.liu_paper import (ADJUSTED_SENTENCE, DISTURBANCE_N, DISTURBANCE_T_S, FIG13_LEVEL_M, FIG13_T_LEVEL_S,
                                        FIG13_T_RECOVER_S,
                                        PRINTED_DELTA, PRINTED_PHI, REFERENCE_STEPS, SWITCH_EPS_M)
from piezo_smc.plants.vcm import TABLE_PLANT, VCM_LIMIT_V, VCMPlantParams, vcm_rigid_matrices

#: Tolerance of the times read from Fig. 13 [s] (the figure's time axis: 0.05 s readable).
T_READ_TOL_S = 0.05
#: "back at the target": within this of 450 um [m] (the switching window of Eq. 15).
RECOVER_BAND_M = SWITCH_EPS_M
#: "recovers" only if it then stays in the band at least this long before the 2 s step [s].
RECOVER_HOLD_S = 0.1
#: Micrometre per metre: the um-state reading of the printed phi1..3 [V/um -> V/m] and delta0.
UM = 1e6
#: The settled hunt of a loop is read over this last stretch before the second step [s].
HUNT_WINDOW_S = 1.0


def min_excursion(p: VCMPlantParams = TABLE_PLANT, u_max: float = VCM_LIMIT_V, F: float = DISTURBANCE_N,
                  dt: float = 1e-5) -> float:
    """Smallest possible displacement [m] of the rigid VCM after a load step ``F`` [N] when the full
    ``+u_max`` [V] is applied at the same instant (the coil's L1/R1 lag bounds any controller)."""
    A, B, _ = vcm_rigid_matrices(p)
    Ad, Bd = zoh(A, B, dt)
    s, xmin = np.zeros(3), 0.0
    while s[1] <= 0.0:
        s = Ad @ s + Bd @ np.array([u_max, F])
        xmin = min(xmin, s[0])
    return -xmin


def dac_velocity(p: VCMPlantParams, cfg: SampledConfig) -> tuple[float, float]:
    """(one VCM DAC step [V], the free VCM's steady velocity for it [m/s]): ``Kv/(Kv Km + R1 cv)`` per volt."""
    lsb = (cfg.vcm_max - cfg.vcm_min) / 2 ** cfg.dac_bits
    return lsb, lsb * p.Kv / (p.Kv * p.Km + p.R1 * p.c_v)


def hunt(tr) -> float:
    """Largest distance [m] from the first target over the `HUNT_WINDOW_S` before the second step."""
    (_, target), (t2, _) = REFERENCE_STEPS[:2]
    m = (tr.time >= t2 - HUNT_WINDOW_S) & (tr.time < t2)
    return float(np.max(np.abs(tr.position[m] - target)))


def um_state_reading(d: IVSCDesign) -> IVSCDesign:
    """The printed phi and delta read for states in um: phi1..3 [V/um], phi4 [V], delta0 [um/s^2]."""
    phi = tuple(v * UM for v in PRINTED_PHI[:3]) + (PRINTED_PHI[3],)
    return replace(d, phi=phi, delta0=PRINTED_DELTA[0] / UM, delta1=PRINTED_DELTA[1])


def metrics(tr) -> dict:
    """t at 440 um [s], excursion after the load step [m], recovery time [s], peak |U| [V]."""
    t, x = tr.time, tr.position
    target = REFERENCE_STEPS[0][1]
    hit = np.nonzero(x >= FIG13_LEVEL_M)[0]
    m = (t >= DISTURBANCE_T_S) & (t < REFERENCE_STEPS[1][0])
    dev = np.abs(x[m] - target)
    out = np.nonzero(dev > RECOVER_BAND_M)[0]
    t_rec = None
    if len(out) and out[-1] < m.sum() - 1 and t[m][-1] - t[m][out[-1] + 1] >= RECOVER_HOLD_S:
        t_rec = float(t[m][out[-1] + 1])
    k2 = int(np.searchsorted(t, REFERENCE_STEPS[1][0])) - 1
    return {"t440_s": float(t[hit[0]]) if len(hit) else None, "x_at_2s_m": float(x[k2]),
            "excursion_m": float(np.max(dev)), "t_recover_s": t_rec if len(out) else float(t[m][0]),
            "u_peak_V": float(np.max(np.abs(tr.control)))}


def run_fig13(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> Outcome:
    """IVSC on the design model: 450 um at 0, 200 um at 2 s, 10 N disturbance at 0.5 s (Fig. 13)."""
    t0, s, out_dir = start(out_dir, parameter_set)
    cfg = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
    t_end = 2.5 if quick else 4.0
    um = um_state_reading(get_set("printed-gains").fig13)
    cases = [(real, s.name, s.fig13, F, cfg) for real in ("model", "dsp") for F in (0.0, DISTURBANCE_N)]
    cases += [("dsp", "24-bit DAC", s.fig13, 0.0, replace(cfg, dac_bits=24)),
              ("model", "unsaturated", replace(s.fig13, u_max=np.inf), DISTURBANCE_N, cfg),
              ("model", "printed gains, um states", um, 0.0, cfg),
              ("model", "printed gains, um states", um, DISTURBANCE_N, cfg)]
    rows, traces = [], {}
    for real, reading, design, F, cfg in cases:
        tr = run_ivsc_design_model(design, TABLE_PLANT, cfg, t_end, list(REFERENCE_STEPS),
                                   [(DISTURBANCE_T_S, F)], ideal=real == "model")
        mt = metrics(tr)
        traces[(real, reading, F)] = tr
        stable = bool(np.all(np.isfinite(tr.position)) and np.max(np.abs(tr.position)) < 1.0)
        rows.append(row("liu-fig13", real, disturbance_N=F, parameter_set=s.name, reading=reading,
                        reference_pp_m=REFERENCE_STEPS[0][1], paper_t440_s=FIG13_T_LEVEL_S,
                        paper_t_recover_s=FIG13_T_RECOVER_S, poles=[str(np.round(z, 3)) for z in design.poles()],
                        stable=stable, t440_agrees=within(mt["t440_s"], FIG13_T_LEVEL_S, T_READ_TOL_S) if not F else None,
                        recovers=(mt["t_recover_s"] is not None) if F else None,
                        recovery_agrees=within(mt["t_recover_s"], FIG13_T_RECOVER_S, T_READ_TOL_S) if F else None,
                        **mt))
    hunts = {reading: hunt(traces[("dsp", reading, 0.0)]) for reading in (s.name, "24-bit DAC")}
    for r in rows:
        if r["realization"] == "dsp" and not r["disturbance_N"]:
            r["hunt_max_m"] = hunts[r["reading"]]
    robust = robustness_rows(s, quick) + ([] if quick else ivsc_rows(s))
    lsb, v_lsb = dac_velocity(TABLE_PLANT, cfg)
    lsb24, v_lsb24 = dac_velocity(TABLE_PLANT, replace(cfg, dac_bits=24))
    wall = time.perf_counter() - t0
    for r in rows + robust:
        r["wall_s"] = wall
    table = [[r["realization"], r["reading"], "yes" if r["disturbance_N"] else "no", fmt(r["t440_s"]),
              yes_no(r["t440_agrees"]), f"{r['x_at_2s_m']*1e6:.4g}",
              fmt(r["excursion_m"] * 1e6) if r["disturbance_N"] else "-",
              fmt(r["t_recover_s"]) if r["disturbance_N"] else "-", yes_no(r["recovers"]),
              f"{r['u_peak_V']:.3g}"] for r in rows]
    md = ["### liu-fig13 -- IVSC on the VCM design model (Eq. 16-29)", "",
          f"Set `{s.name}`: {s.description}. Poles of Eq. 28: "
          + ", ".join(f"{z:.3g}" for z in s.fig13.poles()) + f"; c2 - a3 = {s.fig13.reaching_rate():.3g} 1/s.", "",
          md_table(["realization", "reading", "10 N?", f"t({FIG13_LEVEL_M*1e6:g} um) [s]",
                    f"= {FIG13_T_LEVEL_S} s +- {T_READ_TOL_S}?",
                    "x(2 s) [um]", "excursion after 0.5 s [um]", f"back within {RECOVER_BAND_M*1e6:g} um at [s]", "recovers?",
                    "peak |U| [V]"], table),
          f"Paper: {FIG13_LEVEL_M*1e6:g} um at {FIG13_T_LEVEL_S} s, back at the target at {FIG13_T_RECOVER_S} s despite 10 N. "
          "`model` = exact states and ideal converters (the paper's simulation), `dsp` = 1 kHz, 10 nm sensor, "
          "200 Hz derivative filter, 16-bit DAC. Verdicts: times within "
          f"{T_READ_TOL_S} s of the paper's; 'recovers' = within {RECOVER_BAND_M*1e6:g} um of "
          f"{REFERENCE_STEPS[0][1]*1e6:g} um and staying "
          f"there for at least {RECOVER_HOLD_S:g} s before 2 s. The excursion and the recovery are separate "
          f"questions: no controller limited to {VCM_LIMIT_V:g} V keeps the {TABLE_PLANT.m_total*1e3:g} g VCM from a "
          f"{min_excursion()*1e3:.3g} mm excursion (full +{VCM_LIMIT_V:g} V at the disturbance instant), while "
          f"recovery depends on the limit: `unsaturated` has no {VCM_LIMIT_V:g} V limit (and the suite has no "
          "anti-windup), `printed gains, um states` reads the printed phi1..3 as V/um and delta0 as um/s^2.",
          "", f"The `dsp` row without the disturbance hunts up to {hunts[s.name]*1e6:.2g} um off the target "
          f"over the {HUNT_WINDOW_S:g} s before the step: one {cfg.dac_bits}-bit DAC step of the VCM "
          f"({cfg.vcm_max - cfg.vcm_min:g} V / {2**cfg.dac_bits} = {lsb*1e3:.2g} mV) is {v_lsb*1e6:.2g} um/s of free VCM "
          "velocity (Kv/(Kv Km + R1 cv) per volt), so the integral action hunts over a few um. The `24-bit DAC` "
          f"row, the same loop with a {lsb24*1e6:.2g} uV step ({v_lsb24*1e6:.2g} um/s), hunts up to "
          f"{hunts['24-bit DAC']*1e6:.2g} um off.", "",
          f"Ueq is Eq. 20 as printed (X3 eliminated with sigma = 0, so sigma_dot = (c2 - a3) sigma off the surface); "
          "the audit also runs sigma_dot = 0 solved with the measured X3 (Eq. 19) and finds which design each form "
          f"rejects (docs/liu.md). Where these responses differ from Fig. 13, note that the paper's {ADJUSTED_SENTENCE}.",
          "", robustness_markdown([r for r in robust if r["table"] == "robustness"]), ""]
    if not quick:
        md += [ivsc_markdown([r for r in robust if r["table"] == "sampling"]), ""]
    md += [f"Wall time {wall:.1f} s.", ""]
    return Outcome("liu-fig13", rows + robust, [_fig13(out_dir, traces, s.name)], "\n".join(md))


def _colours(set_name: str) -> dict:
    """Colour of each (realization, reading) in the figure."""
    return {("model", set_name): "#1f77b4", ("dsp", set_name): "#d62728", ("dsp", "24-bit DAC"): "#2ca02c",
            ("model", "unsaturated"): "#9467bd", ("model", "printed gains, um states"): "#7f7f7f"}


def _fig13(out_dir, traces, set_name):
    """Left column (a) without the load step, right column (b) with 10 N from 0.5 s; rows: position,
    velocity, acceleration, control. One colour per case (legend in the top row), U solid, dU dotted,
    Ueq dashed."""
    plt = pyplot()
    colours = _colours(set_name)
    fig, ax = plt.subplots(4, 2, figsize=(10, 11), sharex=True)
    for (real, reading, F), tr in traces.items():
        col = 0 if F == 0.0 else 1
        c = colours[(real, reading)]
        ax[0, col].plot(tr.time, tr.position * (1e6 if col == 0 else 1e3), color=c, label=f"{real}, {reading}")
        if reading.startswith("printed gains"):          # its dU chatter (tens of V) would hide the others
            continue
        ax[1, col].plot(tr.time, tr.signals["v"] * 1e3, color=c)
        ax[2, col].plot(tr.time, tr.signals["a"], color=c)
        ax[3, col].plot(tr.time, tr.control, color=c, lw=1.0)
        ax[3, col].plot(tr.time, tr.signals["du"], color=c, ls=":", lw=1.0)
        if real == "model" and reading == set_name:
            ax[3, col].plot(tr.time, tr.signals["ueq"], color=c, ls="--", lw=0.8)
    for col, (panel, load) in enumerate((("a", "no load step"), ("b", "10 N load step at 0.5 s"))):
        ax[0, col].set_title(f"({panel}) {load}")
        ax[0, col].set_ylabel(f"position x [{'um' if col == 0 else 'mm'}]")
        ax[1, col].set_ylabel("velocity [mm/s]")
        ax[2, col].set_ylabel("acceleration [m/s^2]")
        ax[3, col].set_ylabel("U, dU (dotted), Ueq (dashed) [V]")
        ax[3, col].set_xlabel("t [s]")
        ax[0, col].legend(fontsize=9, loc="lower right")
    ax[1, 0].annotate("printed gains, um states: position only\n(its dU chatters by tens of V)", (0.3, 0.9),
                      xycoords="axes fraction", fontsize=8, color=colours[("model", "printed gains, um states")])
    return save(fig, out_dir, "liu-fig13", f"liu-fig13: IVSC, set '{set_name}' (cf. paper Fig. 13(a)(b))")
