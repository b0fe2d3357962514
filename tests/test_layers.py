"""The layer rules of DESIGN.md, checked on the source: imports go downward only, imports stay light."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {
    "support": {"support"},
    "plants": {"support", "plants"},
    "laws": {"support", "plants", "laws"},
    "circuits": {"support", "plants", "laws", "circuits"},
    "discrete": {"support", "plants", "laws", "discrete"},
    "compare": {"support", "plants", "laws", "circuits", "discrete", "compare"},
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
    """The modules of `package` (a layer, or a room ``compare/cases``); never empty: a guard that checks no
    file would pass whatever the code does, so a folder that moved or emptied fails here."""
    found = sorted((ROOT / package).rglob("*.py"))
    assert found, f"{package}/ holds no module: the layer guards would check nothing (was it moved?)"
    return found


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


def test_static_tools_find_every_module_by_its_path():
    """`piezo_smc/<layer>` links to the layer's folder, so pyright, mypy and an editor (which do not run the
    editable install's import hook) find ``piezo_smc.compare.run.design`` at piezo_smc/compare/run/design.py."""
    for package in ALLOWED:
        link = ROOT / NAMESPACE / package
        assert link.is_symlink() and link.resolve() == ROOT / package, link
        for path in _sources(package):
            seen = link / path.relative_to(ROOT / package)
            assert seen.resolve() == path.resolve(), seen


def _modules(root: Path, layers) -> dict[str, Path]:
    """``piezo_smc.<layer>.<module>`` -> its file, for every module of `layers` under `root`."""
    found = {}
    for layer in layers:
        for path in sorted((root / layer).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join((NAMESPACE,) + (parts[:-1] if parts[-1] == "__init__" else parts))] = path
    return found


def _module_imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of `known` that module `name` (file `path`) imports anywhere in its code (function
    bodies included), ``from PKG import MODULE`` and relative imports resolved."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            out |= {module} | {f"{module}.{a.name}" for a in node.names}
    return (out & known) - {name}


def mutual_imports(root: Path, layers) -> list[tuple[str, str]]:
    """Every pair of modules under `root` of which each imports the other."""
    modules = _modules(root, layers)
    graph = {m: _module_imports(m, p, set(modules)) for m, p in modules.items()}
    return sorted({tuple(sorted((a, b))) for a in graph for b in graph[a] if a in graph[b]})


def test_no_module_pair_imports_each_other():
    """Dependencies between modules are one-way (e.g. `circuits.vendor` imports `circuits.opamps`,
    never the reverse), function-level imports included."""
    assert all(_sources(layer) for layer in ALLOWED)
    assert mutual_imports(ROOT, ALLOWED) == []


def test_mutual_imports_are_found(tmp_path):
    """The check above sees a circle made by a function-level import and by a relative import."""
    (tmp_path / "circuits").mkdir()
    (tmp_path / "circuits" / "__init__.py").write_text("")
    (tmp_path / "circuits" / "a.py").write_text("from . import b\n")
    (tmp_path / "circuits" / "b.py").write_text("def f():\n    from piezo_smc.circuits.a import g\n")
    (tmp_path / "circuits" / "c.py").write_text("import piezo_smc.circuits.a\n")
    assert mutual_imports(tmp_path, ["circuits"]) == [("piezo_smc.circuits.a", "piezo_smc.circuits.b")]


def _loaded(statement: str, heavy: tuple[str, ...]) -> list[str]:
    code = f"import sys\n{statement}\nprint(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return eval(out.stdout)


def test_plants_import_light():
    """`import plants.pea` loads neither PySpice nor matplotlib nor python-control."""
    assert _loaded("import piezo_smc.plants.pea", ("PySpice", "matplotlib", "control")) == []


def test_the_command_lines_help_loads_no_system():
    """The help lists the registry of both papers without importing the Liu system's code (its numba loops:
    ~0.3 CPU-s on the help's ~2.2) or PySpice: the registry reaches `compare.liu` when an experiment runs."""
    assert _loaded("import piezo_smc.compare.cli.parser as p; p.build_parser().format_help()",
                   ("piezo_smc.compare.liu", "PySpice")) == []


def test_numeric_realizations_never_load_pyspice():
    """The ideal and DSP loops never load PySpice (python-control brings matplotlib itself)."""
    assert _loaded("import piezo_smc.laws.ideal, piezo_smc.discrete.loop", ("PySpice",)) == []


# --- the rooms of compare/ (compare/__init__.py) ------------------------------------------------------

#: The rooms of `compare` each may import (besides itself and the layers below `compare`).
ROOMS = {
    "cases": set(),
    "report": {"cases"},
    "liu": {"cases", "report"},
    "run": {"cases", "report", "liu"},
    "api": {"cases", "report", "liu", "run"},
    "cli": {"cases", "report", "run", "api"},
}


def _room_imports(source: str, room: str) -> set[str]:
    """The rooms of `compare` a module of `room` imports, at module level or inside a function;
    relative imports resolved (``from ..report import x`` in a room is the room `report`)."""
    rooms = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = {0: [], 1: [NAMESPACE, "compare", room], 2: [NAMESPACE, "compare"]}.get(node.level)
            if base is None:
                continue                        # above compare/: the layer tests' business
            module = ".".join(base + ([node.module] if node.module else []))
            names = [module] + ([f"{module}.{a.name}" for a in node.names]
                                if module == f"{NAMESPACE}.compare" else [])
        else:
            continue
        for name in names:
            parts = name.split(".")
            if parts[:2] == [NAMESPACE, "compare"] and len(parts) > 2:
                rooms.add(parts[2])
    return rooms


def _room_violations(room: str, source: str) -> set[str]:
    return _room_imports(source, room) - ROOMS[room] - {room}


def test_compare_is_rooms_only():
    """compare/ holds its rooms and its package docstring: no module outside a room."""
    loose = [p.name for p in (ROOT / "compare").glob("*.py") if p.name != "__init__.py"]
    rooms = {p.name for p in (ROOT / "compare").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert not loose and rooms == set(ROOMS), (loose, rooms)
    for room in ROOMS:
        assert ast.get_docstring(ast.parse((ROOT / "compare" / room / "__init__.py").read_text())), room


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_rooms_import_only_the_rooms_before_them(room):
    """report never imports run or cli, run never imports cli, cli is imported by none (ROOMS)."""
    for path in _sources(f"compare/{room}"):
        bad = _room_violations(room, path.read_text())
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


#: A module named in a string as ``'piezo_smc.compare.liu.fig11:run_fig11'`` (what importlib would load).
_NAMED_TARGET = re.compile(r"^piezo_smc(\.\w+)+:\w+$")


def imports_by_string(source: str) -> list[str]:
    """Where `source` imports a module by a name it computes or holds in a string, which the import checks
    above (and static tools) cannot see: a call of ``import_module`` or ``__import__``, or a
    ``'piezo_smc.module:attribute'`` string. (Loading a compiled file by its path,
    `importlib.util.spec_from_file_location` in `support.native`, names no module of the project.)"""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if name in ("import_module", "__import__"):
                found.append(f"line {node.lineno}: {name}(...)")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _NAMED_TARGET.match(node.value):
            found.append(f"line {node.lineno}: {node.value!r}")
    return found


@pytest.mark.parametrize("package", sorted(ALLOWED) + ["scripts"])
def test_no_module_imports_by_string(package):
    """Every dependency between the project's modules is an import statement, so the layer and room checks
    see all of them (the registry once named the Liu experiments as strings for importlib), in the scripts too."""
    bad = {str(p.relative_to(ROOT)): imports_by_string(p.read_text()) for p in _sources(package)}
    assert not {k: v for k, v in bad.items() if v}, bad


@pytest.mark.parametrize("line", ["import importlib\nimportlib.import_module('piezo_smc.compare.liu')",
                                  "from importlib import import_module\nf = import_module(name)",
                                  "m = __import__('piezo_smc.compare.liu.fig11')",
                                  "TARGET = 'piezo_smc.compare.liu.fig11:run_fig11'"])
def test_the_string_check_catches_an_import_by_name(line):
    assert imports_by_string(line)


def test_the_guards_fail_on_an_empty_folder(monkeypatch, tmp_path):
    """A layer or room that moved away leaves no file to check: the guards fail instead of passing."""
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    (tmp_path / "compare" / "cases").mkdir(parents=True)
    checks = (lambda: test_imports_go_downward_only("laws"), lambda: test_rooms_import_only_the_rooms_before_them("cases"),
              lambda: test_no_module_imports_by_string("plants"), test_no_module_pair_imports_each_other)
    for check in checks:
        with pytest.raises(AssertionError, match="holds no module"):
            check()


#: What builds Markdown or a figure: only `report` (and `liu`, the second paper's own sections) may use it.
PRESENTATION = ("md_table", "matplotlib", "savefig", "pyplot")


def _presentation(source: str) -> set[str]:
    """The names of `PRESENTATION` a module imports or calls."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] + ([node.module] if isinstance(node, ast.ImportFrom) and node.module
                                                    else [])
            found |= {p for p in PRESENTATION for n in names if p in n.split(".")}
        elif isinstance(node, ast.Attribute) and node.attr in PRESENTATION:
            found.add(node.attr)
    return found


@pytest.mark.parametrize("room", ["cases", "run", "api", "cli"])
def test_only_the_report_builds_markdown_and_figures(room):
    """cases, run, api and cli hand their numbers to `report` for every table and figure (issue 24; a result's
    own `TrackingResult.plot` is the layer below's)."""
    for path in _sources(f"compare/{room}"):
        assert not _presentation(path.read_text()), f"{path.relative_to(ROOT)} builds {_presentation(path.read_text())}"


@pytest.mark.parametrize("line", ["from piezo_smc.compare.report.tables import md_table",
                                  "def f():\n    import matplotlib.pyplot as plt", "fig.savefig(path)"])
def test_the_presentation_check_catches_a_table_or_figure(line):
    assert _presentation(line)


@pytest.mark.parametrize("room, line", [
    ("report", "from piezo_smc.compare.run.runner import Task"),
    ("report", "def f():\n    from piezo_smc.compare.cli import main"),
    ("run", "from piezo_smc.compare import cli"),
    ("cases", "import piezo_smc.compare.report.tables"),
    ("report", "from ..run import runner"),
    ("run", "from .. import cli"),
])
def test_the_room_check_catches_an_upward_import(room, line):
    assert _room_violations(room, line)

