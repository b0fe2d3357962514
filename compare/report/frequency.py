"""The report's "Every loop in the frequency domain" section: figures and tables of `compare.run.frequency`.

Figures (into the run's figures folder): Bode of L, Nyquist with the M_s circle, |S| and |T|, for the
circuit and the DSP design side by side on shared axes (both hysteresis brackets, the rule's loop-gain band
shaded, the crossovers and the M_s peak marked, ngspice `.ac` points on the circuit's), and the step
responses of the three realizations. Tables: every frozen design's margins (a design at a search bound flagged),
the noise read-out, the checks, the step figures.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from piezo_smc.compare.report.figures import DPI, REALIZATION_COLOURS, _light_minor_ticks, _pyplot, _save
from piezo_smc.compare.report.tables import md_table, nm, pct

#: Line colours of the two hysteresis brackets (a = 0, a = A) and style of the rule's gain band.
BRACKET_COLOURS = ("#1f77b4", "#ff7f0e")
BAND_ALPHA = 0.18
#: Each figure's layout (`Figure.subplots_adjust`): what `Figure.tight_layout` gives the frozen designs' curves at
#: `DPI` (its text is of fixed size and known ranges; tight_layout measured it on every draw, a fifth of a figure's
#: cost); `tests/test_report_figures.py` holds these to tight_layout's.
LAYOUTS = {"bode": {"left": 0.0752, "right": 0.9340, "bottom": 0.0818, "top": 0.9556, "wspace": 0.175, "hspace": 0.076},
           "nyquist": {"left": 0.0577, "right": 0.9834, "bottom": 0.1161, "top": 0.9343, "wspace": 0.055},
           "sensitivity": {"left": 0.0670, "right": 0.9752, "bottom": 0.1513, "top": 0.9179, "wspace": 0.082},
           "step": {"left": 0.0647, "right": 0.9768, "bottom": 0.1451, "top": 0.9179, "wspace": 0.040}}


def _bode(designs: dict[str, dict], ac: dict, names: tuple[str, str], band: tuple[float, float]):
    """`bode_figure`'s figure, laid out (`LAYOUTS`), not written."""
    plt = _pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.4), sharex=True, sharey="row", dpi=DPI)
    for col, name in enumerate(names):
        c = designs[name]
        for colour, (a, L) in zip(BRACKET_COLOURS, c["L"].items()):
            mag = 20 * np.log10(np.abs(L))
            ax[0, col].semilogx(c["f"], mag, color=colour, label=f"a = {a:.3g} (model)")
            ax[0, col].fill_between(c["f"], mag + 20 * math.log10(band[0]), mag + 20 * math.log10(band[1]),
                                    color=colour, alpha=BAND_ALPHA, lw=0)
            ax[1, col].semilogx(c["f"], np.degrees(np.unwrap(np.angle(L))), color=colour)
            if col == 0 and a in ac:
                f, Ls = ac[a]
                ax[0, col].semilogx(f, 20 * np.log10(np.abs(Ls)), "o", ms=3, mfc="none", color=colour,
                                    label=f"a = {a:.3g} (ngspice .ac)")
                ax[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(Ls))), "o", ms=3, mfc="none", color=colour)
        notes = []
        for fig_ in (x for x in c["figures"] if x.gain_factor == 1.0 and x.crossovers_hz):
            colour = BRACKET_COLOURS[list(c["L"]).index(fig_.hysteresis_slope)]
            for fc in fig_.crossovers_hz:
                ax[0, col].axvline(fc, color=colour, lw=0.7, ls=":")
            worst = int(np.argmin(fig_.phase_margins_deg))
            fc = fig_.crossovers_hz[worst]
            phase = np.interp(math.log(fc), np.log(c["f"]),
                              np.degrees(np.unwrap(np.angle(c["L"][fig_.hysteresis_slope]))))
            ax[1, col].plot([fc], [phase], "v", color=colour, ms=7)
            notes.append(f"a = {fig_.hysteresis_slope:.3g}: PM {fig_.phase_margin_deg:.1f} deg at {fc:.4g} Hz (v), "
                         f"delay margin (smallest) {fig_.delay_margin_s * 1e6:.0f} us, GM x{fig_.gm_up:.2f}, M_s {fig_.ms:.2f}")
        ax[1, col].text(0.02, 0.03, "\n".join(notes), transform=ax[1, col].transAxes, fontsize=7, va="bottom",
                        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        ax[0, col].axhline(0.0, color="k", lw=0.8)
        ax[1, col].axhline(-180.0, color="k", lw=0.8)
        ax[0, col].set_title(c["loop"], fontsize=9)
        ax[1, col].set_xlabel("frequency [Hz]")
        ax[0, col].legend(fontsize=7)
    ax[0, 0].set_ylabel("|L| [dB] (band: loop gain x%.3g .. x%.3g)" % band)
    ax[1, 0].set_ylabel("arg L [deg]")
    for a_ in ax.ravel():
        a_.grid(True, which="both", alpha=0.3)
        a_.set_xlim(1.0, 1e6)
    ax[0, 0].set_ylim(-60, 100)
    _light_minor_ticks(fig)
    fig.subplots_adjust(**LAYOUTS["bode"])
    return fig


def bode_figure(designs: dict[str, dict], ac: dict, names: tuple[str, str], band: tuple[float, float],
                path: Path) -> Path:
    """|L| [dB] and arg L [deg] of the two designs `names` (columns), both brackets, the band shaded.
    Written into `path` (`_save`)."""
    return _save(_bode(designs, ac, names, band), path)


def _nyquist(designs: dict[str, dict], names: tuple[str, str], max_sensitivity: float):
    """`nyquist_figure`'s figure, laid out (`LAYOUTS`), not written."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 5), sharex=True, sharey=True, dpi=DPI)
    for col, name in enumerate(names):
        c = designs[name]
        for colour, (a, L) in zip(BRACKET_COLOURS, c["L"].items()):
            ax[col].plot(L.real, L.imag, color=colour, label=f"a = {a:.3g}")
            peak = np.argmax(np.abs(1 / (1 + L)))
            ax[col].plot(L.real[peak], L.imag[peak], "x", color=colour, ms=8,
                         label=f"M_s = {1 / abs(1 + L[peak]):.2f} at {c['f'][peak]:.4g} Hz")
        th = np.linspace(0, 2 * math.pi, 200)
        ax[col].plot(-1 + np.cos(th) / max_sensitivity, np.sin(th) / max_sensitivity, "k--", lw=1,
                     label=f"|1 + L| = 1/{max_sensitivity:g} (rule's M_s bound)")
        ax[col].plot([-1], [0], "k+", ms=10)
        ax[col].set_title(c["loop"], fontsize=9)
        ax[col].set_xlabel("Re L")
        ax[col].legend(fontsize=7, loc="lower right")
        ax[col].grid(True, alpha=0.3)
        ax[col].set_aspect("equal")
    ax[0].set_ylabel("Im L")
    ax[0].set_xlim(-3, 2)
    ax[0].set_ylim(-3, 2)
    fig.subplots_adjust(**LAYOUTS["nyquist"])
    return fig


def nyquist_figure(designs: dict[str, dict], names: tuple[str, str], max_sensitivity: float, path: Path) -> Path:
    """L in the complex plane near -1, both brackets, and the circle |1 + L| = 1 / M_s of the rule's bound.
    Written into `path` (`_save`)."""
    return _save(_nyquist(designs, names, max_sensitivity), path)


def _sensitivity(designs: dict[str, dict], names: tuple[str, str], max_sensitivity: float):
    """`sensitivity_figure`'s figure, laid out (`LAYOUTS`), not written."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), sharey=True, dpi=DPI)
    for col, name in enumerate(names):
        c = designs[name]
        for colour, (a, L) in zip(BRACKET_COLOURS, c["L"].items()):
            ax[col].semilogx(c["f"], 20 * np.log10(np.abs(1 / (1 + L))), color=colour, label=f"|S|, a = {a:.3g}")
            ax[col].semilogx(c["f"], 20 * np.log10(np.abs(L / (1 + L))), color=colour, ls="--",
                             label=f"|T|, a = {a:.3g}")
        ax[col].axhline(20 * math.log10(max_sensitivity), color="k", lw=0.8, ls=":", label="M_s bound")
        ax[col].set_title(c["loop"], fontsize=9)
        ax[col].set_xlabel("frequency [Hz]")
        ax[col].set_xlim(1.0, 1e6)
        ax[col].grid(True, which="both", alpha=0.3)
        ax[col].legend(fontsize=7)
    ax[0].set_ylabel("[dB]")
    ax[0].set_ylim(-60, 12)
    _light_minor_ticks(fig)
    fig.subplots_adjust(**LAYOUTS["sensitivity"])
    return fig


def sensitivity_figure(designs: dict[str, dict], names: tuple[str, str], max_sensitivity: float, path: Path) -> Path:
    """|S| and |T| [dB] of the two designs, both brackets, the M_s bound dashed; written into `path`
    (`_save`)."""
    return _save(_sensitivity(designs, names, max_sensitivity), path)


def _step(traces: dict[str, tuple], height: float, at: float):
    """`step_figure`'s figure, laid out (`LAYOUTS`), not written."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), sharey=True, dpi=DPI)
    for name, (t, x) in traces.items():
        for a_, span in zip(ax, (0.01, None)):
            keep = (t >= at) & ((t <= at + span) if span else True)
            a_.plot((t[keep] - at) * 1e3, x[keep] * 1e9, color=REALIZATION_COLOURS.get(name, "k"), label=name,
                    ls="--" if name == "ideal" else "-", zorder=3 if name == "ideal" else 2)
    for a_, title in zip(ax, ("first 10 ms", "whole run: the slow tail")):
        a_.axhspan(height * 0.99e9, height * 1.01e9, color="k", alpha=0.1, label="±1 %")
        a_.set_xlabel("time after the step [ms]")
        a_.set_title(title, fontsize=9)
        a_.grid(True, alpha=0.3)
    ax[0].set_ylabel("stage position x [nm]")
    ax[0].legend(fontsize=8)
    fig.subplots_adjust(**LAYOUTS["step"])
    return fig


def step_figure(traces: dict[str, tuple], height: float, at: float, path: Path) -> Path:
    """The step responses x(t) [nm] of every realization on one axis, with the 1 % band; written into
    `path` (`_save`)."""
    return _save(_step(traces, height, at), path)


def _ms(v) -> str:
    return "-" if v is None else f"{v * 1e3:.3g}"


def _num(v, digits: int = 3) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def _design(d: dict) -> str:
    """A design's name in the tables, flagged when its searched figures sit at a search bound (its "at_bound")."""
    return d["design"] + (f" (**{', '.join(d['at_bound'])} at a search bound**)" if d["at_bound"] else "")


def markdown(summary: dict) -> str:
    """The section's text and tables from its summary (`compare.run.frequency.frequency_work`)."""
    parts = ["## Every loop in the frequency domain",
             "Every frozen design (`designs/*.toml`: the default plant and rule). "
             "L is the loop broken at the controller output (L = -P L_y, the design rule's), S = 1/(1 + L), "
             "T = L/(1 + L); every case of the rule: hysteresis a = 0 and a = Bouc-Wen A, loop gain x0.8 .. x1.25. "
             "Margins from python-control (`control.stability_margins` on L's frequency response): a loop that "
             "crosses |L| = 1 several times has a phase margin per crossover; the delay margin is PM / w_c at "
             "each, the smallest kept. GM up: the factor the loop gain may rise by before a phase crossover "
             "reaches -1."]
    body = []
    for d in summary["designs"]:
        for c in d["cases"]:
            body.append([_design(d), f"{c['hysteresis_slope']:.3g}", f"{c['gain_factor']:.3g}",
                         "yes" if c["stable"] else "no",
                         ", ".join(f"{f:.4g}" for f in c["crossovers_hz"]),
                         ", ".join(f"{p:.1f}" for p in c["phase_margins_deg"]),
                         _num(c["gain_margin_up"]), f"{c['ms']:.3f}", f"{c['ms_hz']:.4g}",
                         "-" if c["delay_margin_s"] is None else f"{c['delay_margin_s'] * 1e6:.0f}",
                         f"{c['decay_per_s']:.4g}"])
    parts.append(md_table(["design", "a", "gain x", "stable", "crossovers [Hz]", "PM [deg]", "GM up", "M_s",
                           "M_s at [Hz]", "delay margin [us]", "slowest mode [1/s]"], body))
    bound = [d["design"] for d in summary["designs"] if d["at_bound"]]
    if bound:
        parts.append(f"**At a search bound** ({', '.join(bound)}): a searched figure of the design sits at a bound of "
                     "the rule's search (within 2 %, `Design.binding`), so the bound, not the loop, stops it; its "
                     "margins are of a design the search's limit shaped (docs/design.md).")
    ac = summary["ngspice_ac"]
    parts.append("**The circuit's model against ngspice `.ac`** (the loop-gain deck, the sized parts, TL07x) at "
                 f"{ac[0]['frequency_hz']:g} Hz: " + "; ".join(
                     f"a = {r['hysteresis_slope']:.3g}: |L| {r['model_gain']:.4g} vs {r['ngspice_gain']:.4g} "
                     f"({r['gain_error'] * 100:.2f} %), phase {r['phase_error_deg']:.2f} deg: "
                     f"{'agrees' if r['agrees'] else 'DISAGREES'}" for r in ac)
                 + f" (tolerance {ac[0]['gain_tolerance'] * 100:g} % and {ac[0]['phase_tolerance_deg']:g} deg: the "
                 "op-amp poles the model leaves out, the parts' E-series rounding). Margins at the nominal gain, "
                 "ngspice (`circuits.loop_gain.margins` on its sweep) vs the model: " + "; ".join(
                     f"a = {r['hysteresis_slope']:.3g}: PM {r['ngspice_pm_deg']:.1f} vs {r['model_pm_deg']:.1f} deg at "
                     f"{r['ngspice_crossover_hz']:.4g} vs {r['model_crossover_hz']:.4g} Hz, M_s {r['ngspice_ms']:.3f} vs "
                     f"{r['model_ms']:.3f}" for r in ac) + ".")
    sc = summary["sine_check"]
    parts.append(f"**The DSP's sampled loop against a simulated sine** ({sc[0]['pp_m'] * 1e6:g} um pp, linear plant "
                 "a = 0, no noise, ideal converters; x/x_d fitted by least squares at the sample instants after "
                 f"{sc[0]['settle_s']:g} s):\n\n" + md_table(
                     ["f [Hz]", "|x/x_d| simulated", "|x/x_d| sampled loop", "phase sim. [deg]",
                      "phase loop [deg]", "|ratio - 1|", "within"],
                     [[f"{r['frequency_hz']:g}", f"{r['measured_gain']:.5f}", f"{r['predicted_gain']:.5f}",
                       f"{r['measured_phase_deg']:.2f}", f"{r['predicted_phase_deg']:.2f}",
                       f"{r['relative_error']:.1e}", f"{r['tolerance']:.0e}: {'yes' if r['agrees'] else 'NO'}"]
                      for r in sc]))
    noise, sensor = [], summary["sensor_noise"]
    for d in summary["designs"]:
        for bracket, v in d["noise"].items():
            if isinstance(v, dict):
                noise.append([_design(d), bracket, nm(v["measured_error_rms_m"]), nm(v["position_rms_m"]),
                              nm(v["position_rms_m"] * sensor["pp_per_rms"])])
    missing = [f"{d['design']} ({d['noise']['no_readout']})" for d in summary["designs"] if "no_readout" in d["noise"]]
    parts.append("### Sensor noise alone, per design\n\nFrom the noise PSD (`plants.pea`: white noise at "
                 f"{sensor['sequence_rate_hz'] / 1e3:g} kHz through a first-order {sensor['bandwidth_hz'] / 1e3:g} kHz "
                 f"low-pass, {sensor['noise_rms_m'] * 1e9:.3g} nm RMS; the continuous loops read its cubic spline, the "
                 "DSP its samples at its own rate) through |S| (the measured error, what a row's RMS holds) and "
                 "|T (1 + s/w_s)| (the stage position; the DSP's at its sample instants). Expected pp over the "
                 f"{sensor['window_s']:g} s window ~ {sensor['pp_per_rms']:.2g} x RMS (E[max - min] of 2 B T_w "
                 "independent Gaussian samples: an estimate, pp is an extreme-value statistic, which is why the "
                 "checks compare RMS).\n\n"
                 + md_table(["design", "bracket", "measured-error RMS [nm]", "position RMS [nm]",
                             "position pp expected [nm]"], noise)
                 + (f"\n\nNo read-out for {'; '.join(missing)}." if missing else ""))
    rows = summary["noise"]
    if rows:
        parts.append("Beside the run's rows (the measured error's RMS): a row also holds the tracking error, "
                     "uncorrelated with the noise (the two add in quadrature), and its hysteresis moves between the "
                     "brackets, so a noise-dominated row sits near the read-out (within its ensemble's spread); a row well "
                     "above it is tracking-dominated (sqrt(row^2 - read-out^2), the upper bracket's: the tracking part).\n\n" + md_table(
                         ["experiment", "realization", "loop", "row RMS [nm]", "noise RMS, brackets [nm]",
                          "row / read-out", "tracking part [nm]"],
                         [[r["experiment"], r["realization"], r["design"], nm(r["row_rms_m"]),
                           f"{nm(r['noise_rms_low_m'])} .. {nm(r['noise_rms_high_m'])}",
                           f"{r['row_rms_m'] / r['noise_rms_high_m']:.3f} .. {r['row_rms_m'] / r['noise_rms_low_m']:.3f}",
                           nm(r["tracking_rms_implied_m"])] for r in rows]))
    parts.append(f"### Step and settling\n\nA {summary['step_height_m'] * 1e9:g} nm position step, noise-free (noise "
                 "is not what it measures; the DSP with ideal converters, whose 16-bit steps alone kick it past the 1 % band), from "
                 "rest; rise 10-90 %, overshoot, settling into ±1 %.\n\n" + md_table(
                     ["realization", "rise [ms]", "overshoot [%]", "1 % settling [ms]", "slowest mode [1/s]",
                      "ln(100) / slowest [ms]"],
                     [[r["realization"], _ms(r["rise_s"]), f"{r['overshoot_pct']:.1f}", _ms(r["settling_s"]),
                       f"{r['slowest_mode_per_s']:.4g}", _ms(r["settling_predicted_s"])] for r in summary["step"]])
                 + "\n\nThe slowest mode is its loop's at the nominal gain on the a = A bracket (a step from rest: "
                 "Bouc-Wen's h' = A v'); ln(100) / that rate is the time its own decay takes to 1 %, the tail the "
                 "DSP's settling follows (every case's slowest mode: the margins table's decay column).")
    sweep = summary["sweep"]
    if sweep:
        top = max(r["frequency_hz"] for r in sweep)
        at_top = {r["realization"]: r["error_pct"] for r in sweep if r["frequency_hz"] == top}
        parts.append("### Error against reference frequency\n\nThe sweep below (noise-free, the "
                     f"{summary['sweep_pp_m'] * 1e6:g} um pp sine, "
                     "each realization on its own design) answers the paper's \"high frequency operation\": at "
                     f"{top:g} Hz the circuit's error is {pct(at_top.get('analog'))} % and the DSP's "
                     f"{pct(at_top.get('dsp'))} % of the pp reference (its |x/x_d| dips between its crossovers, "
                     "the sine check above).")
    return "\n\n".join(parts)


def figures(curves: dict, summary: dict, names: tuple[str, str], band: tuple[float, float], max_sensitivity: float,
            folder: Path, at: float) -> list[tuple[str, Path]]:
    """(caption, PNG) of every figure of the section, into `folder`."""
    d = curves["designs"]
    return [("Bode of L: circuit (model, ngspice .ac points) and DSP, both brackets, the rule's gain band shaded, "
             "crossovers dotted", bode_figure(d, curves["ac"], names, band, folder / "frequency_bode.png")),
            ("Nyquist of L near -1, with the rule's M_s circle",
             nyquist_figure(d, names, max_sensitivity, folder / "frequency_nyquist.png")),
            ("|S| and |T|: circuit and DSP", sensitivity_figure(d, names, max_sensitivity,
                                                               folder / "frequency_sensitivity.png")),
            ("Step response of every realization (noise-free)",
             step_figure(curves["steps"], summary["step_height_m"], at, folder / "frequency_step.png"))]
