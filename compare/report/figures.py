"""Figures in the style of the paper's oscilloscope captures (Agilent 54622D).

A black screen of 10 x 8 divisions; channel 1 the reference (dashed, drawn over
channel 2 so both stay visible), channel 2 the measured position on the same scale
and zero, channel 3 the error on a scale shared by an experiment's captures; each zero
level is marked at the left edge, as on the scope, and the time base is numbered below.
The error statistics go in the caption (the ensemble's), as in the paper. Every figure is written as a
PNG at `DPI` with a reduced palette (lossless to the eye, a third of the bytes).
matplotlib is imported here only, with the Agg backend.
"""

from __future__ import annotations

import functools
import threading
from pathlib import Path

import numpy as np

from piezo_smc.laws.result import TrackingResult

CHANNEL_COLOURS = {"1": "#f2e600", "2": "#22e34a", "3": "#4aa8ff"}
#: One colour per realization in every plot (sweeps, budget panels).
REALIZATION_COLOURS = {"ideal": "#7f7f7f", "analog": "#1f77b4", "dsp": "#d62728"}
#: Distinct colours for up to 12 variants of one chart (tab10 and two more).
VARIANT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                   "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#000000")
#: PNG resolution [dots per inch]: twice the page's `compare.report.html.DISPLAY_DPI` (the figures are sized
#: in inches for the page and shown at half their pixels, sharp on a 2x screen and when zoomed).
DPI = 200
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


def _save(fig, path: Path) -> Path:
    """Write `fig` (`_write`) and close it."""
    _write(fig, path)
    _pyplot().close(fig)
    return Path(path)


def _write(fig, path: Path) -> Path:
    """Write `fig` at `DPI` as a palette PNG: Agg's pixels (no PNG in between) reduced to 256 colours by Pillow's
    fast octree (each pixel within 15/255 per channel; 6-8x faster than median cut), the figure's face colour
    exact (the octree gives its bucket's mean). Figures are made at `DPI` (`plt.subplots(..., dpi=DPI)`) so that
    a layout pass and the drawing share their text metrics."""
    from PIL import Image
    fig.set_dpi(DPI)
    fig.canvas.draw()
    image = Image.frombuffer("RGBA", fig.canvas.get_width_height(physical=True), fig.canvas.buffer_rgba()).convert("RGB")
    palette = image.quantize(256, method=Image.Quantize.FASTOCTREE)
    colours = palette.getpalette()
    at = 3 * palette.getpixel((0, 0))
    colours[at:at + 3] = image.getpixel((0, 0))              # a corner: the face colour
    palette.putpalette(colours)
    palette.save(path, dpi=(DPI, DPI))
    return Path(path)


def _light_minor_ticks(fig) -> None:
    """The minor ticks of `fig`'s log axes drawn as two artists per axis (their grid lines, where the axis has a
    minor grid, and their tick marks), not as matplotlib's per-tick artists (five each, most of a log figure's
    cost; the same pixels for outward ticks below and left, matplotlib's default). Call once the view limits are
    final; a figure whose minor ticks carry labels (an axis of under a decade) keeps matplotlib's."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.markers import TICKDOWN, TICKLEFT
    from matplotlib.ticker import NullLocator
    import matplotlib as mpl
    drawn = []
    for ax in fig.axes:
        for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            if axis.get_scale() != "log":
                continue
            lo, hi = sorted(axis.get_view_interval())
            locs = [v for v in axis.get_minorticklocs() if lo <= v <= hi]       # those drawn (the locator's overrun)
            if any(axis.get_minor_formatter().format_ticks(locs)):
                return
            drawn.append((ax, axis, name, locs))
    for ax, axis, name, locs in drawn:
        tick = axis._minor_tick_kw
        transform = ax.get_xaxis_transform() if name == "x" else ax.get_yaxis_transform()
        ends = [[(v, 0), (v, 1)] if name == "x" else [(0, v), (1, v)] for v in locs]
        def grid(key: str, alias: str):           # ax.grid(lw=...) keeps the short name: grid_lw
            return tick.get(f"grid_{key}", tick.get(f"grid_{alias}", mpl.rcParams[f"grid.{key}"]))
        if tick.get("gridOn", False):
            ax.add_collection(LineCollection(ends, transform=transform, zorder=1.5, colors=grid("color", "c"),
                                             linewidths=grid("linewidth", "lw"), linestyles=grid("linestyle", "ls"),
                                             alpha=grid("alpha", "alpha")), autolim=False)
        ax.add_line(Line2D(locs if name == "x" else np.zeros(len(locs)), np.zeros(len(locs)) if name == "x" else locs,
                           transform=transform, linestyle="none", clip_on=False, zorder=1.5,
                           marker=TICKDOWN if name == "x" else TICKLEFT,
                           markersize=tick.get("size", mpl.rcParams[f"{name}tick.minor.size"]),
                           markeredgewidth=tick.get("width", mpl.rcParams[f"{name}tick.minor.width"]),
                           color=tick.get("color", mpl.rcParams[f"{name}tick.color"])))
    for ax, axis, name, locs in drawn:
        axis.set_minor_locator(NullLocator())


def scope_scales(window: float, ref_pp: float, err_pp: float) -> tuple[float, float, float]:
    """(time [s/div], position [m/div], error [m/div]) of a capture of `window` [s]: the window
    fills all 10 divisions (the scope's fine time base); the reference spans <= 3.6 of the 8
    divisions and the error <= 2.2, on 1-2-5 scales."""
    return (window / 10 if window > 0 else 1.0), _per_div(ref_pp, 3.6), _per_div(err_pp, 2.2)


#: Columns a capture's traces are reduced to (`peak_detect`): more than the 2x PNG's pixels across the screen.
SCOPE_COLUMNS = 1600


def peak_detect(t: np.ndarray, y: np.ndarray, columns: int = SCOPE_COLUMNS) -> tuple[np.ndarray, np.ndarray]:
    """A trace as a scope's peak-detect mode draws it: its points split into `columns` equal slices (the last
    takes the remainder), each drawn as its minimum and its maximum in the order they occur, so every
    extreme stays on screen and the line costs 2 points a column; a trace of no more points passes unchanged."""
    if t.size <= 2 * columns:
        return t, y
    k = y.size // columns
    blocks = y[:k * columns].reshape(columns, k)
    first = np.arange(columns) * k
    at = [first + blocks.argmin(axis=1), first + blocks.argmax(axis=1)]
    if y.size > k * columns:
        tail = y[k * columns:]
        at += [k * columns + np.array([tail.argmin(), tail.argmax()])]
    at = np.unique(np.concatenate(at))
    return t[at], y[at]


def error_span(result: TrackingResult, startup: float) -> float:
    """The pp [m] of a capture's error channel after `startup` [s] (the span its scale must hold)."""
    return float(np.ptp(result.error[result.time >= startup]))


def _time_text(seconds: float, step: float) -> str:
    """A time-axis label of `seconds` [s]: in ms when a division (`step` [s]) is under 0.1 s, else in s."""
    return f"{seconds * 1e3:.4g}" if step < 0.1 else f"{seconds:.4g}"


def scope_figure(result: TrackingResult, title: str, startup: float, path: Path,
                 error_pp: float | None = None, trace: str = "") -> Path:
    """One capture: reference, measured position and error after `startup` [s].

    The time base spreads the evaluated window over all 10 divisions (the scope's fine
    time adjustment), numbered below the screen; the vertical scales are 1-2-5 steps. The
    error's scale fits `error_pp` [m] when given (the largest of an experiment's captures,
    so that its captures share one error scale), else this capture's own pp. The reference
    is drawn dashed over the position, on its scale and zero (one marker, "1,2"). The
    figure carries no error statistic (the caption has the ensemble's); `trace` names the
    draw shown, e.g. "noise seed 1". Drawn on the process's one `_Screen` (every capture the same pixels as on
    a screen of its own).
    """
    from matplotlib.ticker import FixedFormatter
    sel = result.time >= startup
    t = result.time[sel] - result.time[sel][0]
    ref, pos, err = result.reference[sel], result.measured[sel], result.error[sel]
    ref_pp = np.ptp(ref)
    t_div, pos_div, err_div = scope_scales(t[-1], ref_pp, np.ptp(err) if error_pp is None else error_pp)
    mid, err_mid = 0.5 * (ref.max() + ref.min()), 0.5 * (err.max() + err.min())
    offsets = {"12": 1.0, "3": -2.55}          # [div] channel centres: reference and position share one
    x = t / t_div                              # [div]
    with _SCREEN_LOCK:
        screen = _screen()
        screen.traces["2"].set_data(*peak_detect(x, (pos - mid) / pos_div + offsets["12"]))
        screen.traces["1"].set_data(*peak_detect(x, (ref - mid) / pos_div + offsets["12"]))
        screen.traces["3"].set_data(*peak_detect(x, (err - err_mid) / err_div + offsets["3"]))
        _zero_marker(screen.zeros["12"], -mid / pos_div + offsets["12"], "1,2")
        _zero_marker(screen.zeros["3"], -err_mid / err_div + offsets["3"], "3")
        screen.ax.xaxis.set_major_formatter(FixedFormatter([_time_text(i * t_div, t_div) for i in range(11)]))
        screen.unit.set_text(f"t [{'ms' if t_div < 0.1 else 's'}]")
        for text, label in zip(screen.labels, (f"1 ref {_length(pos_div)}/div", f"2 pos {_length(pos_div)}/div",
                                               f"3 err {_length(err_div)}/div", f"{t_div * 1e3:.3g} ms/div")):
            text.set_text(label)
        screen.title.set_text(title)
        screen.subtitle.set_text(f"reference {ref_pp * 1e6:.2f} µm pp" + (f"; the trace of {trace}" if trace else ""))
        return _write(screen.fig, path)


class _Screen:
    """The capture's figure, made once per process and redrawn per capture (its screen, grid, channel labels and
    markers are the same in every capture; making them cost half of drawing them): the black screen of 10 x 8
    divisions in division units, the three traces (`traces`, by channel), the zero markers (`zeros`), the time
    unit, the four scale labels, the title and the subtitle, every one set by `scope_figure`."""

    def __init__(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        fig = self.fig = Figure(figsize=(6.4, 4.6), dpi=DPI, facecolor="#101010")
        FigureCanvasAgg(fig)
        ax = self.ax = fig.subplots()
        fig.subplots_adjust(left=0.07, right=0.965, top=0.86, bottom=0.1)      # room for the last time label
        ax.set_facecolor("black")
        ax.set_xlim(0, 10)
        ax.set_ylim(-4, 4)
        for x in range(11):
            ax.axvline(x, color="#3a3a3a", lw=0.6)
        for y in range(-4, 5):
            ax.axhline(y, color="#3a3a3a", lw=0.6)
        self.traces = {"2": ax.plot([], [], color=CHANNEL_COLOURS["2"], lw=1.1)[0],
                       "1": ax.plot([], [], color=CHANNEL_COLOURS["1"], lw=1.1, dashes=(6, 3))[0],
                       "3": ax.plot([], [], color=CHANNEL_COLOURS["3"], lw=0.8)[0]}
        self.zeros = {c: ax.text(-0.004, 0, "", color=CHANNEL_COLOURS[k], fontsize=10, va="center", ha="right",
                                 family="monospace", fontweight="bold", transform=ax.get_yaxis_transform(),
                                 clip_on=False) for c, k in (("12", "2"), ("3", "3"))}
        ax.set_xticks(range(11))
        ax.tick_params(axis="x", length=0, pad=3, labelcolor="#d0d0d0", labelsize=9)
        ax.set_yticks([])
        self.unit = ax.text(1.0, -0.075, "", transform=ax.transAxes, color="#d0d0d0", fontsize=9, ha="right",
                            va="top")
        self.labels = [ax.text(0.01 + 0.25 * i, 0.012, "", transform=ax.transAxes, color=colour, fontsize=10,
                               family="monospace", bbox={"facecolor": "black", "edgecolor": "none", "pad": 1})
                       for i, colour in enumerate((*CHANNEL_COLOURS.values(), "#d0d0d0"))]
        self.title = fig.suptitle("", color="white", fontsize=12)
        self.subtitle = ax.set_title("", color="#d0d0d0", fontsize=10.5)


@functools.cache
def _screen() -> _Screen:
    """The process's `_Screen` (made at its first capture)."""
    return _Screen()


_SCREEN_LOCK = threading.Lock()


def error_spectrum(time: np.ndarray, error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(f [Hz], amplitude [m]) of `error` [m] on the uniform grid `time` [s]: the one-sided amplitude spectrum
    through a Hann window, scaled so that a sine of amplitude A on a bin reads A (the DC bin left out). scipy's
    FFT: twice numpy's speed on the run's 100001 points (a prime factor of 9091)."""
    from scipy.fft import rfft
    error = np.asarray(error, float) - np.mean(error)
    window = np.hanning(error.size)
    amplitude = 2 * np.abs(rfft(error * window)) / window.sum()
    f = np.fft.rfftfreq(error.size, float(time[1] - time[0]))
    return f[1:], amplitude[1:]


#: Points per decade the spectra are drawn with (`peak_envelope`): finer than the figure's pixels per decade.
SPECTRUM_POINTS_PER_DECADE = 300


def peak_envelope(f: np.ndarray, a: np.ndarray, per_decade: int = SPECTRUM_POINTS_PER_DECADE
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(f, a) of a spectrum on ascending `f` > 0 reduced to at most `per_decade` points per decade: each the
    largest `a` of its log-spaced slice (at its frequency), so no peak is lost; slices of one point pass."""
    slices = np.floor(np.log10(f) * per_decade)
    starts = np.flatnonzero(np.r_[True, slices[1:] != slices[:-1]])
    peaks = np.maximum.reduceat(a, starts)
    at = starts + np.array([np.argmax(a[i:j]) for i, j in zip(starts, np.r_[starts[1:], a.size])])
    return f[at], peaks


#: The error spectra's frequency axis [Hz]: the evaluated window's 1 Hz resolution up to 25 kHz (half the
#: 50 kHz of the traces' 10 us grid would be the end; the DSP's own Nyquist, 5 kHz, sits inside).
SPECTRUM_HZ = (1.0, 25e3)
#: The spectra's layout (`Figure.subplots_adjust`): `Figure.tight_layout`'s at `DPI`, the same for every
#: spectrum (fixed axis, labels and font sizes; only the decades' 10^k labels change), which
#: `tests/test_report_figures.py` holds it to; tight_layout measured the text on every draw.
SPECTRUM_LAYOUT = {"left": 0.1102, "right": 0.9786, "bottom": 0.1708, "top": 0.9003}


def _spectrum(errors: dict[str, tuple[np.ndarray, np.ndarray]], title: str):
    """`spectrum_figure`'s figure, laid out (`SPECTRUM_LAYOUT`), not written."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.4), dpi=DPI)
    for name, (t, e) in errors.items():
        f, a = error_spectrum(t, e)
        keep = (f > 0) & (f <= SPECTRUM_HZ[1])          # from the first bin: 1/window = 0.99999 Hz, the 1 Hz fundamental
        f, a = peak_envelope(f[keep], a[keep])
        ax.loglog(f, a * 1e9, color=_realization_colour(name), lw=0.9, label=name)
    ax.set_xlim(*SPECTRUM_HZ)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("error amplitude [nm]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    from matplotlib.ticker import FuncFormatter
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))      # decades as 1, 10, 100, never 10^2
    ax.legend(fontsize=8)
    _light_minor_ticks(fig)
    fig.subplots_adjust(**SPECTRUM_LAYOUT)
    return fig


def spectrum_figure(errors: dict[str, tuple[np.ndarray, np.ndarray]], title: str, path: Path) -> Path:
    """The error's amplitude spectrum (`error_spectrum`) of each realization on one log-log axis, in its
    `REALIZATION_COLOURS` colour; `errors`: realization -> (time [s], error [m]) over the evaluated window;
    written into `path` (`_save`)."""
    return _save(_spectrum(errors, title), path)


def _zero_marker(marker, level: float, channel: str) -> None:
    """A channel's zero level [div] on its `marker` (a text left of the screen); an arrow at the edge when off
    screen."""
    shown = min(max(level, -3.85), 3.85)
    mark = "\u25b8" if shown == level else ("\u25b4" if level > shown else "\u25be")
    marker.set_y(shown)
    marker.set_text(f"{channel}{mark}")


#: The budget chart's colours, by what a variant does to the pp error against the as-built bar.
BUDGET_COLOURS = {"as built": "#555555", "lower": "#2a9d4b", "higher": "#c0392b"}


def _bar_text(value: float) -> str:
    """A bar's value [nm] as read: "81.2", "126", "1028" (never "1.03e+03")."""
    return f"{value:.1f}" if value < 100 else f"{value:.0f}"


def bar_chart(labels: list[str], groups: dict[str, list[float | None]], title: str, xlabel: str,
              path: Path, baseline: str | None = None) -> Path:
    """Horizontal bars, one panel per label (e.g. error budget: experiment x variant), each panel on its
    own linear axis from 0 (so that 81 and 126 read apart); a None value draws no bar and leaves no gap.
    With `baseline` (a group's name, e.g. "as built") its bar is grey and drawn as a dashed line across its
    panel, and every other bar is green where it is below it and red where above (`BUDGET_COLOURS`);
    without, each group keeps one colour in every panel. Each bar carries its value; groups with no
    value anywhere are named under the chart."""
    plt = _pyplot()
    names = list(groups)
    colour = variant_colours(names)
    panels = [[(n, groups[n][i]) for n in names if groups[n][i] is not None] for i in range(len(labels))]
    shown = [(i, label, bars) for i, (label, bars) in enumerate(zip(labels, panels)) if bars]
    missing = [n for n in names if all(v is None for v in groups[n])]
    height = 1.1 + sum(0.28 * len(b) + 0.55 for _, _, b in shown) + 0.25 * bool(missing)
    fig, axes = plt.subplots(max(1, len(shown)), 1, squeeze=False, figsize=(9, height), dpi=DPI,
                             gridspec_kw={"height_ratios": [len(b) + 0.9 for _, _, b in shown] or [1]})
    for ax, (i, label, bars) in zip(axes[:, 0], shown):
        ax.set_yticks(np.arange(len(bars)), [n for n, _ in bars], fontsize=8)
        ax.set_ylim(len(bars) - 0.4, -0.6)
        ax.set_xlim(0, 1.18 * max(v for _, v in bars))       # room for the value labels
        ax.set_title(label, loc="left", fontsize=9, fontweight="bold")
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title, fontsize=11)
    notes = []
    if baseline is not None:
        notes.append(f"dashed line and grey bar: {baseline}; green: lower than it; red: higher")
    if missing:
        notes.append("not drawn: " + "; ".join(missing))
    for k, note in enumerate(notes):
        fig.text(0.01, 0.005 + 0.022 * k * 9 / height, note, fontsize=8,
                 color="#a00000" if note.startswith("not drawn") else "#333333")
    fig.tight_layout(rect=(0, 0.035 * len(notes) * 4 / height, 1, 1))   # before the bars: inside their axes,
    for ax, (i, label, bars) in zip(axes[:, 0], shown):                  # they would only cost it time
        base = None if baseline is None else groups[baseline][i]
        def paint(name, value):
            if base is None:
                return colour[name]
            if name == baseline:
                return BUDGET_COLOURS["as built"]
            return BUDGET_COLOURS["lower" if value < base else "higher"]
        drawn = ax.barh(np.arange(len(bars)), [v for _, v in bars], height=0.75, color=[paint(n, v) for n, v in bars])
        ax.bar_label(drawn, [_bar_text(v) for _, v in bars], fontsize=8, padding=3)
        if base is not None:
            ax.axvline(base, color=BUDGET_COLOURS["as built"], ls="--", lw=1)
    return _save(fig, path)


def variant_colours(names: list[str]) -> dict[str, str]:
    """One colour per name, all distinct up to `len(VARIANT_COLOURS)` names, in the order given."""
    return {n: VARIANT_COLOURS[i % len(VARIANT_COLOURS)] for i, n in enumerate(dict.fromkeys(names))}


def plain_ticks(axis) -> None:
    """Tick labels as plain numbers (2, 50, 0.1) on a log axis, never "6x10^0"."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def sweep_figure(x: list[float], series: dict[str, list[float]], xlabel: str, title: str, path: Path,
                 lines: dict[str, float] | None = None, errors: dict[str, list[float]] | None = None) -> Path:
    """Error % against a swept quantity (log-log), one line per realization in its
    `REALIZATION_COLOURS` colour (the first word of a series' name picks it), with ± `errors` [%] (one
    sigma per point) as error bars where given; `lines` are horizontal reference levels [%] drawn dashed
    in their realization's colour."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=DPI)
    for name, values in series.items():
        sigma = (errors or {}).get(name)
        ax.errorbar(x, values, yerr=sigma if sigma and any(sigma) else None, marker="o", label=name,
                    color=_realization_colour(name), capsize=3)
    for name, level in (lines or {}).items():
        ax.axhline(level, color=_realization_colour(name), ls="--", lw=1.3, label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("pp error / pp reference [%]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    plain_ticks(ax.xaxis)
    plain_ticks(ax.yaxis)
    ax.legend()
    _light_minor_ticks(fig)
    fig.tight_layout()
    return _save(fig, path)


def _realization_colour(name: str) -> str:
    first = name.split()[0].split("@")[0] if name.split() else name
    return REALIZATION_COLOURS.get(first, "#333333")
