"""Tests of the Liu et al. experiments (compare/liu.py), quick variants."""

import numpy as np
import pytest

from compare import liu
from discrete.vcm_loop import (DerivativeFilter, SampledConfig, run_ivsc_design_model)
from plants.vcm import TABLE_PLANT

REQUIRED = {"experiment", "realization", "reference_pp_m", "error_pp_m", "error_pct",
            "paper_error_pp_m", "paper_error_pct"}


def test_interface():
    assert set(liu.EXPERIMENTS) == {"liu-fig11", "liu-fig13", "liu-fig14", "liu-fig15"}
    assert liu.PAPER_SETS[0] == "stated"
    with pytest.raises(ValueError, match="unknown Liu parameter set 'nope'; choose one of: stated"):
        liu.get_set("nope")
    with pytest.raises(ValueError):
        liu.run_fig13(__import__("pathlib").Path("/nonexistent-never-created"), "nope")


def test_derivative_filter_constant_acceleration():
    """Tustin filter returns a constant acceleration exactly after its transient."""
    f = DerivativeFilter(200.0, 1e-3)
    f.reset(0.0)
    t = np.arange(200) * 1e-3
    for k, tk in enumerate(t):
        x, v, a = f.update(1e-3 * tk ** 2)
    assert a == pytest.approx(2e-3, rel=1e-6)


def test_fig11_rls_converges(tmp_path):
    out = liu.run_fig11(tmp_path, quick=True)
    rows = {r["case"]: r for r in out.rows}
    for r in out.rows:
        assert REQUIRED <= set(r)
    # tolerance: 10 s quick chirp; noise-free 2 % (observed 1.5 %, 0.4 % for the full 40 s),
    # with 10 nm / 0.1 mA sensor noise 5 %
    assert rows["noise-free"]["max_relerr"] < 0.02
    assert rows["noisy"]["max_relerr"] < 0.05
    assert rows["noisy"]["r_current"] > 0.99
    assert all(p.exists() for p in out.figures)


def test_fig13_stated_poles_time(tmp_path):
    out = liu.run_fig13(tmp_path, quick=True)
    model = [r for r in out.rows if r["realization"] == "model" and r["disturbance_N"] == 0][0]
    # H(s) of Eq. 27 with the stated poles reaches 440 um at 0.4475 s; the sampled loop with
    # exact states within two samples + ZOH lag (10 ms)
    assert model["t440_s"] == pytest.approx(0.4475, abs=0.01)
    assert abs(model["x_at_2s_m"] - 450e-6) < 0.1e-6
    dist = [r for r in out.rows if r["realization"] == "model" and r["disturbance_N"] == 10][0]
    # the printed design does not reject 10 N: excursion larger than the 40 mm physical bound
    assert dist["dev_after_disturbance_m"] > 40e-3


def test_printed_gains_faster(tmp_path):
    cfg = SampledConfig(sensor_window=(-np.inf, np.inf))
    s = liu.get_set("printed-gains")
    d = s.fig13
    # same printed gains but with a3 large enough for a stable reaching law, to isolate the poles
    from dataclasses import replace
    tr = run_ivsc_design_model(replace(d, u_max=1e6), TABLE_PLANT, cfg, 1.0, [(0.0, 450e-6)],
                               [(0.5, 0.0)], ideal=True)
    hit = tr.t[np.argmax(tr.x >= 440e-6)] if tr.x.max() >= 440e-6 else None
    assert hit is None or hit < 0.3


def test_fig14_quick(tmp_path):
    out = liu.run_fig14(tmp_path, quick=True)
    r = out.rows[0]
    # Eq. 33 at 7-8 V with Fn = weight: within 10 % of the printed 1.84 um
    assert r["eq33_step_7_8V_m"] == pytest.approx(1.84e-6, rel=0.1)
    assert r["mean_step_7_8V_m"] > 0
    assert r["conv_error_dt1e7_m"] < 1e-9


def test_fig15_quick_stated_within_10nm(tmp_path):
    """Default set, forward move: rough IVSC to 10 um, IFC to within one sensor code of 10 nm."""
    out = liu.run_fig15(tmp_path, quick=True)
    r = out.rows[0]
    assert r["direction"] == "forward"
    assert r["t_contact_s"] is not None and r["t_rough_s"] is not None and r["t_rough_s"] < 1.0
    assert r["within_10nm"] and abs(r["final_error_m"]) <= 10e-9
    assert r["t_total_s"] is not None and r["t_total_s"] < 2.0


def test_audit_lists_known_issues():
    rows = liu.audit_rows()
    by = {r["quantity"].split(" ")[0]: r for r in rows}
    assert by["a2"]["agrees"] is False and by["b"]["agrees"] is False
    md = liu.audit_markdown()
    assert "| quantity | printed | suite | agrees? | note |" in md
    assert "6225" in md and "12.29" in md
