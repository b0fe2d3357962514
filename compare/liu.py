"""Experiments of Liu et al. (2005), the piezo-VCM dual-stage positioner, and their audit.

Interface used by the CLI:

* ``PAPER_SETS`` -- names of the selectable parameter sets (first = default);
* ``EXPERIMENTS`` -- ``{'liu-fig11', 'liu-fig13', 'liu-fig14', 'liu-fig15'}`` ->
  ``fn(out_dir, parameter_set=PAPER_SETS[0], quick=False) -> LiuOutcome``;
* ``audit_markdown(parameter_set)`` -- the audit section (printed number vs suite).

Every interpretation of an inconsistent printed number is a named parameter set;
nothing is tuned silently.  SI units inside, um/nm only in text and plots.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from discrete.vcm_loop import (DualConfig, SampledConfig, identification_data, regressors,
                               run_dual, run_ivsc_design_model, run_staircase, simulate_vcm)
from laws.vcm_control import (IFCDesign, IVSCDesign, gains_from_poles, identify_vcm, ifc_c,
                              ifc_step, ifc_threshold, model_coefficients, pearson, plant_model_coefficients,
                              poles_from_gains)
from plants.vcm import (DAMPED_PLANT, PRELOAD_PLANT, TABLE_PLANT, VCMPlantParams, single_pulse_step,
                        vcm_rigid_matrices)

# --------------------------------------------------------------------------- printed numbers
STATED_POLES = (-10.0, -14.0 + 12.0j, -14.0 - 12.0j)          # Section 5.2
PRINTED_GAINS = (6225.0, 140.0, 12.29)                       # c1, c2, KI printed after Eq. 29
PRINTED_COEFFS = (1.1006e4, 2875.0, 8.3185e5)                # a2, a3, b printed after Eq. 29
PRINTED_PHI = (-0.01, -0.001, -0.00001, -0.000001)           # phi1..phi4, Section 5.2
PRINTED_DELTA = (500.0, 1850.0)                              # delta0, delta1
PAPER = {
    "t440_s": 0.5, "t_recover_s": 1.47, "t_contact_s": 0.081, "t_rough_s": 0.453,
    "t_fine_s": 0.800, "t_total_s": 1.253, "step_7_8V_m": 1.84e-6, "staircase_total_m": 200e-6,
    "r_velocity": 0.975, "r_displacement": 0.940, "r_current": 0.928,
}
#: Step sizes and friction model of the disturbance used in Fig. 13 [N].
DISTURBANCE_N = 10.0


@dataclass(frozen=True)
class LiuSet:
    """One named interpretation of the paper.

    Attributes
    ----------
    name : str
    description : str
    plant : VCMPlantParams  plant of Fig. 14-15
    fig13 : IVSCDesign  IVSC on the rigid-VCM design model (Fig. 13)
    fig15 : IVSCDesign  rough IVSC of the dual controller on the full plant (Fig. 15)
    ifc : IFCDesign
    dual : DualConfig  switching/settling settings of the Fig. 15 run
    """

    name: str
    description: str
    plant: VCMPlantParams
    fig13: IVSCDesign
    fig15: IVSCDesign
    ifc: IFCDesign
    dual: DualConfig = DualConfig()


def _fig15_design(p: VCMPlantParams, gains: tuple[float, float, float],
                  coeffs: tuple[float, float, float] | None = None) -> IVSCDesign:
    """Rough IVSC for the loaded plant (suite's design, see docs/liu.md).

    Coefficients of Eq. 16 with the moving mass shaft + hammer + table (what X1 = x means
    during rough positioning).  The disturbance d of Eq. 16 is the friction ``R1 Ft / (m L1)``;
    its nominal kinetic part (mu_k Fn, Table 2) goes into Ueq as the feed-forward
    ``u_ff = R1 mu_k Fn / Kv``, and phi4 covers the uncertain rest by Eq. 24:
    ``|phi4| = 1.2 R1 (mu_s - mu_k) Fn / Kv``.  phi1..3 = 0, delta0 = 1e-3 m/s^2, delta1 = 0.
    (With phi4 sized for the whole static friction and no feed-forward the rough stage
    stick-slips in 17-25 um jumps, larger than the 10 um switching window.)
    """
    a2, a3, b = coeffs if coeffs is not None else plant_model_coefficients(p, p.m_total + p.M)
    u_ff = p.R1 * p.mu_k * p.Fn / p.Kv
    phi4 = -1.2 * p.R1 * (p.mu_s - p.mu_k) * p.Fn / p.Kv
    c1, c2, KI = gains
    return IVSCDesign(a2, a3, b, c1, c2, KI, (0.0, 0.0, 0.0, phi4), 1e-3, 0.0, u_ff=u_ff)


def _ifc(p: VCMPlantParams, v_hold: float) -> IFCDesign:
    """IFC of the suite: Eq. 34-35 as the initial step law, threshold V0 from the breakaway
    force, the law re-learned after each pulse, aim 0.4 of the remaining error (0.5 overshot
    in `stated`), at most 2 um per pulse, 0.1 V ratchet above a pulse that did not move."""
    Fv = p.Kv * v_hold / p.R1
    v0 = ifc_threshold(p.static_friction(), Fv, p.ks, p.kc, p.xi_per_volt)
    return IFCDesign(c=ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv), ks=p.ks,
                     xi_per_volt=p.xi_per_volt, v_hold=v_hold, aim=0.4, v0=v0, step_max=2e-6,
                     ratchet=0.1)


def _build_sets() -> dict[str, LiuSet]:
    p = TABLE_PLANT
    coeff = plant_model_coefficients(p)
    stated = gains_from_poles(STATED_POLES)
    # Table 2 Fn: 2 V gives 2.204 N > mu_k Fn = 2.159 N, which violates Eq. 30 while sliding;
    # the hold voltage is lowered to 1.8 V (1.98 N) for this plant (documented).
    v_hold_w = 1.8
    fig13 = IVSCDesign(*coeff, *stated, PRINTED_PHI, *PRINTED_DELTA)
    d_max = p.R1 / (p.m_total * p.L1) * DISTURBANCE_N
    phi4_rob = -1.1 * d_max / coeff[2]
    b = coeff[2]
    robust13 = IVSCDesign(*coeff, *stated, (0.0, 0.0, 0.0, phi4_rob), 2 * b * abs(phi4_rob) * 1e-3, 0.0)
    sets = [
        LiuSet("stated", "Table 1 coefficients (a2=3839, a3=67.1, b=680), the stated poles "
               "-10, -14+-j12 (c1=620, c2=38, KI=5.48), phi/delta as printed in SI; Table 2 plant "
               "(Fn = table weight 8.634 N), IFC hold 1.8 V", p, fig13,
               _fig15_design(p, stated), _ifc(p, v_hold_w)),
        LiuSet("printed-gains", "as 'stated' but the printed c1=6225, c2=140, KI=12.29 (poles -20, "
               "-60+-j15)", p, replace(fig13, c1=PRINTED_GAINS[0], c2=PRINTED_GAINS[1],
                                       KI=PRINTED_GAINS[2]),
               _fig15_design(p, PRINTED_GAINS), _ifc(p, v_hold_w)),
        LiuSet("printed-coefficients", "printed a2, a3, b and printed gains in the controller; the "
               "plant stays Table 1/2", p,
               IVSCDesign(*PRINTED_COEFFS, *PRINTED_GAINS, PRINTED_PHI, *PRINTED_DELTA),
               _fig15_design(p, PRINTED_GAINS, PRINTED_COEFFS), _ifc(p, v_hold_w)),
        LiuSet("robust", "stated poles; phi4 sized by Eq. 24 for the 10 N disturbance (x1.1), "
               "boundary layer for 1 kHz sampling", p, robust13,
               _fig15_design(p, stated), _ifc(p, v_hold_w)),
        LiuSet("preload-12N", "as 'stated' on the plant with the 12 N preload of the Fig. 14 text "
               "(Fn = 20.634 N), IFC hold 2 V (2.2 N, as printed)", PRELOAD_PLANT, fig13,
               _fig15_design(PRELOAD_PLANT, stated), _ifc(PRELOAD_PLANT, 2.0),
               DualConfig(correct_overshoot=True)),
        LiuSet("damping-ratio", "as 'stated' on the plant with Table 2's cs = 0.550, cc = 0.280 read "
               "as damping ratios (cs = 531, cc = 153 N s/m instead of Q ~ 1000), IFC hold 2 V "
               "(2.2 N, as printed)", DAMPED_PLANT, fig13,
               _fig15_design(DAMPED_PLANT, stated), _ifc(DAMPED_PLANT, 2.0)),
    ]
    return {s.name: s for s in sets}


_SETS = _build_sets()
PAPER_SETS: tuple[str, ...] = tuple(_SETS)


def get_set(name: str) -> LiuSet:
    """The named parameter set; ValueError for an unknown name."""
    if name not in _SETS:
        raise ValueError(f"unknown Liu parameter set '{name}'; choose one of: {', '.join(PAPER_SETS)}")
    return _SETS[name]


@dataclass(frozen=True)
class LiuOutcome:
    """What one experiment returns to the runner."""

    experiment: str
    rows: list[dict]
    figures: list[Path]
    markdown: str


def _row(experiment: str, realization: str, **kw) -> dict:
    base = {"experiment": experiment, "realization": realization, "reference_pp_m": None,
            "error_pp_m": None, "error_pct": None, "paper_error_pp_m": None, "paper_error_pct": None}
    base.update(kw)
    return base


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _start(out_dir, parameter_set: str):
    """(start time, set, output folder created, plant, sampled config) of one experiment."""
    s = get_set(parameter_set)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return time.perf_counter(), s, out_dir, s.plant, SampledConfig()


def _save(plt, fig, out_dir, name: str, title: str) -> Path:
    """Title, lay out, write `out_dir/name.png` and close `fig`; return the path."""
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(out_dir) / f"{name}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _fmt(v, unit="", scale=1.0, nd=3):
    return "n/a" if v is None else f"{v * scale:.{nd}g}{unit}"


# =========================================================================== Fig. 11-12 RLS
def run_fig11(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> LiuOutcome:
    """RLS identification of the VCM from the 0.05 V, 0.9-3.8 Hz, 40 s chirp (Fig. 11-12)."""
    t0, s, out_dir, p, cfg = _start(out_dir, parameter_set)
    duration = 10.0 if quick else 40.0
    truth = {"L1": p.L1, "R1": p.R1, "Km": p.Km, "m1": p.m_total, "cv": p.c_v}
    cases = {"noise-free": (0.0, 0.0), "noisy": (10e-9, 0.1e-3)}
    rows, results = [], {}
    for case, (nx, ni) in cases.items():
        data = identification_data(p, cfg, duration=duration, noise_x=nx, noise_i=ni,
                                   rng=np.random.default_rng(0))
        reg = regressors(data, cfg.fs)
        est, hist = identify_vcm(reg["V"], reg["I"], reg["dI"], reg["v"], reg["a"], lam=1.0)
        ident = replace(p, L1=est.L1, R1=est.R1, Km=est.Km, Kv=est.Kv, m_total=est.m1, c_v=est.cv,
                        m_hammer=min(p.m_hammer, 0.5 * est.m1))
        X = simulate_vcm(ident, data["V"], cfg.fs)
        corr = {"velocity": pearson(reg["v"], X[:, 1]), "displacement": pearson(data["x_meas"], X[:, 0]),
                "current": pearson(data["I_meas"], X[:, 2])}
        rel = {k: abs(getattr(est, k) - v) / v for k, v in truth.items()}
        results[case] = (data, reg, est, hist, corr, rel)
        rows.append(_row("liu-fig11", "model", case=case, noise_x_m=nx, noise_i_A=ni,
                         duration_s=duration, **{f"est_{k}": getattr(est, k) for k in truth},
                         **{f"relerr_{k}": v for k, v in rel.items()},
                         max_relerr=max(rel.values()),
                         **{f"r_{k}": v for k, v in corr.items()},
                         **{f"paper_r_{k}": PAPER[f"r_{k}"] for k in corr}))
    wall = time.perf_counter() - t0
    for r in rows:
        r["wall_s"] = wall
    fig = _fig11(out_dir, results, truth, cfg.fs)
    md = ["### liu-fig11 -- RLS identification of the VCM (Eq. 8-12)", "",
          f"Chirp 0.05 V, 0.9-3.8 Hz, {duration:g} s at 1 kHz on the free VCM; derivatives from a "
          "20 Hz zero-phase low-pass applied alike to V, Iv and xi1; forgetting factor 1; Kv = Km.", "",
          "| case | L1 [mH] | R1 [ohm] | Km=Kv [V s/m] | m1 [g] | cv [N s/m] | max rel. err | r(v) | r(x) | r(I) |",
          "|---|---|---|---|---|---|---|---|---|---|",
          f"| Table 1 | {p.L1*1e3:.4g} | {p.R1:.4g} | {p.Km:.4g} | {p.m_total*1e3:.4g} | {p.c_v:.4g} | | "
          f"{PAPER['r_velocity']} | {PAPER['r_displacement']} | {PAPER['r_current']} (paper) |"]
    for case, (_, _, est, _, corr, rel) in results.items():
        md.append(f"| {case} | {est.L1*1e3:.4g} | {est.R1:.4g} | {est.Km:.4g} | {est.m1*1e3:.4g} | "
                  f"{est.cv:.4g} | {max(rel.values())*100:.2f} % | {corr['velocity']:.4f} | "
                  f"{corr['displacement']:.4f} | {corr['current']:.4f} |")
    md += ["", "Noise: position 10 nm RMS white + 10 nm quantization, current 0.1 mA RMS (seed 0). "
           f"Wall time {wall:.1f} s.", ""]
    return LiuOutcome("liu-fig11", rows, [fig], "\n".join(md))


def _fig11(out_dir, results, truth, fs):
    plt = _plt()
    fig, ax = plt.subplots(3, 2, figsize=(11, 9))
    names = ["L1", "R1", "Km", "m1", "cv"]
    units = {"L1": ("mH", 1e3), "R1": ("ohm", 1), "Km": ("V s/m", 1), "m1": ("g", 1e3), "cv": ("N s/m", 1)}
    for j, case in enumerate(results):
        data, reg, est, hist, corr, _ = results[case]
        t = data["t"]
        for i, (nm, col) in enumerate(zip(names, [0, 1, 2, 3, 4])):
            a = ax.flat[i]
            u, sc = units[nm]
            a.plot(t, hist[:, col] * sc, label=case)
            a.axhline(truth[nm] * sc, color="k", ls=":", lw=0.8)
            a.set_ylim(truth[nm] * sc * 0.5, truth[nm] * sc * 1.5)
            a.set_title(f"{nm} [{u}]  (Table 1 dotted)")
            a.set_xlabel("t [s]")
    a = ax.flat[5]
    data, reg, est, hist, corr, _ = results["noisy"]
    a.plot(data["t"], data["x_meas"] * 1e6, label="measured x (noisy)")
    a.set_title("chirp response, displacement [um]")
    a.set_xlabel("t [s]")
    for a in ax.flat[:5]:
        a.legend(fontsize=7)
    a.legend(fontsize=7)
    return _save(plt, fig, out_dir, "liu-fig11", "liu-fig11: RLS estimates of the VCM (cf. paper Fig. 11)")


# =========================================================================== Fig. 13 IVSC
def _ivsc_metrics(tr) -> dict:
    t, x = tr.t, tr.x
    hit = np.nonzero(x >= 440e-6)[0]
    t440 = float(t[hit[0]]) if len(hit) else None
    k2 = int(np.searchsorted(t, 2.0)) - 1
    m = (t >= 0.5) & (t < 2.0)
    dev = float(np.max(np.abs(x[m] - 450e-6))) if m.any() else None
    out = np.nonzero(np.abs(x[m] - 450e-6) > 10e-6)[0]
    t_rec = None
    if dev is not None and dev > 10e-6 and len(out) and out[-1] < m.sum() - 1:
        t_rec = float(t[m][out[-1] + 1])
    return {"t440_s": t440, "x_at_2s_m": float(x[k2]), "final_error_m": float(x[-1] - tr.r[-1]),
            "dev_after_disturbance_m": dev, "t_recover_s": t_rec,
            "u_peak_V": float(np.max(np.abs(tr.u)))}


def run_fig13(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> LiuOutcome:
    """IVSC on the design model: 450 um at 0, 200 um at 2 s, 10 N disturbance at 0.5 s (Fig. 13)."""
    t0 = time.perf_counter()
    s = get_set(parameter_set)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg = SampledConfig(sensor_window=(-np.inf, np.inf))
    t_end = 2.5 if quick else 4.0
    steps = [(0.0, 450e-6), (2.0, 200e-6)]
    rows, traces = [], {}
    for realization, ideal in (("model", True), ("dsp", False)):
        for dist in (0.0, DISTURBANCE_N):
            tr = run_ivsc_design_model(s.fig13, TABLE_PLANT, cfg, t_end, steps, [(0.5, dist)], ideal=ideal)
            mtr = _ivsc_metrics(tr)
            traces[(realization, dist)] = tr
            rows.append(_row("liu-fig13", realization, disturbance_N=dist, parameter_set=s.name,
                             reference_pp_m=450e-6, paper_t440_s=PAPER["t440_s"],
                             paper_t_recover_s=PAPER["t_recover_s"],
                             poles=[str(np.round(z, 3)) for z in s.fig13.poles()], **mtr))
    wall = time.perf_counter() - t0
    for r in rows:
        r["wall_s"] = wall
    fig = _fig13(out_dir, traces, s)
    md = ["### liu-fig13 -- IVSC on the VCM design model (Eq. 16-29)", "",
          f"Set `{s.name}`: {s.description}. Poles of Eq. 28: "
          + ", ".join(f"{z:.3g}" for z in s.fig13.poles()) + f"; c2 - a3 = {s.fig13.reaching_rate():.3g} 1/s.",
          "", "| realization | 10 N? | t(440 um) [s] | x(2 s) [um] | max dev after 0.5 s [um] | back within 10 um at [s] | peak |U| [V] |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['realization']} | {'yes' if r['disturbance_N'] else 'no'} | {_fmt(r['t440_s'])} | "
                  f"{r['x_at_2s_m']*1e6:.4g} | {_fmt(r['dev_after_disturbance_m'], '', 1e6)} | "
                  f"{_fmt(r['t_recover_s'])} | {r['u_peak_V']:.3g} |")
    md += ["", f"Paper: 440 um at 0.5 s, back at the target at {PAPER['t_recover_s']} s despite 10 N. "
           "`model` = exact states and ideal converters (the paper's simulation), `dsp` = 1 kHz, "
           f"10 nm sensor, 200 Hz derivative filter, 16-bit DAC. Wall time {wall:.1f} s.", ""]
    return LiuOutcome("liu-fig13", rows, [fig], "\n".join(md))


def _fig13(out_dir, traces, s):
    plt = _plt()
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for (real, dist), tr in traces.items():
        lab = f"{real}, {'10 N' if dist else 'no dist.'}"
        if dist == 0.0:
            ax[0, 0].plot(tr.t, tr.x * 1e6, label=lab)
            ax[1, 0].plot(tr.t, tr.u, label=lab + " U")
            ax[1, 0].plot(tr.t, tr.ueq, ls="--", label=lab + " Ueq")
        else:
            ax[0, 1].plot(tr.t, tr.x * 1e3, label=lab)
            ax[1, 1].plot(tr.t, tr.u, label=lab + " U")
            ax[1, 1].plot(tr.t, tr.du, ls=":", label=lab + " dU")
    tr = traces[("model", 0.0)]
    ax[0, 0].plot(tr.t, tr.r * 1e6, "k:", lw=0.8, label="r")
    ax[0, 0].set_ylabel("position x [µm]")
    ax[0, 1].set_ylabel("position x [mm] (10 N from 0.5 s)")    # the 10 N case runs away: mm
    ax[1, 0].set_ylabel("VCM voltage U, Ueq [V]")
    ax[1, 1].set_ylabel("VCM voltage U, switching part dU [V]")
    for a in ax.flat:
        a.set_xlabel("t [s]")
        a.legend(fontsize=7)
    return _save(plt, fig, out_dir, "liu-fig13", f"liu-fig13: IVSC, set '{s.name}' (cf. paper Fig. 13)")


# =========================================================================== Fig. 14 IFC staircase
def convergence_study(p: VCMPlantParams, volts=(0.52, 7.5), dts=(8e-7, 4e-7, 2e-7, 1e-7, 5e-8, 2.5e-8),
                      settle: float = 0.03) -> dict:
    """Single-pulse step [m] vs integrator step dt [s] (the integrator's convergence test)."""
    return {V: [single_pulse_step(p, V, settle=settle, dt=dt) for dt in dts] for V in volts} | {"dt": list(dts)}


def run_fig14(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> LiuOutcome:
    """PZT pulses of growing amplitude (0.13 V per 0.1 s period) under 2 V on the VCM (Fig. 14)."""
    t0, s, out_dir, p, cfg = _start(out_dir, parameter_set)
    k = np.arange(54, 62) if quick else np.arange(1, 93)
    amps = 0.13 * k
    st = run_staircase(p, amps, cfg, period=0.1, v_vcm=2.0)
    steps = st["x_after"] - st["x_before"]
    in78 = (amps >= 7.0) & (amps <= 8.0)
    small = amps <= 0.52
    Fv = p.Kv * 2.0 / p.R1
    pred = ifc_step(amps, ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv)
                    if p.static_friction() > Fv else np.nan, p.ks, p.xi_per_volt)
    conv = convergence_study(p, dts=(4e-7, 2e-7, 1e-7, 5e-8) if quick else
                             (8e-7, 4e-7, 2e-7, 1e-7, 5e-8, 2.5e-8))
    runaway = bool(np.any(steps > 50e-6))
    wall = time.perf_counter() - t0
    ref = {V: vals[-1] for V, vals in conv.items() if V != "dt"}
    conv_err_1e7 = max(abs(vals[conv["dt"].index(1e-7)] - ref[V]) for V, vals in conv.items() if V != "dt")
    rows = [_row("liu-fig14", "dsp", parameter_set=s.name, Fn_N=p.Fn, v_vcm_V=2.0,
                 n_pulses=int(len(amps)), total_displacement_m=float(st["x"][-1] - st["x"][0]),
                 paper_total_displacement_m=None if quick else PAPER["staircase_total_m"],
                 mean_step_7_8V_m=float(np.mean(steps[in78])) if in78.any() else None,
                 eq33_step_7_8V_m=float(np.mean(pred[in78])) if in78.any() else None,
                 paper_step_7_8V_m=PAPER["step_7_8V_m"],
                 max_step_small_m=float(np.max(steps[small])) if small.any() else None,
                 runaway=runaway, conv_error_dt1e7_m=float(conv_err_1e7), wall_s=wall)]
    fig = _fig14(out_dir, st, amps, steps, pred, conv, s)
    r = rows[0]
    md = ["### liu-fig14 -- IFC staircase (Eq. 33-36)", "",
          f"Set `{s.name}` (Fn = {p.Fn:.4g} N). {len(amps)} one-sample (1 ms) pulses, 0.13 V apart, "
          "every 0.1 s, VCM held at 2 V (2.204 N).", "",
          "| quantity | paper | Eq. 33 | simulation |", "|---|---|---|---|",
          f"| mean step at 7-8 V [um] | 1.84 | {_fmt(r['eq33_step_7_8V_m'], '', 1e6)} | {_fmt(r['mean_step_7_8V_m'], '', 1e6)} |",
          f"| total travel [um] | {'200' if not quick else 'n/a (quick)'} | "
          f"{np.nansum(pred)*1e6:.4g} | {r['total_displacement_m']*1e6:.4g} |",
          f"| largest step at <= 0.52 V [nm] | ~10 | | {_fmt(r['max_step_small_m'], '', 1e9)} |",
          "", f"Integrator: single-pulse step at dt = 1e-7 s differs from dt = {conv['dt'][-1]:g} s by "
          f"{conv_err_1e7*1e9:.3g} nm. Runaway (a step > 50 um): {runaway}. Wall time {wall:.1f} s.", ""]
    return LiuOutcome("liu-fig14", rows, [fig], "\n".join(md))


def _fig14(out_dir, st, amps, steps, pred, conv, s):
    plt = _plt()
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(st["t"], st["x"] * 1e6)
    a2 = ax[0, 0].twinx()
    a2.plot(st["t"], st["V_pzt"], "r", lw=0.5)
    a2.set_ylabel("V_pzt [V]", color="r")
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("x [um]")
    ax[0, 1].plot(amps, steps * 1e6, "o-", ms=3, label="simulated step")
    ax[0, 1].plot(amps, pred * 1e6, "--", label="Eq. 33, c f(V)")
    ax[0, 1].axhline(1.84, color="k", ls=":", lw=0.8, label="paper 1.84 um (7-8 V)")
    ax[0, 1].set_xlabel("pulse amplitude [V]")
    ax[0, 1].set_ylabel("step [um]")
    ax[0, 1].legend(fontsize=7)
    m = amps <= 1.0
    if m.any():
        ax[1, 0].plot(amps[m], steps[m] * 1e9, "o-")
        ax[1, 0].set_xlabel("pulse amplitude [V]")
        ax[1, 0].set_ylabel("step [nm]")
    else:
        ax[1, 0].text(0.1, 0.5, "quick variant: no pulses below 1 V", transform=ax[1, 0].transAxes)
    dts = np.array(conv["dt"])
    for V, vals in conv.items():
        if V == "dt":
            continue
        vals = np.array(vals)
        ax[1, 1].loglog(dts[:-1], np.abs(vals[:-1] - vals[-1]) * 1e9 + 1e-6, "o-", label=f"{V} V pulse")
    ax[1, 1].set_xlabel("integrator step dt [s]")
    ax[1, 1].set_ylabel(f"|step(dt) - step({dts[-1]:g})| [nm]")
    ax[1, 1].legend(fontsize=7)
    ax[1, 1].set_title("integrator convergence")
    return _save(plt, fig, out_dir, "liu-fig14", f"liu-fig14: PZT impact staircase, set '{s.name}' (cf. paper Fig. 14)")


# =========================================================================== Fig. 15 dual controller
def run_fig15(out_dir: Path, parameter_set: str = PAPER_SETS[0], quick: bool = False) -> LiuOutcome:
    """Dual switching controller: IVSC rough stage, switch at 10 um, IFC to +-10 nm (Fig. 15)."""
    t0 = time.perf_counter()
    s = get_set(parameter_set)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg = SampledConfig(dt_plant=2e-7)
    steps = [(0.0, 450e-6), (2.0, 200e-6)]
    t_end = 2.0 if quick else 5.0
    tr = run_dual(s.plant, s.fig15, s.ifc, cfg, steps if not quick else steps[:1], t_end, s.dual)
    wall = time.perf_counter() - t0
    rows = []
    paper = {0: (PAPER["t_contact_s"], PAPER["t_rough_s"], PAPER["t_fine_s"], PAPER["t_total_s"])}
    for j, ev in enumerate(tr.extra["events"]):
        t_s = ev["t_start"]
        seg = (tr.t >= t_s) & (tr.t < (steps[j + 1][0] if j + 1 < len(steps) and not quick else np.inf))
        final_err = float(tr.y[seg][-1] - ev["reference"])
        true_err = float(tr.x[seg][-1] - ev["reference"])
        rel = lambda v: None if v is None else v - t_s
        pc = paper.get(j, (None,) * 4)
        rows.append(_row("liu-fig15", "dsp", parameter_set=s.name, direction="forward" if j == 0 else "backward",
                         reference_m=ev["reference"], reference_pp_m=abs(ev["reference"] - (0.0 if j == 0 else 450e-6)),
                         final_error_m=final_err, true_final_error_m=true_err,
                         within_10nm=bool(abs(final_err) <= 10e-9),
                         t_contact_s=rel(ev["t_contact"]), t_rough_s=rel(ev["t_fine"]),
                         t_total_s=rel(ev["t_done"]),
                         t_fine_s=None if ev["t_done"] is None or ev["t_fine"] is None else ev["t_done"] - ev["t_fine"],
                         paper_t_contact_s=pc[0], paper_t_rough_s=pc[1], paper_t_fine_s=pc[2],
                         paper_t_total_s=pc[3], handovers=int(ev.get("handovers", 0)),
                         n_pulses=int(np.count_nonzero(tr.extra["V_pzt"][seg])), max_overshoot_m=float(np.max((1 if j == 0 else -1) * (tr.x[seg] - ev["reference"]))),
                         wall_s=wall))
    fig = _fig15(out_dir, tr, s)
    md = ["### liu-fig15 -- dual switching controller (IVSC + IFC)", "",
          f"Set `{s.name}`; rough IVSC designed on the loaded plant (shaft + hammer + table, kinetic "
          "friction as feed-forward in Ueq, phi4 from Eq. 24 for static minus kinetic friction), switch "
          "at 10 um; fine stage: VCM at 0 V until the table rests, hold thrust ramped in over 50 ms, "
          "IFC pulses every 0.1 s once the table is at rest (step law of Eq. 34 with a breakaway "
          "threshold, re-learned after each pulse), target +-10 nm. Opposite-actuator correction "
          f"of an overshoot: {'on' if s.dual.correct_overshoot else 'off'}.", "",
          "| move | contact [s] | rough (to 10 um) [s] | fine [s] | total [s] | pulses | handovers | "
          "final error, measured (true) [nm] | within 10 nm (measured) |",
          "|---|---|---|---|---|---|---|---|---|",
          f"| paper, forward | {PAPER['t_contact_s']} | {PAPER['t_rough_s']} | {PAPER['t_fine_s']} | "
          f"{PAPER['t_total_s']} | | | +-10 | yes |"]
    for r in rows:
        md.append(f"| {r['direction']} to {r['reference_m']*1e6:.0f} um | {_fmt(r['t_contact_s'])} | "
                  f"{_fmt(r['t_rough_s'])} | {_fmt(r['t_fine_s'])} | {_fmt(r['t_total_s'])} | "
                  f"{r['n_pulses']} | {r['handovers']} | {r['final_error_m']*1e9:.4g} ({r['true_final_error_m']*1e9:.4g}) | "
                  f"{'yes' if r['within_10nm'] else 'no'} |")
    md += ["", f"Wall time {wall:.1f} s.", ""]
    return LiuOutcome("liu-fig15", rows, [fig], "\n".join(md))


def _fig15(out_dir, tr, s):
    plt = _plt()
    fig, ax = plt.subplots(3, 1, figsize=(10, 9))
    ax[0].plot(tr.t, tr.x * 1e6, label="x")
    ax[0].plot(tr.t, tr.r * 1e6, "k:", lw=0.8, label="r")
    ax[0].set_ylabel("x [um]")
    ax[0].legend(fontsize=7)
    ax[1].plot(tr.t, tr.extra["V_vcm_f"], label="VCM forward [V]")
    ax[1].plot(tr.t, tr.extra["V_vcm_b"], label="VCM backward [V]")
    ax[1].plot(tr.t, tr.extra["V_pzt"], label="PZT pulse [V]")
    ax[1].plot(tr.t, tr.ueq, "--", lw=0.8, label="Ueq [V]")
    ax[1].legend(fontsize=7)
    err = (tr.y - tr.r) * 1e9
    ax[2].plot(tr.t, np.clip(err, -2000, 2000))
    ax[2].axhline(10, color="k", ls=":", lw=0.8)
    ax[2].axhline(-10, color="k", ls=":", lw=0.8)
    ax[2].set_ylabel("measured error [nm] (clipped +-2 um)")
    for a in ax:
        a.set_xlabel("t [s]")
    return _save(plt, fig, out_dir, "liu-fig15", f"liu-fig15: dual switching controller, set '{s.name}' (cf. paper Fig. 15)")


EXPERIMENTS: dict[str, Callable[..., LiuOutcome]] = {
    "liu-fig11": run_fig11, "liu-fig13": run_fig13, "liu-fig14": run_fig14, "liu-fig15": run_fig15}


# =========================================================================== audit
def min_deviation_10N(p: VCMPlantParams = TABLE_PLANT, u_max: float = 10.0, F: float = DISTURBANCE_N) -> float:
    """Smallest possible displacement [m] of the rigid VCM after a 10 N load step when the full
    +u_max is applied at the same instant (the coil's L1/R1 lag bounds any controller)."""
    from plants.vcm import zoh_discretize

    A, B, _ = vcm_rigid_matrices(p)
    Ad, Bd = zoh_discretize(A, B, 1e-5)
    s = np.zeros(3)
    xmin = 0.0
    for _ in range(200000):
        s = Ad @ s + Bd @ np.array([u_max, F])
        xmin = min(xmin, s[0])
        if s[1] > 0:
            break
    return -xmin


def audit_rows(parameter_set: str = PAPER_SETS[0]) -> list[dict]:
    """Each checkable printed number: (quantity, printed, suite, agrees, note)."""
    s = get_set(parameter_set)
    p = TABLE_PLANT
    a2, a3, b = plant_model_coefficients(p)
    c1s, c2s, KIs = gains_from_poles(STATED_POLES)
    c1p, c2p, KIp = gains_from_poles((-20, -60 + 15j, -60 - 15j))
    pol_printed = poles_from_gains(*PRINTED_GAINS)
    from scipy import signal

    def t440(c1, c2, KI):
        t = np.linspace(0, 2, 40001)
        _, y = signal.step(signal.lti([c1 * KI], [1, c2, c1, c1 * KI]), T=t)
        return float(t[np.argmax(y >= 440 / 450)])

    d10 = p.R1 / (p.m_total * p.L1) * DISTURBANCE_N
    phi4_need = d10 / b
    Fv2 = p.Kv * 2.0 / p.R1
    eq33 = {}
    for name, pl, fr in (("weight", TABLE_PLANT, "s"), ("preload", PRELOAD_PLANT, "s")):
        c = ifc_c(pl.m_shaft, pl.m_hammer + pl.M, pl.static_friction(), Fv2)
        eq33[name] = [float(ifc_step(V, c, pl.ks, pl.xi_per_volt)) for V in (7.0, 8.0)]
    c63 = ifc_c(p.m_total, p.M, p.static_friction(), Fv2)
    eq33_63 = [float(ifc_step(V, c63, p.ks, p.xi_per_volt)) for V in (7.0, 8.0)]
    amps = 0.13 * np.arange(1, 93)
    total_w = float(np.sum(ifc_step(amps, ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv2),
                                    p.ks, p.xi_per_volt)))
    sim_step = single_pulse_step(s.plant, 7.5, settle=0.05)
    sim_step_damped = single_pulse_step(DAMPED_PLANT, 7.5, settle=0.05)
    zeta_s = p.cs / (2 * np.sqrt(p.ks * p.m_shaft * p.m_hammer / p.m_total))
    zeta_c = p.cc / (2 * np.sqrt(p.kc * p.m_hammer))
    rows = [
        ("a2 [1/s^2] (after Eq. 29)", "1.1006e4", f"{a2:.4g} (Table 1 in Eq. 16)", False,
         "printed value does not follow from Table 1"),
        ("a3 [1/s]", "2875", f"{a3:.4g}", False, "R1/L1 + cv/m1 = 38.9 + 28.2"),
        ("b [m/(s^3 V)]", "8.3185e5", f"{b:.4g}", False, "Kv/(m1 L1)"),
        ("c1 from poles -10, -14+-j12", "6225", f"{c1s:.4g}", False,
         f"poles -20, -60+-j15 give {c1p:.5g}"),
        ("c2", "140", f"{c2s:.4g}", False, f"poles -20, -60+-j15 give {c2p:.4g}"),
        ("KI", "12.29", f"{KIs:.4g}", False, f"poles -20, -60+-j15 give {KIp:.4g}; printed gains' poles: "
         + ", ".join(f"{z:.3g}" for z in pol_printed)),
        ("t(440 um), H(s) of Eq. 27 [s]", "0.5", f"{t440(c1s, c2s, KIs):.3f} (stated poles); "
         f"{t440(*PRINTED_GAINS):.3f} (printed gains)", True, "stated poles match the printed time"),
        ("phi4 vs Eq. 24 for 10 N [V]", "-1e-6", f"|phi4| >= {phi4_need:.3g}", False,
         f"d = R1 F/(m1 L1) = {d10:.4g} m/s^3; 7 orders of magnitude too small; with delta0 = 500 "
         "m/s^2 the delivered dU is smaller still"),
        ("10 N rejected, recovery at 1.47 s", "yes", f"min. possible excursion {min_deviation_10N()*1e3:.3g} mm",
         False, "even full +10 V at the disturbance instant lets the 63 g VCM move this far (L1/R1 = "
         f"{p.L1/p.R1*1e3:.3g} ms); 10 N needs {p.R1*10/p.Kv:.3g} V of the 10 V"),
        ("Fn [N] (Table 2)", "8.634", f"{p.M*9.8:.4g} = M g", True, "Table 2's Fn is the weight only, no preload"),
        ("VCM thrust at 2 V [N]", "2.2", f"{Fv2:.4g}", True, "Kv V/R1"),
        ("Eq. 30 Ft >= Fv with 2.2 N", "holds", f"mu_k Fn = {p.mu_k*p.Fn:.4g} N (weight) / "
         f"{PRELOAD_PLANT.mu_k*PRELOAD_PLANT.Fn:.4g} N (12 N preload)", False,
         "violated while sliding fast with Table 2's Fn: mu(v) Fn < 2.2 N above v = 1.5 mm/s, so the "
         "hold must only be applied once the table is slow or at rest (fine-stage entry brakes at 0 V)"),
        ("step at 7-8 V [um], Eq. 33", "1.84", f"{eq33['weight'][0]*1e6:.3g}-{eq33['weight'][1]*1e6:.3g} (Fn weight); "
         f"{eq33['preload'][0]*1e6:.3g}-{eq33['preload'][1]*1e6:.3g} (12 N preload)", True,
         f"matches only with Fn = weight (m1 = shaft 53 g; with m1 = 63 g: {eq33_63[0]*1e6:.3g}-{eq33_63[1]*1e6:.3g})"),
        ("step at 7.5 V [um], three-body simulation", "1.84", f"{sim_step*1e6:.3g} (set '{s.name}'); "
         f"{sim_step_damped*1e6:.3g} (cs, cc as damping ratios)",
         abs(sim_step - 1.84e-6) < 0.5e-6, "Table 2 damping: the PZT/contact modes ring and re-strike the "
         "table; as damping ratios the impact loses energy that Eq. 32 keeps"),
        ("cs, cc [N s/m] as damping ratios", "0.550, 0.280", f"zeta_s = {zeta_s:.2g}, zeta_c = {zeta_c:.2g}",
         False, "Q ~ 1000 for a PZT stack and a steel contact is implausible (stack Q ~ 10-100, "
         "restitution 0.5-0.9); set 'damping-ratio' reads them as ratios"),
        ("staircase total [um], Eq. 33 summed", "~200", f"{total_w*1e6:.4g} (Fn weight)", abs(total_w - 200e-6) < 60e-6,
         "92 pulses 0.13..11.96 V"),
        ("chirp rate [Hz/s]", "0.0725", f"{2.9/40:.4g}", True, "(3.8 - 0.9)/40"),
        ("Fig. 13 reaching rate c2 - a3 [1/s]", "n/a", f"{c2s - a3:.3g} stated / {PRINTED_GAINS[1] - a3:.3g} printed gains",
         None, "positive: Eq. 20 makes sigma unstable without dU (printed gains on Table 1 plant)"),
    ]
    return [{"quantity": q, "printed": pr, "suite": su, "agrees": ag, "note": no} for q, pr, su, ag, no in rows]


def audit_markdown(parameter_set: str = PAPER_SETS[0]) -> str:
    """The audit section: markdown table quantity | printed | suite | agrees? | note."""
    rows = audit_rows(parameter_set)
    lines = [f"### Liu et al. (2005) audit (set `{parameter_set}`)", "",
             "| quantity | printed | suite | agrees? | note |", "|---|---|---|---|---|"]
    for r in rows:
        ag = {True: "yes", False: "no", None: "-"}[r["agrees"]]
        lines.append(f"| {r['quantity']} | {r['printed']} | {r['suite']} | {ag} | {r['note']} |")
    lines += ["", "Parameter sets: " + "; ".join(f"`{n}`: {get_set(n).description}" for n in PAPER_SETS), ""]
    return "\n".join(lines)
