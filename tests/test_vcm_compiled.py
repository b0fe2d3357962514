"""The compiled Liu loops against the pure-Python loops they replaced (kept here as the references): the
Fig. 13 loop on the design model (`discrete.vcm_loop._design_model_kernel`, `python_design_model`), the IVSC on
the three-body plant (`_threebody_ivsc_kernel`, `python_ivsc_threebody`) and the Fig. 14 staircase
(`_staircase_kernel`, `python_staircase`), and the dual controller of Fig. 15 (`run_dual`, `_dual_kernel`) against
the Python state machine `discrete.vcm_dual.run_dual`: the same traces bit for bit."""

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.liu.sets import fig15_variants, get_set
from piezo_smc.discrete import vcm_dual
from piezo_smc.discrete.vcm_dsp import CommandDelay, IVSCLoop, SampledConfig, piecewise, pzt_dac, sense, vcm_dac
from piezo_smc.discrete.vcm_loop import run_dual, run_ivsc_design_model, run_ivsc_threebody, run_staircase
from piezo_smc.laws.vcm_ivsc import chattering_function, ivsc_control
from piezo_smc.support.kernels import zoh
from piezo_smc.plants.liu_paper import DISTURBANCE_N, DISTURBANCE_T_S, REFERENCE_STEPS
from piezo_smc.plants.vcm import DAMPED_PLANT, IV, PRELOAD_PLANT, TABLE_PLANT, XI1, XI1_DOT, vcm_rigid_matrices
from piezo_smc.plants.vcm_threebody import ThreeBodyPlant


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


def python_ivsc_threebody(design, plant, cfg, t_end, r):
    """The sample loop of `run_ivsc_threebody` in Python, as it was: (x, y, u, ueq, du) per sample."""
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    loop = IVSCLoop(design, cfg)
    loop.reset(0.0)
    n = int(round(t_end * cfg.fs))
    out = np.zeros((5, n))
    u = np.zeros(5)
    for k in range(n):
        y = sense(pl.x, cfg)
        U, ueq, du, _ = loop.step(y, r)
        u[0] = vcm_dac(U, cfg)
        out[:, k] = pl.x, y, u[0], ueq, du
        pl.advance(u, cfg.T)
    return out


#: (set, its law, DSP, the table moves > 10 um within the run): the robust set's Fig. 13 law (phi1..3, delta1)
#: pushes the 0.9 kg table by less than a nm in 0.25 s, the rough IVSC of Fig. 15 by tens of um.
THREEBODY = [("stated", "fig15", SampledConfig(dt_plant=2e-7), True),         # the +-250 um window, as liu-fig15
             ("robust", "fig13", SampledConfig(sensor_min=-np.inf, sensor_max=np.inf, dt_plant=2e-7), False),
             ("stated", "fig15", SampledConfig(fs=2000.0, dac_bits=12, dt_plant=2.5e-7), True)]


@pytest.mark.parametrize("set_name, law, cfg, moves", THREEBODY)
def test_compiled_threebody_ivsc_is_the_python_loop_bit_for_bit(set_name, law, cfg, moves):
    s = get_set(set_name)
    d = getattr(s, law)
    ref = python_ivsc_threebody(d, s.plant, cfg, 0.25, 450e-6)
    tr = run_ivsc_threebody(d, s.plant, cfg, 0.25, 450e-6)
    got = np.array([tr.position, tr.measured, tr.control, tr.signals["ueq"], tr.signals["du"]])
    assert (np.ptp(ref[0]) > 10e-6) == moves and np.ptp(ref[2]) > 0.1     # the law acts, the table moves
    assert np.array_equal(got, ref), f"first difference at sample {np.argwhere(got != ref)[0][1]}"
    assert np.array_equal(tr.time, np.arange(len(tr.time)) * cfg.T)


def python_staircase(plant, amplitudes, cfg, period, v_vcm):
    """The sample loop of `run_staircase` in Python, as it was: (x, V_pzt) per sample, x before/after a period."""
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    pl.contact_state(v_vcm)
    ns = int(round(period * cfg.fs))
    x, vp, xb, xa = [], [], [], []
    u = np.array([v_vcm, 0.0, 0.0, 0.0, 0.0])
    for A in amplitudes:
        xb.append(pl.x)
        for i in range(ns):
            u[1] = pzt_dac(A, cfg) if i == 0 else 0.0
            x.append(pl.x)
            vp.append(u[1])
            pl.advance(u, cfg.T)
        xa.append(pl.x)
    return tuple(np.array(v) for v in (x, vp, xb, xa))


@pytest.mark.parametrize("plant, amplitudes, v_vcm", [(TABLE_PLANT, (0.5, 7.5, 9.1), 2.0),
                                                      (PRELOAD_PLANT, (11.0, 0.0, 12.0), 2.0),
                                                      (DAMPED_PLANT, (8.0, 15.5), 1.8)])
def test_compiled_staircase_is_the_python_loop_bit_for_bit(plant, amplitudes, v_vcm):
    cfg = SampledConfig()
    ref = python_staircase(plant, amplitudes, cfg, 0.02, v_vcm)
    st = run_staircase(plant, np.array(amplitudes), cfg, period=0.02, v_vcm=v_vcm)
    assert np.max(ref[3] - ref[2]) > 100e-9                  # a pulse has moved the table
    for name, r in zip(("x", "V_pzt", "x_before", "x_after"), ref):
        assert np.array_equal(st[name], r), name


#: (set, variant, DSP, its dual-controller settings changed, simulated time [s]) of the compiled Fig. 15 loop:
#: both moves of liu-fig15 with the suite's IFC, the paper's IFC (no re-learning) and the paper's IVSC; the
#: hand-overs of 'preload-12N'; a compute delay with position noise; Eq. 15 without the latch at 2 kHz; an
#: IFC fitting its threshold (the Python loop).
DUAL = [("stated", "suite", SampledConfig(dt_plant=2e-7), {}, 2.6),
        ("stated", "paper-IFC", SampledConfig(dt_plant=2e-7), {}, 2.6),
        ("stated", "paper-IVSC", SampledConfig(dt_plant=2e-7), {}, 2.6),
        ("preload-12N", "suite", SampledConfig(dt_plant=2e-7), {}, 3.0),
        ("damping-ratio", "suite", SampledConfig(dt_plant=2e-7, delay_samples=2, noise_x=3e-9, noise_seed=3), {}, 2.6),
        ("stated", "suite", SampledConfig(fs=2000.0, dt_plant=2.5e-7), {"latch": False}, 2.6)]


@pytest.mark.parametrize("set_name, variant, cfg, dual, t_end", DUAL)
def test_compiled_dual_controller_is_the_python_loop_bit_for_bit(set_name, variant, cfg, dual, t_end):
    """`discrete.vcm_loop.run_dual` (one compiled call per move) against `discrete.vcm_dual.run_dual`, the
    Python state machine it replaced in liu-fig15: every signal and every move's record the same."""
    s = fig15_variants(get_set(set_name))[variant]
    d = replace(s.dual, **dual)
    steps = [st for st in REFERENCE_STEPS if st[0] < t_end]
    ref = vcm_dual.run_dual(s.plant, s.fig15, s.ifc, cfg, steps, t_end, d)
    tr = run_dual(s.plant, s.fig15, s.ifc, cfg, steps, t_end, d)
    assert len(ref.metadata["moves"]) == 2 and np.count_nonzero(ref.signals["V_pzt"]) > 0   # two moves, pulses
    if set_name == "preload-12N":
        assert sum(m["handovers"] for m in ref.metadata["moves"]) > 0
    for name in ("time", "reference", "position", "measured", "control"):
        assert np.array_equal(getattr(tr, name), getattr(ref, name)), name
    assert tr.signals.keys() == ref.signals.keys()
    for name, v in ref.signals.items():
        assert np.array_equal(tr.signals[name], v), name
    assert tr.metadata == ref.metadata


def test_dual_controller_fitting_the_threshold_runs_the_python_loop():
    s = get_set("stated")
    ifc, cfg = replace(s.ifc, fit_v0=True), SampledConfig(dt_plant=2e-7)
    ref = vcm_dual.run_dual(s.plant, s.fig15, ifc, cfg, [(0.0, 450e-6)], 1.2, s.dual)
    tr = run_dual(s.plant, s.fig15, ifc, cfg, [(0.0, 450e-6)], 1.2, s.dual)
    assert np.array_equal(tr.position, ref.position) and tr.metadata == ref.metadata
