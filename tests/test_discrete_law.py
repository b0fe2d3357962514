"""Discrete law: difference-equation coefficients vs python-control, stability, retune rule."""

import control
import numpy as np
import pytest

from discrete.law import (METHODS, _assemble, closed_loop_poles, differentiator, discrete_blocks, discrete_law,
                          first_order, is_stable, max_pole_radius, retune, sampled_plant)
from laws.smc_dob import DesignSpec, design, linear_plant, loop_poles
from plants.config import ParameterError
from plants.pea import PlantParams

T = 1e-4
PLANT, SPEC = PlantParams(), DesignSpec()
GAINS = design(PLANT, SPEC)
SS_METHOD = {"euler": "euler", "backward": "backward_diff", "tustin": "tustin"}


def coeffs(sys):
    tf = control.tf(sys)
    num, den = np.trim_zeros(np.ravel(tf.num[0][0]), "f"), np.ravel(tf.den[0][0])
    n = max(len(num), len(den))
    num, den = np.pad(num, (n - len(num), 0)), np.pad(den, (n - len(den), 0))
    return num / den[0], den / den[0]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("tau", [GAINS.tau, 1 / GAINS.g])
def test_first_order_filters_match_sample_system(method, tau):
    ours = coeffs(first_order(tau, T, method))
    ref = coeffs(control.sample_system(control.tf([1.0], [tau, 1.0]), T, method=SS_METHOD[method]))
    np.testing.assert_allclose(ours[0], ref[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours[1], ref[1], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["euler", "backward"])
def test_differentiator_is_pure_backward_difference(method):
    d = differentiator(T, method, GAINS.w_d)
    # (z-1)/(T z) undoes python-control's backward-difference integrator T z/(z-1) exactly
    integ = control.sample_system(control.tf([1.0], [1.0, 0.0]), T, method="backward_diff")
    prod = control.minreal(d * integ, verbose=False)
    np.testing.assert_allclose(control.evalfr(prod, np.exp(1j * np.linspace(0.1, 3.0, 7))), 1.0, rtol=1e-9)
    num, den = coeffs(d)
    np.testing.assert_allclose(num, [1 / T, -1 / T])
    np.testing.assert_allclose(den, [1.0, 0.0])


def test_tustin_differentiator_maps_the_practical_one():
    ref = control.sample_system(control.tf([1.0, 0.0], [1 / GAINS.w_d, 1.0]), T, method="tustin")
    for a, b in zip(coeffs(differentiator(T, "tustin", GAINS.w_d)), coeffs(ref)):
        np.testing.assert_allclose(a, b, rtol=1e-9)


def test_own_assembly_equals_interconnect_wiring():
    a = discrete_law(GAINS, T, "euler")                 # python-control interconnect
    b = _assemble(GAINS, discrete_blocks(GAINS, T, "euler"), T)
    z = np.exp(1j * np.linspace(0.01, 3.1, 9))
    for i in (0, 1):
        np.testing.assert_allclose([control.evalfr(a[0, i], zz) for zz in z],
                                   [control.evalfr(b[0, i], zz) for zz in z], rtol=1e-7)


@pytest.mark.parametrize("method", ["backward", "tustin"])
def test_algebraic_loop_methods_build(method):
    law = discrete_law(GAINS, T, method)
    assert law.dt == T and law.ninputs == 2


def test_delay_zero_poles_equal_laws_loop_poles():
    ours = np.sort(np.abs(closed_loop_poles(PLANT, GAINS, 1 / T, "euler", 0.0)))
    ref = np.sort(np.abs(loop_poles(PLANT, GAINS, law=discrete_law(GAINS, T))))
    np.testing.assert_allclose(ours[-6:], ref[-6:], rtol=1e-6)


def test_fractional_delay_plant_brackets():
    lin = control.ss(linear_plant(PLANT))
    P0, P1, Ph = (sampled_plant(lin, T, d) for d in (0.0, 1.0, 0.5))
    w = np.exp(1j * 2 * np.pi * 500 * T)
    g0, g1, gh = (control.evalfr(P, w) for P in (P0, P1, Ph))
    # a one-sample delay is z^-1; half a sample sits between (phase)
    assert g1 == pytest.approx(g0 / w, rel=1e-9)
    assert np.angle(g1 / g0) < np.angle(gh / g0) < 0


def test_same_gains_unstable_at_10khz_and_retune_is_stable_with_margin():
    """The finding: the analog gains are unstable at 10 kHz (|z| ~ 1.5); the retune is stable x1 and x2."""
    assert max_pole_radius(PLANT, SPEC, 10e3, "euler", 1.0) > 1.2
    assert not is_stable(PLANT, SPEC, 10e3)
    r = retune(PLANT, SPEC, 10e3)
    assert is_stable(PLANT, r, 10e3, gain_margin=2.0)
    assert 0.05 < r.gain_scale < 0.5
    # the rule's "largest": 1 % more gain loses the 6 dB margin
    from discrete.law import scaled_spec
    assert not is_stable(PLANT, scaled_spec(r, 1.01), 10e3, gain_margin=2.0)


def test_same_gains_stable_at_200khz():
    assert is_stable(PLANT, SPEC, 200e3, "euler", 0.0)
    assert retune(PLANT, SPEC, 200e3, delay=0.0) is SPEC


@pytest.mark.parametrize("rate", [0, -1.0, float("nan")])
def test_bad_sample_rate(rate):
    with pytest.raises(ParameterError, match="sample_rate"):
        is_stable(PLANT, SPEC, rate)
