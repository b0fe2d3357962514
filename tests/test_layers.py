"""The layer rules of DESIGN.md, checked on the source: imports go downward only, imports stay light."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {
    "plants": {"plants"},
    "laws": {"plants", "laws"},
    "circuits": {"plants", "laws", "circuits"},
    "discrete": {"plants", "laws", "discrete"},
    "compare": {"plants", "laws", "circuits", "discrete", "compare"},
}


#: The one distribution namespace the layers are installed under (pyproject's package-dir).
NAMESPACE = "piezo_smc"


def _project_imports(path: Path) -> set[str]:
    """The layers `path` imports; a bare layer name (``import plants``) is returned as ``bare:plants``."""
    tree = ast.parse(path.read_text())
    modules = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.append(node.module)
    names = set()
    for m in modules:
        parts = m.split(".")
        if parts[0] == NAMESPACE and len(parts) > 1:
            names.add(parts[1])
        elif parts[0] in ALLOWED:
            names.add(f"bare:{parts[0]}")
    return names


def _sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_go_downward_only(package):
    for path in _sources(package):
        bad = _project_imports(path) - ALLOWED[package]
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_every_import_uses_the_namespace():
    """No file imports a layer by its bare name: that would load a second copy of the module
    (and collide with PyPI's `compare`, `laws`, `circuits`, `discrete` in a user's environment)."""
    files = [p for pkg in ALLOWED for p in _sources(pkg)] + sorted((ROOT / "tests").glob("*.py")) \
        + sorted((ROOT / "scripts").glob("*.py"))
    bad = [f"{p.relative_to(ROOT)}: {sorted(n for n in _project_imports(p) if n.startswith('bare:'))}"
           for p in files if any(n.startswith("bare:") for n in _project_imports(p))]
    assert not bad, bad


def test_installed_names_are_one_namespace():
    """The distribution installs one top-level package, `piezo_smc`, mapped onto the layer folders."""
    import tomllib
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert {p.split(".")[0] for p in tool["packages"]} == {NAMESPACE}
    import piezo_smc.compare as compare_layer
    assert Path(compare_layer.__file__).resolve().parent == ROOT / "compare"


def _loaded(statement: str, heavy: tuple[str, ...]) -> list[str]:
    code = f"import sys\n{statement}\nprint(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return eval(out.stdout)


def test_plants_import_light():
    """`import plants.pea` loads neither PySpice nor matplotlib nor python-control."""
    assert _loaded("import piezo_smc.plants.pea", ("PySpice", "matplotlib", "control")) == []


def test_numeric_realizations_never_load_pyspice():
    """The ideal and DSP loops never load PySpice (python-control brings matplotlib itself)."""
    assert _loaded("import piezo_smc.laws.ideal, piezo_smc.discrete.loop", ("PySpice",)) == []
