"""Discrete law: difference-equation coefficients vs python-control, the sampled loop model's poles and M_s."""

from dataclasses import replace

import control
import numpy as np
import pytest


from piezo_smc.discrete.law import (METHODS, SampledLoop, _assemble, closed_loop_poles, differentiator, discrete_blocks,
                                    discrete_law, first_order, is_stable, sampled_plant)
from piezo_smc.laws.design_rule import case_margins
from piezo_smc.laws.smc_dob import DesignSpec, design, linear_plant, loop_poles
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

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


def test_circuit_gains_unstable_at_10khz_stable_at_200khz():
    """The hand-picked analog figures (the DesignSpec defaults) are unstable as 10 kHz DSP code."""
    assert not is_stable(PLANT, SPEC, 10e3, "euler", 1.0)
    assert is_stable(PLANT, SPEC, 200e3, "euler", 0.0)


A = PLANT.stage.bw_alpha
LOW = replace(SPEC, surface_hz=60.0, reaching_hz=60.0, tau=2e-3, observer_hz=40.0, gain_scale=0.2)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("spec", [SPEC, LOW])
@pytest.mark.parametrize("delay, a, k", [(1.0, 0.0, 1.0), (0.5, A, 2.0), (0.22, A, 0.8), (0.0, A, 1.0)])
def test_sampled_loop_polynomial_poles_equal_state_space_poles(method, spec, delay, a, k):
    """The design rule's fast path: same closed-loop poles (z != 0) as the interconnected state space."""
    g = design(PLANT, spec)
    ref = closed_loop_poles(PLANT, g, 10e3, method, delay, a, k)
    model = SampledLoop(PLANT, 10e3, method, delay)
    Nl, Dl, extra = model.law(g)
    Np, Dp = model.plant(a, k)
    from piezo_smc.laws.smc_dob import polyadd
    ours = np.concatenate([np.roots(polyadd(np.convolve(Dp, Dl), -np.convolve(Np, Nl))), extra])
    ref, ours = ref[np.abs(ref) > 1e-6], ours[np.abs(ours) > 1e-6]
    assert len(ref) == len(ours)
    for p in ref:                                   # each pole matched (relative 1e-6 of |z| <= 2)
        assert np.min(np.abs(ours - p)) < 2e-6


def test_sensitivity_peak_matches_the_state_space_loop():
    """M_s of the sampled loop model equals max |1/(1 - P L)| of the interconnected state-space parts:
    on the model's grid, and refined between its points equal to the maximum of 4001 points between the grid
    points beside the peak (to 1e-6)."""
    g = design(PLANT, LOW)
    law = discrete_law(g, 1e-4)
    model = SampledLoop(PLANT, 10e3, "euler", 1.0)
    f = model.frequencies()
    for a in (0.0, A):
        Pd = sampled_plant(control.ss(linear_plant(PLANT, a)), 1e-4, 1.0)

        def peak(freqs):
            w = 2 * np.pi * freqs
            L = Pd.frequency_response(w).complex.ravel() * law[0, 1].frequency_response(w).complex.ravel()
            return np.max(np.abs(1 / (1 - L)))

        grid = case_margins(model, g, a, 1.0, refine=False)
        assert grid.sensitivity_peak == pytest.approx(peak(f), rel=1e-6)
        i = int(np.argmin(np.abs(f - grid.peak_hz)))
        dense = np.geomspace(f[i - 1], f[i + 1], 4001)
        assert case_margins(model, g, a, 1.0).sensitivity_peak == pytest.approx(peak(dense), rel=1e-6)


@pytest.mark.parametrize("rate", [0, -1.0, float("nan")])
def test_bad_sample_rate(rate):
    with pytest.raises(ParameterError, match="sample_rate"):
        is_stable(PLANT, SPEC, rate)
