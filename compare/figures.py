"""Figures in the style of the paper's oscilloscope captures (Agilent 54622D).

A black screen of 10 x 8 divisions; channel 1 the reference, channel 2 the
measured position (both without offset, as the paper shows them), channel 3 the
error on its own scale; the pp values go in the caption, as in the paper.
matplotlib is imported here only, with the Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from laws.result import TrackingResult

CHANNEL_COLOURS = {"1": "#f2e600", "2": "#22e34a", "3": "#4aa8ff"}
_STEPS = (1, 2, 5)


def _per_div(span: float, divisions: float) -> float:
    """The smallest 1-2-5 scale that fits `span` into `divisions` (1 for an empty or broken span)."""
    if not (np.isfinite(span) and span > 0):
        return 1.0
    raw = span / divisions
    decade = 10 ** np.floor(np.log10(raw))
    return next(s * decade for s in (*_STEPS, 10) if s * decade >= raw * (1 - 1e-12))


def _length(metres: float) -> str:
    """A 1-2-5 scale [m] the way a scope prints it: 200 nm, 5 µm, 1 mm."""
    for factor, unit in ((1e-3, "mm"), (1e-6, "µm"), (1e-9, "nm")):
        if metres >= factor * (1 - 1e-9):
            return f"{metres / factor:.4g} {unit}"
    return f"{metres / 1e-9:.3g} nm"


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def scope_figure(result: TrackingResult, title: str, startup: float, path: Path,
                 paper_error_pp: float | None = None) -> Path:
    """One capture: reference, measured position and error after `startup` [s]."""
    plt = _pyplot()
    sel = result.time >= startup
    t = result.time[sel] - result.time[sel][0]
    ref, pos, err = result.reference[sel], result.measured[sel], result.error[sel]
    ref_pp, err_pp = np.ptp(ref), np.ptp(err)
    pos_div = _per_div(ref_pp, 4.5)               # [m/div]: the reference spans <= 4.5 of 8 divisions
    err_div = _per_div(err_pp, 2.4)               # [m/div]: the error spans <= 2.4 divisions
    t_div = _per_div(t[-1], 10)

    fig, ax = plt.subplots(figsize=(8, 5.4), dpi=110)
    fig.patch.set_facecolor("#101010")
    ax.set_facecolor("black")
    ax.set_xlim(0, 10 * t_div)
    ax.set_ylim(-4, 4)
    for x in range(11):
        ax.axvline(x * t_div, color="#3a3a3a", lw=0.6)
    for y in range(-4, 5):
        ax.axhline(y, color="#3a3a3a", lw=0.6)
    mid = 0.5 * (ref.max() + ref.min())
    ax.plot(t, (ref - mid) / pos_div + 1.5, color=CHANNEL_COLOURS["1"], lw=1.6)
    ax.plot(t, (pos - mid) / pos_div + 1.5, color=CHANNEL_COLOURS["2"], lw=0.7)
    ax.plot(t, (err - 0.5 * (err.max() + err.min())) / err_div - 2.6, color=CHANNEL_COLOURS["3"], lw=0.6)
    ax.set_xticks([]), ax.set_yticks([])
    labels = ((f"1: reference {_length(pos_div)}/div", CHANNEL_COLOURS["1"]),
              (f"2: position {_length(pos_div)}/div", CHANNEL_COLOURS["2"]),
              (f"3: error {_length(err_div)}/div", CHANNEL_COLOURS["3"]),
              (f"time {t_div * 1e3:g} ms/div", "#d0d0d0"))
    for i, (text, colour) in enumerate(labels):
        ax.text(0.01 + 0.25 * i, 0.01, text, transform=ax.transAxes, color=colour, fontsize=7.5,
                family="monospace")
    paper = f"; paper {paper_error_pp * 1e9:.0f} nm pp" if paper_error_pp is not None else ""
    fig.suptitle(title, color="white", fontsize=11)
    ax.set_title(f"reference {ref_pp * 1e6:.2f} µm pp, error {err_pp * 1e9:.1f} nm pp "
                 f"({100 * err_pp / ref_pp:.3g} %){paper}", color="#d0d0d0", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, facecolor=fig.get_facecolor())
    plt.close(fig)
    return path


def bar_chart(labels: list[str], groups: dict[str, list[float | None]], title: str, ylabel: str,
              path: Path) -> Path:
    """Grouped bars on a log scale, one group per label (e.g. error budget: experiment x
    impairment removed); None leaves a gap. Each bar carries its value."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.8), dpi=110)
    width = 0.8 / max(1, len(groups))
    x = np.arange(len(labels))
    for i, (name, values) in enumerate(groups.items()):
        xs = [xi + i * width - 0.4 + width / 2 for xi, v in zip(x, values) if v is not None]
        vs = [v for v in values if v is not None]
        bars = ax.bar(xs, vs, width, label=name)
        ax.bar_label(bars, [f"{v:.3g}" for v in vs], fontsize=6, rotation=90, padding=2)
    ax.set_yscale("log")
    ax.set_ylim(top=ax.get_ylim()[1] * 20)                # room for the value labels
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.grid(axis="y", alpha=0.3, which="major")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def sweep_figure(x: list[float], series: dict[str, list[float]], xlabel: str, title: str, path: Path) -> Path:
    """Error % against a swept quantity (log-log), one line per realization."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    for name, values in series.items():
        ax.loglog(x, values, marker="o", label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("pp error / pp reference [%]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
