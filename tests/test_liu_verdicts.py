"""Liu audit verdicts: the two readings of a sentence, the fragile label (docs/liu.md rules), the Eq. 20 forms."""

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu import audit
from piezo_smc.compare.liu.common import fragile_exact, fragile_seeds, seed_stats, verdict, verdict_text
from piezo_smc.compare.liu.fig15_moves import reading_within
from piezo_smc.compare.liu.fig15_sensitivity import flips
from piezo_smc.laws.vcm_ivsc import gains_from_poles
from piezo_smc.plants.liu_paper import PRINTED_COEFFS, PRINTED_GAINS, SENSOR_LSB_M, STATED_POLES
from piezo_smc.plants.vcm import TABLE_PLANT


def test_fragile_rules():
    # rule 3: an exact value 2.5 ms outside a 50 ms tolerance (5 % of it) is fragile, 9 ms outside is not
    assert fragile_exact(0.4475, 0.5, 0.05) and not fragile_exact(0.441, 0.5, 0.05)
    assert fragile_exact(0.5475, 0.5, 0.05) and not fragile_exact(0.5, 0.5, 0.05)
    # rule 1: seeds that disagree, or an edge within 2 standard errors of the mean
    assert fragile_seeds([9e-9, 11e-9], 0.0, 10e-9)
    assert not fragile_seeds([1e-9, 2e-9, 3e-9], 0.0, 10e-9)
    assert fragile_seeds([-9.9e-9, -9.8e-9, -9.95e-9], 0.0, 10e-9) is False   # all pass, edge 3+ se away
    st = seed_stats([1.0, 2.0, 3.0])
    assert (st["n"], st["mean"], st["std"]) == (3, 2.0, 1.0) and st["se"] == pytest.approx(1 / np.sqrt(3))
    assert verdict(True, True) == "fragile" and verdict(False) == "no" and verdict(None) is None
    assert verdict_text(False, True) == "fragile (no)" and verdict_text(True) == "yes"


def test_fig15_reading_counts_whole_codes():
    assert reading_within(-1.0000000000065512e-08, SENSOR_LSB_M)       # 449.99 um read back in floats
    assert not reading_within(-2e-8, SENSOR_LSB_M)
    nominal = {"direction": "forward", "within_tol": False}
    sens = [{"direction": "forward", "within_tol": True, "quantity": "IFC aim", "value": "0.3"},
            {"direction": "backward", "within_tol": True, "quantity": "IFC aim", "value": "0.3"},
            {"direction": "forward", "within_tol": False, "quantity": "IFC aim", "value": "0.5"}]
    assert flips(nominal, sens, "within_tol") == ["IFC aim 0.3"]


def test_h_step_readings_of_the_440um_sentence():
    gs = gains_from_poles(STATED_POLES)
    assert audit.x_at_level_time(*gs) == pytest.approx(444.1e-6, abs=0.1e-6)
    assert audit.x_at_level_time(*PRINTED_GAINS) == pytest.approx(450.0e-6, abs=0.2e-6)
    # a2/b = Km + R1 cv/Kv: Table 1 gives 5.64 V s/m, the printed triple 0.0132
    a2, _, b = liu.sets.plant_model_coefficients(TABLE_PLANT)
    p = TABLE_PLANT
    assert audit.a2_over_b(a2, b) == pytest.approx(p.Km + p.R1 * p.c_v / p.Kv, rel=1e-12)
    assert audit.a2_over_b(PRINTED_COEFFS[0], PRINTED_COEFFS[2]) == pytest.approx(0.01323, abs=1e-5)


@pytest.mark.slow
def test_audit_two_readings_fragility_and_eq20_forms():
    fig15 = [{"experiment": "liu-fig15", "variant": "suite", "direction": "forward", "reference_m": 450e-6,
              "final_error_m": -1e-8, "true_final_error_m": -12.6e-9, "reading_within": True, "within_tol": False,
              "reading_fragile": False, "true_fragile": True, "fragile_note": "flipped by IFC aim 0.3"}]
    rows = {r["quantity"]: r for r in liu.audit_rows(fig15=fig15)}
    first = rows["440 um at 0.5 s, first crossing: t(440 um) of H(s), stated poles [s]"]
    at = rows["440 um at 0.5 s, position at 0.5 s: x(0.5 s) of H(s), stated poles [um]"]
    assert (first["agrees"], first["verdict"]) == (False, "fragile")
    assert at["verdict"] == "yes"
    assert rows["440 um at 0.5 s, position at 0.5 s: x(0.5 s) of H(s), printed gains [um]"]["verdict"] == "no"
    # Eq. 20 literally rejects the printed gains; with the measured X3 they settle, and the stated design loses 10 N
    assert rows["printed gains on Table 1, Eq. 20 as printed: sigma stable"]["verdict"] == "no"
    assert rows["printed gains on Table 1, sigma_dot = 0 with the measured X3 (Eq. 19): settles at 450 um by 2 s"][
        "verdict"] == "yes"
    assert rows["stated poles, sigma_dot = 0 with the measured X3: recovers from 10 N"]["verdict"] == "no"
    assert rows["Fig. 15 forward, reading: the sensor at the end of the move [um]"]["verdict"] == "yes"
    assert rows["Fig. 15 forward, true error at the end of the move [nm]"]["verdict"] == "fragile"
    assert "adjusted" in rows["Fig. 15 forward, true error at the end of the move [nm]"]["note"]
    md = liu.audit_markdown()
    assert "liu-fig15 not in this run" in md and "fragile (no)" in md
