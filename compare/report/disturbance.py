"""The disturbance experiments' report section: per experiment a table (observer on and off per realization),
the rejection curves |x/F_ext|(f) (predicted lines, simulated points), and the closing comparison.

Nothing here simulates: the rows and the predicted curves come from `compare.run.disturbance`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from piezo_smc.compare.cases import disturbance as dist
from piezo_smc.compare.report.figures import DPI, REALIZATION_COLOURS, _light_minor_ticks, _pyplot, _save
from piezo_smc.compare.report.tables import md_table

#: Frequencies [Hz] of the predicted curves.
CURVE_HZ = np.logspace(0.0, np.log10(5e3), 300)
REALIZATION_TITLES = {"ideal": "ideal loop", "analog": "analog circuit (ngspice)", "dsp": "DSP 10 kHz (delay 0.2)"}


def _num(value: float | None, scale: float, digits: int = 3) -> str:
    return "-" if value is None else f"{value * scale:.{digits}g}"


def step_table(rows: Sequence[dict]) -> str:
    """Peak deviation [nm], its time and the recovery time [ms], the residual [nm] per realization and observer."""
    body = [[r["realization"], r["observer"], _num(r["peak_deviation_m"], 1e9, 4), _num(r["peak_time_s"], 1e3),
             _num(r["recovery_time_s"], 1e3), f"{r['residual_m'] * 1e9:.2g}", _num(r["drive_max_v"], 1.0)]
            for r in rows]
    return md_table(["realization", "observer", "peak deviation [nm]", "at [ms]",
                     f"recovery to {dist.RECOVERY_FRACTION:.0%} of the peak [ms]", "residual [nm]",
                     "largest |u| [V]"], body)


def sine_table(rows: Sequence[dict]) -> str:
    """|x/F| simulated and predicted [um/N] (the bracket), the peak deviation [nm] per frequency, realization, observer."""
    body = []
    for r in rows:
        predicted = (f"{r['predicted_x_over_f_m_per_n'] * 1e6:.4g} ({r['predicted_low_m_per_n'] * 1e6:.4g}.."
                     f"{r['predicted_high_m_per_n'] * 1e6:.4g})")
        verdict = "yes" if r["agrees"] else "**no**"
        body.append([f"{r['frequency_hz']:g}", r["realization"], r["observer"], f"{r['x_over_f_m_per_n'] * 1e6:.4g}",
                     f"{r['x_over_f_phase_deg']:.0f}", predicted, verdict, _num(r["peak_deviation_m"], 1e9, 4)])
    return md_table(["f [Hz]", "realization", "observer", "simulated abs(x/F) [um/N]", "phase [deg]",
                     "predicted [um/N] (bracket)", "within", "peak deviation [nm]"], body)


def experiment_markdown(name: str, rows: Sequence[dict], level: float, plant) -> str:
    """The h3 section of one disturbance experiment: what was applied, and its table."""
    first = rows[0]
    span = level / (dist.FORCE_FRACTION * plant.stage.stiffness)          # the stroke [m]
    head = (f"### {name}: {first['description'] if first['load'] == 'step' or first['tracking'] else 'sine forces at rest'}"
            f"\n\nLoad {level:.3g} N ({dist.FORCE_FRACTION:.0%} of the blocked force k x stroke, "
            f"{plant.stage.stiffness * 1e-6:.3g} N/um x {span * 1e6:.4g} um), applied at {first['load_onset_s'] * 1e3:g} ms"
            + (f" as a {dist.STEP_RISE * 1e6:g} us ramp" if first["load"] == "step" else "")
            + "; deviation = true position"
            + (" minus the unloaded run's (the same reference, observer state and realization)" if first["tracking"]
               else " (the unloaded stage stays at 0)")
            + ". Noise-free, one run each.")
    if first["load"] == "step":
        return head + "\n\n" + step_table(rows)
    note = ("\n\nabs(x/F): the deviation's fundamental (least squares over the last whole periods, "
            f"from {first['fit_start_s'] * 1e3:.0f} ms on) over the force amplitude.")
    note += (" Predicted: each realization's loop model at the Bouc-Wen initial slope a = A (a small load "
             "from rest moves h along it); the bracket spans the slopes that the run's piezo swing v reaches "
             "(A (1 - (B + G) v) .. A" + (", the tracking's swing included" if first["tracking"] else "")
             + ") widened by the fit's 5 % (`compare.run.disturbance`).")
    return head + note + "\n\n" + sine_table(rows)


def rejection_figure(rows: Sequence[dict], curves: dict[tuple[str, str], np.ndarray], stage: np.ndarray,
                     path: Path) -> Path:
    """|x/F_ext| [um/N] against f [Hz] (`CURVE_HZ`), one panel per realization (shared axes): predicted lines
    (observer on solid, off dashed), simulated points (on filled, off open) and the stage alone without control
    (`stage`, x/F of the flexure, dotted); written into `path` (`_save`)."""
    return _save(_rejection(rows, curves, stage), path)


#: The rejection figure's layout (`Figure.subplots_adjust`): what `Figure.tight_layout` gave the run's curves when
#: the figure was laid out at matplotlib's 100 dpi (the same frames as before); its texts are fixed but for the
#: y axis' decades (10^-5..10^1 on the run's), and tight_layout measured them on every draw (half the figure's
#: cost). `tests/test_disturbance.py` holds it to tight_layout's.
REJECTION_LAYOUT = {"left": 0.0616, "right": 0.9881, "bottom": 0.1604, "top": 0.83, "wspace": 0.0528}


def _rejection(rows: Sequence[dict], curves: dict[tuple[str, str], np.ndarray], stage: np.ndarray):
    """`rejection_figure`'s figure, laid out (`REJECTION_LAYOUT`), not written."""
    plt = _pyplot()
    reals = list(dict.fromkeys(r for r, _ in curves))
    fig, axes = plt.subplots(1, len(reals), figsize=(4.2 * len(reals), 3.8), sharex=True, sharey=True, dpi=DPI)
    for ax, real in zip(np.atleast_1d(axes), reals):
        colour = REALIZATION_COLOURS.get(real, "#333333")
        for state, style, face in (("on", "-", colour), ("off", "--", "none")):
            ax.loglog(CURVE_HZ, np.abs(curves[(real, state)]) * 1e6, style, color=colour, lw=1.3,
                      label=f"predicted, observer {state}")
            pts = [r for r in rows if r["realization"] == real and r["observer"] == state]
            ax.loglog([r["frequency_hz"] for r in pts], [r["x_over_f_m_per_n"] * 1e6 for r in pts], "o",
                      mfc=face, mec=colour, color=colour, ms=6, label=f"simulated, observer {state}")
        ax.loglog(CURVE_HZ, np.abs(stage) * 1e6, ":", color="#555555", lw=1.0, label="stage alone (no control)")
        ax.set_title(REALIZATION_TITLES.get(real, real), fontsize=10)
        ax.set_xlabel("load-force frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("|x / F_ext| [µm/N]")
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("Load-force rejection at rest: lower is stiffer", fontsize=11)
    _light_minor_ticks(fig)
    fig.subplots_adjust(**REJECTION_LAYOUT)
    return fig


def closing_markdown(rows: Sequence[dict]) -> str:
    """What the observer buys: per realization the observer-off / observer-on ratio of each experiment's
    figure (step: peak deviation; sine: abs(x/F)); > 1 means the observer helps."""
    reals = list(dict.fromkeys(r["realization"] for r in rows))
    by = {(r["experiment"], r["realization"], r["observer"]): r for r in rows}
    body = []
    for exp in dict.fromkeys(r["experiment"] for r in rows):
        key = "peak_deviation_m" if by[(exp, reals[0], "on")]["load"] == "step" else "x_over_f_m_per_n"
        cells = []
        for real in reals:
            on, off = by.get((exp, real, "on")), by.get((exp, real, "off"))
            cells.append("-" if on is None or off is None or not on[key] else f"{off[key] / on[key]:.3g}")
        body.append([exp, "peak deviation" if key == "peak_deviation_m" else "abs(x/F)", *cells])
    return ("### What the observer buys\n\nObserver off / observer on, per realization (above 1: the observer "
            "rejects the load better). \"Off\": in the ideal loop and the DSP the law's observer filter is "
            "replaced by 0 (the estimate u_hat is 0, u = u_smc, the SMC's PI on phi kept); in the circuit the "
            "output summer's u_hat input is grounded (the observer disconnected).\n\n"
            + md_table(["experiment", "figure", *reals], body))
