"""The Liu figures' fixed layouts (`compare.liu.common.LAYOUTS`) against what `Figure.tight_layout` gives the same
figure: no axes reaching past tight_layout's box by more than a pixel (text would overlap or be cut), none leaving
more than `SLACK` of it unused."""

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu.common import LAYOUTS

#: Unused room a fixed layout may leave against tight_layout's [in]: the parameter sets and the quick run move the
#: tick labels by up to 0.18 in (`LAYOUTS`), so one run's figure has that much room another needs.
SLACK = 0.18
#: The share of the height below the axes each figure keeps for a figure legend (liu-fig11's), as tight_layout's
#: ``rect`` had it [-].
LEGEND_BOTTOM = {"liu-fig11": 0.07}


def layout_problems(fig, name: str, slack: float = SLACK) -> list[str]:
    """What is wrong with `fig`'s fixed layout against tight_layout's from matplotlib's default layout (how the
    figures were laid out before): an axes [in] past tight_layout's box by more than a pixel, or `slack` inside it."""
    import matplotlib as mpl
    w, h = fig.get_size_inches()
    fixed = [ax.get_position().extents * (w, h, w, h) for ax in fig.axes]
    fig.subplots_adjust(**{k: mpl.rcParams[f"figure.subplot.{k}"]
                           for k in ("left", "right", "bottom", "top", "wspace", "hspace")})
    fig.tight_layout(rect=(0.0, LEGEND_BOTTOM.get(name, 0.0), 1.0, 1.0))
    tight = [ax.get_position().extents * (w, h, w, h) for ax in fig.axes]
    problems = []
    for i, (f, t) in enumerate(zip(fixed, tight)):
        over = np.r_[t[:2] - f[:2], f[2:] - t[2:]]                    # > 0: the fixed axes reaches past tight's
        if over.max() > 1 / fig.dpi or -over.min() > slack:
            problems.append(f"{name} axes {i}: fixed {np.round(f, 3)} in vs tight_layout {np.round(t, 3)} in")
    return problems


def checked_runs(monkeypatch, tmp_path, quick: bool, parameter_set: str = liu.PAPER_SETS[0]) -> dict[str, list[str]]:
    """Run the four Liu experiments with each figure checked (`layout_problems`) instead of written."""
    from piezo_smc.compare.report import figures

    found = {}

    def check(fig, path):
        found[path.stem] = layout_problems(fig, path.stem)
        figures._pyplot().close(fig)
        return path

    monkeypatch.setattr(figures, "_save", check)
    for run in (liu.run_fig11, liu.run_fig13, liu.run_fig14, liu.run_fig15):
        run(tmp_path, parameter_set, quick=quick)
    return found


@pytest.mark.parametrize("quick", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_fixed_layouts_are_tight_layout_s_on_the_default_set(monkeypatch, tmp_path, quick):
    """The default set's five figures, quick and (slow) as `piezo-smc run` draws them."""
    found = checked_runs(monkeypatch, tmp_path, quick)
    assert sorted(found) == sorted(LAYOUTS)
    assert not any(found.values()), found
