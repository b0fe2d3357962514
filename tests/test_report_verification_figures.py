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
