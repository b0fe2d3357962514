"""The schematics are drawn once per circuit and copied from the cache after, under the cache's rules:
keyed on everything drawn, an entry read only when whole, this user's alone and no link."""

import dataclasses
import os

import pytest

from piezo_smc.circuits import schematics as sch
from piezo_smc.circuits.blocks import controller_blocks
from piezo_smc.circuits.bom import netlist_names
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams


@pytest.fixture
def drawn(monkeypatch):
    """Fake drawings (the cache's logic, not schemdraw's): each call writes numbered sheets; returns the calls."""
    calls = []

    def fake(stem):
        calls.append(stem.name)
        paths = [stem.with_suffix(f".{fmt}") for fmt in sch.FORMATS]
        for p in paths:
            p.write_bytes(f"{p.name} drawing {len(calls)}".encode())
        return paths
    monkeypatch.setattr(sch, "draw_controller", lambda blocks, stem, names: fake(stem))
    monkeypatch.setattr(sch, "draw_block", lambda block, stem, names: fake(stem))
    return calls


def _sheets(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_second_run_copies_the_real_sheets_without_drawing(private_cache, tmp_path, monkeypatch):
    first = sch.write_schematics(tmp_path / "a")
    assert len(first) == 28 and all(p.stat().st_size > 1000 for p in first)

    def no_drawing(*args):
        raise AssertionError("drawn again")
    monkeypatch.setattr(sch, "draw_controller", no_drawing)
    monkeypatch.setattr(sch, "draw_block", no_drawing)
    second = sch.write_schematics(tmp_path / "b")
    assert [p.name for p in second] == [p.name for p in first]
    assert _sheets(tmp_path / "b") == _sheets(tmp_path / "a")
    assert all(p.stat().st_mode & 0o777 == 0o600 for p in (private_cache / "schematics").rglob("*") if p.is_file())


def test_a_tampered_or_truncated_entry_is_drawn_again(private_cache, tmp_path, drawn):
    sch.write_schematics(tmp_path / "a")
    assert len(drawn) == 14
    entry = next((private_cache / "schematics").iterdir())
    sheet = entry / "block_gain_k.png"
    os.chmod(sheet, 0o600)
    sheet.write_bytes(b"edited")
    sch.write_schematics(tmp_path / "b")
    assert len(drawn) == 28                                  # drawn again, not the edited bytes
    assert (tmp_path / "b" / "block_gain_k.png").read_bytes() != b"edited"


def test_an_entry_others_may_write_or_through_a_link_is_not_read(private_cache, tmp_path, drawn):
    sch.write_schematics(tmp_path / "a")
    entry = next((private_cache / "schematics").iterdir())
    os.chmod(entry, 0o777)
    sch.write_schematics(tmp_path / "b")
    assert len(drawn) == 28
    os.chmod(entry, 0o700)
    moved = tmp_path / "elsewhere"
    entry.rename(moved)
    entry.symlink_to(moved, target_is_directory=True)
    sch.write_schematics(tmp_path / "c")
    assert len(drawn) == 42 and entry.is_symlink()           # not read, and nothing written through it


def test_the_key_follows_every_part_value_and_designator():
    plant = PlantParams()
    blocks = controller_blocks(plant, design(plant))
    names = netlist_names(blocks)
    key = sch.drawing_key(blocks, names)
    assert sch.drawing_key(controller_blocks(plant, design(plant)), names) == key
    moved = [dataclasses.replace(b, parts=tuple(dataclasses.replace(p, value=p.value * 1.01) if p.ref == "Rf" else p
                                                for p in b.parts)) if b.name == "gain_k" else b for b in blocks]
    assert sch.drawing_key(moved, names) != key
    renamed = {**names, "gain_k": {**names["gain_k"], "Rf": "R99"}}
    assert sch.drawing_key(blocks, renamed) != key


def test_without_a_cache_every_run_draws(tmp_path, monkeypatch, drawn):
    monkeypatch.setenv("PIEZO_SMC_CACHE", "off")
    sch.write_schematics(tmp_path / "a")
    sch.write_schematics(tmp_path / "b")
    assert len(drawn) == 28
