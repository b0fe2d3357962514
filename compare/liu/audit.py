"""The audit of Liu et al. (2005): each checkable printed number against the suite's value.

Every verdict is computed from the two numbers and the stated tolerance of its row; where a sentence
admits two readings both are rows, and a verdict within its own uncertainty of the tolerance's edge is
labelled fragile (docs/liu.md, "Verdicts: two readings and fragile").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from piezo_smc.compare.liu.common import FRAGILE_FRACTION, fragile_exact, verdict, verdict_text
from piezo_smc.compare.liu.fig13 import RECOVER_BAND_M, metrics, min_excursion, um_state_reading
from piezo_smc.compare.liu.fig15 import design_text
from piezo_smc.compare.liu.sets import PAPER_SETS, get_set
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model
from piezo_smc.laws.vcm_ifc import ifc_c, ifc_step
from piezo_smc.laws.vcm_ivsc import (closed_loop_step, gains_from_poles, plant_model_coefficients, poles_from_gains,
                                     switching_gain_bounds)
from piezo_smc.plants.liu_paper import (ADJUSTED_SENTENCE, CHIRP_DURATION_S, CHIRP_F0_HZ, CHIRP_F1_HZ, CHIRP_RATE_HZ_PER_S,
                                        DISTURBANCE_N, DISTURBANCE_T_S, FINAL_TOL_M, FIG13_LEVEL_M, FIG13_T_LEVEL_S, FIG13_T_RECOVER_S, G_PAPER,
                                        IFC_HOLD_THRUST_N, IFC_HOLD_V, PRELOAD_N, PRINTED_COEFFS, PRINTED_GAINS,
                                        PRINTED_GAINS_POLES, PRINTED_PHI, REFERENCE_STEPS, SENSOR_SPAN_M,
                                        STAIRCASE_INCREMENT_V, STAIRCASE_PULSES, STAIRCASE_TOTAL_M, STATED_POLES,
                                        STEP_7_8V_M, STEP_BAND_V)
from piezo_smc.plants.vcm import DAMPED_PLANT, PRELOAD_PLANT, TABLE_PLANT
from piezo_smc.plants.vcm_threebody import single_pulse_step

#: Relative tolerance for a printed coefficient or gain (printed with 3-5 digits) [-].
REL_PRINTED = 0.01
#: Relative tolerance for a number read from a figure [-].
REL_FIGURE = 0.2
#: Tolerance of a time read from a figure [s].
T_FIGURE = 0.05
#: Smallest plausible damping ratio of a multilayer PZT stack (Q <= 100) [-].
ZETA_PLAUSIBLE = 0.005
#: "440 um at 0.5 s" read as the position at 0.5 s: half a unit of the printed "440" [m].
X_LEVEL_TOL_M = 5e-6


def t_level(c1: float, c2: float, KI: float) -> float:
    """Time [s] at which H(s) of Eq. 27 first reaches 440/450 of a step (reading "first crossing")."""
    t, y = closed_loop_step(c1, c2, KI)
    return float(t[np.argmax(y >= FIG13_LEVEL_M / REFERENCE_STEPS[0][1])])


def x_at_level_time(c1: float, c2: float, KI: float) -> float:
    """Position [m] of H(s) at 0.5 s after the 450 um step (reading "position at 0.5 s")."""
    t, y = closed_loop_step(c1, c2, KI)
    return float(np.interp(FIG13_T_LEVEL_S, t, y) * REFERENCE_STEPS[0][1])


def a2_over_b(a2: float, b: float) -> float:
    """``a2/b = (Kv Km + R1 cv)/Kv = Km + R1 cv/Kv`` [V s/m] (Eq. 16): m1 and L1 cancel."""
    return a2 / b


def _rel(value: float, printed: float, rel: float) -> bool:
    return abs(value - printed) <= rel * abs(printed)


def audit_rows(parameter_set: str = PAPER_SETS[0], fig15: list[dict] | None = None) -> list[dict]:
    """Each checkable printed number: quantity, printed, suite, tolerance, agrees, fragile, verdict, note.

    ``fig15``: this run's summary rows (liu-fig15's give the two readings of Fig. 15's final position)."""
    s = get_set(parameter_set)
    p = TABLE_PLANT
    a2, a3, b = plant_model_coefficients(p)
    gs, gp = gains_from_poles(STATED_POLES), gains_from_poles(PRINTED_GAINS_POLES)
    d10 = p.R1 / (p.m_total * p.L1) * DISTURBANCE_N
    phi4_need = d10 / b
    Fv = p.Kv * IFC_HOLD_V / p.R1
    band = np.array(STEP_BAND_V)
    c_w = ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv)
    eq33 = ifc_step(band, c_w, p.ks, p.xi_per_volt)
    eq33_pre = ifc_step(band, ifc_c(p.m_shaft, p.m_hammer + p.M, PRELOAD_PLANT.static_friction(), Fv), p.ks, p.xi_per_volt)
    total12 = p.mu_s * PRELOAD_N
    eq33_12 = ifc_step(band, ifc_c(p.m_shaft, p.m_hammer + p.M, total12, Fv), p.ks, p.xi_per_volt)
    amps = STAIRCASE_INCREMENT_V * np.arange(1, STAIRCASE_PULSES + 1)
    total_w = float(np.sum(ifc_step(amps, c_w, p.ks, p.xi_per_volt)))
    sim_step = single_pulse_step(s.plant, float(band.mean()), settle=0.05)
    sim_damped = single_pulse_step(DAMPED_PLANT, float(band.mean()), settle=0.05)
    zeta_s = p.cs / (2 * np.sqrt(p.ks * p.m_shaft * p.m_hammer / p.m_total))
    zeta_c = p.cc / (2 * np.sqrt(p.kc * p.m_hammer))
    exc = min_excursion()
    cfg = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
    runs = {}
    pg = get_set("printed-gains").fig13
    for name, design, F in (("saturated", s.fig13, DISTURBANCE_N),
                            ("unsaturated", replace(s.fig13, u_max=np.inf), DISTURBANCE_N),
                            ("um", um_state_reading(pg), 0.0), ("pg-x3", replace(pg, ueq_form="measured-x3"), 0.0),
                            ("x3", replace(s.fig13, ueq_form="measured-x3"), DISTURBANCE_N)):
        tr = run_ivsc_design_model(design, p, cfg, REFERENCE_STEPS[1][0], list(REFERENCE_STEPS[:1]),
                                   [(DISTURBANCE_T_S, F)], ideal=True)
        runs[name] = metrics(tr) | {"finite": bool(np.all(np.abs(tr.position) < 1.0)),
                                    "x_max_m": float(np.max(np.abs(tr.position)))}
    bounds = switching_gain_bounds(s.fig13, a2, a3, b)
    rate = (CHIRP_F1_HZ - CHIRP_F0_HZ) / CHIRP_DURATION_S
    f = lambda v, n=4: f"{v:.{n}g}"      # noqa: E731
    rel_txt, fig_txt = f"+-{REL_PRINTED:.0%}", f"+-{REL_FIGURE:.0%}"
    rows = [
        ("a2 [1/s^2] (after Eq. 29)", f(PRINTED_COEFFS[0]), f"{f(a2)} (Table 1 in Eq. 16)", rel_txt,
         _rel(a2, PRINTED_COEFFS[0], REL_PRINTED), "printed value does not follow from Table 1"),
        ("a3 [1/s]", f(PRINTED_COEFFS[1]), f(a3), rel_txt, _rel(a3, PRINTED_COEFFS[1], REL_PRINTED),
         f"R1/L1 + cv/m1 = {p.R1/p.L1:.3g} + {p.c_v/p.m_total:.3g}"),
        ("b [m/(s^3 V)]", f(PRINTED_COEFFS[2]), f(b), rel_txt, _rel(b, PRINTED_COEFFS[2], REL_PRINTED), "Kv/(m1 L1)"),
        *[(f"{n} from poles -10, -14+-j12", f(pv), f(sv), rel_txt, _rel(sv, pv, REL_PRINTED),
           f"poles -20, -60+-j15 give {f(qv, 5)}") for n, pv, sv, qv in zip(("c1", "c2", "KI"), PRINTED_GAINS, gs, gp)],
        ("poles of the printed gains", "-10, -14+-j12", ", ".join(f"{z:.3g}" for z in poles_from_gains(*PRINTED_GAINS)),
         rel_txt, np.allclose(np.sort_complex(poles_from_gains(*PRINTED_GAINS)), np.sort_complex(STATED_POLES),
                              rtol=REL_PRINTED), "the printed gains place -20, -60+-j15"),
        *[(f"440 um at 0.5 s, first crossing: t(440 um) of H(s), {name} [s]", f"{FIG13_T_LEVEL_S}",
           f"{t_level(*g):.4f}", f"+-{T_FIGURE} s", abs(t_level(*g) - FIG13_T_LEVEL_S) <= T_FIGURE,
           fragile_exact(t_level(*g), FIG13_T_LEVEL_S, T_FIGURE), "Eq. 27, exact")
          for name, g in (("stated poles", gs), ("printed gains", PRINTED_GAINS))],
        *[(f"440 um at 0.5 s, position at 0.5 s: x(0.5 s) of H(s), {name} [um]", f"{FIG13_LEVEL_M*1e6:g}",
           f"{x_at_level_time(*g)*1e6:.4g}", f"+-{X_LEVEL_TOL_M*1e6:g} um",
           abs(x_at_level_time(*g) - FIG13_LEVEL_M) <= X_LEVEL_TOL_M,
           fragile_exact(x_at_level_time(*g), FIG13_LEVEL_M, X_LEVEL_TOL_M), "Eq. 27, exact")
          for name, g in (("stated poles", gs), ("printed gains", PRINTED_GAINS))],
        ("printed gains on Table 1, Eq. 20 as printed: sigma stable", "yes", f"c2 - a3 = {pg.reaching_rate():.3g} 1/s",
         "c2 - a3 < 0", pg.reaching_rate() < 0, None,
         "Eq. 20 eliminates X3 with sigma = 0, so sigma_dot = (c2 - a3) sigma off the surface: the reason the "
         "printed gains are rejected (set `printed-gains`)"),
        ("printed gains on Table 1, sigma_dot = 0 with the measured X3 (Eq. 19): settles at 450 um by 2 s", "yes",
         f"x(2 s) = {runs['pg-x3']['x_at_2s_m']*1e6:.4g} um, t(440 um) = {fmt_t(runs['pg-x3']['t440_s'])} s",
         f"+-{RECOVER_BAND_M*1e6:g} um", abs(runs["pg-x3"]["x_at_2s_m"] - REFERENCE_STEPS[0][1]) <= RECOVER_BAND_M,
         None, "no disturbance; stable in this form"),
        ("stated poles, sigma_dot = 0 with the measured X3: recovers from 10 N", "yes",
         "never" if runs["x3"]["t_recover_s"] is None else f"{runs['x3']['t_recover_s']:.3g} s",
         f"back within {RECOVER_BAND_M*1e6:g} um", runs["x3"]["t_recover_s"] is not None, None,
         f"x(2 s) = {runs['x3']['x_at_2s_m']*1e3:.4g} mm: without Eq. 20's (c2 - a3) sigma term only the tiny "
         "printed phi act on the disturbance"),
        ("a2/b of the printed coefficients = Km + R1 cv/Kv [V s/m]", f"{a2_over_b(PRINTED_COEFFS[0], PRINTED_COEFFS[2]):.4g}",
         f"{a2_over_b(a2, b):.4g} (Table 1)", rel_txt, _rel(a2_over_b(a2, b), a2_over_b(PRINTED_COEFFS[0], PRINTED_COEFFS[2]),
                                                             REL_PRINTED), None,
         f"m1, L1 cancel: any parameters behind the printed triple have Km <= {a2_over_b(PRINTED_COEFFS[0], PRINTED_COEFFS[2]):.3g}, "
         f"{p.Km / a2_over_b(PRINTED_COEFFS[0], PRINTED_COEFFS[2]):.0f}x below Table 1's {p.Km:g}; {ADJUSTED_SENTENCE}"),
        ("printed gains, phi/delta read for states in um: bounded", "yes",
         f"max |x| = {runs['um']['x_max_m']*1e6:.4g} um", "|x| < 1 m", runs["um"]["finite"],
         "phi1..3 in V/um and delta0 in um/s^2 make dU dominate"),
        ("printed gains, states in um: settles at 450 um by 2 s", "yes",
         f"x(2 s) = {runs['um']['x_at_2s_m']*1e6:.4g} um", f"+-{RECOVER_BAND_M*1e6:g} um",
         abs(runs["um"]["x_at_2s_m"] - REFERENCE_STEPS[0][1]) <= RECOVER_BAND_M,
         "1 kHz sampling: dU chatters against the 10 V limit"),
        *[(f"|phi{i + 1}| vs Eq. {22 if i < 2 else 23} [SI]", f"{abs(PRINTED_PHI[i]):g}", f">= {bd:.3g}",
           "|printed| >= bound", abs(PRINTED_PHI[i]) >= bd, "stated poles, exact model coefficients")
          for i, bd in enumerate(bounds)],
        ("|phi4| vs Eq. 24 for 10 N [V]", f"{abs(PRINTED_PHI[3]):g}", f">= {phi4_need:.3g}", "|printed| >= bound",
         abs(PRINTED_PHI[3]) >= phi4_need, f"d = R1 F/(m1 L1) = {d10:.4g} m/s^3"),
        ("excursion after 10 N [mm]", "small (table at the target in Fig. 13)", f">= {exc*1e3:.3g} with +10 V at once",
         f"<= {SENSOR_SPAN_M/2*1e6:g} um", exc <= SENSOR_SPAN_M / 2,
         f"the coil's L1/R1 = {p.L1/p.R1*1e3:.3g} ms lag; any controller limited to 10 V"),
        ("recovery from 10 N, 10 V limit [s]", f"{FIG13_T_RECOVER_S}",
         "never" if runs["saturated"]["t_recover_s"] is None else f"{runs['saturated']['t_recover_s']:.3g}",
         f"+-{T_FIGURE} s", runs["saturated"]["t_recover_s"] is not None and
         abs(runs["saturated"]["t_recover_s"] - FIG13_T_RECOVER_S) <= T_FIGURE, "suite's limit, no anti-windup"),
        ("recovery from 10 N, unsaturated [s]", f"{FIG13_T_RECOVER_S}",
         ("never" if runs["unsaturated"]["t_recover_s"] is None else f"{runs['unsaturated']['t_recover_s']:.3g}")
         + f" (peak {runs['unsaturated']['u_peak_V']:.3g} V)", f"+-{T_FIGURE} s",
         runs["unsaturated"]["t_recover_s"] is not None and
         abs(runs["unsaturated"]["t_recover_s"] - FIG13_T_RECOVER_S) <= T_FIGURE,
         f"back within {RECOVER_BAND_M*1e6:g} um; needs more than the 10 V"),
        ("Fn [N] (Table 2)", f(p.Fn), f"{f(p.M * G_PAPER)} = M g", "+-1 mN", abs(p.Fn - p.M * G_PAPER) <= 1e-3,
         "Table 2's Fn is the weight only, no preload"),
        (f"VCM thrust at {IFC_HOLD_V:g} V [N]", f"{IFC_HOLD_THRUST_N}", f(Fv), "+-0.05 N", abs(Fv - IFC_HOLD_THRUST_N) <= 0.05,
         "Kv V/R1"),
        (f"Eq. 30 Ft >= Fv with {IFC_HOLD_THRUST_N} N", "holds", f"mu_k Fn = {f(p.mu_k * p.Fn)} N", "mu_k Fn >= Fv",
         p.mu_k * p.Fn >= Fv, "violated while sliding fast (mu(v) Fn falls towards mu_k Fn above v_s)"),
        ("step at 7-8 V, Eq. 33, Fn = weight [um]", f"{STEP_7_8V_M*1e6:g}", f"{eq33[0]*1e6:.3g}-{eq33[1]*1e6:.3g}",
         "printed inside the 7-8 V range", bool(eq33[0] <= STEP_7_8V_M <= eq33[1]), "m1 = shaft 53 g, m2' = hammer + table"),
        ("step at 7-8 V, Eq. 33, Fn = weight + 12 N [um]", f"{STEP_7_8V_M*1e6:g}",
         f"{eq33_pre[0]*1e6:.3g}-{eq33_pre[1]*1e6:.3g}", "printed inside", bool(eq33_pre[0] <= STEP_7_8V_M <= eq33_pre[1]),
         "the Fig. 14 text's preload added to the weight"),
        ("step at 7-8 V, Eq. 33, Fn = 12 N total [um]", f"{STEP_7_8V_M*1e6:g}",
         f"{eq33_12[0]*1e6:.3g}-{eq33_12[1]*1e6:.3g}", "printed inside", bool(eq33_12[0] <= STEP_7_8V_M <= eq33_12[1]),
         f"'a preload Fn = 12 N' read as the whole normal force (mu_s Fn = {total12:.3g} N)"),
        ("step at 7.5 V, three-body simulation [um]", f"{STEP_7_8V_M*1e6:g}",
         f"{sim_step*1e6:.3g} (set '{s.name}'); {sim_damped*1e6:.3g} (cs, cc as damping ratios)", fig_txt,
         _rel(sim_step, STEP_7_8V_M, REL_FIGURE), "Table 2 damping: the modes ring and re-strike the table"),
        ("cs, cc as N s/m: damping ratios", f"{TABLE_PLANT.cs:.3f}, {TABLE_PLANT.cc:.3f}", f"zeta_s = {zeta_s:.2g}, zeta_c = {zeta_c:.2g}",
         f"zeta >= {ZETA_PLAUSIBLE}", min(zeta_s, zeta_c) >= ZETA_PLAUSIBLE, "set 'damping-ratio' reads them as ratios"),
        ("staircase total, Eq. 33 summed [um]", f"~{STAIRCASE_TOTAL_M*1e6:g}", f"{total_w*1e6:.4g} (Fn weight)", fig_txt,
         _rel(total_w, STAIRCASE_TOTAL_M, REL_FIGURE), f"{STAIRCASE_PULSES} pulses {amps[0]:.2f}..{amps[-1]:.2f} V"),
        ("chirp rate [Hz/s]", f"{CHIRP_RATE_HZ_PER_S}", f"{rate:.4g}", "+-1e-4", abs(rate - CHIRP_RATE_HZ_PER_S) <= 1e-4,
         f"({CHIRP_F1_HZ} - {CHIRP_F0_HZ})/{CHIRP_DURATION_S:g}"),
    ]
    rows += fig15_rows(fig15 or [])
    out = []
    for r in rows:
        q, pr, su, tol, ag, fr, no = r if len(r) == 7 else (*r[:5], None, r[5])
        ag = None if ag is None else bool(ag)
        out.append({"quantity": q, "printed": pr, "suite": su, "tolerance": tol, "agrees": ag,
                    "fragile": fr, "verdict": verdict(ag, bool(fr)), "note": no})
    return out


def fmt_t(t: float | None) -> str:
    """A time [s] as '0.226', or 'never' for None."""
    return "never" if t is None else f"{t:.3g}"


def fig15_rows(rows: list[dict]) -> list[tuple]:
    """Both readings of "449.99-450.01 um" (Fig. 15, forward) from liu-fig15's `suite` row, when this run has it."""
    fwd = [r for r in rows if r.get("experiment") == "liu-fig15" and r.get("variant") == "suite"
           and r.get("direction") == "forward"]
    if not fwd:
        return [("Fig. 15 final position, both readings", "449.99-450.01 um", "liu-fig15 not in this run", "-", None,
                 None, "")]
    r = fwd[0]
    band = f"{(REFERENCE_STEPS[0][1] - FINAL_TOL_M)*1e6:.2f}-{(REFERENCE_STEPS[0][1] + FINAL_TOL_M)*1e6:.2f} um"
    why = r["fragile_note"] + f"; {ADJUSTED_SENTENCE}"
    return [("Fig. 15 forward, reading: the sensor at the end of the move [um]", band,
             f"{(r['reference_m'] + r['final_error_m'])*1e6:.2f}", "the printed band (10 nm codes)",
             r["reading_within"], r["reading_fragile"], why),
            ("Fig. 15 forward, true error at the end of the move [nm]", f"+-{FINAL_TOL_M*1e9:g}",
             f"{r['true_final_error_m']*1e9:.4g}", f"+-{FINAL_TOL_M*1e9:g} nm", r["within_tol"], r["true_fragile"], why)]


def audit_markdown(parameter_set: str = PAPER_SETS[0], rows: list[dict] | None = None) -> str:
    """The audit section: quantity | printed | suite | tolerance | agrees? | note.

    ``rows``: the summary rows of this run's Liu experiments (liu-fig15's give the Fig. 15 readings)."""
    audit = audit_rows(parameter_set, rows)
    table = [[r["quantity"], r["printed"], r["suite"], r["tolerance"],
              "-" if r["tolerance"] == "-" else verdict_text(r["agrees"], r["fragile"]), r["note"]] for r in audit]
    sets = [[f"`{n}`", get_set(n).description, design_text(get_set(n))] for n in PAPER_SETS]
    return "\n".join([f"### Liu et al. (2005) audit (set `{parameter_set}`)", "",
                      md_table(["quantity", "printed", "suite", "tolerance", "agrees?", "note"], table),
                      "A verdict is *fragile* when the number lies within its own uncertainty of the tolerance's edge "
                      "(docs/liu.md: seeds disagree or the edge is within 2 standard errors; a change of the liu-fig15 "
                      f"sensitivity table flips it; an exact value within {FRAGILE_FRACTION:.0%} of the tolerance from "
                      "the edge).", "",
                      "#### Parameter sets and the Fig. 15 design each runs", "",
                      md_table(["set", "interpretation", "Fig. 15 design (liu-fig15 `suite`)"], sets)])
