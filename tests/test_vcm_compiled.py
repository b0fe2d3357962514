"""The compiled Fig. 13 loop (`discrete.vcm_loop._design_model_kernel`) against the pure-Python loop it
replaced (`python_design_model` below, kept here as the reference): the same traces bit for bit."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.liu.sets import get_set
from piezo_smc.discrete.vcm_dsp import CommandDelay, IVSCLoop, SampledConfig, piecewise, sense, vcm_dac
from piezo_smc.discrete.vcm_loop import run_ivsc_design_model
from piezo_smc.laws.vcm_ivsc import chattering_function, ivsc_control
from piezo_smc.support.kernels import zoh
from piezo_smc.plants.liu_paper import DISTURBANCE_N, DISTURBANCE_T_S, REFERENCE_STEPS
from piezo_smc.plants.vcm import IV, TABLE_PLANT, XI1, XI1_DOT, vcm_rigid_matrices


def python_ivsc_control(X1, X2, X3, Z, r, d):
    """Eq. 17, 19-21, 25 as the Python function it was before `laws.vcm_ivsc.ivsc_law`."""
    s_int = X1 - d.KI * Z
    sigma = d.c1 * s_int + d.c2 * X2 + X3
    x3_term = (d.c2 - d.a3) * (d.c1 * s_int + d.c2 * X2) if d.ueq_form == "eq20" else (d.a3 - d.c2) * X3
    ueq = (d.c1 * d.KI * (r - X1) - d.c1 * X2 + d.a2 * X2 + x3_term) / d.b
    if d.u_ff:
        ueq += d.u_ff * np.sign(r - X1)
    p1, p2, p3, p4 = d.phi
    du = (p1 * abs(s_int) + p2 * abs(X2) + p3 * abs(X3) + p4) * (sigma / (abs(sigma) + d.delta0 + d.delta1 * abs(X1 - r)))
    return min(max(ueq + du, -d.u_max), d.u_max), ueq, du, sigma


def python_design_model(design, plant, cfg, t_end, steps, disturbance, ideal):
    """The sample loop of `run_ivsc_design_model` in Python, as it was: (x, y, u, ueq, du, sigma) per sample."""
    A, B, _ = vcm_rigid_matrices(plant)
    Ad, Bd = zoh(A, B, cfg.T)
    n = int(round(t_end * cfg.fs))
    loop = IVSCLoop(design, cfg)
    loop.reset(0.0)
    delay = CommandDelay(cfg.delay_samples, 0.0)
    xs = np.zeros(3)
    out = np.zeros((6, n))
    for k in range(n):
        t = k * cfg.T
        r, F = piecewise(steps, t), piecewise(disturbance, t)
        acc = (-plant.c_v * xs[XI1_DOT] + plant.Kv * xs[IV] - F) / plant.m_total
        if ideal:
            y = xs[XI1]
            U, ueq, du, sig = python_ivsc_control(y, xs[XI1_DOT], acc, loop.Z, r, design)
            loop.Z += cfg.T * (r - y)
        else:
            y = sense(xs[XI1], cfg)
            _, X2, X3 = loop.filt.update(y)
            U, ueq, du, sig = python_ivsc_control(y, X2, X3, loop.Z, r, design)
            loop.Z += cfg.T * (r - y)
            U = vcm_dac(U, cfg)
        out[:, k] = xs[XI1], y, U, ueq, du, sig
        xs = Ad @ xs + Bd @ np.array([delay(U), F])
    return out


FREE = SampledConfig(sensor_min=-np.inf, sensor_max=np.inf)
CASES = [("stated", True, 0.0, FREE), ("stated", False, DISTURBANCE_N, FREE),
         ("stated", False, 0.0, SampledConfig()),                       # the +-250 um window clips the reading
         ("robust", False, 0.0, replace(FREE, delay_samples=2)), ("printed-gains", True, DISTURBANCE_N, FREE),
         ("stated", False, 0.0, replace(FREE, fs=500.0, dac_bits=24))]


@pytest.mark.parametrize("set_name, ideal, load, cfg", CASES)
def test_compiled_design_model_is_the_python_loop_bit_for_bit(set_name, ideal, load, cfg):
    d = get_set(set_name).fig13
    steps, dist = list(REFERENCE_STEPS), [(DISTURBANCE_T_S, load)]
    ref = python_design_model(d, TABLE_PLANT, cfg, 2.2, steps, dist, ideal)
    tr = run_ivsc_design_model(d, TABLE_PLANT, cfg, 2.2, steps, dist, ideal=ideal)
    got = np.array([tr.position, tr.measured, tr.control, tr.signals["ueq"], tr.signals["du"], tr.signals["sigma"]])
    assert got.shape == ref.shape
    assert np.array_equal(got, ref), f"first difference at sample {np.argwhere(got != ref)[0][1]}"


def test_compiled_law_is_the_python_law_with_feed_forward_and_measured_x3():
    rng = np.random.default_rng(7)
    for d in (get_set("stated").fig15, replace(get_set("printed-gains").fig13, ueq_form="measured-x3", u_max=np.inf)):
        for X1, X2, X3, Z, r in rng.normal(0.0, [1e-4, 1e-3, 1e-2, 1e-5, 1e-4], size=(200, 5)):
            assert ivsc_control(X1, X2, X3, Z, r, d) == python_ivsc_control(X1, X2, X3, Z, r, d)
    assert np.isnan(chattering_function(0.0, 0.0, 0.0, 0.0))      # 0/0 as numpy gives it (NaN), not a raise
