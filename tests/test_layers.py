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


def _project_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names & set(ALLOWED)


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_go_downward_only(package):
    for path in sorted((ROOT / package).glob("*.py")):
        bad = _project_imports(path) - ALLOWED[package]
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def _loaded(statement: str, heavy: tuple[str, ...]) -> list[str]:
    code = f"import sys\n{statement}\nprint(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return eval(out.stdout)


def test_plants_import_light():
    """`import plants.pea` loads neither PySpice nor matplotlib nor python-control."""
    assert _loaded("import plants.pea", ("PySpice", "matplotlib", "control")) == []


def test_numeric_realizations_never_load_pyspice():
    """The ideal and DSP loops never load PySpice (python-control brings matplotlib itself)."""
    assert _loaded("import laws.ideal, discrete.loop", ("PySpice",)) == []
