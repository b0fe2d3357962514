"""Markdown tables, written in one place: every cell escaped, text columns left, numbers right.

Python-Markdown's ``tables`` extension splits a row at every unescaped ``|``, so a
cell such as ``|phi4| >= 9.08`` or a header ``peak |U| [V]`` must carry ``\\|``.
"""

from __future__ import annotations

import re
from typing import Sequence

_NUMBER = re.compile(r"^[\s*~<>=+\-−±]*\d[\d.,\s]*(e[+\-]?\d+)?\s*(%|nm|um|µm|mm|m|V|s|x|\w{0,3})?[\s*]*(\(.*\))?$")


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
