"""Computed files kept in the cache by the SHA-256 of what they are computed from (the drawn schematics, the
frozen designs' frequency-domain tables), so that a run whose inputs did not change copies them instead.

An entry is a folder ``<cache>/<kind>/<key[:32]>`` holding the files and `MANIFEST` (the schema, the full key
and each file's SHA-256), under the build cache's rule (`support.native.cache_folder`: the root and the kind's
folder this user's alone; none when the cache is off). An entry is data: it is read only when its folder and
every file are this user's, no one else may write them and none is a link, each file is a regular file of at
most `MAX_FILE_BYTES` and matches its SHA-256, and the manifest names exactly the files asked for; anything else
is computed again. It is written whole into a private work folder and renamed into place, files 0600 (an entry
of ours that fails its checks is replaced; one that is not ours, or a link, is left as it is).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path

from piezo_smc.support.native import cache_folder, make_cache_folder, not_private

#: The layout of an entry, its manifest's name, and the largest file read back [bytes].
SCHEMA, MANIFEST, MAX_FILE_BYTES = 1, "manifest.json", 1 << 24


def _entry(kind: str, key: str) -> Path | None:
    folder = cache_folder(kind)
    return None if folder is None else folder / key[:32]


def read_private(path: Path, limit: int = MAX_FILE_BYTES, unread: bool = False) -> bytes | None:
    """The regular file `path` of this user that no one else may write (never through a link), of at most
    `limit` bytes, else None; `unread`: that no one else may read either (mode 0600, a secret)."""
    if not_private(path) is not None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > limit or (unread and info.st_mode & 0o077):
            return None
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, limit + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError:
        return None
    finally:
        os.close(fd)
    return b"".join(chunks) if size <= limit else None


def kept(kind: str, key: str, names: list[str]) -> dict[str, bytes] | None:
    """The files `names` (name -> bytes) of the entry of `key` under `kind`, or None when there is none that
    passes every check (module docstring)."""
    entry = _entry(kind, key)
    if entry is None or not os.path.isdir(entry) or not_private(entry) is not None:
        return None
    raw = read_private(entry / MANIFEST)
    try:
        manifest = json.loads(raw.decode("utf-8")) if raw is not None else None
    except ValueError:                       # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return None
    if not (isinstance(manifest, dict) and manifest.get("schema") == SCHEMA and manifest.get("key") == key
            and isinstance(manifest.get("files"), dict) and sorted(manifest["files"]) == sorted(names)):
        return None
    out = {}
    for name in names:
        data = read_private(entry / name)
        if data is None or hashlib.sha256(data).hexdigest() != manifest["files"][name]:
            return None
        out[name] = data
    return out


def keep(kind: str, key: str, files: dict[str, bytes]) -> None:
    """`files` (name -> bytes) kept as the entry of `key` under `kind` (module docstring; an entry another
    process made meanwhile stays). A failure leaves no entry and raises nothing: the cache only saves time."""
    entry = _entry(kind, key)
    if entry is None:
        return
    try:
        make_cache_folder(entry.parent)
        work = Path(tempfile.mkdtemp(prefix=f".{entry.name}.", dir=entry.parent))
    except OSError:
        return
    try:
        for name, data in files.items():
            _private_file(work / name, data)
        sums = {name: hashlib.sha256(data).hexdigest() for name, data in files.items()}
        _private_file(work / MANIFEST, json.dumps({"schema": SCHEMA, "key": key, "files": sums}).encode())
        if kept(kind, key, sorted(files)) is None and os.path.isdir(entry) and not_private(entry) is None:
            stale = Path(tempfile.mkdtemp(prefix=f".{entry.name}.stale.", dir=entry.parent))
            os.rename(entry, stale / "entry")            # an entry of ours that fails its checks: replaced
            shutil.rmtree(stale, ignore_errors=True)
        os.rename(work, entry)
    except OSError:
        pass
    finally:
        shutil.rmtree(work, ignore_errors=True)


def write_new(path: Path, data: bytes, mode: int = 0o644) -> Path:
    """`data` written to `path` (made, or emptied; never through a link); returns `path`."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC, mode)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    return path


def _private_file(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
