"""The results folder: replaced whole, only when every run succeeded, never a folder of someone else's."""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


class OutputError(OSError):
    """The output folder cannot be written."""


#: Written into every results folder: only a folder holding it may be replaced.
MARKER = ".piezo-smc-results"


def check_replaceable(out: Path) -> None:
    """Refuse an `out` that is a file, or a non-empty folder this tool did not write."""
    out = Path(out)
    blocking = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise OutputError(f"output {out}: {blocking} is a file, not a folder; choose another --out")
    if out.is_symlink():
        raise OutputError(f"output {out} is a symbolic link (to {os.readlink(out)}); the folder is replaced "
                          "whole, so give the real folder or a new one as --out")
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {out} exists and is not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise OutputError(f"output folder {out} holds files piezo-smc did not write; it would be replaced "
                          "whole, so choose an empty or new --out")


@contextmanager
def atomic_dir(out: Path) -> Iterator[Path]:
    """Yield a fresh staging folder beside `out`; on success it replaces `out` whole.

    `out` must be missing, empty, or an earlier piezo-smc results folder (it holds
    `MARKER`). On any exception the staging folder is removed and `out` is left as it was.
    """
    out = Path(out)
    check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write output folder {out}: {exc.strerror or exc}") from None
    try:
        yield stage
        (stage / MARKER).write_text("written by piezo-smc; the folder is replaced whole on the next run\n")
        umask = os.umask(0)
        os.umask(umask)
        stage.chmod(0o777 & ~umask)          # mkdtemp makes it 0700; results are for colleagues too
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
    out = Path(out)
    check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(tempfile.mkdtemp(prefix=f".{out.name}.probe.", dir=out.parent))
    except OSError as exc:
        raise OutputError(f"cannot write output folder {out}: {exc.strerror or exc}") from None
