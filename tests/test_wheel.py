"""The wheel is the tool: built from the checkout, installed into a fresh virtual environment outside it, it
checks its frozen designs and its netlists, runs an experiment and the API examples.

The wheel is built by pip in its isolated build environment (setuptools>=77 of pyproject's build-system, from
PyPI or pip's cache, as `make install` gets it), from a copy of the checkout's files. The fresh environment
gets its runtime dependencies from the project's .venv through a ``.pth`` path line (no download): Python
adds such a path to sys.path without reading the ``.pth`` files inside it, so the editable install's import
hook there stays inactive and only the wheel provides ``piezo_smc`` (checked). Measured 2026-12-22: 4 min
17 s in all on the loaded 2-core machine.
"""

import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The frozen designs the wheel must carry (`compare.run.design.FROZEN`, one file each).
DESIGNS = sorted(p.name for p in (ROOT / "designs").glob("*.toml"))
#: The checked-in SPICE decks and their README the wheel must carry (what `netlists --check` reads).
NETLISTS = sorted(p.name for p in (ROOT / "netlists").iterdir())


def _run(cmd, cwd, env=None, timeout=900) -> subprocess.CompletedProcess:
    out = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{cmd}: exit {out.returncode}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


def _source_copy(dest: Path) -> Path:
    """The checkout's files (tracked and new, not ignored; links kept as links) in `dest`: the build writes its
    build/ and egg-info there, not into the checkout."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"],
                            capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        src, dst = ROOT / name, dest / name
        if not src.exists() and not src.is_symlink():
            continue                                          # deleted in the work tree
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        else:
            shutil.copy2(src, dst)
    return dest


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the fresh venv's python, its bin folder, a work folder outside the checkout, the wheel's path)."""
    base = tmp_path_factory.mktemp("wheel")
    source = _source_copy(base / "source")
    dist = base / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", dist, source],
         cwd=base)
    (wheel,) = dist.glob("piezo_smc-*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", venv], cwd=base)
    python = venv / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=base)
                .stdout.strip())
    (site / "project-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], cwd=base)
    work = base / "work"
    work.mkdir()
    return python, venv / "bin", work, wheel, site


@pytest.mark.slow
def test_the_wheel_carries_the_frozen_designs_the_netlists_and_only_piezo_smc(installed):
    *_, wheel, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    assert sorted(n.rsplit("/", 1)[1] for n in names if n.startswith("piezo_smc/designs/")) == DESIGNS
    assert sorted(n.rsplit("/", 1)[1] for n in names if n.startswith("piezo_smc/netlists/")) == NETLISTS
    assert "piezo_smc/netlists/closed_loop_fig8.cir" in names
    (metadata,) = {n.split("/")[0] for n in names} - {"piezo_smc"}
    assert metadata.endswith(".dist-info")


@pytest.mark.slow
def test_the_installed_wheel_is_the_one_imported(installed):
    python, _, work, _, site = installed
    out = _run([python, "-c", "import piezo_smc.compare.run.design as d, piezo_smc; "
                              "print(piezo_smc.__file__); print(d.FROZEN_DIR)"], cwd=work).stdout.split()
    assert Path(out[0]).resolve().is_relative_to(site.resolve()) and not Path(out[0]).resolve().is_relative_to(ROOT)
    assert Path(out[1]) == site / "piezo_smc" / "designs"


@pytest.mark.slow
def test_design_check_and_the_frozen_designs_from_the_wheel(installed):
    """`design --check` passes every frozen file from the wheel, and `design` reads the frozen board (it once
    searched afresh there, "not a frozen design: the parameters differ from the defaults")."""
    _, bin_, work, _, _ = installed
    check = _run([bin_ / "piezo-smc", "design", "--check"], cwd=work).stdout
    assert check.count("holds the rule") == len(DESIGNS), check
    shown = _run([bin_ / "piezo-smc", "design"], cwd=work).stdout
    assert "source: frozen (designs/analog-tl07x.toml)" in shown, shown


@pytest.mark.slow
def test_the_netlists_shipped_are_current(installed):
    """`netlists --check` from the wheel finds its decks (piezo_smc/netlists) and each one current."""
    _, bin_, work, _, site = installed
    check = _run([bin_ / "piezo-smc", "netlists", "--check"], cwd=work).stdout
    assert check.strip() == f"netlists in {site / 'piezo_smc' / 'netlists'} are current", check


@pytest.mark.slow
@pytest.mark.ngspice
def test_a_short_run_from_the_wheel(installed):
    """One experiment, all three realizations, a few seeds: the rows are the frozen designs' (their figures are
    in the rows' settings)."""
    _, bin_, work, _, _ = installed
    out = work / "results"
    _run([bin_ / "piezo-smc", "run", "--experiments", "yannier-fig6", "--seeds", "2", "--no-budget", "--quiet",
          "--jobs", "2", "--out", out], cwd=work)
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [r["realization"] for r in rows] == ["ideal", "analog", "dsp"]
    frozen = {"analog": 982.8, "dsp": 386.6}                  # design.surface_hz of designs/*.toml
    assert rows[2]["settings"]["spec"]["surface_hz"] == frozen["dsp"]
    assert math.isclose(rows[1]["settings"]["gains"]["C"], 2 * math.pi * frozen["analog"], rel_tol=1e-12)


@pytest.mark.slow
@pytest.mark.ngspice
@pytest.mark.parametrize("script", ["three_realizations.py", "unstable_design.py"])
def test_the_api_examples_from_the_wheel(installed, script):
    """The examples print from the wheel what docs/examples.md shows: the frozen designs' figures and errors,
    and the refusal of a design the rule rejects (seeded runs: the same digits)."""
    python, _, work, _, _ = installed
    shutil.copy(ROOT / "examples" / script, work)
    printed = _run([python, script], cwd=work).stdout
    section = (ROOT / "docs" / "examples.md").read_text().split(f'--8<-- "examples/{script}"', 1)[1]
    shown = section.split("It prints", 1)[1].split("```text\n", 1)[1].split("```", 1)[0].splitlines()
    assert printed.splitlines()[:len(shown)] == shown, printed
