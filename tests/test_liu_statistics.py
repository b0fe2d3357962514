"""Liu statistics: the dual controller over noise seeds (rows with mean, spread, se) and the settling table."""

import json

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu.fig15_seeds import seed_rows, seeds_markdown
from piezo_smc.compare.liu.fig15_settling import settling_rows
from piezo_smc.discrete.vcm_dsp import SENSOR_NOISE_RMS_M, SampledConfig, position_noise
from piezo_smc.plants.liu_paper import FINAL_TOL_M, SENSOR_LSB_M


def test_position_noise_is_seeded_and_off_by_default():
    assert not position_noise(SampledConfig(), 10).any()
    a = position_noise(SampledConfig(noise_x=3e-9, noise_seed=4), 20000)
    assert np.array_equal(a, position_noise(SampledConfig(noise_x=3e-9, noise_seed=4), 20000))
    assert not np.array_equal(a, position_noise(SampledConfig(noise_x=3e-9, noise_seed=5), 20000))
    assert a.std() == pytest.approx(3e-9, rel=0.03)           # 3 sigma of a 20 000-sample RMS estimate: 1.5 %
    assert SENSOR_NOISE_RMS_M == pytest.approx(SENSOR_LSB_M / np.sqrt(12))


@pytest.mark.slow
def test_seed_rows_carry_mean_spread_and_standard_error():
    s = liu.get_set("stated")
    rows = seed_rows(s, SampledConfig(dt_plant=2e-7), 2.0, range(1, 3))
    (r,) = rows                                                # the forward move only within 2 s
    e = r["ensemble"]
    te = e["true_final_error_m"]
    assert e["n"] == 2 and e["seeds"] == [1, 2]
    assert te["se"] == pytest.approx(te["std"] / np.sqrt(2)) and te["min"] <= te["mean"] <= te["max"]
    assert r["true_final_error_m"] == te["mean"] and r["true_final_error_se_m"] == te["se"]
    assert r["within_tol"] == (abs(te["mean"]) <= FINAL_TOL_M)
    if r["seeds_within_tol"] not in (0, 2):
        assert r["verdict"] == "fragile"
    json.dumps(rows, allow_nan=False)                          # summary.json holds them as they are
    assert "mean +- se" in seeds_markdown(rows)


@pytest.mark.slow
def test_settling_rows_verdict_from_the_true_error():
    (r,) = settling_rows(liu.get_set("stated"), SampledConfig(dt_plant=2e-7), (50e-6,))
    assert r["t_rough_s"] is not None and r["t_total_s"] is not None and r["t_rough_s"] < r["t_total_s"] < 1.5
    assert r["within_tol"] == (abs(r["true_final_error_m"]) <= FINAL_TOL_M)
