"""The documentation site: it builds with warnings as errors, its API reference covers the public names, and
the examples it shows run and print what it says they print."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import piezo_smc as ps

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def test_the_site_builds_without_warnings(tmp_path):
    """`mkdocs build --strict` (what `make docs` runs): a broken link, a missing page or an unresolved API
    entry is an error; the API page carries the docstrings."""
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    for docstring in (ps.simulate.__doc__, ps.TrackingResult.__doc__, ps.RunOptions.__doc__):
        assert docstring.split("\n")[0].split("`")[0].strip() in api
    examples = (tmp_path / "site" / "examples" / "index.html").read_text()
    assert "One reference, the three realizations, the frozen designs" in examples        # the script itself
    findings = (tmp_path / "site" / "findings" / "index.html").read_text()
    headline = (ROOT / "README.md").read_text().split("[start:headline]", 1)[1].split("[end:headline]", 1)[0]
    rows = [line.split("|")[1].strip() for line in headline.splitlines() if line.startswith("| yannier-")]
    assert len(rows) == 6 and all(row in findings for row in rows)     # the README's table, one source


def test_the_reference_documents_every_public_name():
    """Each name of `piezo_smc.__all__` has its `:::` entry in docs/api.md, at the object `ps` gives (so the
    strict build renders its docstring and its members' docstrings, and a name added to the API without its
    entry fails here)."""
    import importlib
    entries = re.findall(r"^::: (piezo_smc\.[\w.]+)\.(\w+)$", (ROOT / "docs" / "api.md").read_text(), re.M)
    documented = {name: getattr(importlib.import_module(module), name) for module, name in entries}
    missing = [n for n in ps.__all__ if n not in documented]
    assert not missing, missing
    assert all(documented[n] is getattr(ps, n) for n in ps.__all__)


def test_the_readme_points_to_the_api_docs():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python API", 1)[1].split("\n## ", 1)[0]
    assert "import piezo_smc as ps" in section and "make docs" in section and "docs/guide.md" in section


def test_every_page_the_readme_links_is_in_the_sites_nav():
    """The README is a newcomer's page: the detail it points to lives in docs/, each page in mkdocs.yml's nav."""
    import yaml
    linked = set(re.findall(r"\]\(docs/([\w-]+\.md)\)", (ROOT / "README.md").read_text()))

    def pages(entry):
        if isinstance(entry, str):
            return {entry}
        items = entry.values() if isinstance(entry, dict) else entry
        return set().union(*(pages(e) for e in items))
    nav = pages(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"])
    assert {"cli.md", "findings.md", "layers.md", "codegen.md", "performance.md"} <= linked
    assert linked <= nav and all((ROOT / "docs" / page).is_file() for page in linked), linked - nav


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_every_example_uses_the_public_api_only(script):
    """An example imports the package only as ``import piezo_smc as ps`` and names only `ps.__all__`'s names."""
    import ast
    tree = ast.parse(script.read_text())
    ours = [a for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names if a.name.startswith("piezo_smc")]
    assert [(a.name, a.asname) for a in ours] == [("piezo_smc", "ps")]
    assert not [n.module for n in ast.walk(tree)
                if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("piezo_smc")]
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and getattr(n.value, "id", "") == "ps"}
    assert used and used <= set(ps.__all__), used - set(ps.__all__)


def _printed_block(page: str, script: str) -> list[str]:
    """The lines of the ```text block after "It prints" in the section of docs/`page` that shows `script`
    (none: the page quotes no output of it)."""
    section = (ROOT / "docs" / page).read_text().split(f'--8<-- "examples/{script}"', 1)[1].split("\n## ", 1)[0]
    if "It prints" not in section:
        return []
    return section.split("It prints", 1)[1].split("```text\n", 1)[1].split("```", 1)[0].splitlines()


def test_the_examples_page_quotes_the_output_of_its_scripts():
    """The page shows every script of examples/, and quotes the output of those two (the test below compares
    it with what they print)."""
    page = (ROOT / "docs" / "examples.md").read_text()
    assert all(f'--8<-- "examples/{p.name}"' in page for p in EXAMPLES)
    quoted = [p.name for p in EXAMPLES if _printed_block("examples.md", p.name)]
    assert {"three_realizations.py", "unstable_design.py"} <= set(quoted), quoted


@pytest.mark.slow
@pytest.mark.ngspice
@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_every_example_runs(script, tmp_path):
    """Each script in examples/ runs as a user would run it (from another folder); those the examples page
    quotes print what it quotes (the runs are seeded: the same digits on every run)."""
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.strip()
    quoted = _printed_block("examples.md", script.name)
    assert out.stdout.splitlines()[:len(quoted)] == quoted
