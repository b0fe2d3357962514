"""summary.json and summary.md (the results folder itself: `compare.output`)."""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path
from typing import Any

from compare.metrics import tracking_lost


def package_version() -> str:
    """The installed piezo-smc version."""
    try:
        return metadata.version("piezo-smc")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def write_json(path: Path, rows: list[dict[str, Any]], ngspice: str | None, extra: dict | None = None) -> None:
    """summary.json: {"version", "ngspice", "rows", ...extra}."""
    doc = {"version": package_version(), "ngspice": ngspice, "rows": rows, **(extra or {})}
    path.write_text(json.dumps(doc, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")


def _nm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e9:.1f}"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:#.3g}"


def _by(rows):
    return {(r["experiment"], r["realization"]): r for r in rows}


def _printed(exp: str, paper_row: dict | None) -> tuple[float, float | None, str] | None:
    """(pp [m], % , realization) the paper printed for `exp`, from a row or the registry."""
    if paper_row is not None:
        return paper_row["paper_error_pp_m"], paper_row["paper_error_pct"], paper_row["realization"]
    from compare.experiments import EXPERIMENTS
    e = EXPERIMENTS.get(exp)
    if e is None or e.paper_error_pp is None:
        return None
    return e.paper_error_pp, e.paper_error_pct, e.paper_realization


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """Paper vs each realization, one line per experiment: pp error [nm] and [%].

    `paper` names the realization the paper measured; `sim/paper` divides that
    realization's simulated pp error by the printed one; `dsp/analog` is the
    equal-reference ratio of error percentages.
    """
    realizations = list(dict.fromkeys(r["realization"] for r in rows))
    experiments = list(dict.fromkeys(r["experiment"] for r in rows))
    by = _by(rows)
    head = ["experiment", "reference pp [um]", "paper [nm]", "paper [%]"]
    for real in realizations:
        head += [f"{real} [nm]", f"{real} [%]"]
    head += ["sim/paper", "dsp/analog"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    any_lost = False
    for exp in experiments:
        first = next(r for r in rows if r["experiment"] == exp)
        paper = next((r for r in rows if r["experiment"] == exp and r["paper_error_pp_m"] is not None), None)
        printed = _printed(exp, paper)
        ref_pp = first["reference_pp_m"]
        cells = [exp, "-" if ref_pp is None else f"{ref_pp * 1e6:.2f}",
                 "-" if printed is None else f"{_nm(printed[0])} ({printed[2]})",
                 "-" if printed is None else _pct(printed[1])]
        for real in realizations:
            r = by.get((exp, real))
            lost = r is not None and tracking_lost(r)
            cells += [_nm(r and r["error_pp_m"]) + (" **no tracking**" if lost else ""), _pct(r and r["error_pct"])]
            any_lost = any_lost or lost
        cells.append("-" if paper is None or paper["error_pp_m"] is None
                     else f"{paper['error_pp_m'] / paper['paper_error_pp_m']:.2f}")
        dsp, ana = by.get((exp, "dsp")), by.get((exp, "analog"))
        cells.append(f"{dsp['error_pct'] / ana['error_pct']:.1f}" if dsp and ana else "-")
        lines.append("| " + " | ".join(cells) + " |")
    if any_lost:
        lines.append("\n**no tracking**: the pp error exceeds the reference's own pp, so the loop was unstable or "
                     "saturated and the figure is not a tracking error (check the parameters).")
    return "\n".join(lines) + "\n"


def ratio_markdown(rows: list[dict[str, Any]]) -> str:
    """The paper's headline ratio ("almost 18 times") next to ours, across and at equal amplitude."""
    by = _by(rows)
    dsp6, ana8 = by.get(("yannier-fig6", "dsp")), by.get(("yannier-fig8", "analog"))
    if not (dsp6 and ana8):
        return ""
    lines = ["## DSP vs analog: the headline ratio\n",
             "The paper's \"almost 18 times better\" divides the DSP's 2.5 % at 4.5 um (Fig. 6) by the analog "
             "circuit's 0.14 % at 35.69 um (Fig. 8): different amplitudes. Both ratios, paper and simulated:\n",
             "| ratio | paper | simulated |", "|---|---|---|",
             f"| DSP fig6 % / analog fig8 % (the paper's) | {2.5 / 0.14:.1f} | "
             f"{dsp6['error_pct'] / ana8['error_pct']:.1f} |"]
    for exp in ("yannier-fig6", "yannier-fig7", "yannier-fig8"):
        d, a = by.get((exp, "dsp")), by.get((exp, "analog"))
        if d and a:
            lines.append(f"| DSP % / analog % at equal reference, {exp} | - | {d['error_pct'] / a['error_pct']:.1f} |")
    return "\n".join(lines) + "\n"
