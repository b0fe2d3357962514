"""The RLS of Liu et al. done right: gated samples, the in-range chirp, running vs final Km, Eq. 8's gain."""

import numpy as np
import pytest

from piezo_smc.compare import liu
from piezo_smc.compare.liu import fig11
from piezo_smc.laws.vcm_rls import identify_vcm


def _linear_data(n=4000, seed=3):
    """Exact data of Eq. 9's two regressions: V = L1 dI + R1 I + Km v, Km I = m1 a + cv v."""
    rng = np.random.default_rng(seed)
    dI, I, v, a = rng.normal(size=(4, n))
    L1, R1, Km, m1, cv = 0.094, 3.657, 4.029, 0.063, 1.778
    I = (m1 * a + cv * v) / Km
    return L1 * dI + R1 * I + Km * v, I, dI, v, a, (L1, R1, Km, m1, cv)


def test_skipped_samples_do_not_update_and_km_modes():
    V, I, dI, v, a, truth = _linear_data()
    est, hist = identify_vcm(V, I, dI, v, a)
    assert [est.L1, est.R1, est.Km] == pytest.approx(truth[:3], rel=1e-6)
    # exact data, yet the mass fit fed the running Km(k) keeps its early errors: m1 0.2 % off
    assert abs(est.m1 / truth[3] - 1) > 1e-3
    none, _ = identify_vcm(V, I, dI, v, a, use=np.zeros(len(V), dtype=bool))
    assert none.L1 == 0.0 and none.m1 == 0.0
    # a corrupted stretch left out: the estimate is the clean one
    Vbad = V.copy()
    Vbad[:500] += 5.0
    gated, _ = identify_vcm(Vbad, I, dI, v, a, use=np.arange(len(V)) >= 500)
    assert gated.R1 == pytest.approx(truth[1], rel=1e-6)
    final, _ = identify_vcm(V, I, dI, v, a, km="final")
    assert [final.m1, final.cv] == pytest.approx(truth[3:], rel=1e-6)
    with pytest.raises(ValueError, match="Km mode"):
        identify_vcm(V, I, dI, v, a, km="first")


def test_window_helpers():
    x = np.concatenate([np.zeros(30), np.full(70, 1.0)])
    assert fig11.best_window_fraction(x, 0.5) == 0.7
    clipped = np.zeros(100, dtype=bool)
    clipped[50] = True
    use = fig11.gate(clipped, 1000.0, 0.005)
    assert not use[45:56].any() and use[:45].all() and use[56:].all()


@pytest.fixture(scope="module")
def outcome(tmp_path_factory):
    """liu-fig11's quick variant, run once for this module's tests."""
    return liu.run_fig11(tmp_path_factory.mktemp("fig11"), quick=True)


@pytest.fixture(scope="module")
def quick(outcome):
    return {r["case"]: r for r in outcome.rows}


def test_fig11_rls_converges_and_window_clips(outcome, quick):
    required = {"experiment", "realization", "reference_pp_m", "error_pp_m", "error_pct", "paper_error_pp_m",
                "paper_error_pct"}
    assert all(required <= set(r) for r in outcome.rows)
    # tolerance: 10 s quick chirp; noise-free 2 % (observed 1.5 %, 0.4 % for the full 40 s),
    # with 10 nm / 0.1 mA sensor noise 5 %
    assert quick["noise-free"]["max_relerr"] < 0.02
    assert quick["noisy"]["max_relerr"] < 0.05
    # 0.05 V on the free VCM: 0.177 m/s/V x 0.05 V / (2 pi 0.9 Hz) = 1.6 mm amplitude >> 250 um
    assert quick["noisy"]["peak_displacement_m"] > 1e-3
    assert quick["noisy, +-250 um window"]["clipped_fraction"] > 0.5
    assert all(p.exists() for p in outcome.figures) and len(outcome.figures) == 2


def test_in_range_chirp_is_not_clipped_and_identifies(quick):
    band = [r for c, r in quick.items() if c.startswith("noisy, in-range chirp") and c.endswith("Hz")]
    (r,) = band
    assert r["clipped_fraction"] == 0.0 and r["chirp_amplitude_V"] == pytest.approx(0.05)
    assert r["peak_displacement_m"] < fig11.SENSOR_SPAN_M
    # 10 s quick chirp, 10 nm / 0.1 mA noise: within 5 % (40 s: 1.46 %, 0.23 % with the final Km)
    assert r["max_relerr"] < 0.05
    assert r["ensemble"]["n"] == 2 and r["max_relerr_se"] == r["ensemble"]["max_relerr"]["se"]
    # the paper's window clips nearly everything; the estimate from its clipped data is far off
    assert quick["noisy, +-250 um window"]["clipped_fraction"] > 0.9
    assert quick["noisy, +-250 um window"]["max_relerr"] > 0.5
    assert 0 < quick["noisy, +-250 um window, unclipped samples only"]["samples_used_fraction"] < 0.1
