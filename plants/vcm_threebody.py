"""The three-body plant of the piezo-VCM positioner (Liu et al. 2005, Eq. 1-7), integrated.

State layout by name (`STATE_NAMES`, `IX`), the numba kernel and `ThreeBodyPlant`, which
advances the two actuators and the table with held inputs (`INPUT_NAMES`).  The parameters
and the design models are in `plants.vcm`.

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

import numba
import numpy as np

from piezo_smc.plants.liu_paper import IFC_HOLD_V
from piezo_smc.plants.vcm import VCMPlantParams

#: Default integrator step [s] (see module docstring; convergence in tests/test_liu_plant.py).
DT_DEFAULT = 1e-7

#: State vector layout of the full plant.
STATE_NAMES = ("s1_f", "u1_f", "s2_f", "u2_f", "I_f", "s1_b", "u1_b", "s2_b", "u2_b", "I_b",
               "x", "v", "stuck")
N_STATE = len(STATE_NAMES)
(S1_F, U1_F, S2_F, U2_F, I_F, S1_B, U1_B, S2_B, U2_B, I_B, X_TABLE, V_TABLE, STUCK) = range(N_STATE)
#: State index by name, e.g. ``y[IX["x"]]`` (the constants above are the same numbers, for numba).
IX = {name: i for i, name in enumerate(STATE_NAMES)}
#: Input vector layout: VCM voltages [V], PZT voltages [V], external force on the table [N] (+x).
INPUT_NAMES = ("V_vcm_f", "V_pzt_f", "V_vcm_b", "V_pzt_b", "F_ext")


def kernel_params(p: VCMPlantParams) -> np.ndarray:
    """Parameter vector of the numba kernel (order fixed by `advance_states`)."""
    return np.array([p.m_shaft, p.m_hammer, p.M, p.c_v, p.L1, p.R1, p.Kv, p.Km, p.ks, p.cs, p.kc, p.cc,
                     p.xi_per_volt, p.mu_s, p.mu_k, p.Fn, p.v_s, p.sigma2, p.gap_forward, p.gap_backward],
                    dtype=np.float64)


@numba.njit(cache=True)
def contact_force(delta, ddelta, kc, cc):
    """Unilateral Kelvin-Voigt contact of Eq. 5 [N]: ``kc delta + cc ddelta`` while the overlap ``delta`` [m] is
    positive and the force pushes (0 otherwise); ``ddelta`` [m/s], ``kc`` [N/m], ``cc`` [N s/m]."""
    if delta <= 0.0:
        return 0.0
    f = kc * delta + cc * ddelta
    return f if f > 0.0 else 0.0


@numba.njit(cache=True)
def advance_states(y, u, prm, dt, nsteps, rec, every):
    """Advance the state ``y`` (in place) by ``nsteps`` steps of ``dt`` with inputs ``u`` held.

    If ``every > 0`` the state is written into ``rec`` every ``every`` steps.
    Returns the number of rows written.

    The loop has no division: ``dt/m1``, ``dt/m2``, ``dt/M``, ``1/den`` and ``1/v_s`` are formed once
    per call, with the other step-invariant products (``dt cv/m1``, ``dt Kv/m1``, ``dt/L V``), for speed:
    the loop was bound by its seven divisions a step; replaying recorded liu-fig15 inputs, 1.5 s a
    run, the plant costs 0.111 instead of 0.171 CPU-s (1.54x).  The scheme is unchanged; the results
    differ from dividing in the loop only in rounding, which the Liu closed loops (stick-slip,
    quantized sensor) amplify to small moves (docs/liu.md).
    numba's cache does not follow this function into its cached callers (`discrete.vcm_loop`): after
    changing it, delete their ``__pycache__/vcm_loop.*.nb[ic]`` or they keep the old kernel.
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
    h1 = dt / m1                           # velocity steps per force [s/kg]
    h2 = dt / m2
    c1 = 1.0 - h1 * cv                     # shaft velocity kept through a step of viscous damping [-]
    h1Kv = h1 * Kv                         # shaft velocity step per coil current [m/(s A)]
    hM = dt / M
    r_den = 1.0 / (1.0 + dt * R / L)       # implicit-in-R coil update: I <- (I + dt/L (V - Km u)) r_den
    a_L = dt / L
    aVf = a_L * Vf
    aVb = a_L * Vb
    aKm = a_L * Km
    r_vs = 1.0 / vs                        # [s/m]
    dmu = mus - muk
    nrec = 0
    for k in range(nsteps):
        # forces at the start of the step
        Fsf = ks * (s2f - s1f - ef) + cs * (u2f - u1f)
        Fsb = ks * (s2b - s1b - eb) + cs * (u2b - u1b)
        Fcf = contact_force(s2f - x - gf, u2f - v, kc, cc)
        Fcb = contact_force(s2b + x - gb, u2b + v, kc, cc)
        # actuator velocities (semi-implicit: velocities first, positions with new velocities)
        u1f = c1 * u1f + h1 * Fsf + h1Kv * If
        u2f += h2 * (-Fsf - Fcf)
        u1b = c1 * u1b + h1 * Fsb + h1Kv * Ib
        u2b += h2 * (-Fsb - Fcb)
        # table with exact stick/slip decision
        Fapp = Fcf - Fcb + Fext
        if stuck > 0.5:
            if Fapp > fs_static:
                stuck = 0.0
                v = hM * (Fapp - fs_static)
            elif Fapp < -fs_static:
                stuck = 0.0
                v = hM * (Fapp + fs_static)
            else:
                v = 0.0
        else:
            w = v * r_vs
            mu = muk + dmu * np.exp(-w * w)
            sg = 1.0 if v > 0.0 else -1.0
            vn = v + hM * (Fapp - sg * mu * Fn - sig2 * v)
            if vn * sg <= 0.0:
                vn = 0.0
                stuck = 1.0
            v = vn
        # coil currents (implicit in R)
        If = (If + aVf - aKm * u1f) * r_den
        Ib = (Ib + aVb - aKm * u1b) * r_den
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
        self._prm = kernel_params(params)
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
            k = advance_states(self.y, u, self._prm, self.dt, n, rec, record_every)
            self.t += n * self.dt
            return rec[:k]
        advance_states(self.y, u, self._prm, self.dt, n, _NO_REC, 0)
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
        ff = contact_force(y[S2_F] - y[X_TABLE] - p.gap_forward, y[U2_F] - y[V_TABLE], p.kc, p.cc)
        fb = contact_force(y[S2_B] + y[X_TABLE] - p.gap_backward, y[U2_B] + y[V_TABLE], p.kc, p.cc)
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
