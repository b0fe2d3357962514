"""Tests of the piezo-VCM plant (plants/vcm.py, plants/vcm_threebody.py)."""

import numpy as np
import pytest

from piezo_smc.support.kernels import RK4_HALF_STEPS, RK4_NODES, rk4_stage, zoh
from piezo_smc.plants.vcm import PRELOAD_PLANT, TABLE_PLANT, friction_force, vcm_rigid_matrices
from piezo_smc.plants.vcm_threebody import IX, STATE_NAMES, ThreeBodyPlant, single_pulse_step


def test_table_values_and_split():
    p = TABLE_PLANT
    assert p.m_total == pytest.approx(63e-3)          # Table 1
    assert p.m_shaft + p.m_hammer == pytest.approx(p.m_total)
    assert p.Fn == pytest.approx(p.M * 9.8, rel=1e-4)  # Table 2 Fn is the weight
    assert PRELOAD_PLANT.Fn == pytest.approx(p.Fn + 12.0, rel=1e-4)
    from piezo_smc.support.config import describe
    assert all(unit and src for _, _, unit, src in describe(p))


def test_friction_model_limits():
    p = TABLE_PLANT
    # Eq. 7: mu -> mu_s at low speed, mu_k well above v_s; Eq. 6 adds sigma2 v
    assert friction_force(1e-9, p) == pytest.approx(p.mu_s * p.Fn, rel=1e-6)
    assert friction_force(0.1, p) == pytest.approx(p.mu_k * p.Fn + p.sigma2 * 0.1, rel=1e-9)
    assert friction_force(-0.1, p) == pytest.approx(-(p.mu_k * p.Fn + p.sigma2 * 0.1), rel=1e-9)


def test_stuck_below_breakaway_and_contact_equilibrium():
    """A held 2 V (2.2 N < mu_s Fn = 2.59 N) must not move a stuck table at all."""
    pl = ThreeBodyPlant(TABLE_PLANT)
    pl.contact_state(2.0)
    x0 = pl.x
    pl.advance(np.array([2.0, 0.0, 0.0, 0.0, 0.0]), 0.01)
    assert pl.x == x0 and pl.y[IX["stuck"]] == 1.0
    ff, _ = pl.contact_forces()
    # contact carries the VCM thrust Kv V/R1 within 1 % after 10 ms (light ringing only)
    assert ff == pytest.approx(TABLE_PLANT.Kv * 2 / TABLE_PLANT.R1, rel=0.01)


def test_breakaway_above_static_friction():
    pl = ThreeBodyPlant(TABLE_PLANT)
    pl.contact_state(0.0)
    pl.advance(np.array([0.0, 0.0, 0.0, 0.0, 1.1 * TABLE_PLANT.static_friction()]), 0.01)
    # net 0.26 N on 0.881 kg for 10 ms: ~ 0.5 a t^2 = 15 um (friction drops to mu_k: more)
    assert pl.x > 10e-6


def test_free_vcm_matches_linear_model():
    """Hammer out of contact: the three-body VCM side follows the rigid linear model (Eq. 2-3)."""
    p = TABLE_PLANT
    pl = ThreeBodyPlant(p, dt=2e-7)
    A, B, _ = vcm_rigid_matrices(p)
    Ad, Bd = zoh(A, B, 0.02)
    s = Ad @ np.zeros(3) + Bd @ np.array([0.05, 0.0])
    pl.advance(np.array([0.05, 0.0, 0.0, 0.0, 0.0]), 0.02)
    # the PZT mode (9 kHz) is not excited by a 0.05 V step: agreement within 0.5 %
    assert pl.y[IX["s1_f"]] == pytest.approx(s[0], rel=5e-3)
    assert pl.coil_current(+1) == pytest.approx(s[2], rel=5e-3)
    assert pl.x == 0.0


def test_integrator_convergence():
    """Single-pulse step converges in dt: 1e-7 s within 1 nm of 2.5e-8 s (observed ~0.1 nm)."""
    ref = single_pulse_step(TABLE_PLANT, 7.5, settle=0.03, dt=2.5e-8)
    s1 = single_pulse_step(TABLE_PLANT, 7.5, settle=0.03, dt=1e-7)
    s4 = single_pulse_step(TABLE_PLANT, 7.5, settle=0.03, dt=4e-7)
    assert ref > 1e-6
    assert abs(s1 - ref) < 1e-9
    assert abs(s4 - ref) >= abs(s1 - ref) - 1e-12


def test_preload_steps_smaller():
    assert single_pulse_step(PRELOAD_PLANT, 7.5) < 0.2 * single_pulse_step(TABLE_PLANT, 7.5)


def test_damping_ratio_reading():
    """Table 2's cs, cc read as damping ratios: 0.55 / 0.28 of the PZT and contact modes; the
    impact then loses energy and a 7.5 V step falls well below the undamped one."""
    from piezo_smc.plants.vcm import DAMPED_PLANT
    p = DAMPED_PLANT
    m_red = p.m_shaft * p.m_hammer / p.m_total
    assert p.cs / (2 * np.sqrt(p.ks * m_red)) == pytest.approx(0.55)
    assert p.cc / (2 * np.sqrt(p.kc * p.m_hammer)) == pytest.approx(0.28)
    assert TABLE_PLANT.cs / (2 * np.sqrt(TABLE_PLANT.ks * m_red)) < 1e-3     # as printed: Q ~ 1000
    assert single_pulse_step(p, 7.5) < 0.3 * single_pulse_step(TABLE_PLANT, 7.5)


def test_state_names_index():
    assert [IX[n] for n in STATE_NAMES] == list(range(len(STATE_NAMES)))


def test_zoh_matches_closed_form():
    """First-order lag x' = -a x + a u: Ad = exp(-a T), Bd = 1 - exp(-a T)."""
    Ad, Bd = zoh(np.array([[-3.0]]), np.array([[3.0]]), 0.1)
    assert Ad[0, 0] == pytest.approx(np.exp(-0.3), rel=1e-12)
    assert Bd[0, 0] == pytest.approx(1 - np.exp(-0.3), rel=1e-12)


def test_rk4_stage_is_the_classical_step():
    """y' = y from 1 over h, stage by stage: RK4 gives the Taylor polynomial to h^4 exactly."""
    h, s, k, y = 0.1, np.array([1.0]), np.empty((4, 1)), np.empty(1)
    y[:] = s
    for q in range(4):
        k[q] = y                                  # f(t, y) = y
        rk4_stage(q, s, h, k, y)
    assert s[0] == pytest.approx(1 + h + h**2 / 2 + h**3 / 6 + h**4 / 24, rel=1e-14)
    assert RK4_NODES == (0.0, 0.5, 0.5, 1.0) and RK4_HALF_STEPS == tuple(round(2 * c) for c in RK4_NODES)