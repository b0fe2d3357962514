"""The verification figures: the loop-gain plot with its margins listed and M_s at the rule's worst gain, and a
Monte Carlo histogram whose few draws still show as bars beside the spec line."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from piezo_smc.circuits.loop_gain import margins
from piezo_smc.compare.report.html import display_size
from piezo_smc.compare.report.verification import HISTOGRAM_BINS, _bins, _phase_crossing, bode_figure


def _loop(f: np.ndarray, k: float) -> np.ndarray:
    """A type-1 loop with two poles, k / (s (1 + s/w1) (1 + s/w2)): one gain and one phase crossover."""
    s = 2j * np.pi * f
    return k / (s * (1 + s / (2 * np.pi * 3e3)) * (1 + s / (2 * np.pi * 2e4)))


def test_the_gain_margin_is_read_at_the_phase_crossover():
    f = np.logspace(0, 6, 6001)
    L = _loop(f, 2 * np.pi * 1.5e3)
    m = margins(f, L)
    fg = _phase_crossing(f, L, m.gm_up_db)
    w1, w2 = 2 * np.pi * 3e3, 2 * np.pi * 2e4
    step = f[1] / f[0] - 1                                                    # the grid's relative spacing
    assert fg == pytest.approx(np.sqrt(w1 * w2) / (2 * np.pi), rel=step)     # arg L = -180 deg at sqrt(w1 w2)


def test_the_loop_gain_plot_is_drawn_at_2x(tmp_path):
    f = np.logspace(0, 6, 3001)
    curves = {name: (f, _loop(f, k), _loop(f, k), margins(f, _loop(f, k)))
              for name, k in (("a=0", 2 * np.pi * 1.5e3), ("a=A", 2 * np.pi * 2.2e3))}
    path = bode_figure(tmp_path / "bode.png", curves, "tl07x", 2.0)
    with Image.open(path) as image:
        assert image.size == tuple(2 * v for v in display_size(path.read_bytes())) == (2200, 1160)


def test_a_few_draws_beside_a_far_spec_line_still_show_as_bars():
    """Three draws within 0.02 nm, the spec line 20 nm away: every bin is 1/40 of the axis (0.5 nm), not 1/20
    of the draws' own spread (0.001 nm, a bar no wider than a hair line)."""
    pp = np.array([50.01, 50.02, 50.03])
    edges = _bins(pp, (50.0, 70.0))
    span = edges[-1] - edges[0]
    assert edges[0] <= 50.0 and edges[-1] >= 70.0 and len(edges) == HISTOGRAM_BINS + 1
    assert np.diff(edges) == pytest.approx(np.full(HISTOGRAM_BINS, span / HISTOGRAM_BINS))
    assert np.histogram(pp, edges)[0].sum() == 3


def test_three_monte_carlo_draws_show_as_bars(tmp_path):
    """`verify --monte-carlo 3`: three draws within 0.02 nm of each other, the spec line 20 nm away. The first
    panel (no legend patch in its colour) holds visible blue bars: at least a bar's worth of pixels."""
    from piezo_smc.compare.cases.acceptance import BRACKET_KEYS, ERROR_SPEC, FIXED_ROWS, MC_EXPERIMENTS, MonteCarlo
    from piezo_smc.compare.report.verification import montecarlo_figure

    def draw(label, pp):
        return {"label": label, "ok": True, "stable": True, **{f"pp_{e}": pp for e in MC_EXPERIMENTS},
                **{f"pm_deg_{k}": 40.0 + 100 * (pp - 50e-9) * 1e9 for k in BRACKET_KEYS}}
    rows = [draw(f"fixed {k}", 50e-9) for k in range(FIXED_ROWS)] + [draw(f"draw {k}", (50 + 0.01 * k) * 1e-9)
                                                                      for k in (1, 2, 3)]
    path = montecarlo_figure(tmp_path / "mc.png", MonteCarlo(rows, [], 0.0, [], {}))
    assert ERROR_SPEC >= 10e-9                                   # the spec line sits far from the draws
    with Image.open(path) as image:
        rgb = np.asarray(image.convert("RGB"), float)
    panel = rgb[:, : rgb.shape[1] // (len(MC_EXPERIMENTS) + 1)]
    blue = np.linalg.norm(panel - np.array([31, 119, 180]), axis=2) < 40     # matplotlib's tab:blue
    width = panel.shape[1] * 0.8 / HISTOGRAM_BINS                             # one bin of the axis [px], about
    assert blue.sum() > 5 * width, blue.sum()



def _fits(curves: dict) -> list[str]:
    """`_fits_tight_layout` of the Bode figure of `curves`."""
    from test_report_figures import _fits_tight_layout
    from piezo_smc.compare.report.figures import _pyplot
    from piezo_smc.compare.report.verification import _bode
    from piezo_smc.laws.design_rule import DesignRule
    rule = DesignRule()
    fig = _bode(curves, "tl07x", rule.max_sensitivity, rule.gain_headroom)
    problems = _fits_tight_layout(fig)
    _pyplot().close(fig)
    return problems


def test_the_loop_gain_plot_s_fixed_layout_is_tight_layout_s():
    """On a loop of the run's shape (|L| from 64 dB, one crossover near 1.5 kHz; every axis limit and text but the
    top of |L| and the numbers listed is fixed): `BODE_LAYOUT` holds the text as tight_layout would."""
    f = np.logspace(0, 6, 3001)
    curves = {name: (f, _loop(f, k), _loop(f, k), margins(f, _loop(f, k)))
              for name, k in (("a=0", 2 * np.pi * 1.5e3), ("a=0.40648", 2 * np.pi * 2.2e3))}
    problems = _fits(curves)
    assert not problems, problems


@pytest.mark.ngspice
def test_the_loop_gain_plot_s_fixed_layout_on_the_run_s_curves():
    """On the curves `piezo-smc run` draws (the shipped design's circuit, ngspice .ac, both brackets; |L| from
    95-99 dB and its numbers listed in the box): `BODE_LAYOUT` holds the text as tight_layout would."""
    from piezo_smc.circuits.loop_gain import brackets, circuit_loop_gain, ideal_loop_gain
    from piezo_smc.circuits.opamps import BOARD_OPAMP
    from piezo_smc.laws.smc_dob import DesignSpec, design
    from piezo_smc.plants.pea import PlantParams
    plant = PlantParams()
    gains = design(plant, DesignSpec())
    curves = {}
    for name, pl in brackets(plant).items():
        f, L = circuit_loop_gain(pl, gains, BOARD_OPAMP)
        curves[name] = (f, L, ideal_loop_gain(pl, gains, f), margins(f, L))
    problems = _fits(curves)
    assert not problems, problems
