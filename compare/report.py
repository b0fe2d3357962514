"""summary.json, summary.md and the atomic results/ folder."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any, Iterator


class OutputError(OSError):
    """The output folder cannot be written."""


def package_version() -> str:
    """The installed piezo-smc version."""
    try:
        return metadata.version("piezo-smc")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@contextmanager
def atomic_dir(out: Path) -> Iterator[Path]:
    """Yield a fresh staging folder beside `out`; on success it replaces `out` whole.

    On any exception the staging folder is removed and `out` is left as it was.
    """
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write output folder {out}: {exc.strerror or exc}") from None
    try:
        yield stage
        old = None
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            out.rename(old)
        stage.rename(out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def check_writable(out: Path) -> None:
    """Fail early (before any simulation) when `out` cannot be created or replaced."""
    with atomic_dir(Path(out).with_name(Path(out).name + ".probe")):
        pass
    shutil.rmtree(Path(out).with_name(Path(out).name + ".probe"), ignore_errors=True)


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
    return "-" if v is None else f"{v:.3g}"


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """Paper vs each realization, one line per experiment: pp error [nm] and [%]."""
    realizations = list(dict.fromkeys(r["realization"] for r in rows))
    experiments = list(dict.fromkeys(r["experiment"] for r in rows))
    by = {(r["experiment"], r["realization"]): r for r in rows}
    head = ["experiment", "reference pp [um]", "paper [nm]", "paper [%]"]
    for real in realizations:
        head += [f"{real} [nm]", f"{real} [%]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for exp in experiments:
        first = next(r for r in rows if r["experiment"] == exp)
        paper = next((r for r in rows if r["experiment"] == exp and r["paper_error_pp_m"] is not None), None)
        cells = [exp, f"{first['reference_pp_m'] * 1e6:.2f}",
                 _nm(paper and paper["paper_error_pp_m"]), _pct(paper and paper["paper_error_pct"])]
        for real in realizations:
            r = by.get((exp, real))
            cells += [_nm(r and r["error_pp_m"]), _pct(r and r["error_pct"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
