"""The frozen designs' frequency-domain tables are computed once per content (designs and code) and read back
from the cache to the bit; an entry that fails a check is computed again."""

import json
import shutil

import numpy as np
import pytest

from piezo_smc.compare.run import frequency as fr
from piezo_smc.laws.frequency import LoopFigures


@pytest.fixture
def computed(monkeypatch):
    """A cheap stand-in for `design_frequency` (the cache's logic, not the margins'); returns its calls."""
    calls = []

    def fake(stem, key, rule):
        calls.append(stem)
        f = np.array([1.0, 10.0, 100.0])
        return ({"design": stem, "cases": [{"gain_margin_up": float("inf"), "stable": np.bool_(True)}]},
                {"f": f, "L": {0.0: f * (1 + 2j), 0.406: f / 3 - 1j}, "figures": [], "loop": "model"})
    monkeypatch.setattr(fr, "design_frequency", fake)
    return calls


def test_the_cached_tables_are_the_computed_ones_to_the_bit(private_cache, monkeypatch):
    tables, curves = fr._frequency_domain()

    def no_computing(*args):
        raise AssertionError("computed again")
    monkeypatch.setattr(fr, "design_frequency", no_computing)
    again, read = fr._frequency_domain()
    assert json.dumps(again) == json.dumps(tables)           # inf written as Infinity both times
    assert sorted(read) == sorted(curves)
    for stem, c in curves.items():
        assert np.array_equal(read[stem]["f"], c["f"]) and read[stem]["loop"] == c["loop"]
        assert read[stem]["L"].keys() == c["L"].keys()
        assert all(np.array_equal(read[stem]["L"][a], L) and read[stem]["L"][a].dtype == complex
                   for a, L in c["L"].items())
        assert all(isinstance(x, LoopFigures) for x in read[stem]["figures"])
        assert [x.crossovers_hz for x in read[stem]["figures"]] == [x.crossovers_hz for x in c["figures"]]
        assert [x.gm_up for x in read[stem]["figures"]] == [x.gm_up for x in c["figures"]]


def test_an_edited_or_misshapen_entry_is_computed_again(private_cache, computed):
    fr._frequency_domain()
    n = len(computed)
    entry = next((private_cache / fr.CACHE_KIND).iterdir())
    tables = entry / fr.TABLES_FILE
    tables.write_bytes(tables.read_bytes().replace(b"model", b"modem"))      # the SHA-256 no longer matches
    assert fr._frequency_domain()[1][computed[0]]["loop"] == "model" and len(computed) == 2 * n
    fr._frequency_domain()                                   # the edited entry was replaced by the computed one
    assert len(computed) == 2 * n and b"modem" not in tables.read_bytes()


def test_the_key_follows_the_frozen_design_files(tmp_path, monkeypatch):
    key = fr.tables_key()
    copy = tmp_path / "designs"
    shutil.copytree(fr.FROZEN_DIR, copy)
    monkeypatch.setattr(fr, "FROZEN_DIR", copy)
    assert fr.tables_key() == key
    first = sorted(copy.glob("*.toml"))[0]
    first.write_text(first.read_text() + "\n")
    assert fr.tables_key() != key
