"""The results folder: built beside `--out`, swapped in whole when every run succeeded, never someone else's.

`atomic_dir(out)` does everything, in this order, before the caller simulates anything:

1. refuses an `out` that is a file, a symbolic link, a mount point, the current folder
   (or one above it), a name too long for its staging folder, or a folder holding
   anything the manifest `MARKER` does not list with its size and SHA-256;
2. takes the lock ``.NAME.lock`` beside `out` (``fcntl.flock``): a second run on the same
   `out` is *refused* at once (exit 2), it does not wait;
3. removes staging folders left by a run that was killed (only a dead run leaves them,
   since a live one holds the lock), then creates this run's ``.NAME.stage-XXXXXXXX``.

When the caller's block ends normally the manifest is written and the staging folder
is exchanged with `out` in one `renameat2(RENAME_EXCHANGE)` (two renames where the
file system has no exchange); on any exception the staging folder is removed and `out`
is left as it was. Every OSError is one `OutputError` line naming the path and the cause.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import glob
import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from piezo_smc.compare.console import check_interrupt


class OutputError(OSError):
    """The output folder cannot be written (the message is one line: the path and the cause)."""


#: The manifest written into every results folder: every file and folder piezo-smc wrote there.
MARKER = ".piezo-smc-results"
_STAGE, _OLD, _LOCK = ".stage-", ".old-", ".lock"
#: bytes the staging folder's name adds to `out`'s: "." + ".stage-" + 8 random characters
_NAME_EXTRA = 1 + len(_STAGE) + 8


def _cause(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _checked_path(out: Path) -> None:
    """Refuse an `out` whose path cannot hold a replaceable folder."""
    whole = Path(os.path.abspath(out))
    parent = next(p for p in (whole.parent, *whole.parent.parents) if p.exists())
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    size = len(whole.name.encode())
    if size + _NAME_EXTRA > name_max:
        raise OutputError(f"output {out}: the folder name is {size} bytes; at most {name_max - _NAME_EXTRA} fit "
                          f"here (its staging folder beside it adds {_NAME_EXTRA} to the {name_max}-byte limit)")
    blocking = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise OutputError(f"output {out}: {blocking} is a file, not a folder; choose another --out")
    if out.is_symlink():
        raise OutputError(f"output {out} is a symbolic link (to {os.readlink(out)}); the folder is replaced "
                          "whole, so give the real folder or a new one as --out")
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {out} exists and is not a folder; choose another --out")
    real = out.resolve()
    if real == Path.cwd() or real in Path.cwd().parents:
        raise OutputError(f"output {out} is the current folder (or holds it); the folder is replaced whole, "
                          "so give a subfolder such as --out results")
    if out.is_dir() and os.path.ismount(out):
        raise OutputError(f"output {out} is a mount point; the folder is replaced whole by a rename, so give a "
                          "folder inside it")


def _checked(out: Path) -> None:
    """`_checked_path`, with any OSError of looking at the path (ENAMETOOLONG, EACCES...) as one line."""
    try:
        _checked_path(out)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"output {out}: {_cause(exc)}{f' ({exc.filename})' if exc.filename else ''}") from None


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _contents(folder: Path) -> tuple[list[str], list[str]]:
    """(folders, files) under `folder`, as sorted POSIX paths relative to it (the manifest excluded)."""
    def unreadable(exc: OSError):
        raise OutputError(f"cannot read {exc.filename}: {_cause(exc)}; piezo-smc checks every file of the old "
                          "results before replacing them") from None
    folders, files = [], []
    for root, dirs, names in os.walk(folder, onerror=unreadable):
        rel = Path(root).relative_to(folder)
        folders += [(rel / d).as_posix() for d in dirs]
        files += [(rel / n).as_posix() for n in names if (rel / n).as_posix() != MARKER]
    return sorted(folders), sorted(files)


def write_manifest(folder: Path) -> None:
    """Write `MARKER` into `folder`: every folder and file in it, files with size [bytes] and SHA-256."""
    folders, files = _contents(folder)
    doc = {"written_by": "piezo-smc", "note": "the folder is replaced whole on the next run; a file not "
           "listed here (or changed since) makes piezo-smc refuse to replace it",
           "folders": folders,
           "files": {f: {"size": (folder / f).stat().st_size, "sha256": _sha256(folder / f)} for f in files}}
    (folder / MARKER).write_text(json.dumps(doc, indent=1) + "\n")


def _foreign(out: Path) -> str | None:
    """What in the existing folder `out` piezo-smc did not write (None: nothing; it may be replaced)."""
    try:
        if not any(out.iterdir()):
            return None
    except OSError as exc:
        raise OutputError(f"cannot read output folder {out}: {_cause(exc)}; piezo-smc checks every file of the "
                          "old results before replacing them") from None
    try:
        doc = json.loads((out / MARKER).read_text())
        listed, known = set(doc["folders"]), dict(doc["files"])
    except FileNotFoundError:
        return "files (it has no manifest " + MARKER + ")"
    except (OSError, ValueError, KeyError, TypeError):
        return f"files (its manifest {MARKER} is not one piezo-smc wrote)"
    folders, files = _contents(out)
    for name in folders:
        if name not in listed or (out / name).is_symlink():
            return name
    for name in files:
        entry = known.get(name)
        if entry is None or (out / name).is_symlink():
            return name
        path = out / name
        try:
            if path.stat().st_size != entry["size"] or _sha256(path) != entry["sha256"]:
                return f"{name} (changed since piezo-smc wrote it)"
        except OSError as exc:
            raise OutputError(f"cannot read {path}: {_cause(exc)}; piezo-smc checks every file of the old "
                              "results before replacing them") from None
    return None


def check_replaceable(out: Path) -> None:
    """Refuse an `out` that cannot be replaced whole, or that holds anything piezo-smc did not write."""
    out = Path(os.path.normpath(out))
    _checked(out)
    if out.is_dir():
        what = _foreign(out)
        if what is not None:
            raise OutputError(f"output folder {out} holds {what}, which piezo-smc did not write; it would be "
                              "replaced whole, so move that away or choose an empty or new --out")


def _beside(out: Path, suffix: str) -> Path:
    return out.with_name(f".{out.name}{suffix}")


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``.NAME.lock`` beside `out`; refuse (OutputError) when another run holds it. The file is removed after."""
    path = _beside(out, _LOCK)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot write output folder {out}: {path}: {_cause(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"output folder {out} is being written by another piezo-smc run (it holds {path}); "
                              "wait for it to finish or choose another --out") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:           # the previous holder removed it between our open and flock
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
        os.close(fd)


def _remove(path: Path) -> None:
    """Remove the folder `path`, read-only subfolders included; a warning line names what stays."""
    def writable_again(func, name, _info):
        try:
            os.chmod(os.path.dirname(name), stat.S_IRWXU)
            if os.path.isdir(name) and not os.path.islink(name):
                os.chmod(name, stat.S_IRWXU)
            func(name)
        except OSError:
            pass
    shutil.rmtree(path, onerror=writable_again)
    if os.path.lexists(path):
        print(f"piezo-smc: warning: could not remove {path} (the previous results); remove it yourself",
              file=sys.stderr)


def _remove_debris(out: Path) -> None:
    """Staging and old folders of `out` left by a killed run (a live run holds the lock, so none is live).

    An old folder is put back when a run was killed between its two renames (`out` missing).
    """
    for suffix in (_OLD, _STAGE, ".probe."):
        for p in out.parent.glob(glob.escape(f".{out.name}{suffix}") + "*"):
            if not p.is_dir() or p.is_symlink():
                continue
            if suffix == _OLD and not out.exists():
                p.rename(out)
            else:
                _remove(p)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap folders `a` and `b` atomically (Linux renameat2); False where the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), ctypes.c_uint(_RENAME_EXCHANGE))
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _commit(stage: Path, out: Path) -> None:
    """Put `stage` in place of `out` in one step when possible; the old results are removed after."""
    write_manifest(stage)
    umask = os.umask(0)
    os.umask(umask)
    stage.chmod(0o777 & ~umask)          # mkdtemp makes it 0700; results are for colleagues too
    if not out.exists():
        stage.rename(out)
    elif _exchange(stage, out):
        _remove(stage)                   # it holds the old results now
    else:
        old = _beside(out, f"{_OLD}{os.getpid()}")
        out.rename(old)
        try:
            stage.rename(out)
        except OSError:
            old.rename(out)
            raise
        _remove(old)


@contextmanager
def atomic_dir(out: Path) -> Iterator[Path]:
    """Yield a fresh staging folder beside `out`; when the block ends normally it replaces `out` whole.

    `out` must be missing, empty, or an earlier piezo-smc results folder unchanged
    (every entry listed in its `MARKER`). On any exception the staging folder is removed
    and `out` is left as it was. Raises `OutputError` (one line) for every OSError here.
    """
    out = Path(os.path.normpath(out))
    _checked(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {out.parent} for output {out}: {_cause(exc)}") from None
    with _locked(out):
        check_replaceable(out)
        _remove_debris(out)
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".{out.name}{_STAGE}", dir=out.parent))
        except OSError as exc:
            raise OutputError(f"cannot write output folder {out}: {_cause(exc)}") from None
        try:
            yield stage
            check_interrupt()              # never swap in results of an interrupted run
            _commit(stage, out)
        except OutputError:
            raise
        except ConnectionError:            # a Dask scheduler lost: not the output's fault
            raise
        except OSError as exc:
            where = f" ({exc.filename})" if exc.filename else ""
            raise OutputError(f"cannot write results into {out}: {_cause(exc)}{where}; the old folder is untouched"
                              .replace(str(stage), str(out))) from None
        finally:
            if stage.exists():
                _remove(stage)
