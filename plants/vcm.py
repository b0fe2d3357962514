"""Piezo-VCM dual-stage positioner of Liu et al. (Precision Engineering 29 (2005) 411-422).

Three bodies per actuator side and one table (paper Eq. 1-7):

* VCM shaft ``m1`` driven by the coil force ``Fv = Kv Iv`` and damped by ``cv``;
* hammer ``m2`` joined to the shaft by the PZT stack, a spring/damper
  ``(ks, cs)`` whose rest length grows by ``xi_s V`` (so ``Fp = ks xi_s``, Eq. 4);
* Kelvin-Voigt contact ``Fc = kc delta + cc delta_dot`` (Eq. 5) between hammer and
  table, unilateral (no pull, ``Fc >= 0``);
* table ``M`` with the continuous friction model (Eq. 6-7)
  ``Ft = mu(v) Fn sgn(v) + sigma2 v``, ``mu(v) = mu_k + (mu_s - mu_k) exp(-(v/v_s)^2)``;
* VCM coil ``Vin = R1 Iv + L1 dIv/dt + Km xi1_dot`` (Eq. 3).

The device has two such actuators (Fig. 9, Fig. 15): the *forward* one pushes the
table towards +x, the *backward* one (on the opposite side) towards -x.  Each
actuator uses its own coordinate, positive towards the table.

Integrator
----------
The PZT mode (about 9 kHz) and the hammer-table contact mode (about 10-30 kHz) are
stiff and lightly damped, and the friction has a discontinuity at v = 0.  We use a
fixed-step semi-implicit (symplectic) Euler scheme at ``dt = 1e-7 s`` by default
(omega_max dt ~ 0.006, i.e. ~1000 steps per period of the fastest mode) with an
exact stick/slip decision at every step (Karnopp-style): a stuck table stays stuck
while the applied force is within the static friction ``mu_s Fn``; a sliding table
that would reverse within a step is stopped and re-decided.  The coil current is
updated implicitly in ``R1``.  A smoothed ``sgn`` would let the table creep under any
force below breakaway and erase the nanometre steps of Fig. 14 (docs/liu.md).
Convergence in ``dt`` is tested in ``tests/test_liu_plant.py`` and plotted by the
``liu-fig14`` experiment.

All quantities SI (m, s, V, N, A).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numba
import numpy as np

from piezo_smc.plants.config import param
from piezo_smc.plants.liu_paper import G_PAPER, IFC_HOLD_V, PRELOAD_N

#: Default integrator step [s] (see module docstring; convergence in tests/test_liu_plant.py).
DT_DEFAULT = 1e-7

_T1 = "Liu 2005 Table 1 (identified VCM)"
_T2 = "Liu 2005 Table 2"


@dataclass(frozen=True)
class VCMPlantParams:
    """Physical parameters of the piezo-VCM positioner, SI units (unit and source per field,
    listed by ``piezo-smc params``)."""

    m_total: float = param(63e-3, "kg", "> 0", _T1 + ": total moving mass m1 (shaft + PZT + hammer)")
    m_hammer: float = param(10e-3, "kg", "> 0",
                            "chosen: split of m1 not given; hammer + half a 5x5x20 mm PZT (~8 g + 2 g)")
    c_v: float = param(1.778, "N s/m", ">= 0", _T1)
    L1: float = param(94e-3, "H", "> 0", _T1)
    R1: float = param(3.657, "ohm", "> 0", _T1)
    Kv: float = param(4.029, "N/A", "> 0", _T1)
    Km: float = param(4.029, "V s/m", "> 0", _T1)
    xi_per_volt: float = param(1.24e-7, "m/V", "> 0", _T2 + " / Eq. 4 (xi_s)")
    M: float = param(0.881, "kg", "> 0", _T2 + "; Section 4 'mass of 881 g'")
    ks: float = param(27.7e6, "N/m", "> 0", _T2)
    kc: float = param(7.48e6, "N/m", "> 0", _T2)
    cs: float = param(0.550, "N s/m", ">= 0", _T2 + " (as N s/m: damping ratio 5.7e-4)")
    cc: float = param(0.280, "N s/m", ">= 0", _T2 + " (as N s/m: damping ratio 5.1e-4)")
    mu_s: float = param(0.30, "1", "> 0", _T2)
    mu_k: float = param(0.25, "1", "> 0", _T2)
    Fn: float = param(8.634, "N", "> 0", _T2 + "; = 0.881 kg x 9.8 m/s^2, the weight (no preload)")
    v_s: float = param(1.0e-3, "m/s", "> 0", _T2 + " (vs, Stribeck velocity of Eq. 7)")
    sigma2: float = param(0.400, "N s/m", ">= 0", _T2 + " (printed 'delta2': viscous friction of Eq. 6)")
    gap_forward: float = param(50e-6, "m", ">= 0",
                               "chosen: initial forward hammer-table gap ('smaller than the VCM stroke')")
    gap_backward: float = param(500e-6, "m", ">= 0",
                                "chosen: backward gap at x = 0, i.e. 50 um again at the 450 um target")

    @property
    def m_shaft(self) -> float:
        """VCM moving-shaft mass m1 [kg] = m_total - m_hammer."""
        return self.m_total - self.m_hammer

    def with_preload(self, preload: float) -> "VCMPlantParams":
        """Same plant with a spring preload added to the normal force.

        Parameters
        ----------
        preload : float  [N]  e.g. 12 N, the Fig. 14 text ("a preload Fn = 12 N")
        """
        return replace(self, Fn=self.M * G_PAPER + preload)

    def with_damping_ratios(self, zeta_s: float = 0.550, zeta_c: float = 0.280) -> "VCMPlantParams":
        """Same plant with Table 2's cs, cc read as damping *ratios* (dimensionless).

        As N s/m the printed values give damping ratios of 5e-4 (Q ~ 1000, implausible for a
        PZT stack or a steel contact; docs/liu.md).  Read as ratios:
        ``cs = 2 zeta_s sqrt(ks m1 m2/(m1 + m2))`` (shaft and hammer at the stack's ends),
        ``cc = 2 zeta_c sqrt(kc m2)`` (hammer on the stuck, 90x heavier table).
        The same order results from reading the unit as N s/mm (550, 280 N s/m).

        Parameters
        ----------
        zeta_s, zeta_c : float  [-]  PZT and contact damping ratios
        """
        m1, m2 = self.m_shaft, self.m_hammer
        return replace(self, cs=2 * zeta_s * np.sqrt(self.ks * m1 * m2 / (m1 + m2)),
                       cc=2 * zeta_c * np.sqrt(self.kc * m2))

    def static_friction(self) -> float:
        """Breakaway friction mu_s Fn [N]."""
        return self.mu_s * self.Fn

    def to_array(self) -> np.ndarray:
        """Parameter vector for the numba kernel (order fixed by `_advance`)."""
        return np.array([self.m_shaft, self.m_hammer, self.M, self.c_v, self.L1, self.R1, self.Kv,
                         self.Km, self.ks, self.cs, self.kc, self.cc, self.xi_per_volt, self.mu_s,
                         self.mu_k, self.Fn, self.v_s, self.sigma2, self.gap_forward,
                         self.gap_backward], dtype=np.float64)


#: The paper's plant: Table 1 + Table 2 (Fn = table weight only).
TABLE_PLANT = VCMPlantParams()
#: The Fig. 14 text's condition: 12 N spring preload on top of the weight (Fn = 20.634 N).
PRELOAD_PLANT = TABLE_PLANT.with_preload(PRELOAD_N)
#: Table 2's cs = 0.550, cc = 0.280 read as damping ratios (cs = 531 N s/m, cc = 152 N s/m).
DAMPED_PLANT = TABLE_PLANT.with_damping_ratios()


# --------------------------------------------------------------------------- friction
def friction_coefficient(v: float | np.ndarray, p: VCMPlantParams) -> np.ndarray:
    """Continuous friction coefficient mu(v) of Eq. 7 [-].

    Parameters
    ----------
    v : float or ndarray  table velocity [m/s]
    p : VCMPlantParams
    """
    v = np.asarray(v, dtype=float)
    return p.mu_k + (p.mu_s - p.mu_k) * np.exp(-(np.abs(v) / p.v_s) ** 2)


def friction_force(v: float | np.ndarray, p: VCMPlantParams) -> np.ndarray:
    """Sliding friction Ft(v) of Eq. 6 [N] (opposes motion; value 0 at v = 0, where stiction decides).

    Parameters
    ----------
    v : float or ndarray  table velocity [m/s]
    """
    v = np.asarray(v, dtype=float)
    return friction_coefficient(v, p) * p.Fn * np.sign(v) + p.sigma2 * v


# --------------------------------------------------------------------------- rigid VCM (design model)
#: States of the rigid VCM model (`vcm_rigid_matrices`): position [m], velocity [m/s], coil current [A].
RIGID_NAMES = ("xi1", "xi1_dot", "Iv")
XI1, XI1_DOT, IV = range(len(RIGID_NAMES))


def vcm_rigid_matrices(p: VCMPlantParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear VCM of Eq. 2-3 with the hammer free (no contact), shaft + hammer rigid.

    States ``[xi1 [m], xi1_dot [m/s], Iv [A]]``; inputs ``[Vin [V], F_load [N]]`` where
    ``F_load`` opposes the motion (the paper's Fc = Ft).

    Returns
    -------
    A : ndarray (3, 3)
    B : ndarray (3, 2)
    C : ndarray (3, 3)  identity
    """
    m = p.m_total
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -p.c_v / m, p.Kv / m],
                  [0.0, -p.Km / p.L1, -p.R1 / p.L1]])
    B = np.array([[0.0, 0.0],
                  [0.0, -1.0 / m],
                  [1.0 / p.L1, 0.0]])
    return A, B, np.eye(3)


# --------------------------------------------------------------------------- three-body kernel
#: State vector layout of the full plant.
STATE_NAMES = ("s1_f", "u1_f", "s2_f", "u2_f", "I_f", "s1_b", "u1_b", "s2_b", "u2_b", "I_b",
               "x", "v", "stuck")
N_STATE = len(STATE_NAMES)
(S1_F, U1_F, S2_F, U2_F, I_F, S1_B, U1_B, S2_B, U2_B, I_B, X_TABLE, V_TABLE, STUCK) = range(N_STATE)
#: State index by name, e.g. ``y[IX["x"]]`` (the constants above are the same numbers, for numba).
IX = {name: i for i, name in enumerate(STATE_NAMES)}
#: Input vector layout: VCM voltages [V], PZT voltages [V], external force on the table [N] (+x).
INPUT_NAMES = ("V_vcm_f", "V_pzt_f", "V_vcm_b", "V_pzt_b", "F_ext")


@numba.njit(cache=True)
def _contact(delta, ddelta, kc, cc):
    if delta <= 0.0:
        return 0.0
    f = kc * delta + cc * ddelta
    return f if f > 0.0 else 0.0


@numba.njit(cache=True)
def _advance(y, u, prm, dt, nsteps, rec, every):
    """Advance the state ``y`` (in place) by ``nsteps`` steps of ``dt`` with inputs ``u`` held.

    If ``every > 0`` the state is written into ``rec`` every ``every`` steps.
    Returns the number of rows written.
    """
    m1 = prm[0]; m2 = prm[1]; M = prm[2]; cv = prm[3]; L = prm[4]; R = prm[5]
    Kv = prm[6]; Km = prm[7]; ks = prm[8]; cs = prm[9]; kc = prm[10]; cc = prm[11]
    xiV = prm[12]; mus = prm[13]; muk = prm[14]; Fn = prm[15]; vs = prm[16]; sig2 = prm[17]
    gf = prm[18]; gb = prm[19]
    Vf = u[0]; Pf = u[1]; Vb = u[2]; Pb = u[3]; Fext = u[4]
    s1f = y[S1_F]; u1f = y[U1_F]; s2f = y[S2_F]; u2f = y[U2_F]; If = y[I_F]
    s1b = y[S1_B]; u1b = y[U1_B]; s2b = y[S2_B]; u2b = y[U2_B]; Ib = y[I_B]
    x = y[X_TABLE]; v = y[V_TABLE]; stuck = y[STUCK]
    ef = xiV * Pf
    eb = xiV * Pb
    fs_static = mus * Fn
    a_L = dt / L
    den = 1.0 + dt * R / L
    nrec = 0
    for k in range(nsteps):
        # forces at the start of the step
        Fsf = ks * (s2f - s1f - ef) + cs * (u2f - u1f)
        Fsb = ks * (s2b - s1b - eb) + cs * (u2b - u1b)
        Fcf = _contact(s2f - x - gf, u2f - v, kc, cc)
        Fcb = _contact(s2b + x - gb, u2b + v, kc, cc)
        # actuator velocities (semi-implicit: velocities first, positions with new velocities)
        u1f += dt * (-cv * u1f + Fsf + Kv * If) / m1
        u2f += dt * (-Fsf - Fcf) / m2
        u1b += dt * (-cv * u1b + Fsb + Kv * Ib) / m1
        u2b += dt * (-Fsb - Fcb) / m2
        # table with exact stick/slip decision
        Fapp = Fcf - Fcb + Fext
        if stuck > 0.5:
            if Fapp > fs_static:
                stuck = 0.0
                v = dt * (Fapp - fs_static) / M
            elif Fapp < -fs_static:
                stuck = 0.0
                v = dt * (Fapp + fs_static) / M
            else:
                v = 0.0
        else:
            mu = muk + (mus - muk) * np.exp(-(v / vs) * (v / vs))
            sg = 1.0 if v > 0.0 else -1.0
            vn = v + dt * (Fapp - sg * mu * Fn - sig2 * v) / M
            if vn * sg <= 0.0:
                vn = 0.0
                stuck = 1.0
            v = vn
        # coil currents (implicit in R)
        If = (If + a_L * (Vf - Km * u1f)) / den
        Ib = (Ib + a_L * (Vb - Km * u1b)) / den
        # positions
        s1f += dt * u1f
        s2f += dt * u2f
        s1b += dt * u1b
        s2b += dt * u2b
        x += dt * v
        if every > 0 and (k + 1) % every == 0 and nrec < rec.shape[0]:
            _store(rec[nrec], s1f, u1f, s2f, u2f, If, s1b, u1b, s2b, u2b, Ib, x, v, stuck)
            nrec += 1
    _store(y, s1f, u1f, s2f, u2f, If, s1b, u1b, s2b, u2b, Ib, x, v, stuck)
    return nrec


@numba.njit(cache=True)
def _store(dst, s1f, u1f, s2f, u2f, If, s1b, u1b, s2b, u2b, Ib, x, v, stuck):
    """Write the named state values into ``dst`` in the order of `STATE_NAMES`."""
    dst[S1_F] = s1f; dst[U1_F] = u1f; dst[S2_F] = s2f; dst[U2_F] = u2f; dst[I_F] = If
    dst[S1_B] = s1b; dst[U1_B] = u1b; dst[S2_B] = s2b; dst[U2_B] = u2b; dst[I_B] = Ib
    dst[X_TABLE] = x; dst[V_TABLE] = v; dst[STUCK] = stuck


_NO_REC = np.zeros((0, N_STATE))


class ThreeBodyPlant:
    """The full two-sided piezo-VCM positioner, advanced with held inputs.

    Parameters
    ----------
    params : VCMPlantParams
    dt : float  [s]  integrator step (default `DT_DEFAULT`)

    Notes
    -----
    Initial state: everything at rest at 0, hammers at their gaps, table stuck at x = 0.
    `contact_state` places the forward hammer in static equilibrium against the table
    under a held VCM voltage (used by the Fig. 14 staircase).
    """

    def __init__(self, params: VCMPlantParams, dt: float = DT_DEFAULT):
        self.params = params
        self.dt = float(dt)
        self._prm = params.to_array()
        self.y = np.zeros(N_STATE)
        self.y[STUCK] = 1.0
        self.t = 0.0

    def contact_state(self, v_vcm: float, x0: float = 0.0) -> None:
        """Set the forward actuator in static contact with a stuck table at ``x0``.

        Parameters
        ----------
        v_vcm : float  [V]  held forward VCM voltage; the static thrust Kv v_vcm / R1 is
            carried by the PZT spring and the contact spring.
        x0 : float  [m]  table position
        """
        p = self.params
        F = p.Kv * v_vcm / p.R1
        s2 = x0 + p.gap_forward + F / p.kc
        s1 = s2 + F / p.ks
        self.y[:] = 0.0
        self.y[S1_F], self.y[S2_F], self.y[I_F] = s1, s2, v_vcm / p.R1
        self.y[X_TABLE] = x0
        self.y[STUCK] = 1.0

    def advance(self, u: np.ndarray, duration: float, record_every: int = 0) -> np.ndarray:
        """Advance by ``duration`` [s] with the input vector ``u`` held (see `INPUT_NAMES`).

        Returns the recorded states (rows every ``record_every`` steps) or an empty array.
        """
        n = int(round(duration / self.dt))
        u = np.asarray(u, dtype=np.float64)
        if record_every > 0:
            rec = np.zeros((n // record_every, N_STATE))
            k = _advance(self.y, u, self._prm, self.dt, n, rec, record_every)
            self.t += n * self.dt
            return rec[:k]
        _advance(self.y, u, self._prm, self.dt, n, _NO_REC, 0)
        self.t += n * self.dt
        return _NO_REC

    @property
    def x(self) -> float:
        """Table position [m]."""
        return float(self.y[X_TABLE])

    @property
    def v(self) -> float:
        """Table velocity [m/s]."""
        return float(self.y[V_TABLE])

    def coil_current(self, side: int) -> float:
        """Coil current [A] of the forward (``side`` +1) or backward (-1) VCM."""
        return float(self.y[I_F if side > 0 else I_B])

    def contact_forces(self) -> tuple[float, float]:
        """Current contact forces (forward, backward) [N] (the kernel's unilateral Eq. 5)."""
        p, y = self.params, self.y
        ff = _contact(y[S2_F] - y[X_TABLE] - p.gap_forward, y[U2_F] - y[V_TABLE], p.kc, p.cc)
        fb = _contact(y[S2_B] + y[X_TABLE] - p.gap_backward, y[U2_B] + y[V_TABLE], p.kc, p.cc)
        return ff, fb


def single_pulse_step(params: VCMPlantParams, v_pzt: float, v_vcm: float = IFC_HOLD_V,
                      pulse_width: float = 1e-3, settle: float = 0.03,
                      dt: float = DT_DEFAULT) -> float:
    """Table displacement [m] caused by one rectangular PZT pulse under a held VCM voltage.

    Parameters
    ----------
    params : VCMPlantParams
    v_pzt : float  [V]  pulse amplitude
    v_vcm : float  [V]  held VCM voltage (2 V in Fig. 14)
    pulse_width : float  [s]  pulse duration (one DAC sample in Eq. 36)
    settle : float  [s]  time simulated after the pulse starts
    dt : float  [s]  integrator step
    """
    pl = ThreeBodyPlant(params, dt)
    pl.contact_state(v_vcm)
    x0 = pl.x
    pl.advance(np.array([v_vcm, v_pzt, 0.0, 0.0, 0.0]), pulse_width)
    pl.advance(np.array([v_vcm, 0.0, 0.0, 0.0, 0.0]), settle - pulse_width)
    return pl.x - x0
