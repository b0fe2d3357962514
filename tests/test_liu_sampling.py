"""The Liu laws as sampled code: Eq. 15 without the latch, the compute delay, the sample-rate sweep."""

import json
from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu import sampling
from piezo_smc.discrete.vcm_dsp import CommandDelay, SampledConfig
from piezo_smc.discrete.vcm_loop import run_dual
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model
from piezo_smc.laws.vcm_switch import DualSwitch, Mode


def test_eq15_without_latch_returns_to_the_rough_stage():
    latched, printed = DualSwitch(10e-6, 10e-9), DualSwitch(10e-6, 10e-9, latch=False)
    for sw in (latched, printed):
        assert sw.update(450e-6, 0.0, False) is Mode.ROUGH
        assert sw.update(450e-6, 445e-6, False) is Mode.FINE
    assert not latched.latch_held
    # an excursion out of the 10 um band after the switch: only Eq. 15 as printed restarts the IVSC
    assert latched.update(450e-6, 430e-6, False) is Mode.FINE
    assert printed.update(450e-6, 430e-6, False) is Mode.ROUGH
    assert latched.latch_held and not printed.latch_held
    assert printed.update(450e-6, 449.995e-6, True) is Mode.DONE


def test_run_whose_latch_never_held_is_the_no_latch_run():
    """The latch is the switch's only difference: a run it never acted in is the no-latch run to the bit
    (what lets `sampling.dual_rows` reuse liu-fig15's own run)."""
    s = liu.get_set("stated")
    cfg = SampledConfig(dt_plant=2e-7)
    a = run_dual(s.plant, s.fig15, s.ifc, cfg, [(0.0, 450e-6)], 1.2, s.dual)
    b = run_dual(s.plant, s.fig15, s.ifc, cfg, [(0.0, 450e-6)], 1.2, replace(s.dual, latch=False))
    assert a.metadata["latch_held"] is False and b.metadata["latch_held"] is False
    assert a.metadata["moves"][0]["t_done"] is not None           # the move went through rough, fine and done
    for k in ("position", "measured", "control"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    assert all(np.array_equal(a.signals[k], b.signals[k]) for k in a.signals)
    assert a.metadata["moves"] == b.metadata["moves"]


def test_command_delay():
    d = CommandDelay(2, 0.0)
    assert [d(u) for u in (1.0, 2.0, 3.0, 4.0)] == [0.0, 0.0, 1.0, 2.0]
    assert CommandDelay(0, 0.0)(5.0) == 5.0


def test_one_sample_delay_shifts_the_design_model_response():
    s = liu.get_set("stated")
    cfg = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
    a = run_ivsc_design_model(s.fig13, s.plant, cfg, 0.2, [(0.0, 450e-6)], [], ideal=True)
    b = run_ivsc_design_model(s.fig13, s.plant, SampledConfig(sensor_min=-np.inf, sensor_max=np.inf, delay_samples=1),
                              0.2, [(0.0, 450e-6)], [], ideal=True)
    # the first command reaches the coil one sample later: the position is still 0 one sample in
    assert a.position[1] > 0.0 and b.position[1] == 0.0 and b.position[2] == pytest.approx(a.position[1])
    assert b.control[0] == a.control[0]                  # the command itself is the same


@pytest.mark.slow
def test_dual_rows_no_latch_and_rates():
    rows = sampling.dual_rows(liu.get_set("stated"), SampledConfig(dt_plant=2e-7))
    nolatch = [r for r in rows if r["variant"] == "suite, Eq. 15 without latch"]
    assert [r["direction"] for r in nolatch] == ["forward", "backward"]
    for r in rows:
        assert r["chatters"] == (r["fine_entries"] > 1)
        assert r["within_tol"] == (abs(r["true_final_error_m"]) <= 10e-9)
    assert {r["fs_Hz"] for r in rows if "fs_Hz" in r} == {2000.0, 1000.0}
    json.dumps(rows, allow_nan=False)


def test_ivsc_rate_rows_judge_the_end_position():
    rows = sampling.ivsc_rows(liu.get_set("stated"))
    assert [(r["fs_Hz"], r["delay_samples"]) for r in rows] == list(sampling.IVSC_GRID)
    for r in rows:
        assert r["within_eps"] == (r["stable"] and abs(r["x_end_m"] - 450e-6) <= 10e-6)
    json.dumps(rows, allow_nan=False)
