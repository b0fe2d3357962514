"""liu-fig14: open-loop PZT impact staircase under a held VCM voltage (Eq. 33-36, Fig. 14)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.compare.liu.common import fmt, pyplot, row, save, start, within, yes_no
from piezo_smc.compare.liu.sets import PAPER_SETS
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_staircase
from piezo_smc.laws.vcm_ifc import ifc_c, ifc_step
from piezo_smc.plants.liu_paper import (IFC_HOLD_V, SMALL_BAND_V, STAIRCASE_INCREMENT_V, STAIRCASE_PERIOD_S,
                                        STAIRCASE_PULSES, STAIRCASE_TOTAL_M, STEP_7_8V_M, STEP_BAND_V, STEP_SMALL_M)
from piezo_smc.plants.vcm import VCMPlantParams
from piezo_smc.plants.vcm_threebody import single_pulse_step

#: Relative tolerance of a step read from Fig. 14(b) and of the total of Fig. 14(a) [-].
READ_TOL_REL = 0.2
#: A pulse step larger than this is a runaway (the table slid instead of stepping) [m].
RUNAWAY_M = 50e-6
#: Integrator steps of the convergence study [s] (the last is the reference).
CONVERGENCE_DTS = (8e-7, 4e-7, 2e-7, 1e-7, 5e-8, 2.5e-8)


def convergence_study(p: VCMPlantParams, volts=(SMALL_BAND_V[1], 7.5), dts=CONVERGENCE_DTS,
                      settle: float = 0.03) -> dict:
    """Single-pulse step [m] vs integrator step dt [s]: ``{V: [step per dt], 'dt': dts}``."""
    return {V: [single_pulse_step(p, V, settle=settle, dt=dt) for dt in dts] for V in volts} | {"dt": list(dts)}


def run_fig14(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> Outcome:
    """PZT pulses of growing amplitude (0.13 V per 0.1 s period) under 2 V on the VCM (Fig. 14)."""
    t0, s, out_dir = start(out_dir, parameter_set)
    p, cfg = s.plant, SampledConfig()
    k = np.arange(54, 62) if quick else np.arange(1, STAIRCASE_PULSES + 1)
    amps = STAIRCASE_INCREMENT_V * k
    st = run_staircase(p, amps, cfg)
    steps = st["x_after"] - st["x_before"]
    in78 = (amps >= STEP_BAND_V[0]) & (amps <= STEP_BAND_V[1])
    small = amps <= SMALL_BAND_V[1]
    Fv = p.Kv * IFC_HOLD_V / p.R1
    pred = ifc_step(amps, ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv)
                    if p.static_friction() > Fv else np.nan, p.ks, p.xi_per_volt)
    conv = convergence_study(p, dts=CONVERGENCE_DTS[1:-1] if quick else CONVERGENCE_DTS)
    wall = time.perf_counter() - t0
    dts = conv.pop("dt")
    conv_err = max(abs(vals[dts.index(1e-7)] - vals[-1]) for vals in conv.values())
    mean78 = float(np.mean(steps[in78])) if in78.any() else None
    total = float(st["x"][-1] - st["x"][0])
    r = row("liu-fig14", "dsp", parameter_set=s.name, Fn_N=p.Fn, v_vcm_V=IFC_HOLD_V, n_pulses=int(len(amps)),
            total_displacement_m=total, paper_total_displacement_m=None if quick else STAIRCASE_TOTAL_M,
            mean_step_7_8V_m=mean78, eq33_step_7_8V_m=float(np.mean(pred[in78])) if in78.any() else None,
            paper_step_7_8V_m=STEP_7_8V_M, step_agrees=within(mean78, STEP_7_8V_M, READ_TOL_REL * STEP_7_8V_M),
            total_agrees=None if quick else within(total, STAIRCASE_TOTAL_M, READ_TOL_REL * STAIRCASE_TOTAL_M),
            max_step_small_m=float(np.max(steps[small])) if small.any() else None,
            runaway=bool(np.any(steps > RUNAWAY_M)), conv_error_dt1e7_m=float(conv_err), wall_s=wall)
    fig = _fig14(out_dir, st, amps, steps, pred, conv, dts, s.name)
    band = f"{STEP_BAND_V[0]:g}-{STEP_BAND_V[1]:g} V"
    table = [[f"mean step at {band} [um]", f"{STEP_7_8V_M*1e6:g}", fmt(r["eq33_step_7_8V_m"], 1e6),
              fmt(mean78, 1e6), yes_no(r["step_agrees"])],
             ["total travel [um]", "n/a (quick)" if quick else f"{STAIRCASE_TOTAL_M*1e6:g}",
              f"{np.nansum(pred)*1e6:.4g}", f"{total*1e6:.4g}", yes_no(r["total_agrees"])],
             [f"largest step at <= {SMALL_BAND_V[1]} V [nm]", f"~{STEP_SMALL_M*1e9:g}", "",
              fmt(r["max_step_small_m"], 1e9), "-"]]
    md = ["### liu-fig14 -- IFC staircase (Eq. 33-36)", "",
          f"Set `{s.name}` (Fn = {p.Fn:.4g} N). {len(amps)} one-sample (1 ms) pulses, {STAIRCASE_INCREMENT_V} V "
          f"apart, every {STAIRCASE_PERIOD_S} s, VCM held at {IFC_HOLD_V} V ({Fv:.4g} N).", "",
          md_table(["quantity", "paper", "Eq. 33", "simulation", f"simulation = paper +- {READ_TOL_REL:.0%}?"], table),
          f"Integrator: single-pulse step at dt = 1e-7 s differs from dt = {dts[-1]:g} s by {conv_err*1e9:.3g} nm. "
          f"Runaway (a step > {RUNAWAY_M*1e6:g} um): {yes_no(r['runaway'])}. Wall time {wall:.1f} s.", ""]
    return Outcome("liu-fig14", [r], [fig], "\n".join(md))


def _fig14(out_dir, st, amps, steps, pred, conv, dts, set_name):
    from matplotlib.ticker import NullFormatter

    plt = pyplot()
    fig, ax = plt.subplots(3, 2, figsize=(10, 10))
    ax[0, 0].plot(st["t"], st["x"] * 1e6)
    a2 = ax[0, 0].twinx()
    a2.plot(st["t"], st["V_pzt"], "r", lw=0.5)
    a2.set_ylabel("V_pzt [V]", color="r")
    ax[0, 0].set_ylabel("x [um]")
    ax[0, 0].set_title("(a) displacement and pulses")
    ax[0, 1].plot(amps, steps * 1e6, "o-", ms=3, label="simulated step")
    ax[0, 1].plot(amps, pred * 1e6, "--", label="Eq. 33, c f(V)")
    ax[0, 1].axhline(STEP_7_8V_M * 1e6, color="k", ls=":", lw=0.8,
                     label=f"paper {STEP_7_8V_M*1e6:g} um ({STEP_BAND_V[0]:g}-{STEP_BAND_V[1]:g} V)")
    ax[0, 1].set_xlabel("pulse amplitude [V]")
    ax[0, 1].set_ylabel("step [um]")
    ax[0, 1].set_title("(b) step per pulse")
    ax[0, 1].legend(fontsize=9)
    t_pulse = np.repeat(amps, len(st["t"]) // len(amps))         # amplitude of the running period
    panels = ((ax[1, 0], STEP_BAND_V, 1e6, "um", "(c) micrometre motion"),
              (ax[1, 1], SMALL_BAND_V, 1e9, "nm", "(d) nanometre motion"))
    for a, band, scale, unit, title in panels:
        m = (t_pulse >= band[0] - 1e-9) & (t_pulse <= band[1] + 1e-9)
        if m.any():
            a.plot(st["t"][m], (st["x"][m] - st["x"][m][0]) * scale)
        else:
            a.text(0.1, 0.5, "quick variant: no pulses in this band", transform=a.transAxes)
        a.set_ylabel(f"x - x(start) [{unit}]")
        a.set_title(f"{title}, {band[0]:g}-{band[1]:g} V")
    for V, vals in conv.items():
        vals = np.array(vals)
        ax[2, 0].loglog(dts[:-1], np.abs(vals[:-1] - vals[-1]) * 1e9 + 1e-6, "o-", label=f"{V} V pulse")
    ax[2, 0].set_xticks(dts[:-1], [f"{d:.0e}" for d in dts[:-1]])       # the steps run, no overlapping minor labels
    ax[2, 0].xaxis.set_minor_formatter(NullFormatter())
    ax[2, 0].yaxis.set_minor_formatter(NullFormatter())
    ax[2, 0].set_xlabel("integrator step dt [s]")
    ax[2, 0].set_ylabel(f"|step(dt) - step({dts[-1]:g})| [nm]")
    ax[2, 0].legend(fontsize=9)
    ax[2, 0].set_title("(e) integrator convergence")
    ax[2, 1].axis("off")
    for a in (ax[0, 0], ax[1, 0], ax[1, 1]):
        a.set_xlabel("t [s]")
    return save(fig, out_dir, "liu-fig14", f"liu-fig14: PZT impact staircase, set '{set_name}' (cf. paper Fig. 14)")
