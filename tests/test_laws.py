"""The SMC + DOB law: its algebra, its design, and the ideal closed loop."""


import control
import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.laws.ideal import simulate_ideal
from piezo_smc.laws.smc_dob import DesignSpec, blocks, controller, design, design_spec, loop_poles
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import simulate_open_loop

#: The design rule's starting figures (hand-picked gains): what these tests of the loop itself were written on;
#: the simulations take no default design.
HAND_PICKED = DesignSpec()


def test_gain_K_is_the_inverse_nominal_input_gain(plant):
    g = design(plant)
    s = plant.stage
    assert g.K == pytest.approx(s.mass / (s.transformation_ratio * plant.amplifier.gain))


def test_eq20_is_a_pi_on_phi(plant):
    """u_smc = u_tilde + K phi with u_tilde = u_smc/(tau s + 1) is K (1 + 1/(tau s)) phi."""
    g = design(plant)
    tau = blocks(g)["tau_filter"]
    smc = g.K * control.feedback(control.tf([1.0], [1.0]), tau, sign=+1)   # u_smc = K phi + u_tilde
    pi = control.tf([g.K * g.tau, g.K], [g.tau, 0])
    w = np.logspace(0, 5, 50)
    assert np.allclose(smc(1j * w), pi(1j * w), rtol=1e-9)


def test_controller_matches_the_law_by_hand(plant):
    """The wired state-space law equals the closed-form transfer functions from (xd, xm) to u."""
    g = design(plant)
    law = controller(g)
    s = 1j * np.logspace(0, 5, 40)
    F = s / (1 + s / g.w_d)
    Q = g.g / (s + g.g)
    phi_e = g.D * g.C + (g.D + g.C) * F + F**2
    smc = g.K * (1 + 1 / (g.tau * s)) * phi_e          # u_smc per unit e
    # u = u_smc + Q (u - K F^2 xm)  =>  u = (u_smc - Q K F^2 xm) / (1 - Q)
    u_xd = smc / (1 - Q)
    u_xm = (-smc - Q * g.K * F**2) / (1 - Q)
    resp = law(s)  # shape (1, 2, n)
    assert np.allclose(resp[0, 0], u_xd, rtol=1e-6)
    assert np.allclose(resp[0, 1], u_xm, rtol=1e-6)


def test_default_design_is_stable_for_both_linearizations(plant):
    g = design(plant)
    for slope in (0.0, plant.stage.bw_alpha):
        assert loop_poles(plant, g, slope).real.max() < -100.0   # slowest pole faster than 16 Hz


def test_design_spec_validation():
    with pytest.raises(ParameterError, match="design.tau: must be between 1e-07 and 10"):
        design_spec({"tau": 0})
    with pytest.raises(ParameterError, match="design.gain: unknown parameter"):
        design_spec({"gain": 1})


@pytest.fixture(scope="module")
def fig8_quiet(quiet_plant):
    exp = EXPERIMENTS["yannier-fig8"]
    return exp, simulate_ideal(exp.reference, exp.duration, quiet_plant, HAND_PICKED)


def test_ideal_loop_tracks_far_below_the_open_loop_hysteresis_error(quiet_plant, fig8_quiet):
    """Noise-free ideal loop on the 35.69 um 1 Hz sine: pp error < 1 % of the open-loop error.

    Open loop: the same sine driven through the inverse static gain G_hv T/k; its
    error is the hysteresis (several um). The loop must cut it by more than 100x.
    """
    exp, res = fig8_quiet
    closed = tracking_metrics(res.time, res.reference, res.true_error, exp.startup)
    dt = 1e-4
    t = np.arange(0, exp.duration, dt)
    xd = exp.reference(t)
    u = xd / (quiet_plant.amplifier.gain * quiet_plant.stage.gain)
    x = simulate_open_loop(quiet_plant, u, dt, step=1e-5)[:, 0]
    opened = tracking_metrics(t, xd, xd - x, exp.startup)
    assert opened.error_pp > 1e-6
    assert closed.error_pp < 0.01 * opened.error_pp
    assert closed.error_pp < 5e-9          # the law's deterministic error on this sine, noise-free


def test_ideal_loop_is_converged_in_its_step(quiet_plant, fig8_quiet):
    """A 2 us RK4 step instead of the default 5 us moves the noise-free error trace by < 0.05 nm."""
    exp, fine = fig8_quiet
    coarse = simulate_ideal(exp.reference, exp.duration, quiet_plant, HAND_PICKED, step=2e-6)
    assert np.max(np.abs(coarse.true_error - fine.true_error)) < 0.05e-9


def test_ideal_loop_with_noise_is_reproducible(plant):
    exp = EXPERIMENTS["yannier-fig6"]
    a = simulate_ideal(exp.reference, 0.2, plant, HAND_PICKED)
    b = simulate_ideal(exp.reference, 0.2, plant, HAND_PICKED)
    assert np.array_equal(a.measured, b.measured)
    assert a.metadata["realization"] == "ideal"


def test_ideal_loop_rejects_bad_step(plant):
    with pytest.raises(ValueError, match="must divide"):
        simulate_ideal(EXPERIMENTS["yannier-fig6"].reference, 0.1, plant, HAND_PICKED, step=3e-6)


def test_sampled_reference_is_the_reference_once_per_grid():
    """`laws.result.sampled`: the experiments' references evaluated once per grid (the same array, read-only,
    equal to evaluating it); a reference that is not hashable is evaluated each time."""
    from piezo_smc.laws.result import sampled
    ref = EXPERIMENTS["yannier-fig11"].reference
    a, b = sampled(ref, 15000, 1e-4), sampled(ref, 15000, 1e-4)
    assert a is b and not a.flags.writeable
    assert np.array_equal(a, ref(np.arange(15000) * 1e-4))
    assert sampled(ref, 100, 2e-4) is not a

    class Unhashable:
        __hash__ = None

        def __call__(self, t):
            return 2.0 * t

    assert np.array_equal(sampled(Unhashable(), 5, 0.5), [0.0, 1.0, 2.0, 3.0, 4.0])


def test_the_noise_free_start_up_is_simulated_once_and_changes_nothing(plant):
    """Seeds share the start-up before the noise (one memo entry for two seeds), and the split run is the
    one-piece run of the same kernel to the last bit, with and without a loop delay."""
    import dataclasses
    from piezo_smc.compare.cases.references import Sine
    from piezo_smc.laws import ideal
    from piezo_smc.laws.result import sampled
    from piezo_smc.plants.pea import NOISE_RATE, noise_free_steps, noise_sequence
    reference, duration = Sine(10e-6, 1.0), 0.1
    ideal._start_ups.clear()
    for delay in (0.0, 7e-5):
        for seed in (1, 2):
            p = dataclasses.replace(plant, sensor=dataclasses.replace(plant.sensor, noise_seed=seed, noise_onset=0.05))
            split = ideal.simulate_ideal(reference, duration, p, HAND_PICKED, loop_delay=delay)
            n, step = round(duration / ideal.IDEAL_STEP), ideal.IDEAL_STEP
            A, B, C, D = ideal._law_matrices(design(p))
            noise = noise_sequence(p.sensor, duration + step)
            quiet = noise_free_steps(noise, step, n)
            assert 0.04 / step < quiet < 0.05 / step and not noise[:int(quiet * step * NOISE_RATE) + 1].any()
            rec, u_hist = np.empty((n // 2 + 1, 4)), np.zeros(n + 1)
            rows = ideal._simulate(np.zeros(5 + A.shape[0]), A, B, C, D, p.packed(), sampled(reference, 2 * n + 1, step / 2),
                                   np.zeros(2 * n + 1), noise, NOISE_RATE, step, n, 2, round(delay / step), 0, n + 1, rec, u_hist)
            whole = rec[:rows]
            assert np.array_equal(split.position, whole[:, 0]) and np.array_equal(split.control, whole[:, 2])
            assert np.array_equal(split.measured, whole[:, 1])
    assert len(ideal._start_ups) == 2                      # one per delay, shared by the seeds
