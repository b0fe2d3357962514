"""What every Liu et al. experiment shares: summary rows, verdicts, figures (its outcome: `compare.cases.experiments.Outcome`)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from piezo_smc.compare.liu.sets import LiuSet, get_set


def row(experiment: str, realization: str, **values) -> dict:
    """A summary row with the keys every row of the suite has (None where not applicable, and
    in place of a NaN or infinite number, which JSON cannot hold)."""
    base = {"experiment": experiment, "realization": realization, "reference_pp_m": None,
            "error_pp_m": None, "error_pct": None, "paper_error_pp_m": None, "paper_error_pct": None}
    finite = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in values.items()}
    return base | finite


def within(value: float | None, target: float, tol: float) -> bool:
    """Verdict: ``|value - target| <= tol`` (False when ``value`` is None: never reached)."""
    return value is not None and abs(value - target) <= tol


#: An exact value closer to its tolerance's edge than this fraction of the tolerance has a fragile verdict
#: (docs/liu.md, "Verdicts: two readings and fragile", rule 3) [-].
FRAGILE_FRACTION = 0.1
#: Standard errors of a seed mean within which the tolerance's edge makes the verdict fragile (rule 1) [-].
FRAGILE_SE = 2.0


def fragile_exact(value: float, target: float, tol: float) -> bool:
    """Rule 3: ``| |value - target| - tol | < FRAGILE_FRACTION tol`` for an exact (noise-free) value."""
    return abs(abs(value - target) - tol) < FRAGILE_FRACTION * tol


def fragile_seeds(values: list[float], target: float, tol: float) -> bool:
    """Rule 1: the seeds disagree on ``|value - target| <= tol``, or an edge ``target +- tol`` lies within
    the mean +- `FRAGILE_SE` standard errors."""
    st = seed_stats(values)
    passes = {abs(v - target) <= tol for v in values}
    return len(passes) > 1 or any(abs(st["mean"] - edge) <= FRAGILE_SE * st["se"] for edge in (target - tol, target + tol))


#: What the spread of a seed ensemble means, as printed.
SPREAD = "+-1 sigma (sample standard deviation over the seeds) and min..max"


def seed_stats(values: list[float]) -> dict:
    """n, mean, std (sample standard deviation), se = std/sqrt(n), min, max of a quantity over seeds
    (the keys of the Yannier part's `ensemble` entries)."""
    v = np.asarray(values, dtype=float)
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return {"n": int(len(v)), "mean": float(v.mean()), "std": std, "se": std / math.sqrt(len(v)),
            "min": float(v.min()), "max": float(v.max())}


def verdict(passes: bool | None, fragile: bool = False) -> str | None:
    """'yes', 'no', 'fragile' (within its uncertainty of the edge) or None (not judged)."""
    return None if passes is None else "fragile" if fragile else "yes" if passes else "no"


def verdict_text(passes: bool | None, fragile: bool = False) -> str:
    """As printed: 'yes', 'no', 'fragile (yes)', 'fragile (no)', '-'."""
    return f"fragile ({yes_no(passes)})" if fragile and passes is not None else yes_no(passes)


def yes_no(flag: bool | None) -> str:
    """'yes' / 'no' / '-' (not judged) for a verdict."""
    return {True: "yes", False: "no", None: "-"}[flag]


def fmt(v, scale: float = 1.0, nd: int = 3) -> str:
    """``v * scale`` with ``nd`` significant digits, 'n/a' for None."""
    return "n/a" if v is None else f"{v * scale:.{nd}g}"


def start(out_dir, parameter_set: str) -> tuple[float, LiuSet, Path]:
    """(start time [s], the set, output folder created) of one experiment; the set is checked
    before anything is written."""
    s = get_set(parameter_set)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return time.perf_counter(), s, out_dir


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported only when a figure is drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Each figure's layout (`Figure.subplots_adjust`, fractions of the figure): every axes inside the box
#: `Figure.tight_layout` gave it at its own resolution on each parameter set's run, full and quick (liu-fig11 with
#: the axes above 0.07 of the height, its figure legend below): the outer edges the tightest of the twelve runs,
#: wspace and hspace the widest axes that fit every run's columns and rows (measured 2026-12-22, docs/liu.md
#: "Speed").  The sets and the quick run move the tick labels by at most 0.18 in (fig13's and fig15's y labels on
#: 'printed-gains', fig14's twin axis on 'preload-12N' and in the quick run); tight_layout measured the text on
#: every draw (~0.24 CPU-s a figure).  `tests/test_liu_figures.py` holds them to tight_layout's.
LAYOUTS = {
    "liu-fig11": {"left": 0.0518, "right": 0.9849, "bottom": 0.1316, "top": 0.9280, "wspace": 0.1392, "hspace": 0.1834},
    "liu-fig12": {"left": 0.0787, "right": 0.9849, "bottom": 0.0732, "top": 0.9145, "wspace": 0.2469, "hspace": 0.2301},
    "liu-fig13": {"left": 0.0987, "right": 0.9850, "bottom": 0.0532, "top": 0.9378, "wspace": 0.2390, "hspace": 0.1592},
    "liu-fig14": {"left": 0.0777, "right": 0.9740, "bottom": 0.0586, "top": 0.9316, "wspace": 0.3248, "hspace": 0.3358},
    "liu-fig15": {"left": 0.0877, "right": 0.9850, "bottom": 0.0488, "top": 0.9430, "wspace": 0.2000, "hspace": 0.3832},
}


def save(fig, out_dir: Path, name: str, title: str) -> Path:
    """Title, lay out (`LAYOUTS`), write ``out_dir/name.png`` and close ``fig``; return the path.

    Log axes' minor ticks drawn light (`compare.report.figures._light_minor_ticks`: the same pixels); written at
    the report's figure resolution `compare.report.figures.DPI` as its palette PNG (`compare.report.figures._save`:
    Agg's pixels, 256 colours), whose pHYs chunk records it: the report shows a figure at its size in inches at
    its display resolution."""
    from piezo_smc.compare.report.figures import _light_minor_ticks, _save

    _light_minor_ticks(fig)
    fig.suptitle(title)
    fig.subplots_adjust(**LAYOUTS[name])
    return _save(fig, Path(out_dir) / f"{name}.png")
