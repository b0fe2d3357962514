"""Eq. 28's robustness claim tested: each IVSC law on other plants, verdict against the law's own H(s)."""

import json

import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu import robustness


@pytest.fixture(scope="module")
def rows():
    return {(r["law"], r["plant"]): r for r in robustness.robustness_rows(liu.get_set("stated"), quick=True)}


def test_nominal_plant_follows_h_and_heavier_shaft_does_not(rows):
    nominal = rows[("stated (Eq. 20)", "design model, m1 x1 (63 g)")]
    # exact states at 1 kHz: within a few um of H(s) (ZOH lag), inside the 10 um band
    assert nominal["max_dev_from_H_m"] < 5e-6 and nominal["verdict"] == "yes"
    heavy = rows[("stated (Eq. 20)", "design model, m1 x2 (126 g)")]
    # Eq. 20 uses the nominal a2, a3, b: m1 x2 overshoots to ~466 um and reaches 440 um at ~0.30 s
    assert heavy["peak_m"] == pytest.approx(466e-6, abs=2e-6) and heavy["t440_s"] == pytest.approx(0.303, abs=0.01)
    assert heavy["follows_H"] is False
    loaded = rows[("stated (Eq. 20)", "design model, loaded mass m1 + M (944 g)")]
    assert loaded["follows_H"] is False and loaded["max_dev_from_H_m"] > 1e-4
    for r in rows.values():
        assert r["follows_H"] == (r["max_dev_from_H_m"] <= robustness.ROBUST_TOL_M)
        assert r["verdict"] in ("yes", "no", "fragile")


def test_markdown_has_the_table(rows):
    json.dumps(list(rows.values()), allow_nan=False)       # summary.json holds them as they are
    md = robustness.robustness_markdown(list(rows.values()))
    assert "| law | plant |" in md and "loaded mass" in md
