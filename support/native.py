"""C extensions built with cffi and the system compiler at first use, kept in the cache by content.

The suite's one build helper, under every layer: the generated DSP law (`discrete.cbuild`) and
shared ngspice's source and step callbacks (`circuits.native_sources`) are built by it.

A build is an extension module named by the SHA-256 of its declarations, source, flags, $CFLAGS
(which could ask for -ffast-math) and cffi's and Python's versions, kept in
`build_dir` ($PIEZO_SMC_CACHE/<kind>, else $XDG_CACHE_HOME/piezo-smc/<kind>, ~/.cache by
default; with PIEZO_SMC_CACHE=off a temporary folder of the process). Processes that build the
same module at once each compile in their own folder and rename the result into place; a
process without a compiler loads a module built before. A build is code, so it is loaded only when
this user owns it, its folder and the cache folder, none is a symbolic link and no one else may write
them (as ssh treats its keys), and when it matches the SHA-256 written beside it at build time (a
truncated file is built again, not loaded); a cache that others may write is left alone and the
module is built in a private folder of the process (removed when it ends). That rule (`not_private`,
`cache_folder`) is also the design cache's and the output folders' (`compare.run.design`,
`compare.run.output`). Compiled with ``-O2
-ffp-contract=off``: no fused multiply-adds, so C arithmetic rounds as numpy's and Python's does.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shlex
import shutil
import stat
import sys
import sysconfig
import tempfile
from functools import lru_cache
from pathlib import Path

from piezo_smc.support.config import ParameterError

#: The compiler flags of every build (C99, optimized, each product rounded on its own).
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")


class CompilerMissing(ParameterError):
    """No C compiler to build with (one line: which compiler was looked for)."""


def compiler(what: str = "the C law") -> str:
    """The C compiler cffi will call ($CC, else Python's build compiler), as a path; `CompilerMissing` if absent."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    name = shlex.split(cc)[0] if cc.strip() else "cc"
    path = shutil.which(name)
    if path is None:
        raise CompilerMissing(f"{what} needs a C compiler: {name!r} (from "
                              f"{'$CC' if os.environ.get('CC') else 'the Python build'}) was not found; "
                              "install gcc (apt-get install gcc) or set CC")
    return path


def build_dir(kind: str) -> Path:
    """Where builds of `kind` (e.g. ``c-law``) are kept (see the module docstring)."""
    return _cache_root() / kind


def cache_root() -> Path | None:
    """The suite's cache folder (builds, designs): $PIEZO_SMC_CACHE, else $XDG_CACHE_HOME/piezo-smc
    (~/.cache/piezo-smc); None when PIEZO_SMC_CACHE is off."""
    env = os.environ.get("PIEZO_SMC_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "piezo-smc"


def make_cache_folder(folder: Path) -> None:
    """Make `folder` (a kind under the cache root) and the root, each 0700 (missing parents above them get
    the default mode), so that the checks of `extension` find them this user's under any umask."""
    folder.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    folder.mkdir(mode=0o700, exist_ok=True)


def _cache_root() -> Path:
    return cache_root() or _private_dir()


@lru_cache(maxsize=1)
def _private_dir() -> Path:
    """A folder of this process (mode 0700), removed when the process ends (workers too)."""
    from multiprocessing.util import Finalize
    path = Path(tempfile.mkdtemp(prefix="piezo-smc-native-"))
    Finalize(None, shutil.rmtree, args=(path,), kwargs={"ignore_errors": True}, exitpriority=0)
    return path


def extension(kind: str, prefix: str, cdef: str, source: str, what: str):
    """The extension module of `cdef` (its declarations) and `source` (C), built at first use, else loaded.

    kind : the cache folder (`build_dir`); prefix : the module name's start (the digest of the source,
    the flags, $CFLAGS, cffi's and Python's versions follows); what : how a failure names it
    (``'the C law'``). A build that fails, or does not load, raises RuntimeError (one line).
    """
    import cffi
    # not $CC: a process without a compiler (CC unset or elsewhere) loads what one with a compiler built
    key = "\0".join([cdef, source, " ".join(FLAGS), os.environ.get("CFLAGS", ""), cffi.__version__, sys.version])
    name = f"{prefix}_{hashlib.sha256(key.encode()).hexdigest()[:20]}"
    file = name + importlib.machinery.EXTENSION_SUFFIXES[0]
    folder = cache_folder(kind)
    if folder is None or not ours_or_absent(folder / file):
        folder = _private_dir() / kind   # no cache, or one (or a build) others may write: left alone, never loaded
    target = folder / file
    module = _load(name, target, what)
    if module is None:
        _build(name, cdef, source, target, what)
        module = _load(name, target, what)
        if module is None:
            raise RuntimeError(f"{what}: the build {target} changed before it was loaded; run again")
    return module


def not_private(path: Path, container: bool = False) -> str | None:
    """Why `path` is not this user's alone (a symbolic link, another user's, writable by group or others), or
    None when it is, or does not exist: the rule of the build and design caches and of the output folders.

    `container` True is the rule of a folder that a file or folder is made in: root's folders are accepted
    too, and so is a folder others may write when it is sticky (like /tmp: no one else may rename or remove
    what is made in it)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(st.st_mode):
        return "a symbolic link"
    if st.st_uid != os.getuid() and not (container and st.st_uid == 0):
        return f"owned by another user (uid {st.st_uid})"
    if st.st_mode & 0o022 and not (container and st.st_mode & stat.S_ISVTX):
        return f"writable by {'others' if st.st_mode & 0o002 else 'its group'} (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def ours_or_absent(path: Path) -> bool:
    """True when `path` does not exist, or is a folder or file of this user that no one else may write and
    not a symbolic link (`not_private`; a build is code: it is loaded only from there)."""
    return not_private(path) is None


def cache_folder(kind: str) -> Path | None:
    """The cache folder of `kind` under `cache_root` when it may be used: the root and the folder (where
    they exist) this user's and no one else's to write (`ours_or_absent`); None when the cache is off or
    is not so."""
    root = cache_root()
    if root is None or not (ours_or_absent(root) and ours_or_absent(root / kind)):
        return None
    return root / kind


def _checksum(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _load(name: str, target: Path, what: str):
    """The module built into `target`, or None when there is none that is ours and matches its checksum
    (written beside it by `_build`: a truncated or foreign file is built again, never loaded)."""
    if not target.exists() or not ours_or_absent(target):
        return None
    try:
        want = _checksum(target).read_text().strip()
        data = target.read_bytes()
    except OSError:
        return None
    if hashlib.sha256(data).hexdigest() != want:
        return None
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except ImportError as exc:
        raise RuntimeError(f"{what}: {target} does not load ({exc}); delete it to build it again") from None
    return module


#: True: a line on stderr before each build (a command's progress output sets it,
#: `compare.run.executors.silent_steps_announced`)
say_builds = False


def _build(name: str, cdef: str, source: str, target: Path, what: str) -> None:
    """Compile into a work folder beside `target`, then put the module and its checksum in place."""
    import cffi
    cc = compiler(what)
    if say_builds:
        sys.stderr.write(f"piezo-smc: compiling C with {cc} ({what}, {name}; kept in {target.parent} for the "
                         "next runs)\n")
        sys.stderr.flush()                   # one write: the workers' lines do not interleave
    make_cache_folder(target.parent)
    work = Path(tempfile.mkdtemp(prefix=name + ".", dir=target.parent))
    try:
        ffi = cffi.FFI()
        ffi.cdef(cdef)
        ffi.set_source(name, source, extra_compile_args=list(FLAGS))
        try:
            built = Path(ffi.compile(tmpdir=str(work), verbose=False))
        except Exception as exc:           # noqa: BLE001 - cffi wraps the compiler's failure in its own types
            raise RuntimeError(f"{what} did not compile ({type(exc).__name__}: {' '.join(str(exc).split())})") from None
        os.chmod(built, 0o755)
        (work / "sum").write_text(hashlib.sha256(built.read_bytes()).hexdigest() + "\n")
        os.replace(work / "sum", _checksum(target))
        os.replace(built, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
