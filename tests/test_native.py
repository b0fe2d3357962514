"""The one build of C extensions (support/native.py): by content into the cache, loaded only when it is ours."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.support import native

CDEF = "double twice(double x);"
SOURCE = "double twice(double x) { return 2.0 * x; }"


def test_a_build_is_kept_by_content_and_loaded_again(tmp_path, monkeypatch):
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    first = native.extension("test-kind", "_piezo_test", CDEF, SOURCE, "the test module")
    path = Path(first.__file__)
    assert path.parent == tmp_path / "test-kind" and first.lib.twice(1.5) == 3.0
    stamp = path.stat().st_mtime_ns
    again = native.extension("test-kind", "_piezo_test", CDEF, SOURCE, "the test module")
    assert Path(again.__file__) == path and path.stat().st_mtime_ns == stamp          # loaded, not rebuilt
    other = native.extension("test-kind", "_piezo_test", CDEF, SOURCE.replace("2.0", "3.0"), "the test module")
    assert Path(other.__file__) != path and other.lib.twice(1.0) == 3.0


@pytest.mark.parametrize("where", ["file", "folder"])
def test_a_build_others_may_write_is_never_loaded(tmp_path, monkeypatch, where):
    """A cached build is code: one that another user could have written (group- or world-writable file or
    folder) is left as it is, and the module is built afresh in a private folder."""
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    path = Path(native.extension("test-kind", "_piezo_test", CDEF, SOURCE, "the test module").__file__)
    target = path if where == "file" else path.parent
    os.chmod(target, target.stat().st_mode | 0o020)
    content = path.read_bytes()
    module = native.extension("test-kind", "_piezo_test", CDEF, SOURCE, "the test module")
    assert Path(module.__file__).parent != path.parent and module.lib.twice(2.0) == 4.0
    assert path.read_bytes() == content


def test_a_source_that_does_not_compile_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    with pytest.raises(RuntimeError) as exc:
        native.extension("test-kind", "_piezo_test", CDEF, "double twice(double x) { return x +; }", "the test module")
    assert str(exc.value).startswith("the test module did not compile") and "\n" not in str(exc.value).strip()
    assert not list((tmp_path / "test-kind").glob("*.so"))


def test_a_missing_compiler_names_it(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/gcc")
    with pytest.raises(native.CompilerMissing, match="the test module needs a C compiler: '/nonexistent/gcc'"):
        native.compiler("the test module")


def _child(cache: str, umask: int | None = None) -> str:
    """Build or load the test module in a fresh process (this one never maps the file: truncating a loaded
    extension in place would crash it with SIGBUS); returns 'twice(4.0) path'."""
    code = (f"import os, sys; {'' if umask is None else f'os.umask({umask}); '}from piezo_smc.support import native; "
            "m = native.extension('test-kind', '_piezo_test', sys.argv[1], sys.argv[2], 'the test module'); "
            "print(m.lib.twice(4.0), m.__file__)")
    done = subprocess.run([sys.executable, "-c", code, CDEF, SOURCE], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PIEZO_SMC_CACHE": cache})
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_truncated_build_is_built_again_not_loaded(tmp_path):
    """A build whose bytes do not match the SHA-256 written beside it (a crash mid-copy, a full disk) would
    crash dlopen: it is built again in its place."""
    path = Path(_child(str(tmp_path)).split()[1])
    assert (path.parent / (path.name + ".sha256")).exists()
    path.write_bytes(path.read_bytes()[:100])
    assert _child(str(tmp_path)).split() == ["8.0", str(path)] and path.stat().st_size > 100


def test_a_group_writable_umask_still_hits_the_cache(tmp_path):
    """With umask 002 (Debian's default for users with their own group) the cache folders and builds are made
    0700 / 0755, so the next process loads the build instead of refusing it as writable by others."""
    files = [_child(str(tmp_path / "cache"), umask=0o002).split()[1] for _ in range(2)]
    assert files[0] == files[1] and Path(files[0]).parent == tmp_path / "cache" / "test-kind"


def test_the_private_folder_goes_with_its_process():
    """PIEZO_SMC_CACHE=off builds in a folder of the process, removed when the process ends."""
    built = Path(_child("off").split()[1])
    assert built.name.startswith("_piezo_test_") and not built.parent.parent.exists()


def test_a_cache_whose_parents_are_missing_is_made(tmp_path, monkeypatch):
    """A fresh account without ~/.cache: the cache folder and its missing parents are made (the cache and
    the build's folder 0700)."""
    root = tmp_path / "no" / "such" / "cache"
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(root))
    module = native.extension("test-kind", "_piezo_test", CDEF, SOURCE, "the test module")
    assert Path(module.__file__).parent == root / "test-kind"
    assert root.stat().st_mode & 0o777 == (root / "test-kind").stat().st_mode & 0o777 == 0o700
