"""The one build of C extensions (plants/native.py): by content into the cache, loaded only when it is ours."""

import os
from pathlib import Path

import pytest

from piezo_smc.plants import native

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
