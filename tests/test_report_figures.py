"""The report's figures: captures over the whole screen, distinct colours, plain tick labels, small PNGs."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from piezo_smc.compare.report.html import display_size
from piezo_smc.compare.report.figures import (REALIZATION_COLOURS, bar_chart, plain_ticks, scope_figure, scope_scales,
                                              sweep_figure, variant_colours, _realization_colour)
from piezo_smc.laws.result import TrackingResult


def test_the_capture_fills_all_ten_divisions():
    t_div, pos_div, err_div = scope_scales(1.75, 35.6e-6, 52e-9)        # fig9: 1.75 s evaluated
    assert 10 * t_div == pytest.approx(1.75)
    assert pos_div == pytest.approx(10e-6) and 35.6e-6 / pos_div <= 3.6  # 1-2-5, fits its divisions
    assert err_div == pytest.approx(50e-9) and 52e-9 / err_div <= 2.2


def test_a_capture_is_a_small_palette_png(tmp_path):
    t = np.arange(0, 1.3, 1e-5)
    ref = 2.25e-6 * (1 - np.cos(2 * np.pi * t))
    noise = np.random.default_rng(1).normal(0, 10e-9, t.size)
    result = TrackingResult(t, ref, ref - 20e-9, ref - 20e-9 + noise, 0 * t)
    path = scope_figure(result, "test", 0.3, tmp_path / "scope.png", 110e-9)
    with Image.open(path) as image:
        assert image.mode == "P" and image.size == (1280, 920)          # drawn at 2x ...
    assert display_size(path.read_bytes()) == (640, 460)               # ... of the page's size
    assert path.stat().st_size < 60_000


def test_a_capture_drawn_after_another_is_the_same_image(tmp_path):
    """The captures share one figure per process (`_Screen`): a capture drawn after one of another scale, time base,
    title and trace label is the same PNG, byte for byte, as when drawn first."""
    t = np.arange(0, 1.3, 1e-5)
    ref = 2.25e-6 * (1 - np.cos(2 * np.pi * t))
    noise = np.random.default_rng(1).normal(0, 10e-9, t.size)
    first = scope_figure(TrackingResult(t, ref, ref, ref + noise, 0 * t), "one", 0.3, tmp_path / "a.png", 110e-9)
    big = TrackingResult(t[:20000], 40 * ref[:20000], 0 * t[:20000], 40 * ref[:20000] - 3e-6, 0 * t[:20000])
    scope_figure(big, "another title", 0.0, tmp_path / "b.png", trace="noise seed 7")
    again = scope_figure(TrackingResult(t, ref, ref, ref + noise, 0 * t), "one", 0.3, tmp_path / "c.png", 110e-9)
    assert first.read_bytes() == again.read_bytes() != (tmp_path / "b.png").read_bytes()


def test_an_experiment_s_captures_share_one_error_scale(tmp_path):
    """Two captures of one experiment, errors 20 nm and 400 nm pp: both drawn on the scale that holds 400 nm
    (the error trace of the small one spans 1/20 of the large one's divisions, not the same height)."""
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.report.build import error_spans
    t = np.arange(0, 1.5, 1e-5)
    ref = EXPERIMENTS["yannier-fig6"].reference(t)
    results = [TrackingResult(t, ref, ref + e * np.sin(9 * t), ref + e * np.sin(9 * t), 0 * t) for e in (10e-9, 200e-9)]
    spans = error_spans([(EXPERIMENTS["yannier-fig6"], real, r) for real, r in zip(("ideal", "dsp"), results)])
    assert spans == {"yannier-fig6": pytest.approx(400e-9, rel=1e-3)}
    assert scope_scales(1.0, 4.5e-6, spans["yannier-fig6"])[2] == pytest.approx(200e-9)


def test_every_variant_has_its_own_colour():
    names = ["as built", "ideal ADC", "ideal DAC", "no compute delay", "100 kHz", "noise-free sensor",
             "circuit's gains, unretuned", "one-factor retune", "ideal op-amps", "HV amplifier 10x", "x"]
    colours = variant_colours(names)
    assert len(set(colours.values())) == len(names)


def test_budget_chart_draws_what_it_has(tmp_path):
    path = bar_chart(["fig6 dsp", "fig8 analog"], {"as built": [104.0, 50.0], "ideal ADC": [105.0, None],
                                                  "ideal op-amps": [None, 49.0], "lost": [None, None]},
                     "budget", "pp error [nm]", tmp_path / "b.png")
    with Image.open(path) as image:
        assert image.size[0] == 1800


def test_log_ticks_read_as_plain_numbers():
    from piezo_smc.compare.report.figures import _pyplot
    plt = _pyplot()
    fig, ax = plt.subplots()
    ax.loglog([5, 200], [0.4, 40])
    plain_ticks(ax.xaxis)
    plain_ticks(ax.yaxis)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    plt.close(fig)
    assert labels and all(label.replace(".", "").isdigit() for label in labels), labels
    assert "10" in labels and "0.5" in labels


def test_sweep_colours_follow_the_realization():
    assert _realization_colour("analog circuit at 1 Hz") == _realization_colour("analog") == REALIZATION_COLOURS["analog"]
    assert _realization_colour("dsp@1Hz") == REALIZATION_COLOURS["dsp"]


def test_sweep_figure_with_a_reference_line(tmp_path):
    path = sweep_figure([5, 10, 20], {"dsp": [2.5, 1.1, 0.6]}, "rate [kHz]", "t", tmp_path / "s.png",
                        {"analog circuit at 1 Hz": 0.46})
    assert path.stat().st_size > 5_000


def test_traces_csv_is_every_tenth_sample_in_si_units(tmp_path):
    """What the csv module reads back: the header's columns, every 10th sample, 9 significant digits."""
    import csv
    t = np.arange(0, 0.01, 1e-5)
    ref = 1e-6 * np.sin(2 * np.pi * 50 * t)
    result = TrackingResult(t, ref, ref - 3e-9, ref - 3e-9 + 1e-10 * np.cos(t * 1e4), -0.5 + 100 * t)
    result.to_csv(tmp_path / "run.csv")
    with (tmp_path / "run.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "reference_m", "position_m", "measured_m", "error_m", "control_V"]
    values = np.array(rows[1:], dtype=float)
    assert values.shape == (100, 6)
    expected = np.column_stack([t, ref, result.position, result.measured, result.error, result.control])[::10]
    np.testing.assert_allclose(values, expected, rtol=1e-8, atol=0)
    assert rows[2][0] == "0.0001" and rows[1][5] == "-0.5"


def test_the_error_spectrum_reads_a_sine_s_amplitude():
    """A 20 nm sine at 7 Hz and a 3 nm one at 300 Hz on a 1 s window (bin-centred): the spectrum reads 20 and 3 nm
    at their bins (Hann's amplitude correction), and far less between them (Hann's sidelobes)."""
    from piezo_smc.compare.report.figures import error_spectrum
    t = np.arange(0, 1.0, 1e-5)
    f, a = error_spectrum(t, 20e-9 * np.sin(2 * np.pi * 7 * t) + 3e-9 * np.cos(2 * np.pi * 300 * t) + 5e-9)
    assert f[0] == pytest.approx(1.0)
    assert a[f == 7][0] == pytest.approx(20e-9, rel=1e-6) and a[f == 300][0] == pytest.approx(3e-9, rel=1e-6)
    between = (f > 20) & (f < 280)
    assert a[between].max() < 1e-3 * 3e-9


def test_the_spectra_share_one_axis(tmp_path):
    from piezo_smc.compare.report.figures import spectrum_figure
    t = np.arange(0, 1.0, 1e-5)
    path = spectrum_figure({r: (t, k * 1e-9 * np.sin(2 * np.pi * 7 * t)) for k, r in enumerate(REALIZATION_COLOURS, 1)},
                           "spectra", tmp_path / "s.png")
    with Image.open(path) as image:
        assert image.size == (1400, 680) and display_size(path.read_bytes()) == (700, 340)


def test_the_spectrum_s_envelope_keeps_every_peak():
    from piezo_smc.compare.report.figures import peak_envelope
    f = np.arange(1.0, 25001.0)
    a = np.random.default_rng(3).random(f.size)
    a[[4, 999, 17000]] = [5.0, 7.0, 9.0]                              # peaks at 5 Hz, 1 kHz, 17 kHz
    fe, ae = peak_envelope(f, a, per_decade=100)
    assert fe.size <= 100 * np.log10(25000) + 2 and np.all(np.diff(fe) > 0)
    assert {(5.0, 5.0), (1000.0, 7.0), (17001.0, 9.0)} <= set(zip(fe, ae))
    assert np.array_equal(fe[:9], f[:9])                              # below 10 Hz every bin is its own slice


def test_peak_detect_keeps_every_extreme_in_two_points_a_column():
    from piezo_smc.compare.report.figures import peak_detect
    t = np.arange(100_003) * 1e-5
    y = np.random.default_rng(5).normal(size=t.size)
    y[[17, 50_000, 100_002]] = [9.0, -9.0, 8.0]                       # spikes, one in the remainder
    tp, yp = peak_detect(t, y, columns=1000)
    assert tp.size <= 2 * 1000 + 2 and np.all(np.diff(tp) > 0)
    assert yp.max() == 9.0 and yp.min() == -9.0 and 8.0 in yp
    k = t.size // 1000                                               # every column's own extremes are kept
    assert np.isin(y[:1000 * k].reshape(1000, k).max(axis=1), yp).all()


def _fits_tight_layout(fig, slack: float = 0.12) -> list[str]:
    """What is wrong with `fig`'s fixed layout against the one `Figure.tight_layout` gives it from matplotlib's
    default layout (as the figures were laid out before): an axes (in inches) reaching past tight_layout's box by
    more than a pixel (text would overlap or be cut), or leaving more than `slack` [in] of it unused."""
    import matplotlib as mpl
    w, h = fig.get_size_inches()
    fixed = [ax.get_position().extents * (w, h, w, h) for ax in fig.axes]
    fig.subplots_adjust(**{k: mpl.rcParams[f"figure.subplot.{k}"]
                           for k in ("left", "right", "bottom", "top", "wspace", "hspace")})
    fig.tight_layout()
    tight = [ax.get_position().extents * (w, h, w, h) for ax in fig.axes]
    pixel = 1 / fig.dpi
    problems = []
    for i, (f, t) in enumerate(zip(fixed, tight)):
        over = np.r_[t[:2] - f[:2], f[2:] - t[2:]]                    # > 0: the fixed axes reaches past tight's
        if over.max() > pixel or -over.min() > slack:
            problems.append(f"axes {i}: fixed {np.round(f, 3)} in vs tight_layout {np.round(t, 3)} in")
    return problems


@pytest.mark.parametrize("nm", [1e-2, 1.0, 1e3])
def test_the_spectrum_s_fixed_layout_is_tight_layout_s(nm):
    """Spectra whose decades run from 10^-8 to 10^3 nm (the y labels' widths: exponents of one digit, which every
    run's spectra have): `SPECTRUM_LAYOUT` holds the text as tight_layout would."""
    from piezo_smc.compare.report.figures import _pyplot, _spectrum
    t = np.arange(0, 1.0, 1e-5)
    rng = np.random.default_rng(2)
    errors = {r: (t, nm * 1e-9 * (np.sin(2 * np.pi * 7 * t) + 10 ** k * rng.normal(size=t.size)))
              for k, r in enumerate(REALIZATION_COLOURS, -3)}
    fig = _spectrum(errors, "yannier-fig11: error amplitude spectrum of each realization (the captures' draw)")
    problems = _fits_tight_layout(fig)
    _pyplot().close(fig)
    assert not problems, problems


def test_the_frequency_figures_fixed_layouts_are_tight_layout_s():
    """On the frozen designs' curves (what the run draws; the ngspice points left out: they sit inside the axes)
    and a step of the run's height with 45 % overshoot: each `LAYOUTS` holds the text as tight_layout would."""
    from piezo_smc.compare.report import frequency as words
    from piezo_smc.compare.report.figures import _pyplot
    from piezo_smc.compare.run import frequency as fr
    from piezo_smc.laws.design_rule import DesignRule
    _, curves = fr._frequency_domain()
    names, rule = (fr.CIRCUIT_DESIGN, fr.DSP_DESIGN), DesignRule()
    t = np.linspace(0.0, fr.STEP_RUN, 25001)
    rise = np.clip(t - fr.STEP_AT, 0, None)
    steps = {r: (t, fr.STEP_HEIGHT * (1 - np.exp(-rise / tau) * np.cos(rise / tau)) * (t >= fr.STEP_AT))
             for r, tau in (("ideal", 1e-3), ("analog", 1.2e-3), ("dsp", 2e-3))}
    figures = {"bode": words._bode(curves, {}, names, (1 / rule.gain_headroom, rule.gain_headroom)),
               "nyquist": words._nyquist(curves, names, rule.max_sensitivity),
               "sensitivity": words._sensitivity(curves, names, rule.max_sensitivity),
               "step": words._step(steps, fr.STEP_HEIGHT, fr.STEP_AT)}
    problems = {kind: _fits_tight_layout(fig) for kind, fig in figures.items()}
    for fig in figures.values():
        _pyplot().close(fig)
    assert not any(problems.values()), problems


@pytest.mark.parametrize("grid", [{"alpha": 0.3}, {"lw": 1.5, "c": "#2ca02c"}, {"linewidth": 0.4, "color": "k"}])
def test_light_minor_ticks_draw_matplotlib_s_pixels(tmp_path, grid):
    """A log-log axis with a minor grid (two decades and a half on x, four on y), its style given by long or short
    names (`grid`): its minor ticks as `_light_minor_ticks` draws them give the PNG matplotlib's own ticks give,
    byte for byte."""
    from piezo_smc.compare.report.figures import DPI, _light_minor_ticks, _pyplot, _save
    plt = _pyplot()
    paths = []
    for light in (False, True):
        fig, ax = plt.subplots(figsize=(4, 3), dpi=DPI)
        ax.loglog([3, 700], [0.02, 300], color="#d62728")
        ax.set_xlim(2, 900)
        ax.grid(True, which="both", **grid)
        if light:
            _light_minor_ticks(fig)
            assert not ax.xaxis.get_minorticklocs().size                # matplotlib's minor ticks are gone
        fig.subplots_adjust(left=0.15, bottom=0.15)
        paths.append(_save(fig, tmp_path / f"{light}.png"))
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_the_spectrum_figure_keeps_the_references_fundamental():
    """A run's window of 100001 points at 10 us has bins at k x 0.99999 Hz: the drawn curve starts at the first,
    where a 1 Hz reference's error sits, not at the second (1.99998 Hz) that a ">= 1 Hz" cut would leave."""
    from piezo_smc.compare.report.figures import _pyplot, _spectrum
    t = np.arange(100001) * 1e-5
    fig = _spectrum({"ideal": (t, 40e-9 * np.sin(2 * np.pi * t / (t.size * 1e-5)))}, "spectra")
    f = fig.axes[0].lines[0].get_xdata()
    _pyplot().close(fig)
    assert f[0] == pytest.approx(1 / (t.size * 1e-5), rel=1e-9)
