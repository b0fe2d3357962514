"""Markdown tables, written in one place: every cell escaped, text columns left, numbers right.

Python-Markdown's ``tables`` extension splits a row at every unescaped ``|``, so a
cell such as ``|phi4| >= 9.08`` or a header ``peak |U| [V]`` must carry ``\\|``.
"""

from __future__ import annotations

import re
from typing import Sequence

from piezo_smc.compare.cases.rows import RunRow

_FIGURE = r"\d[\d.,\s]*(e[+\-]?\d+)?"
_NUMBER = re.compile(rf"^[\s*~<>=+\-−±]*{_FIGURE}(±\s*{_FIGURE})?\s*(%|nm|um|µm|mm|m|V|s|x|\w{{0,3}})?[\s*]*(\(.*\))?$")


def escape(cell: object) -> str:
    """`cell` as text safe inside a markdown table cell (pipes escaped, no line breaks)."""
    text = "" if cell is None else str(cell)
    return text.replace("\\|", "|").replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def _is_number(text: str) -> bool:
    return bool(text.strip()) and bool(_NUMBER.match(text.strip()))


def md_table(headers: Sequence[object], rows: Sequence[Sequence[object]], align: str | None = None) -> str:
    """A markdown table. `align` is one letter per column, ``l`` or ``r``; by default a column
    whose non-empty cells all read as numbers (units allowed) is right-aligned, others left."""
    head = [escape(h) for h in headers]
    body = [[escape(c) for c in r] for r in rows]
    if any(len(r) != len(head) for r in body):
        raise ValueError("md_table: every row needs one cell per header")
    if align is None:
        align = "".join("r" if any(r[i].strip() for r in body) and all(_is_number(r[i]) or not r[i].strip()
                                                                        or r[i].strip() == "-" for r in body)
                        else "l" for i in range(len(head)))
    if len(align) != len(head) or set(align) - {"l", "r"}:
        raise ValueError(f"md_table: align must be one of l/r per column, got {align!r}")
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(rule) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- values in cells
def pct(value: float | None) -> str:
    """A percentage with 3 significant digits, trailing zeros kept and no bare point ("201", "0.500")."""
    return "-" if value is None else f"{value:#.3g}".rstrip(".")


def nm(value: float | None) -> str:
    """A length [m] in nanometres with one decimal."""
    return "-" if value is None else f"{value * 1e9:.1f}"


def spread(row: RunRow, key: str, scale: float, digits: int, extremes: bool = False) -> str:
    """The row's figure `key` scaled, as "mean ± sigma" when the row carries an ensemble of more than one
    run, with " (min..max)" when `extremes`; the plain value otherwise ("-" when missing)."""
    stats = row.stat(key)
    if stats is None:
        value = getattr(row, key)
        return "-" if value is None else f"{value * scale:.{digits}f}"
    text = f"{stats.mean * scale:.{digits}f} ± {stats.std * scale:.{digits}f}"
    if extremes:
        text += f" ({stats.min * scale:.{digits}f}..{stats.max * scale:.{digits}f})"
    return text


def delay_band(row: RunRow | None) -> str:
    """A DSP row's pp error over its compute delays: "lo..hi nm over 0..1 sample" ("-" without one)."""
    band = row.delay_band if row is not None else None
    if not band or not band.error_pp_m:
        return "-"
    pairs = [(d, e) for d, e in zip(band.delay_samples, band.error_pp_m) if e is not None]
    missing = [d for d, e in zip(band.delay_samples, band.error_pp_m) if e is None]
    unit = "sample" if max(band.delay_samples) <= 1 else "samples"
    note = f"; no design at {', '.join(f'{d:g}' for d in missing)} {unit}" if missing else ""
    if not pairs:
        return note[2:]
    delays, errors = [d for d, _ in pairs], [e for _, e in pairs]
    return (f"{min(errors) * 1e9:.1f}..{max(errors) * 1e9:.1f} nm over "
            f"{min(delays):g}..{max(delays):g} {unit}" + note)


def designs_markdown(rows: Sequence[tuple]) -> str:
    """A table of designs: rows of (label, `DesignSpec`, error coefficient [s^2], the search's best [s^2],
    worst M_s [1], file name, the searched figures at a search bound (e.g. ["gain_scale"]; empty: none))."""
    return md_table(["design", "C = D [Hz]", "tau [ms]", "g [Hz]", "k", "error coefficient [s^2]",
                     "search's best [s^2]", "worst M_s", "at a search bound", "file"],
                    [[label, f"{s.surface_hz:.4g}", f"{s.tau * 1e3:.4g}", f"{s.observer_hz:.4g}", f"{s.gain_scale:.4g}",
                      f"{coefficient:.4g}", f"{searched:.4g}", f"{worst_ms:.4f}",
                      "**" + ", ".join(bound) + "**" if bound else "none", f"`{file}`"]
                     for label, s, coefficient, searched, worst_ms, file, bound in rows])
