"""liu-fig11: RLS identification of the VCM (Eq. 8-12, Fig. 11) and its re-simulation (Fig. 12)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.compare.liu.common import SPREAD, fmt, pyplot, row, save, seed_stats, start
from piezo_smc.compare.liu.sets import PAPER_SETS
from piezo_smc.compare.report.figures import peak_detect
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import identification_data, regressors, simulate_vcm
from piezo_smc.laws.vcm_rls import identify_vcm, pearson
from piezo_smc.plants.liu_paper import (CHIRP_AMPLITUDE_V, CHIRP_DURATION_S, CHIRP_F0_HZ, CHIRP_F1_HZ, FIG12_WINDOW_S,
                                        PEARSON_R, SENSOR_SPAN_M)
from piezo_smc.plants.vcm import IV, XI1, XI1_DOT


#: Noise of the 'noisy' cases: position [m] RMS (before the 10 nm quantization), current [A] RMS.
NOISE_X_M, NOISE_I_A = 10e-9, 0.1e-3
#: Samples within this time of a clipped reading are left out by the gated case [s] (the 20 Hz zero-phase
#: low-pass spreads a clip over its neighbours; 0 s leaves 125 %, 0.05 s 8 % from 0.3 % of the samples).
GATE_MARGIN_S = 0.02
#: The in-range chirps fill this fraction of the sensor window [-].
IN_RANGE_FILL = 0.9
#: Derivative-filter corners [Hz] and initial covariances F(0) = f0 I of the sensitivity table (20 Hz, 1e6 nominal).
CUTOFFS_HZ = (10.0, 20.0, 100.0)
F0S = (1e2, 1e6, 1e10)
#: Noise seeds of the seeded cases (first = the seed of the single-run columns) [-].
SEEDS = range(0, 4)
UNITS = {"L1": ("mH", 1e3), "R1": ("ohm", 1.0), "Km": ("V s/m", 1.0), "m1": ("g", 1e3), "cv": ("N s/m", 1.0)}


@dataclass(frozen=True)
class Case:
    """One identification: noise, chirp (amplitude [V], frequency scale [-]), sensor window [m] (None: none),
    RLS on the unclipped samples only, Km of the mass fit (`laws.vcm_rls.KM_MODES`), run over `SEEDS`."""

    noisy: bool
    amplitude: float = CHIRP_AMPLITUDE_V
    f_scale: float = 1.0
    window: tuple[float, float] | None = None
    gated: bool = False
    km: str = "running"
    seeded: bool = False


def best_window_fraction(x: np.ndarray, span: float = SENSOR_SPAN_M) -> float:
    """Largest fraction of the samples ``x`` [m] that one window of width ``span`` [m] can hold, over all placements."""
    xs = np.sort(x)
    return float(np.max(np.searchsorted(xs, xs + span, side="right") - np.arange(len(xs))) / len(xs))


def gate(clipped: np.ndarray, fs: float, margin: float = GATE_MARGIN_S) -> np.ndarray:
    """Samples [bool] farther than ``margin`` [s] from every clipped one (the RLS updates only on these)."""
    n = int(round(margin * fs))
    near = np.convolve(clipped.astype(float), np.ones(2 * n + 1), mode="same") > 0
    return ~near


def _free_range(p, duration: float, amplitude: float = CHIRP_AMPLITUDE_V, f_scale: float = 1.0) -> np.ndarray:
    free = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
    return identification_data(p, free, amplitude=amplitude, f0=CHIRP_F0_HZ * f_scale, f1=CHIRP_F1_HZ * f_scale,
                               duration=duration)["x_true"]


def _centred(x: np.ndarray) -> tuple[float, float]:
    c = 0.5 * float(x.min() + x.max())
    return c - SENSOR_SPAN_M / 2, c + SENSOR_SPAN_M / 2


def in_range_cases(p, duration: float) -> dict[str, Case]:
    """Two chirps whose free-VCM response fills `IN_RANGE_FILL` of the window (centred on their range):
    the paper's scaled down in amplitude (the VCM is linear), and the paper's 0.05 V with both frequencies
    scaled up (displacement ~ 1/f: the scale is iterated to the fill)."""
    x = _free_range(p, duration)
    k_amp = IN_RANGE_FILL * SENSOR_SPAN_M / float(np.ptp(x))
    amp = k_amp * CHIRP_AMPLITUDE_V
    k_f = 1.0
    for _ in range(4):
        k_f *= float(np.ptp(_free_range(p, duration, f_scale=k_f))) / (IN_RANGE_FILL * SENSOR_SPAN_M)
    win_f = _centred(_free_range(p, duration, f_scale=k_f))
    f_txt = f"{CHIRP_F0_HZ*k_f:.2g}-{CHIRP_F1_HZ*k_f:.3g} Hz"
    return {f"noisy, in-range chirp {amp*1e3:.2g} mV": Case(True, amp, window=_centred(x * k_amp)),
            f"noisy, in-range chirp {f_txt}": Case(True, f_scale=k_f, window=win_f, seeded=True),
            f"noisy, in-range chirp {f_txt}, final Km": Case(True, f_scale=k_f, window=win_f, km="final", seeded=True)}


def _cases(p, duration: float) -> dict[str, Case]:
    paper_win = (-SENSOR_SPAN_M / 2, SENSOR_SPAN_M / 2)        # centred on the start position
    return {"noise-free": Case(False), "noisy": Case(True, seeded=True),
            "noisy, final Km": Case(True, km="final", seeded=True),
            "noisy, +-250 um window": Case(True, window=paper_win),
            "noisy, +-250 um window, unclipped samples only": Case(True, window=paper_win, gated=True),
            **in_range_cases(p, duration)}


def _identify_case(p, c: Case, duration: float, seed: int, cutoff: float = 20.0, f0: float = 1e6,
                   literal: bool = False):
    cfg = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf) if c.window is None else \
        SampledConfig(sensor_min=c.window[0], sensor_max=c.window[1])
    nx, ni = (NOISE_X_M, NOISE_I_A) if c.noisy else (0.0, 0.0)
    data = identification_data(p, cfg, amplitude=c.amplitude, f0=CHIRP_F0_HZ * c.f_scale, f1=CHIRP_F1_HZ * c.f_scale,
                               duration=duration, noise_x=nx, noise_i=ni, rng=np.random.default_rng(seed))
    reg = regressors(data, cfg.fs, cutoff)
    use = gate(data["clipped"], cfg.fs) if c.gated else None
    est, hist = identify_vcm(reg["V"], reg["I"], reg["dI"], reg["v"], reg["a"], f0=f0, use=use, km=c.km, literal=literal)
    return cfg, data, reg, est, hist, use


def _relerr(est, truth: dict) -> dict:
    return {k: abs(getattr(est, k) - v) / v for k, v in truth.items()}


def run_fig11(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> Outcome:
    """RLS identification of the VCM from the 0.05 V, 0.9-3.8 Hz, 40 s chirp (Fig. 11-12), the in-range
    identification the paper could have run, the Km, filter and F(0) sensitivities, the noise seeds."""
    t0, s, out_dir = start(out_dir, parameter_set)
    p = s.plant
    duration = CHIRP_DURATION_S / 4 if quick else CHIRP_DURATION_S
    truth = {"L1": p.L1, "R1": p.R1, "Km": p.Km, "m1": p.m_total, "cv": p.c_v}
    lo, hi = FIG12_WINDOW_S if not quick else (duration - 2.0, duration)
    cases = _cases(p, duration)
    seeds = SEEDS[:2] if quick else SEEDS
    rows, results = [], {}
    for case, spec in cases.items():
        cfg, data, reg, est, hist, use = _identify_case(p, spec, duration, seeds[0])
        ident = replace(p, L1=est.L1, R1=est.R1, Km=est.Km, Kv=est.Kv, m_total=est.m1, c_v=est.cv,
                        m_hammer=min(p.m_hammer, 0.5 * est.m1))
        w = (data["t"] >= lo) & (data["t"] < hi)
        with np.errstate(over="ignore", invalid="ignore"):      # a clipped reading can give an unstable estimate
            sim = simulate_vcm(ident, data["V"], cfg.fs)
            corr = {"velocity": pearson(reg["v"][w], sim[w, XI1_DOT]),
                    "displacement": pearson(data["x_meas"][w], sim[w, XI1]),
                    "current": pearson(data["I_meas"][w], sim[w, IV])}
        rel = _relerr(est, truth)
        results[case] = (data, reg, hist, sim, w)
        ens = None
        if spec.seeded:                                         # the same case on every seed
            errs = [max(_relerr(_identify_case(p, spec, duration, k)[3], truth).values()) for k in seeds[1:]]
            ens = {"n": len(seeds), "seeds": list(seeds), "method": f"{len(seeds)} noise seeds", "spread": SPREAD,
                   "max_relerr": seed_stats([max(rel.values()), *errs])}
        rows.append(row("liu-fig11", "model", case=case, noise_x_m=NOISE_X_M if spec.noisy else 0.0,
                        noise_i_A=NOISE_I_A if spec.noisy else 0.0, duration_s=duration, chirp_amplitude_V=spec.amplitude,
                        chirp_band_Hz=[CHIRP_F0_HZ * spec.f_scale, CHIRP_F1_HZ * spec.f_scale],
                        sensor_window_m=None if spec.window is None else list(spec.window), km_mode=spec.km,
                        gated=spec.gated, samples_used_fraction=1.0 if use is None else float(np.mean(use)),
                        clipped_fraction=float(np.mean(data["clipped"])),
                        peak_displacement_m=float(np.max(np.abs(data["x_true"]))),
                        best_window_fraction=best_window_fraction(data["x_true"]),
                        **{f"est_{k}": getattr(est, k) for k in truth}, **{f"relerr_{k}": v for k, v in rel.items()},
                        max_relerr=max(rel.values()), max_relerr_se=None if ens is None else ens["max_relerr"]["se"],
                        ensemble=ens, pearson_window_s=[lo, hi],
                        **{f"r_{k}": v for k, v in corr.items()}, **{f"paper_r_{k}": PEARSON_R[k] for k in corr}))
    sens = [] if quick else _sensitivity_rows(p, cases["noisy"], duration, truth, seeds[0])
    wall = time.perf_counter() - t0
    for r in rows + sens:
        r["wall_s"] = wall
    figs = [_fig11(out_dir, results, truth, s.name), _fig12(out_dir, results, lo, hi, s.name)]
    return Outcome("liu-fig11", rows + sens, figs, _markdown(rows, sens, p, duration, lo, hi, wall))


def _sensitivity_rows(p, spec, duration: float, truth: dict, seed: int) -> list[dict]:
    """The noisy case with one choice changed: derivative-filter corner, F(0) with either gain of Eq. 8."""
    cases = [("derivative filter corner", f"{fc:g} Hz", {"cutoff": fc}) for fc in CUTOFFS_HZ]
    cases += [(f"F(0), {'Eq. 8 as printed: F(k) psi(k)' if lit else 'normalized gain F(k+1) psi(k)'}", f"{f0:g} I",
               {"f0": f0, "literal": lit}) for lit in (False, True) for f0 in F0S]
    out = []
    for quantity, value, kw in cases:
        with np.errstate(over="ignore", invalid="ignore"):      # the printed gain can diverge
            est = _identify_case(p, spec, duration, seed, **kw)[3]
        rel = _relerr(est, truth)
        out.append(row("liu-fig11", "model", case="sensitivity", quantity=quantity, value=value, duration_s=duration,
                       **{f"relerr_{k}": v for k, v in rel.items()}, max_relerr=max(rel.values())))
    return out


def _markdown(rows, sens, p, duration, lo, hi, wall) -> str:
    table = [["Table 1 / paper", f"{p.L1*1e3:.4g}", f"{p.R1:.4g}", f"{p.Km:.4g}", f"{p.m_total*1e3:.4g}",
              f"{p.c_v:.4g}", "", "", "", *(f"{PEARSON_R[k]}" for k in ("velocity", "displacement", "current"))]]
    for r in rows:
        e = (r["ensemble"] or {}).get("max_relerr")
        table.append([r["case"], f"{r['est_L1']*1e3:.4g}", f"{r['est_R1']:.4g}", f"{r['est_Km']:.4g}",
                      f"{r['est_m1']*1e3:.4g}", f"{r['est_cv']:.4g}", f"{r['max_relerr']*100:.3g} %",
                      "" if e is None else f"{e['mean']*100:.3g} +- {e['se']*100:.2g} %",
                      f"{r['clipped_fraction']*100:.0f} % / {r['samples_used_fraction']*100:.0f} %",
                      *(fmt(r[f"r_{k}"], nd=4) for k in ("velocity", "displacement", "current"))])
    by = {r["case"]: r for r in rows}
    amp_r, frq_r, frq_km = [r for r in rows if r["case"].startswith("noisy, in-range")]
    md = ["### liu-fig11 -- RLS identification of the VCM (Eq. 8-12) and Fig. 12", "",
          f"Chirp {CHIRP_AMPLITUDE_V} V, {CHIRP_F0_HZ}-{CHIRP_F1_HZ} Hz, {duration:g} s at 1 kHz on the free VCM; "
          "derivatives from a 20 Hz zero-phase low-pass applied alike to V, Iv and xi1; forgetting factor 1; "
          f"Kv = Km. Pearson r of the re-simulated identified model over {lo:g}-{hi:g} s (Fig. 12(b)).", "",
          md_table(["case", "L1 [mH]", "R1 [ohm]", "Km=Kv [V s/m]", "m1 [g]", "cv [N s/m]", "max rel. err (seed 0)",
                    f"over {len(SEEDS) if sens else 2} seeds, mean +- se", "clipped / used", "r(v)", "r(x)", "r(I)"],
                   table),
          f"The data are generated from Table 1 with the same model structure the RLS fits, so r = 1.000 "
          f"is what an exact fit gives and cannot be compared with the paper's measured "
          f"{PEARSON_R['velocity']}-{PEARSON_R['current']}: the paper's r contains its unmodelled dynamics. "
          f"The 0.05 V chirp moves the free VCM by up to {fmt(by['noisy']['peak_displacement_m'], 1e3)} mm, far "
          f"beyond the sensor's +-250 um: no placement of a 500 um window holds more than "
          f"{by['noisy']['best_window_fraction']*100:.1f} % of its samples, and with the window centred on the start "
          f"the reading is clipped in {by['noisy, +-250 um window']['clipped_fraction']*100:.0f} % of them. A clipped "
          "sample is wrong data, not missing data: the reading (and so the velocity) stands still while the coil "
          "still sees the back-EMF of the moving shaft, so Eq. 9's electrical regression is fed a false Km Iv "
          f"balance ({by['noisy, +-250 um window']['max_relerr']*100:.3g} %). Leaving those samples out (every sample "
          f"within {GATE_MARGIN_S:g} s of a clipped one) gives "
          f"{by['noisy, +-250 um window, unclipped samples only']['max_relerr']*100:.3g} % from the "
          f"{by['noisy, +-250 um window, unclipped samples only']['samples_used_fraction']*100:.2g} % of the samples "
          "left (the result hangs on the margin). **The in-range identification the paper could have run**: a chirp "
          f"whose free-VCM response fills {IN_RANGE_FILL:.0%} of the window (window centred on its range, nothing "
          f"clipped): the paper's chirp at {amp_r['chirp_amplitude_V']*1e3:.2g} mV gives {amp_r['max_relerr']*100:.3g} % "
          "(the current is then ~2 mA against the 0.1 mA noise); the paper's 0.05 V with the band moved up to "
          f"{frq_r['chirp_band_Hz'][0]:.2g}-{frq_r['chirp_band_Hz'][1]:.3g} Hz gives {frq_r['max_relerr']*100:.3g} %, "
          f"{frq_km['max_relerr']*100:.3g} % with the final Km (seed 0; mean +- se over the seeds in the table).", "",
          f"Km in the mass fit: Eq. 9's Fv = Kv Iv uses the running Km(k) (sequential RLS), whose early errors "
          f"stay in the mass fit's sums: {by['noisy']['max_relerr']*100:.3g} % against "
          f"{by['noisy, final Km']['max_relerr']*100:.3g} % with a second pass on the final Km (`final Km`).", ""]
    if sens:
        st = [[r["quantity"], r["value"], *(f"{r[f'relerr_{k}']*100:.3g}" for k in UNITS),
               f"{r['max_relerr']*100:.3g} %"] for r in sens]
        md += ["#### liu-fig11 sensitivity (the `noisy` case, seed 0, one choice changed)", "",
               md_table(["changed", "value", *(f"{k} err [%]" for k in UNITS), "max rel. err"], st),
               "The derivative filter is the suite's choice (the paper names none); Eq. 8 as printed "
               "(gain F(k) psi(k), not normalized by lam + psi^T F psi) matches the normalized gain only for "
               "some F(0).", ""]
    md += [f"Noise: position {NOISE_X_M*1e9:g} nm RMS + 10 nm quantization, current {NOISE_I_A*1e3:g} mA "
           f"RMS; the single-run columns are seed 0. Wall time {wall:.1f} s.", ""]
    return "\n".join(md)


def _fig11(out_dir, results, truth, set_name):
    """Panels (a)-(e): the running RLS estimate of each parameter per case (one legend, below), Table 1 dotted;
    (f) the chirp response against the +-250 um sensor reading."""
    plt = pyplot()
    fig, ax = plt.subplots(3, 2, figsize=(10, 9.5), sharex=True)
    shown = [c for c in results if c in ("noise-free", "noisy", "noisy, +-250 um window")
             or (c.startswith("noisy, in-range chirp") and c.endswith("Hz"))]
    panels = "abcdef"
    for case in shown:
        data, _, hist, _, _ = results[case]
        for i, name in enumerate(UNITS):
            ax.flat[i].plot(*peak_detect(data["t"], hist[:, i] * UNITS[name][1]), label=case)
    for i, name in enumerate(UNITS):
        unit, sc = UNITS[name]
        a = ax.flat[i]
        a.axhline(truth[name] * sc, color="k", ls=":", lw=0.8, label="Table 1")
        a.set_ylim(truth[name] * sc * 0.5, truth[name] * sc * 1.5)
        a.set_title(f"({panels[i]}) {name} [{unit}]")
    data = results["noisy, +-250 um window"][0]
    a = ax.flat[5]
    a.plot(*peak_detect(data["t"], data["x_true"] * 1e6), lw=0.8, label="true x")
    a.plot(*peak_detect(data["t"], data["x_meas"] * 1e6), lw=0.8, label="sensor reading (+-250 um)")
    a.set_title("(f) chirp response, displacement [um]")
    a.legend(fontsize=9, loc="upper right")             # loc='best' scans 40 000-point lines: seconds
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    handles, labels = ax.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9)
    return save(fig, out_dir, "liu-fig11", f"liu-fig11: RLS estimates of the VCM, set '{set_name}' (cf. paper Fig. 11)")


def _fig12(out_dir, results, lo, hi, set_name):
    """Left: recorded (the noisy case) and the identified model re-simulated, per quantity; right: their
    difference, recorded - identified, in the same unit."""
    plt = pyplot()
    data, reg, _, sim, w = results["noisy"]
    t = data["t"][w]
    fig, ax = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    quantities = ((reg["v"][w], sim[w, XI1_DOT], "velocity", "mm/s", 1e3, "mm/s", 1e3),
                  (data["x_meas"][w], sim[w, XI1], "displacement", "mm", 1e3, "um", 1e6),
                  (data["I_meas"][w], sim[w, IV], "current", "mA", 1e3, "mA", 1e3))
    for i, (meas, est, name, unit, scale, res_unit, res_scale) in enumerate(quantities):
        a, r = ax[i]
        a.plot(t, meas * scale, lw=1.4, label="recorded (noisy case)")
        a.plot(t, est * scale, "--", lw=1.0, color="k", label="identified model")
        a.set_ylabel(f"{name} [{unit}]")
        a.set_title(f"({'ace'[i]}) {name}")
        r.plot(t, (meas - est) * res_scale, lw=0.8, color="#d62728")
        r.axhline(0.0, color="k", lw=0.5)
        r.set_ylabel(f"recorded - identified [{res_unit}]")
        r.set_title(f"({'bdf'[i]}) residual, {name}")
    ax[0, 0].legend(fontsize=9, loc="lower left")
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    return save(fig, out_dir, "liu-fig12", f"liu-fig12: recorded vs estimated, {lo:g}-{hi:g} s, set '{set_name}' "
                "(cf. paper Fig. 12(b))")
