"""What every Liu et al. experiment shares: summary rows, verdicts, figures (its outcome: `compare.cases.experiments.Outcome`)."""

from __future__ import annotations

import math
import time
from pathlib import Path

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


def save(fig, out_dir: Path, name: str, title: str) -> Path:
    """Title, lay out, write ``out_dir/name.png`` and close ``fig``; return the path."""
    plt = pyplot()
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(out_dir) / f"{name}.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
