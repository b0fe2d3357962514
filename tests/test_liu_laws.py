"""Tests of the Liu et al. control laws (laws/vcm_rls.py, vcm_ivsc.py, vcm_ifc.py, vcm_switch.py)."""

import numpy as np
import pytest

from piezo_smc.laws.vcm_ifc import IFCController, IFCDesign, ifc_c, ifc_inverse, ifc_step, ifc_threshold
from piezo_smc.laws.vcm_ivsc import (IVSCDesign, chattering_function, gains_from_poles, ivsc_control, model_coefficients,
                                     poles_from_gains, switching_gain_bounds)
from piezo_smc.laws.vcm_rls import RLS, pearson
from piezo_smc.laws.vcm_switch import DualSwitch, Mode
from piezo_smc.plants.vcm import TABLE_PLANT


def test_model_coefficients_from_table1():
    p = TABLE_PLANT
    a2, a3, b = model_coefficients(p.m_total, p.c_v, p.L1, p.R1, p.Kv, p.Km)
    assert a2 == pytest.approx(3839, rel=1e-3)
    assert a3 == pytest.approx(67.13, rel=1e-3)
    assert b == pytest.approx(680.3, rel=1e-3)


def test_gains_from_poles_stated_and_printed():
    c1, c2, KI = gains_from_poles([-10, -14 + 12j, -14 - 12j])
    assert (c1, c2) == pytest.approx((620.0, 38.0))
    assert KI == pytest.approx(3400 / 620)
    c1, c2, KI = gains_from_poles([-20, -60 + 15j, -60 - 15j])
    assert (c1, c2, KI) == pytest.approx((6225, 140, 12.29), rel=1e-3)
    r = np.sort_complex(poles_from_gains(620.0, 38.0, 3400 / 620))
    assert r == pytest.approx(np.sort_complex(np.array([-14 - 12j, -14 + 12j, -10])), abs=1e-6)


def test_equivalent_control_zeroes_sigma_dot():
    """On the nominal plant with d = 0, Ueq of Eq. 20 gives sigma_dot = (c2 - a3) sigma."""
    a2, a3, b = 3839.0, 67.1, 680.0
    c1, c2, KI = gains_from_poles([-10, -14 + 12j, -14 - 12j])
    d = IVSCDesign(a2, a3, b, c1, c2, KI, (0, 0, 0, 0), 500.0, 0.0, u_max=1e9)
    rng = np.random.default_rng(1)
    for _ in range(20):
        X1, X2, X3, Z, r = rng.normal(size=5) * [1e-4, 1e-3, 1e-2, 1e-5, 1e-4]
        U, ueq, du, sigma = ivsc_control(X1, X2, X3, Z, r, d)
        sdot = c1 * (X2 - KI * (r - X1)) + c2 * X3 + (-a2 * X2 - a3 * X3 + b * U)
        assert du == 0.0
        assert sdot == pytest.approx((c2 - a3) * sigma, rel=1e-9, abs=1e-12)


def test_equivalent_control_with_measured_x3_zeroes_sigma_dot_everywhere():
    """Eq. 19's definition solved with the measured X3: sigma_dot = 0 on the nominal plant off the surface too."""
    a2, a3, b = 3839.0, 67.1, 680.0
    c1, c2, KI = gains_from_poles([-10, -14 + 12j, -14 - 12j])
    d = IVSCDesign(a2, a3, b, c1, c2, KI, (0, 0, 0, 0), 500.0, 0.0, u_max=1e9, ueq_form="measured-x3")
    assert d.reaching_rate() == 0.0
    rng = np.random.default_rng(2)
    for _ in range(20):
        X1, X2, X3, Z, r = rng.normal(size=5) * [1e-4, 1e-3, 1e-2, 1e-5, 1e-4]
        U, _, _, sigma = ivsc_control(X1, X2, X3, Z, r, d)
        sdot = c1 * (X2 - KI * (r - X1)) + c2 * X3 + (-a2 * X2 - a3 * X3 + b * U)
        assert abs(sigma) > 1e-3
        assert sdot == pytest.approx(0.0, abs=1e-9 * abs(sigma) * max(c2, a3))
    with pytest.raises(ValueError, match="equivalent-control form"):
        IVSCDesign(a2, a3, b, c1, c2, KI, (0, 0, 0, 0), 500.0, 0.0, ueq_form="eq21")


def test_chattering_function_bounded_and_odd():
    for s in (-1e3, -1.0, 0.0, 1.0, 1e3):
        m = chattering_function(s, 1e-5, 500.0, 1850.0)
        assert abs(m) < 1 and m == pytest.approx(-chattering_function(-s, 1e-5, 500.0, 1850.0))


def test_rls_recovers_linear_parameters():
    rng = np.random.default_rng(0)
    theta = np.array([0.094, 3.657, 4.029])
    est = RLS(3, lam=1.0, f0=1e6)
    for _ in range(500):
        psi = rng.normal(size=3)
        est.update(psi, psi @ theta)
    assert est.theta == pytest.approx(theta, rel=1e-6)


def test_pearson():
    x = np.linspace(0, 1, 50)
    assert pearson(x, 2 * x + 1) == pytest.approx(1.0)
    assert pearson(x, -x) == pytest.approx(-1.0)


def test_ifc_inverse_roundtrip_and_eq33_number():
    p = TABLE_PLANT
    Fv = p.Kv * 2 / p.R1
    c = ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv)
    for x in (10e-9, 1e-6, 5e-6):
        V = ifc_inverse(x, c, p.ks, p.xi_per_volt)
        assert ifc_step(V, c, p.ks, p.xi_per_volt) == pytest.approx(x, rel=1e-12)
    # Eq. 33 at 7-8 V with Fn = weight brackets the printed 1.84 um
    lo, hi = ifc_step(np.array([7.0, 8.0]), c, p.ks, p.xi_per_volt)
    assert lo < 1.84e-6 < hi
    with pytest.raises(ValueError):
        ifc_c(0.05, 0.9, 1.0, 2.0)


def test_ifc_controller_raises_amplitude_when_stuck():
    p = TABLE_PLANT
    d = IFCDesign(c=1.0, ks=p.ks, xi_per_volt=p.xi_per_volt, aim=0.5, adapt=True)
    ctl = IFCController(d)
    v1 = ctl.next_pulse(1e-6, 0.0)
    v2 = ctl.next_pulse(1e-6, 0.0)   # did not move
    assert v2 > v1
    assert ctl.next_pulse(-1e-8, 0.0) == 0.0


def test_dual_switch_sequence():
    """Rough until Eq. 15 switches, fine latched, done only within tol *and* at rest, fine
    again as soon as |e| > tol (the done-latch bug: a moving table passing the band)."""
    sw = DualSwitch(10e-6, 10e-9)
    assert sw.update(450e-6, 0.0, True) is Mode.ROUGH
    assert sw.update(450e-6, 441e-6, False) is Mode.FINE
    assert sw.update(450e-6, 430e-6, True) is Mode.FINE           # latched
    assert sw.update(450e-6, 449.995e-6, False) is Mode.FINE      # in the band but moving
    assert sw.update(450e-6, 449.995e-6, True) is Mode.DONE
    assert sw.update(450e-6, 449.98e-6, True) is Mode.FINE        # 20 nm off: back to fine
    assert sw.update(200e-6, 449.995e-6, True) is Mode.ROUGH


def test_switching_gain_bounds_zero_for_matched_design_with_no_reach():
    """Eq. 22-23 with exact coefficients: the phi1 bound is c1 |c2 - a3| / b."""
    c1, c2, KI = gains_from_poles([-10, -14 + 12j, -14 - 12j])
    d = IVSCDesign(3839.0, 67.1, 680.0, c1, c2, KI, (0, 0, 0, 0), 500.0, 0.0)
    b1, b2, b3 = switching_gain_bounds(d, 3839.0, 67.1, 680.0)
    assert b1 == pytest.approx(c1 * abs(c2 - 67.1) / 680.0)
    assert b3 == pytest.approx(abs(2 * 67.1 - c2) / 680.0)
    assert b2 > 0


def test_ifc_threshold_and_ratchet():
    """Below the learned threshold no step is predicted; after a pulse that did not move the
    table the next amplitude rises by at most the ratchet."""
    p = TABLE_PLANT
    Fv = p.Kv * 1.8 / p.R1
    v0 = ifc_threshold(p.static_friction(), Fv, p.ks, p.kc, p.xi_per_volt)
    # (mu_s Fn - Fv) / (2 k_ser xi) = 0.61 N / (2 * 5.89e6 * 1.24e-7) = 0.42 V
    assert v0 == pytest.approx(0.416, abs=0.01)
    c = ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv)
    ctl = IFCController(IFCDesign(c=c, ks=p.ks, xi_per_volt=p.xi_per_volt, aim=0.4, v0=v0,
                                  ratchet=0.1))
    assert ctl.predict(0.9 * v0) == 0.0
    v1 = ctl.next_pulse(30e-9, 0.0)
    v2 = ctl.next_pulse(30e-9, 0.0)          # no motion seen
    assert ctl.v0 == pytest.approx(v1) and v1 < v2 <= v1 + 0.1 + 1e-12
    v3 = ctl.next_pulse(10e-9, 20e-9)        # moved 20 nm: g re-learned from it
    assert ctl.g == pytest.approx(20e-9 / (v2 - v1) ** 2)
    assert v3 < v2


def test_paper_ifc_does_not_learn():
    """adapt=False keeps the fixed c of Eq. 35: the same error gives the same pulse."""
    p = TABLE_PLANT
    c = ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), p.Kv * 2 / p.R1)
    ctl = IFCController(IFCDesign(c=c, ks=p.ks, xi_per_volt=p.xi_per_volt, aim=1.0, adapt=False))
    v1 = ctl.next_pulse(1e-6, 0.0)
    assert v1 == pytest.approx(ifc_inverse(1e-6, c, p.ks, p.xi_per_volt))
    assert ctl.next_pulse(1e-6, 0.5e-6) == pytest.approx(v1)
