"""The frozen designs (designs/*.toml): committed data every command reads, checked against the rule;
one design however the search's inputs are perturbed; a cache that is data, never code."""

import json
import pickle
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import piezo_smc.compare.run.design as dz
from piezo_smc.discrete.law import SampledLoop
from piezo_smc.laws.design_rule import DesignRule, choose
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.config import ParameterError
from piezo_smc.plants.pea import PlantParams

ROOT = Path(__file__).resolve().parents[1]
PLANT, SPEC, RULE = PlantParams(), DesignSpec(), DesignRule()


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_every_command_reads_the_frozen_designs():
    """The default plant's designs come from designs/, noise settings and the [design] figures aside."""
    noisy = replace(PLANT, sensor=replace(PLANT.sensor, noise_seed=7, noise_rms=3e-9))
    d = dz.dsp_design(noisy, replace(SPEC, surface_hz=123.0), RULE)
    assert d.source == "frozen (designs/dsp-10kHz-euler-delay0.2.toml)"
    frozen = dz.read_frozen(dz.FROZEN_DIR / "dsp-10kHz-euler-delay0.2.toml")
    assert d.spec == DesignSpec(**frozen["spec"])
    assert dz.analog_design(PLANT, SPEC, RULE).source == "frozen (designs/analog-tl07x.toml)"


def test_design_check_passes_on_main():
    out = _cli("design", "--check")
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("PASS") == len(dz.FROZEN)


def test_design_check_fails_on_a_design_that_breaks_the_rule(tmp_path):
    """A frozen file edited to 1.5x the SMC gain: M_s past 2 at loop gain x1.25, exit 1, the file named."""
    folder = tmp_path / "designs"
    shutil.copytree(dz.FROZEN_DIR, folder)
    path = folder / "analog-tl07x.toml"
    k = dz.read_frozen(path)["spec"]["gain_scale"]
    path.write_text(path.read_text().replace(f"gain_scale = {k!r}", f"gain_scale = {k * 1.5!r}"))
    out = _cli("design", "--check", "--dir", str(folder))
    assert out.returncode == 1, out.stdout + out.stderr
    assert "FAIL designs/analog-tl07x.toml: breaks the rule" in out.stdout
    assert out.stdout.count("PASS") == len(dz.FROZEN) - 1


def test_design_check_fails_on_a_part_that_is_not_the_sized_one(tmp_path):
    folder = tmp_path / "designs"
    shutil.copytree(dz.FROZEN_DIR, folder)
    path = folder / "analog-tl07x.toml"
    text = path.read_text()
    first = next(line for line in text.splitlines() if line.startswith("value = ") and "e-" not in line)
    path.write_text(text.replace(first, "value = 9310.0", 1))
    found = {name: (ok, why) for name, ok, why in dz.check_frozen(folder)}
    assert found["designs/analog-tl07x.toml"] == (False, "its [[part]] list is not what sizing its figures gives")


def test_a_malformed_frozen_file_is_one_line(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text("schema = 1\n[spec\n")
    with pytest.raises(ParameterError, match="not a readable design file"):
        dz.read_frozen(path)
    path.write_text('schema = 1\n[inputs]\nsha256 = "x"\n[rule]\n[spec]\n[search]\n')
    with pytest.raises(ParameterError, match="`case` missing"):
        dz.read_frozen(path)


def test_design_says_when_it_searched(tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("[stage]\nresonance_hz = 2050.0\n")
    out = _cli("design", "--realization", "dsp", "--params", str(params))
    assert out.returncode == 0, out.stderr
    assert "source: searched" in out.stdout and "not a frozen design" in out.stdout
    out = _cli("design", "--write", "--params", str(params))
    assert out.returncode == 2 and "--params does not apply to --write/--check" in out.stderr


@pytest.mark.parametrize("grid", ["perturbed 1e-12", "601 points", "900 points"])
def test_the_search_lands_on_the_frozen_design_however_its_inputs_move(grid):
    """The tie-break and the canonical rounding: the same four-digit design when the frequency grid
    moves by 1e-12 or has other points (the old search moved 0.2 % along the ridge under such changes)."""
    model = SampledLoop(PLANT, 10e3, "euler", 0.2)
    f0 = model.frequencies()
    f = {"perturbed 1e-12": f0 * (1 + 1e-12), "601 points": np.geomspace(f0[0], f0[-1], 601),
         "900 points": np.geomspace(f0[0], f0[-1], 900)}[grid]
    model.frequencies = lambda: f
    d = choose(model, PLANT, SPEC, RULE)
    assert d.spec == DesignSpec(**dz.read_frozen(dz.FROZEN_DIR / "dsp-10kHz-euler-delay0.2.toml")["spec"])


def _plant():
    return replace(PLANT, stage=replace(PLANT.stage, resonance_hz=PLANT.stage.resonance_hz * 1.02))


def test_a_crafted_cache_entry_is_never_run_and_a_foreign_design_never_used(tmp_path, monkeypatch, capsys):
    """A pickle that would run code, and a valid entry of another design under this key's name: both
    ignored with one line, the design searched again (and no file written by the pickle)."""
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    key = dz._key("dsp", _plant(), SPEC, RULE, {})
    searched = dz._get(key)
    entry = dz._cache_file(key)
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))

    entry.write_bytes(pickle.dumps(Evil()))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    assert dz._get(key) == searched and not marker.exists()
    assert "design cache entry" in capsys.readouterr().err
    other = dz._key("dsp", _plant(), SPEC, RULE, {"delay": 0.5})
    dz._get(other)
    foreign = json.loads(dz._cache_file(other).read_text())
    entry.write_text(json.dumps(foreign))                 # right layout and digest, another key
    monkeypatch.setattr(dz, "_DESIGNS", {})
    assert dz._loaded(key) is None
    foreign["key"] = dz._entry_name(key)                  # the key forged, the digest now wrong
    entry.write_text(json.dumps(foreign))
    assert dz._loaded(key) is None
    assert "pickle" not in Path(dz.__file__).read_text()


@pytest.mark.parametrize("doc", ["docs/design.md", "README.md"])
def test_the_documented_design_table_is_the_frozen_files(doc):
    start, end = dz.TABLE_MARKERS
    text = (ROOT / doc).read_text()
    assert text.count(start) == 1 and text.count(end) == 1, f"{doc} lacks the generated table's markers"
    table = text.split(start)[1].split(end)[0].strip()
    assert table == dz.frozen_markdown().strip(), f"{doc}: regenerate the table with compare.run.design.frozen_markdown"


def test_the_numeric_stack_is_pinned_and_installed():
    """constraints.txt pins what the frozen numbers were verified with, and make installed exactly that."""
    from importlib.metadata import version
    pins = dict(line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines()
                if line and not line.startswith("#"))
    for name in ("numpy", "scipy", "control", "numba", "PySpice"):
        assert pins.get(name) == version(name), name
