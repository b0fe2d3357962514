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
from piezo_smc.support.config import ParameterError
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


def _edited_designs(tmp_path, stem: str, old: str, new: str) -> Path:
    """A copy of designs/ with one line of `stem`.toml edited (`old` -> `new`)."""
    folder = tmp_path / "designs"
    shutil.copytree(dz.FROZEN_DIR, folder)
    path = folder / f"{stem}.toml"
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))
    return path


def _cli_on(folder: Path, *args):
    """The command line with `folder` as the frozen designs (the checkout's designs/ stays as it is)."""
    code = ("import sys; from pathlib import Path; import piezo_smc.compare.run.design as dz; "
            f"dz.FROZEN_DIR = Path({str(folder)!r}); from piezo_smc.compare.cli.main import main; "
            "sys.exit(main(sys.argv[1:]))")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=600)


def _one_line(done) -> str:
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    return lines[0]


DSP_RUN = ("run", "--realizations", "dsp", "--experiments", "yannier-fig6", "--no-budget", "--quiet", "--jobs", "1")


def test_run_refuses_a_frozen_design_edited_past_the_rule(tmp_path):
    """The issue's case: gain_scale = 3.0 in the main DSP design (unstable in every case) is refused before
    any simulation, the file and its cases named; nothing is written."""
    path = _edited_designs(tmp_path, "dsp-10kHz-euler-delay0.2", "gain_scale = 0.2438", "gain_scale = 3.0")
    line = _one_line(_cli_on(path.parent, *DSP_RUN, "--out", tmp_path / "res"))
    assert f"{path}: breaks the design rule (a = 0, loop gain x0.8: unstable;" in line and "design --write" in line
    assert not (tmp_path / "res").exists()


def test_verify_refuses_a_frozen_circuit_edited_past_the_rule(tmp_path):
    """1.5x the circuit's SMC gain: M_s past 2 at loop gain x1.25 (design --check's case), refused by verify."""
    k = dz.read_frozen(dz.FROZEN_DIR / "analog-tl07x.toml")["spec"]["gain_scale"]
    path = _edited_designs(tmp_path, "analog-tl07x", f"gain_scale = {k!r}", f"gain_scale = {k * 1.5!r}")
    line = _one_line(_cli_on(path.parent, "verify", "--out", tmp_path / "res"))
    assert f"{path}: breaks the design rule (" in line and "loop gain x1.25: M_s" in line and "> 2" in line
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize("old, new, says", [
    ("gain_scale = 0.2438", "gain_scale = nan", "spec.gain_scale: must be finite, got nan"),
    ("tau = 0.0005118", "tau = 100.0", "spec.tau: must be between 1e-07 and 10, got 100.0"),
    ("max_sensitivity = 2.0", "max_sensitivity = 3.0", "its [rule] {'max_sensitivity': 3.0"),
])
def test_run_refuses_a_frozen_value_naming_the_file(tmp_path, old, new, says):
    path = _edited_designs(tmp_path, "dsp-10kHz-euler-delay0.2", old, new)
    line = _one_line(_cli_on(path.parent, *DSP_RUN, "--out", tmp_path / "res"))
    assert line.startswith(f"piezo-smc: error: {path}: ") and says in line, line


def _signed(entry: dict) -> dict:
    """`entry` re-digested as anyone may: the SHA-256 of its content (the old cache's only check)."""
    import hashlib
    content = {k: v for k, v in entry.items() if k not in ("sha256", "hmac")}
    return {**content, "sha256": hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()}


def test_an_edited_cache_entry_that_holds_the_rule_is_not_taken_for_the_search(tmp_path, monkeypatch, capsys):
    """The issue's case: an entry moved off the search's answer (a 10 % slower observer, 11 % more error
    coefficient, still within the rule), its digest recomputed: without the per-user secret it is refused and
    the design searched again."""
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    key = dz._key("dsp", _plant(), SPEC, RULE, {})
    searched = dz._get(key)
    path = dz._cache_file(key)
    entry = json.loads(path.read_text())
    entry["spec"]["observer_hz"] *= 0.9
    assert dz.holds(dz.evaluate(dz._model(key), key[1], DesignSpec(**entry["spec"]), RULE))
    path.write_text(json.dumps(_signed(entry)))
    assert dz._loaded(key) is None and "signature does not match" in capsys.readouterr().err
    import hmac
    entry["hmac"] = hmac.new(b"a guessed key" * 3, b"", "sha256").hexdigest()
    path.write_text(json.dumps(entry))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    assert dz._get(key).spec == searched.spec


@pytest.mark.parametrize("meddle", ["group-writable cache", "another user's cache", "key others may read",
                                    "entry is a link"])
def test_a_cache_others_may_write_is_never_read(tmp_path, monkeypatch, meddle):
    """A valid signed entry becomes untrusted when the build cache's rules fail: nothing is read from such a
    cache (the design is searched) and nothing written into it."""
    import os
    if meddle == "another user's cache" and os.getuid() != 0:
        pytest.skip("only root can give a folder to another user")
    root = tmp_path / "cache"
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(root))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    key = dz._key("dsp", _plant(), SPEC, RULE, {})
    searched = dz._get(key)
    path = dz._cache_file(key)
    assert dz._loaded(key) == searched
    if meddle == "group-writable cache":
        (root / "designs").chmod(0o770)
    elif meddle == "another user's cache":
        os.chown(root, 65534, 65534)
    elif meddle == "key others may read":
        (root / "designs" / dz.SECRET_FILE).chmod(0o644)
    else:
        moved = tmp_path / "elsewhere.json"
        path.rename(moved)
        path.symlink_to(moved)
    assert dz._loaded(key) is None
    if meddle in ("group-writable cache", "another user's cache"):
        before = sorted((p.name, p.stat().st_mtime_ns) for p in (root / "designs").iterdir())
        assert dz.cache_dir() is None and dz._stored(key, searched) is searched
        assert sorted((p.name, p.stat().st_mtime_ns) for p in (root / "designs").iterdir()) == before


@pytest.mark.slow
def test_design_write_regenerates_its_files_and_leaves_the_others(tmp_path):
    """design --write into a copy of designs/ holding a user's notes and an edited design: every frozen file
    is written afresh (the committed ones, to the byte: the search is deterministic), the notes untouched."""
    path = _edited_designs(tmp_path, "dsp-10kHz-euler-delay0.2", "gain_scale = 0.2438", "gain_scale = 3.0")
    notes = path.parent / "NOTES.md"
    notes.write_text("my notes\n")
    out = _cli("design", "--write", "--dir", str(path.parent))
    assert out.returncode == 0, out.stderr
    for stem, *_ in dz.FROZEN:
        assert (path.parent / f"{stem}.toml").read_bytes() == (dz.FROZEN_DIR / f"{stem}.toml").read_bytes(), stem
    assert notes.read_text() == "my notes\n"
    assert sorted(p.name for p in path.parent.iterdir()) == sorted(
        [f"{stem}.toml" for stem, *_ in dz.FROZEN] + ["NOTES.md"])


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


@pytest.mark.parametrize("doc", ["docs/design.md"])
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
