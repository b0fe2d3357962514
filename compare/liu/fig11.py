"""liu-fig11: RLS identification of the VCM (Eq. 8-12, Fig. 11) and its re-simulation (Fig. 12)."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.compare.liu.common import fmt, pyplot, row, save, start
from piezo_smc.compare.liu.sets import PAPER_SETS
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import identification_data, regressors, simulate_vcm
from piezo_smc.laws.vcm_rls import identify_vcm, pearson
from piezo_smc.plants.liu_paper import (CHIRP_AMPLITUDE_V, CHIRP_DURATION_S, CHIRP_F0_HZ, CHIRP_F1_HZ, FIG12_WINDOW_S,
                                        PEARSON_R, SENSOR_SPAN_M)
from piezo_smc.plants.vcm import IV, XI1, XI1_DOT

#: Noise of the 'noisy' cases: position [m] RMS (before the 10 nm quantization), current [A] RMS.
NOISE_X_M, NOISE_I_A = 10e-9, 0.1e-3
#: (position noise [m], current noise [A], sensor window clipped?) per case.
CASES = {"noise-free": (0.0, 0.0, False), "noisy": (NOISE_X_M, NOISE_I_A, False),
         "noisy, +-250 um window": (NOISE_X_M, NOISE_I_A, True)}
UNITS = {"L1": ("mH", 1e3), "R1": ("ohm", 1.0), "Km": ("V s/m", 1.0), "m1": ("g", 1e3), "cv": ("N s/m", 1.0)}


def run_fig11(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> Outcome:
    """RLS identification of the VCM from the 0.05 V, 0.9-3.8 Hz, 40 s chirp (Fig. 11-12)."""
    t0, s, out_dir = start(out_dir, parameter_set)
    p = s.plant
    duration = CHIRP_DURATION_S / 4 if quick else CHIRP_DURATION_S
    truth = {"L1": p.L1, "R1": p.R1, "Km": p.Km, "m1": p.m_total, "cv": p.c_v}
    window = (-SENSOR_SPAN_M / 2, SENSOR_SPAN_M / 2)           # centred on the start position
    lo, hi = FIG12_WINDOW_S if not quick else (duration - 2.0, duration)
    rows, results = [], {}
    for case, (nx, ni, clip) in CASES.items():
        cfg = SampledConfig(sensor_min=window[0], sensor_max=window[1]) if clip else \
            SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
        data = identification_data(p, cfg, duration=duration, noise_x=nx, noise_i=ni, rng=np.random.default_rng(0))
        reg = regressors(data, cfg.fs)
        est, hist = identify_vcm(reg["V"], reg["I"], reg["dI"], reg["v"], reg["a"])
        ident = replace(p, L1=est.L1, R1=est.R1, Km=est.Km, Kv=est.Kv, m_total=est.m1, c_v=est.cv,
                        m_hammer=min(p.m_hammer, 0.5 * est.m1))
        w = (data["t"] >= lo) & (data["t"] < hi)
        with np.errstate(over="ignore", invalid="ignore"):      # a clipped reading can give an unstable estimate
            sim = simulate_vcm(ident, data["V"], cfg.fs)
            corr = {"velocity": pearson(reg["v"][w], sim[w, XI1_DOT]),
                    "displacement": pearson(data["x_meas"][w], sim[w, XI1]),
                    "current": pearson(data["I_meas"][w], sim[w, IV])}
        rel = {k: abs(getattr(est, k) - v) / v for k, v in truth.items()}
        results[case] = (data, reg, hist, sim, w)
        rows.append(row("liu-fig11", "model", case=case, noise_x_m=nx, noise_i_A=ni, duration_s=duration,
                        clipped_fraction=float(np.mean(data["clipped"])),
                        peak_displacement_m=float(np.max(np.abs(data["x_true"]))),
                        **{f"est_{k}": getattr(est, k) for k in truth}, **{f"relerr_{k}": v for k, v in rel.items()},
                        max_relerr=max(rel.values()), pearson_window_s=[lo, hi],
                        **{f"r_{k}": v for k, v in corr.items()}, **{f"paper_r_{k}": PEARSON_R[k] for k in corr}))
    wall = time.perf_counter() - t0
    for r in rows:
        r["wall_s"] = wall
    figs = [_fig11(out_dir, results, truth, s.name), _fig12(out_dir, results, lo, hi, s.name)]
    table = [["Table 1 / paper", f"{p.L1*1e3:.4g}", f"{p.R1:.4g}", f"{p.Km:.4g}", f"{p.m_total*1e3:.4g}",
              f"{p.c_v:.4g}", "", "", *(f"{PEARSON_R[k]}" for k in ("velocity", "displacement", "current"))]]
    for r in rows:
        table.append([r["case"], f"{r['est_L1']*1e3:.4g}", f"{r['est_R1']:.4g}", f"{r['est_Km']:.4g}",
                      f"{r['est_m1']*1e3:.4g}", f"{r['est_cv']:.4g}", f"{r['max_relerr']*100:.2f} %",
                      f"{r['clipped_fraction']*100:.0f} %",
                      *(fmt(r[f"r_{k}"], nd=4) for k in ("velocity", "displacement", "current"))])
    md = ["### liu-fig11 -- RLS identification of the VCM (Eq. 8-12) and Fig. 12", "",
          f"Chirp {CHIRP_AMPLITUDE_V} V, {CHIRP_F0_HZ}-{CHIRP_F1_HZ} Hz, {duration:g} s at 1 kHz on the free VCM; "
          "derivatives from a 20 Hz zero-phase low-pass applied alike to V, Iv and xi1; forgetting factor 1; "
          f"Kv = Km. Pearson r of the re-simulated identified model over {lo:g}-{hi:g} s (Fig. 12(b)).", "",
          md_table(["case", "L1 [mH]", "R1 [ohm]", "Km=Kv [V s/m]", "m1 [g]", "cv [N s/m]", "max rel. err",
                    "clipped", "r(v)", "r(x)", "r(I)"], table),
          f"The data are generated from Table 1 with the same model structure the RLS fits, so r = 1.000 "
          f"is what an exact fit gives and cannot be compared with the paper's measured "
          f"{PEARSON_R['velocity']}-{PEARSON_R['current']}: the paper's r contains its unmodelled dynamics. "
          f"The 0.05 V chirp moves the free VCM by up to {fmt(rows[0]['peak_displacement_m'], 1e3)} mm, far "
          f"beyond the sensor's +-250 um: with the window the reading is clipped in "
          f"{rows[-1]['clipped_fraction']*100:.0f} % of the samples and the estimate degrades as shown "
          "(the paper does not say how its chirp stayed in range).",
          "", f"Noise: position {NOISE_X_M*1e9:g} nm RMS + 10 nm quantization, current {NOISE_I_A*1e3:g} mA "
          f"RMS (seed 0). Wall time {wall:.1f} s.", ""]
    return Outcome("liu-fig11", rows, figs, "\n".join(md))


def _fig11(out_dir, results, truth, set_name):
    plt = pyplot()
    fig, ax = plt.subplots(3, 2, figsize=(11, 9))
    for case, (data, _, hist, _, _) in results.items():
        for i, name in enumerate(UNITS):
            unit, sc = UNITS[name]
            a = ax.flat[i]
            a.plot(data["t"], hist[:, i] * sc, label=case)
            a.axhline(truth[name] * sc, color="k", ls=":", lw=0.8)
            a.set_ylim(truth[name] * sc * 0.5, truth[name] * sc * 1.5)
            a.set_title(f"{name} [{unit}]  (Table 1 dotted)")
            a.set_xlabel("t [s]")
            a.legend(fontsize=7)
    data = results["noisy, +-250 um window"][0]
    a = ax.flat[5]
    a.plot(data["t"], data["x_true"] * 1e6, lw=0.8, label="true x")
    a.plot(data["t"], data["x_meas"] * 1e6, lw=0.8, label="sensor reading (+-250 um)")
    a.set_title("chirp response, displacement [um]")
    a.set_xlabel("t [s]")
    a.legend(fontsize=7)
    return save(fig, out_dir, "liu-fig11", f"liu-fig11: RLS estimates of the VCM, set '{set_name}' (cf. paper Fig. 11)")


def _fig12(out_dir, results, lo, hi, set_name):
    plt = pyplot()
    data, reg, _, sim, w = results["noisy"]
    t = data["t"][w]
    fig, ax = plt.subplots(3, 1, figsize=(10, 8))
    for a, (meas, est, label) in zip(ax, ((reg["v"][w] * 1e3, sim[w, XI1_DOT] * 1e3, "velocity [mm/s]"),
                                          (data["x_meas"][w] * 1e3, sim[w, XI1] * 1e3, "displacement [mm]"),
                                          (data["I_meas"][w] * 1e3, sim[w, IV] * 1e3, "current [mA]"))):
        a.plot(t, meas, lw=0.8, label="recorded (noisy case)")
        a.plot(t, est, "--", lw=0.8, label="identified model")
        a.set_ylabel(label)
        a.set_xlabel("t [s]")
        a.legend(fontsize=7)
    return save(fig, out_dir, "liu-fig12", f"liu-fig12: recorded vs estimated, {lo:g}-{hi:g} s, set '{set_name}' "
                "(cf. paper Fig. 12(b))")
