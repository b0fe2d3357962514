"""The output folders of every command that writes: built beside `--out`, swapped in whole when every run
succeeded, never someone else's (`atomic_dir`: run, verify, sweep, codegen), or files replaced in a folder
that holds files of its own (`replace_files`: netlists, design --write).

`atomic_dir(out)` does everything, in this order, before the caller simulates anything:

1. refuses an `out` that is a file, a symbolic link, a mount point, the current folder
   (or one above it), a name too long for its staging folder, a folder that is not this
   user's alone or is made in one others may meddle in (`support.native.not_private`), or a
   folder holding anything the manifest `MARKER` does not list with its size and SHA-256;
2. takes the lock ``.NAME.lock`` beside `out` (``fcntl.flock`` on a file created with
   O_EXCL | O_NOFOLLOW and signed with this run's PID and host): a second run on the same
   `out` is *refused* at once (exit 2), it does not wait; a lock that is not piezo-smc's
   (a user's file, a symbolic link) is refused and left alone;
3. removes staging and old folders left by a run that was killed (only a dead run leaves
   them, since a live one holds the lock) - only those holding piezo-smc's signed
   `FOLDER_MARK`: a folder by such a name without it is refused and kept - then creates
   this run's ``.NAME.stage-XXXXXXXX`` and signs it.

When the caller's block ends normally the manifest is written, `out` is looked at again
(the same folder as at the start, nothing in it that piezo-smc did not write: else the
new results go to ``NAME.new-TIME-XXXX`` beside it and `out` stays as it is) and the
staging folder is exchanged with `out` in one `renameat2(RENAME_EXCHANGE)` (two renames
where the file system has no exchange; `out` is marked just before, so that a kill at
any instant leaves only marked folders); on any exception the staging folder is removed
and `out` is left as it was. No folder outside the removed ones has its mode changed; the new
folder is readable by others and writable only by this user (so the next run accepts it).
Every OSError is one `OutputError` line naming the path and the cause.

`replace_files(folder, texts, mark)` is for folders that are the checkout's (netlists/, designs/):
only files beginning with `mark` are replaced, all written beside the old ones first and renamed
into place when all are written.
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
import socket
import stat
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from piezo_smc.compare.run.console import check_interrupt
from piezo_smc.support import native


class OutputError(OSError):
    """The output folder cannot be written (the message is one line: the path and the cause)."""


#: The manifest written into every results folder: every file and folder piezo-smc wrote there.
MARKER = ".piezo-smc-results"
_STAGE, _OLD, _LOCK = ".stage-", ".old-", ".lock"
#: bytes the staging folder's name adds to `out`'s: "." + ".stage-" + 8 random characters
_NAME_EXTRA = 1 + len(_STAGE) + 8


def _cause(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _checked_kind(out: Path) -> None:
    """Refuse an `out` that is a symbolic link or a file, or under a file."""
    blocking = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise OutputError(f"output {out}: {blocking} is a file, not a folder; choose another folder")
    if out.is_symlink():
        raise OutputError(f"output {out} is a symbolic link (to {os.readlink(out)}); piezo-smc never writes "
                          "through a link, so give the real folder or a new one")
    if out.exists() and not out.is_dir():
        raise OutputError(f"output {out} exists and is not a folder; choose another folder")


def _checked_owner(out: Path) -> None:
    """Refuse an `out` that is not this user's alone, or that sits in a folder others could meddle in
    (`support.native.not_private`: the rule of the build cache)."""
    why = native.not_private(out)
    if why is not None:
        raise OutputError(f"output {out} is {why}; piezo-smc writes only into folders that are yours alone "
                          "(chmod go-w, or choose another folder)")
    container = next(p for p in (Path(os.path.abspath(out)).parent, *Path(os.path.abspath(out)).parent.parents)
                     if p.exists())
    why = native.not_private(container, container=True)
    if why is not None:
        raise OutputError(f"output {out}: the folder it is made in, {container}, is {why}; someone else could "
                          "swap what piezo-smc writes there, so choose a folder of yours")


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
    _checked_kind(out)
    real = out.resolve()
    if real == Path.cwd() or real in Path.cwd().parents:
        raise OutputError(f"output {out} is the current folder (or holds it); the folder is replaced whole, "
                          "so give a subfolder such as --out results")
    if out.is_dir() and os.path.ismount(out):
        raise OutputError(f"output {out} is a mount point; the folder is replaced whole by a rename, so give a "
                          "folder inside it")
    _checked_owner(out)


def _checked_folder(out: Path) -> None:
    """Refuse an `out` that files are written into (`replace_files`) when it is not a folder of this user's alone."""
    _checked_kind(out)
    _checked_owner(out)


def _checked(out: Path, check=_checked_path) -> None:
    """`check` (`_checked_path`), with any OSError of looking at the path (ENAMETOOLONG, EACCES...) as one line."""
    try:
        check(out)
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
    """(folders, files) under `folder`, as sorted POSIX paths relative to it (the manifest and the
    staging folder's `FOLDER_MARK` excluded)."""
    def unreadable(exc: OSError):
        raise OutputError(f"cannot read {exc.filename}: {_cause(exc)}; piezo-smc checks every file of the old "
                          "results before replacing them") from None
    folders, files = [], []
    for root, dirs, names in os.walk(folder, onerror=unreadable):
        rel = Path(root).relative_to(folder)
        folders += [(rel / d).as_posix() for d in dirs]
        files += [(rel / n).as_posix() for n in names if (rel / n).as_posix() not in (MARKER, FOLDER_MARK)]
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
        names = sorted(p.name for p in out.iterdir())
        if not names:
            return None
    except OSError as exc:
        raise OutputError(f"cannot read output folder {out}: {_cause(exc)}; piezo-smc checks every file of the "
                          "old results before replacing them") from None
    try:
        doc = json.loads((out / MARKER).read_text())
        listed, known = set(doc["folders"]), dict(doc["files"])
    except FileNotFoundError:
        return f"{names[0]} (and it has no manifest {MARKER})"
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return f"files (its manifest {MARKER} is not one piezo-smc wrote)"
    if not (all(isinstance(f, str) for f in listed) and all(
            isinstance(e, dict) and type(e.get("size")) is int and isinstance(e.get("sha256"), str)
            for e in known.values())):
        return f"files (its manifest {MARKER} is not one piezo-smc wrote)"
    mark = out / FOLDER_MARK
    if os.path.lexists(mark) and not _ours(_read_nofollow(mark) or ""):
        return FOLDER_MARK
    folders, files = _contents(out)
    for name in folders + files:
        if (out / name).is_symlink():
            return f"{name} (a symbolic link)"
    for name in folders:
        if name not in listed:
            return name
    for name in files:
        entry = known.get(name)
        if entry is None:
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


def _signature() -> str:
    """What piezo-smc writes into its lock and its folders' `FOLDER_MARK`: who, which process, which host."""
    return f"written by piezo-smc\npid {os.getpid()}\nhost {socket.gethostname()}\n"


def _ours(text: str) -> bool:
    return text.startswith("written by piezo-smc\npid ")


def _read_nofollow(path: Path, limit: int = 4096) -> str | None:
    """The start of the regular file `path`, never through a symbolic link (None: not such a file)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        return os.read(fd, limit).decode(errors="replace")
    finally:
        os.close(fd)


#: tries [count] and pause between them [s] when a lock is found empty (its creator is writing it)
_LOCK_TRIES, _LOCK_PAUSE = 20, 0.05


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``.NAME.lock`` beside `out`; refuse (OutputError) when another run holds it.

    The lock is created with O_EXCL | O_NOFOLLOW and signed (`_signature`); an existing one is
    taken over only when it is piezo-smc's (signed) and no live run holds it. A file that is
    not piezo-smc's, or a symbolic link, is refused and left alone. The lock is removed after,
    only if it is still this run's."""
    path = _beside(out, _LOCK)
    busy = OutputError(f"output folder {out} is being written by another piezo-smc run (it holds {path}); "
                       "wait for it to finish or choose another --out")
    empty = False
    for _ in range(_LOCK_TRIES):
        created = True
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except FileExistsError:
            created = False
            try:
                fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
            except FileNotFoundError:           # its holder removed it meanwhile: try again
                continue
            except OSError as exc:
                what = "a symbolic link" if exc.errno == errno.ELOOP else f"unusable ({_cause(exc)})"
                raise OutputError(f"cannot take the lock of output folder {out}: {path} is {what}, not "
                                  "piezo-smc's lock; remove it or choose another --out") from None
        except OSError as exc:
            raise OutputError(f"cannot write output folder {out}: {path}: {_cause(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise busy from None
        info = os.fstat(fd)
        try:
            same = os.path.samestat(info, os.lstat(path))
        except FileNotFoundError:           # the previous holder removed it between our open and flock
            same = False
        text = "" if created else os.pread(fd, 4096, 0).decode(errors="replace")
        if same and not created and info.st_uid != os.getuid():
            os.close(fd)
            raise OutputError(f"cannot take the lock of output folder {out}: {path} is another user's (uid "
                              f"{info.st_uid}), not this run's lock; remove it or choose another --out")
        if same and not created and not stat.S_ISREG(info.st_mode):
            os.close(fd)
            raise OutputError(f"cannot take the lock of output folder {out}: {path} is not a regular file, "
                              "not piezo-smc's lock; remove it or choose another --out")
        if same and not created and not _ours(text):
            os.close(fd)
            if text:                        # a user's file: never ours to rewrite or remove
                raise OutputError(f"cannot take the lock of output folder {out}: {path} is not piezo-smc's "
                                  "lock (piezo-smc did not write it); move it away or choose another --out")
            empty = True
            time.sleep(_LOCK_PAUSE)         # empty: its creator has not signed it yet
            continue
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, _signature().encode(), 0)
            break
        os.close(fd)
    else:
        if empty:
            raise OutputError(f"cannot take the lock of output folder {out}: {path} is an empty file that "
                              "piezo-smc did not sign; remove it or choose another --out")
        raise busy
    try:
        yield
    finally:
        try:
            still_ours = os.pread(fd, 4096, 0).decode(errors="replace") == _signature()
            if still_ours and os.path.samestat(os.fstat(fd), os.lstat(path)):
                os.unlink(path)
        except OSError:
            pass
        os.close(fd)


#: The file piezo-smc writes (`_signature`) into its staging and old folders beside `out`: only
#: a folder holding it is ever removed or put back.
FOLDER_MARK = ".piezo-smc-folder"


def _mark(folder: Path) -> None:
    fd = os.open(folder / FOLDER_MARK, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        os.write(fd, _signature().encode())
    finally:
        os.close(fd)


def _marked(folder: Path) -> bool:
    """True when `folder` is a real folder holding piezo-smc's `FOLDER_MARK`."""
    if folder.is_symlink() or not folder.is_dir() or not native.ours_or_absent(folder):
        return False
    text = _read_nofollow(folder / FOLDER_MARK)
    return text is not None and _ours(text)


def _remove(path: Path) -> None:
    """Remove the folder `path`, read-only subfolders inside it included (never a mode outside it);
    a warning line names what stays."""
    top = os.path.abspath(path)

    def writable_again(func, name, _info):
        try:
            parent = os.path.dirname(name)
            if parent.startswith(top) and not os.path.islink(parent):
                os.chmod(parent, stat.S_IRWXU)
            if name != top and os.path.isdir(name) and not os.path.islink(name):
                os.chmod(name, stat.S_IRWXU)
            func(name)
        except OSError:
            pass
    if path.is_symlink():
        return
    shutil.rmtree(path, onerror=writable_again)
    if os.path.lexists(path):
        print(f"piezo-smc: warning: could not remove {path} (the previous results); remove it yourself",
              file=sys.stderr)


def _debris(out: Path) -> list[Path]:
    """Staging, probe and old folders beside `out` (by name; whether piezo-smc wrote them is `_marked`)."""
    found = []
    for suffix in (_OLD, _STAGE, ".probe."):
        found += sorted(out.parent.glob(glob.escape(f".{out.name}{suffix}") + "*"))
    return found


def _remove_debris(out: Path) -> None:
    """Staging and old folders of `out` left by a killed run (a live run holds the lock, so none is live).

    Only folders holding piezo-smc's `FOLDER_MARK` are touched; anything else by those names is
    refused (OutputError) and left as it is. An old folder is put back when a run was killed
    between its two renames (`out` missing)."""
    debris = _debris(out)
    foreign = next((p for p in debris if not _marked(p)), None)
    if foreign is not None:
        raise OutputError(f"{foreign} beside output {out} was not written by piezo-smc (it has no {FOLDER_MARK}); "
                          "piezo-smc would take it for its own staging folder, so move or rename it")
    for p in debris:
        if p.name.startswith(f".{out.name}{_OLD}") and not out.exists():
            p.rename(out)
            (out / FOLDER_MARK).unlink()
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


def _identity(out: Path) -> tuple:
    """What `out` is on disk: its parent's real path and its own (device, inode), None when missing."""
    try:
        info = os.lstat(out)
        own = (info.st_dev, info.st_ino, stat.S_ISLNK(info.st_mode))
    except FileNotFoundError:
        own = None
    return os.path.realpath(out.parent), own


def _visible(out: Path, what: str) -> Path:
    """A new empty folder ``NAME.WHAT-TIME-XXXX`` beside `out`, for results kept aside (a rename onto it
    replaces it)."""
    return Path(tempfile.mkdtemp(prefix=f"{out.name}.{what}-{time.strftime('%Y%m%d-%H%M%S')}-", dir=out.parent))


def _keep_new(stage: Path, out: Path, why: str) -> OutputError:
    """Move the finished `stage` to a visible ``NAME.new-TIME-XXXX`` folder beside `out`; the error saying so."""
    kept = _visible(out, "new")
    write_manifest(stage)
    stage.rename(kept)
    os.unlink(kept / FOLDER_MARK)
    return OutputError(f"output folder {out} {why}, so it was left as it is; the new results are in {kept}")


def _chmod_dir(folder: Path, mode: int) -> None:
    """chmod the real folder `folder` (never through a symbolic link)."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    try:
        os.fchmod(fd, mode)
    finally:
        os.close(fd)


def _commit(stage: Path, out: Path, before: tuple) -> None:
    """Put `stage` in place of `out` in one step when possible; the old results are removed after.

    Just before the swap `out` is looked at again: when it is no longer the folder it was at
    the start (`before`, `_identity`) or holds anything piezo-smc did not write, nothing is
    swapped and the new results are kept beside it (`_keep_new`)."""
    write_manifest(stage)
    umask = os.umask(0)
    os.umask(umask)
    _chmod_dir(stage, 0o755 & ~umask)       # mkdtemp makes it 0700; results are for colleagues to read
    if _identity(out) != before:
        raise _keep_new(stage, out, "was moved or replaced during the run")
    try:
        _checked(out)
        what = _foreign(out) if out.is_dir() else None
    except OutputError as exc:
        raise _keep_new(stage, out, f"can no longer be replaced ({exc})") from None
    if what is not None:
        raise _keep_new(stage, out, f"changed during the run: it holds {what}, which piezo-smc did not write")
    if not out.exists():
        stage.rename(out)
        os.unlink(out / FOLDER_MARK)
        return
    try:                                 # the old results carry a mark through the swap too, so that
        _mark(out)                       # a kill at any instant leaves only marked folders beside `out`
    except FileExistsError:              # one a killed run left (check_replaceable: it is signed)
        pass
    try:
        exchanged = _exchange(stage, out)
        if not exchanged:
            old = _beside(out, f"{_OLD}{os.getpid()}")
            out.rename(old)
    except OSError:
        os.unlink(out / FOLDER_MARK)
        raise
    if not exchanged:
        try:
            stage.rename(out)
        except OSError:
            old.rename(out)
            os.unlink(out / FOLDER_MARK)
            raise
        os.unlink(out / FOLDER_MARK)
        _remove(old)
        return
    os.unlink(out / FOLDER_MARK)         # the new results' (the staging folder's) mark
    try:
        what = _foreign(stage)           # it holds the old results now: changed in the last instant?
    except OutputError as exc:
        what = str(exc)
    if what is None:
        _remove(stage)
        return
    kept = _visible(out, "old")
    stage.rename(kept)
    os.unlink(kept / FOLDER_MARK)
    print(f"piezo-smc: warning: the previous results changed during the swap ({what}); they are in {kept}",
          file=sys.stderr)


@contextmanager
def atomic_dir(out: Path) -> Iterator[Path]:
    """Yield a fresh staging folder beside `out`; when the block ends normally it replaces `out` whole.

    `out` must be missing, empty, or an earlier piezo-smc results folder unchanged
    (every entry listed in its `MARKER`), at the start and again just before the swap. On
    any exception the staging folder is removed and `out` is left as it was. Raises
    `OutputError` (one line) for every OSError here.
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
        before = _identity(out)
        try:
            stage = Path(tempfile.mkdtemp(prefix=f".{out.name}{_STAGE}", dir=out.parent))
        except OSError as exc:
            raise OutputError(f"cannot write output folder {out}: {_cause(exc)}") from None
        try:
            _mark(stage)
        except OSError as exc:
            shutil.rmtree(stage, ignore_errors=True)      # just made, empty but for a part of the mark
            raise OutputError(f"cannot write output folder {out}: {_cause(exc)}") from None
        try:
            yield stage
            check_interrupt()              # never swap in results of an interrupted run
            _commit(stage, out, before)
        except OutputError:
            raise
        except OSError as exc:
            where = f" ({exc.filename})" if exc.filename else ""
            raise OutputError(f"cannot write results into {out}: {_cause(exc)}{where}; the old folder is untouched"
                              .replace(str(stage), str(out))) from None
        finally:
            if _marked(stage):
                _remove(stage)


def _not_replaceable(path: Path, mark: str) -> str | None:
    """Why the existing `path` is not a file piezo-smc may replace (None: missing, or a regular file that
    begins with `mark`, the line piezo-smc heads such a file with)."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(info.st_mode):
        return "is a symbolic link"
    if not stat.S_ISREG(info.st_mode):
        return "is not a regular file"
    head = _read_nofollow(path, len(mark.encode()))
    if head is None or not head.startswith(mark):
        return f"was not written by piezo-smc (it does not begin with {mark!r})"
    return None


def check_files(folder: Path, names, mark: str) -> None:
    """Refuse (`OutputError`, one line) what `replace_files` would refuse for files `names` in `folder`."""
    folder = Path(os.path.normpath(folder))
    _checked(folder, _checked_folder)
    for name in names:
        why = _not_replaceable(folder / name, mark)
        if why is not None:
            raise OutputError(f"{folder / name} {why}; piezo-smc replaces only the files it wrote there, "
                              "so move it away or choose another folder")


def replace_files(folder: Path, texts: dict[str, str], mark: str) -> list[Path]:
    """Write `texts` (file name -> text, each beginning with `mark`) into `folder`; return the paths.

    For a folder that holds files of its own besides piezo-smc's (the checkout's netlists/ and
    designs/): the rule there is the line piezo-smc heads each of its files with (`mark`), a
    manifest's equivalent that a merge cannot make stale. An existing file by one of those names is
    replaced only when it is a regular file beginning with `mark`; a user's file, a symbolic link or
    a folder by such a name is refused (`OutputError`, one line) before anything is written, and
    every other file is left alone. `folder` must be this user's alone (`_checked_folder`). The texts
    are written to new temporary files in `folder` first and renamed onto their names only when all
    are written (a full disk leaves every old file as it was); a rename replaces a name, it never
    writes through a link. `folder`'s lock (`_locked`) is held throughout.
    """
    folder = Path(os.path.normpath(folder))
    assert all(text.startswith(mark) for text in texts.values()), "every text must begin with its mark"
    check_files(folder, texts, mark)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder {folder}: {_cause(exc)}") from None
    umask = os.umask(0)
    os.umask(umask)
    with _locked(folder):
        check_files(folder, texts, mark)
        staged: dict[str, str] = {}
        try:
            for name, text in texts.items():
                fd, staged[name] = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    os.fchmod(f.fileno(), 0o644 & ~umask)
                    f.write(text)
            check_interrupt()
            check_files(folder, texts, mark)     # again just before: a file put there meanwhile is kept
        except BaseException as exc:
            for tmp in staged.values():
                Path(tmp).unlink(missing_ok=True)
            if isinstance(exc, OSError) and not isinstance(exc, OutputError):
                raise OutputError(f"cannot write into {folder}: {_cause(exc)}; every old file there is as it "
                                  "was") from None
            raise
        paths = []
        for name, tmp in staged.items():
            try:
                os.replace(tmp, folder / name)
            except OSError as exc:
                for left in list(staged.values())[len(paths):]:
                    Path(left).unlink(missing_ok=True)
                raise OutputError(f"cannot put {folder / name} in place: {_cause(exc)}; {len(paths)} of "
                                  f"{len(staged)} files were replaced") from None
            paths.append(folder / name)
    return paths
