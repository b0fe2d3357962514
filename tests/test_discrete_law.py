"""Discrete law: difference-equation coefficients vs python-control, stability, retune rule."""

from dataclasses import replace

import control
import numpy as np
import pytest

import math

from discrete.law import (METHODS, RETUNE_STEPS, _assemble, closed_loop_poles, decay_rates, differentiator,
                          discrete_blocks, discrete_law, first_order, is_stable, largest_k, lattice_spec,
                          loop_poles_fast, margins_met, max_pole_radius, retune, retune_search, retune_uniform,
                          sampled_plant, scaled_spec, sensitivity_peak, slowest_decay, slowest_mode)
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


def test_same_gains_unstable_at_10khz_and_uniform_retune_is_stable_with_margin():
    """The finding: the analog gains are unstable at 10 kHz (|z| ~ 1.5); the one-factor retune is stable x1, x2."""
    assert max_pole_radius(PLANT, SPEC, 10e3, "euler", 1.0) > 1.2
    assert not is_stable(PLANT, SPEC, 10e3)
    r = retune_uniform(PLANT, SPEC, 10e3)
    assert is_stable(PLANT, r, 10e3, gain_margin=2.0)
    assert 0.05 < r.gain_scale < 0.5
    # the rule's "largest": 1 % more gain loses the 6 dB margin
    assert not is_stable(PLANT, scaled_spec(r, 1.01), 10e3, gain_margin=2.0)


A = PLANT.stage.bw_alpha


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("spec", [SPEC, scaled_spec(SPEC, 0.25), lattice_spec(SPEC, (0, 0, 6, 0), 0.2)])
@pytest.mark.parametrize("delay, a, k", [(1.0, 0.0, 1.0), (0.5, A, 2.0), (0.0, A, 1.0)])
def test_polynomial_loop_poles_equal_state_space_poles(method, spec, delay, a, k):
    """The retune search's fast path: same closed-loop poles (z != 0) as the interconnected state space."""
    g = design(PLANT, spec)
    ref = closed_loop_poles(PLANT, g, 10e3, method, delay, a, k)
    ours = loop_poles_fast(PLANT, g, 10e3, method, delay, a, k)
    ref, ours = ref[np.abs(ref) > 1e-6], ours[np.abs(ours) > 1e-6]
    assert len(ref) == len(ours)
    for p in ref:                                   # each pole matched (relative 1e-6 of |z| <= 2)
        assert np.min(np.abs(ours - p)) < 2e-6


def test_slow_mode_is_the_low_frequency_pair_of_the_two_integrators():
    """docs/dsp.md: the tau-PI and the observer's integral on a spring-like plant make a pair

        s^2 + 2 z w s + w^2,  w^2 = k' g C D / (tau w_n^2),
        2 z w = k' ((1 + g tau) C D + g (C + D)) / (tau w_n^2),  k' = gain_scale (1 - a),

    (valid while k' << 1). Checked on the uniform retune, where that pair is the slowest
    mode, within 15 %. The analog design's slowest pair is well damped (zeta > 0.6 at
    a = A, -702 +- 790j 1/s); the uniform retune's is not (zeta < 0.2).
    """
    w_n2 = PLANT.stage.stiffness / PLANT.stage.mass
    u = retune_uniform(PLANT, SPEC, 10e3)
    g = design(PLANT, u)
    for a in (0.0, A):
        kp = u.gain_scale * (1 - a)
        w2 = kp * g.g * g.C * g.D / (g.tau * w_n2)
        two_zw = kp * ((1 + g.g * g.tau) * g.C * g.D + g.g * (g.C + g.D)) / (g.tau * w_n2)
        z = closed_loop_poles(PLANT, g, 10e3, "euler", 1.0, a)
        s = np.log(z[np.argmin(decay_rates(z, 10e3))]) * 10e3
        assert -s.real == pytest.approx(two_zw / 2, rel=0.15)
        assert abs(s) == pytest.approx(math.sqrt(w2), rel=0.15)
        assert -s.real / abs(s) < 0.2
    p = loop_poles(PLANT, design(PLANT, SPEC), A)
    slow = p[np.argmax(p.real)]
    assert -slow.real / abs(slow) > 0.6


RT = retune_search(PLANT, SPEC, 10e3)


def test_retune_has_the_stated_margins():
    """6 dB gain margin (state-space path, a = 0 and a = A) and 0.5 sample of delay margin; K is the largest."""
    r = retune(PLANT, SPEC, 10e3)
    assert r == RT.spec
    assert is_stable(PLANT, r, 10e3, gain_margin=2.0)
    g = design(PLANT, r)
    for a in (0.0, A):
        assert np.max(np.abs(closed_loop_poles(PLANT, g, 10e3, "euler", 1.5, a))) < 1.0
    # bisection to 1 %: 2 % more K loses a margin
    assert not margins_met(PLANT, replace(r, gain_scale=r.gain_scale * 1.02), 10e3, gain_margin=2.0,
                           delay_margin=0.5)
    # never above the design: bandwidths <= the design's, tau >= the design's, K factor <= 1
    assert r.surface_hz <= SPEC.surface_hz and r.reaching_hz <= SPEC.reaching_hz
    assert r.observer_hz <= SPEC.observer_hz and r.tau >= SPEC.tau and r.gain_scale <= SPEC.gain_scale


def test_retune_is_a_lattice_maximum_of_the_slowest_decay():
    """No neighbour on the sqrt(2) lattice (each with its own largest K) has a faster slowest mode.

    The neighbours are re-evaluated here with the state-space poles, not taken from the search.
    """
    assert all(0 <= i <= RETUNE_STEPS for i in RT.index)
    for axis in range(4):
        for step in (1, -1):
            n = list(RT.index)
            n[axis] += step
            if not 0 <= n[axis] <= RETUNE_STEPS:
                continue
            k = largest_k(lambda k: margins_met(PLANT, lattice_spec(SPEC, tuple(n), k), 10e3, gain_margin=2.0,
                                                delay_margin=0.5))
            if k is None:
                continue
            g = design(PLANT, lattice_spec(SPEC, tuple(n), k))
            d = min(np.min(decay_rates(closed_loop_poles(PLANT, g, 10e3, "euler", 1.0, a), 10e3)) for a in (0, A))
            assert d <= RT.decay + 1e-6


def test_retune_at_10khz_lowers_the_observer_and_k_and_speeds_up_the_slow_mode():
    """The 10 kHz finding: keep C, D, tau; observer 2 kHz -> 250 Hz; K x ~0.2; slowest decay 5.9 -> 45 1/s."""
    assert RT.index == (0, 0, 6, 0)
    assert RT.spec.observer_hz == pytest.approx(250.0)
    assert 0.15 < RT.k < 0.25
    uni = slowest_decay(PLANT, retune_uniform(PLANT, SPEC, 10e3), 10e3)
    assert 5 < uni < 7
    assert RT.decay > 6 * uni
    d, f = slowest_mode(PLANT, RT.spec, 10e3)
    assert d == pytest.approx(RT.decay) and 20 < f < 50
    # robustness no worse than the uniform rule's: peak sensitivity (both ~3.6, set by the 800 Hz resonance)
    assert sensitivity_peak(PLANT, RT.spec, 10e3) <= sensitivity_peak(PLANT, retune_uniform(PLANT, SPEC, 10e3), 10e3)


def test_sensitivity_peak_matches_the_state_space_loop():
    """M_s from the polynomials equals |1/(1 - P L)| evaluated on the interconnected state-space parts."""
    r = RT.spec
    g = design(PLANT, r)
    law = discrete_law(g, 1e-4)
    f = np.logspace(-1, np.log10(5e3), 4000)[:-1]
    w = 2 * np.pi * f
    Ly = law[0, 1].frequency_response(w).complex.ravel()
    ref = 0.0
    for a in (0.0, A):
        Pd = sampled_plant(control.ss(linear_plant(PLANT, a)), 1e-4, 1.0)
        ref = max(ref, np.max(np.abs(1 / (1 - Pd.frequency_response(w).complex.ravel() * Ly))))
    assert sensitivity_peak(PLANT, r, 10e3) == pytest.approx(ref, rel=1e-6)


def test_same_gains_stable_at_200khz():
    assert is_stable(PLANT, SPEC, 200e3, "euler", 0.0)
    assert retune(PLANT, SPEC, 200e3, delay=0.0) is SPEC


@pytest.mark.parametrize("rate", [0, -1.0, float("nan")])
def test_bad_sample_rate(rate):
    with pytest.raises(ParameterError, match="sample_rate"):
        is_stable(PLANT, SPEC, rate)
