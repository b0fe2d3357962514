"""C extensions built with cffi and the system compiler at first use, kept in the cache by content.

The suite's one build helper, under every layer: the generated DSP law (`discrete.cbuild`) and
shared ngspice's source and step callbacks (`circuits.native_sources`) are built by it.

A build is an extension module named by the SHA-256 of its declarations and source, kept in
`build_dir` ($PIEZO_SMC_CACHE/<kind>, else $XDG_CACHE_HOME/piezo-smc/<kind>, ~/.cache by
default; with PIEZO_SMC_CACHE=off a temporary folder of the process). Processes that build the
same module at once each compile in their own folder and rename the result into place; a
process without a compiler loads a module built before. A build is code, so it is loaded only when
this user owns it and its folder and no one else may write them (as ssh treats its keys); any other
is left alone and the module is built afresh in a private folder. Compiled with ``-O2
-ffp-contract=off``: no fused multiply-adds, so C arithmetic rounds as numpy's and Python's does.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shlex
import shutil
import sysconfig
import tempfile
from functools import lru_cache
from pathlib import Path

from piezo_smc.plants.config import ParameterError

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
    env = os.environ.get("PIEZO_SMC_CACHE")
    if env is not None:
        if env.strip().lower() in ("", "off", "0", "no"):
            return _private_dir() / kind
        return Path(env) / kind
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "piezo-smc" / kind


@lru_cache(maxsize=1)
def _private_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="piezo-smc-native-"))


def extension(kind: str, prefix: str, cdef: str, source: str, what: str):
    """The extension module of `cdef` (its declarations) and `source` (C), built at first use, else loaded.

    kind : the cache folder (`build_dir`); prefix : the module name's start (the digest follows);
    what : how a failure names it (``'the C law'``). A build that fails raises RuntimeError.
    """
    digest = hashlib.sha256((cdef + "\0" + source).encode()).hexdigest()[:20]
    name = f"{prefix}_{digest}"
    folder = build_dir(kind)
    target = folder / (name + importlib.machinery.EXTENSION_SUFFIXES[0])
    if target.exists() and not (_ours(target) and _ours(folder)):
        folder = _private_dir() / kind                   # someone else's build: never loaded, built afresh
        target = folder / target.name
    if not target.exists():
        _build(name, cdef, source, folder, target, what)
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _ours(path: Path) -> bool:
    """True when this user owns `path` and no one else may write it (a build is code: it is loaded only then)."""
    st = path.stat()
    return st.st_uid == os.getuid() and not st.st_mode & 0o022


def _build(name: str, cdef: str, source: str, folder: Path, target: Path, what: str) -> None:
    import cffi
    compiler(what)
    folder.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=name + ".", dir=folder))
    try:
        ffi = cffi.FFI()
        ffi.cdef(cdef)
        ffi.set_source(name, source, extra_compile_args=list(FLAGS))
        try:
            built = Path(ffi.compile(tmpdir=str(work), verbose=False))
        except Exception as exc:           # noqa: BLE001 - cffi wraps the compiler's failure in its own types
            raise RuntimeError(f"{what} did not compile ({type(exc).__name__}: {exc})") from None
        os.replace(built, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
