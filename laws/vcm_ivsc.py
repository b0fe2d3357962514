"""Integral variable structure control (IVSC) of Liu et al. (2005), Eq. 16-29, as mathematics.

The third-order VCM design model (Eq. 16), the pole-placement gains (Eq. 28-29), the
switching-gain bounds (Eq. 22-24), the modified sign function (Eq. 25) and the control law
(Eq. 17, 19-21).  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from piezo_smc.plants.vcm import VCM_LIMIT_V, VCMPlantParams


def model_coefficients(m1: float, cv: float, L1: float, R1: float, Kv: float, Km: float
                       ) -> tuple[float, float, float]:
    """Coefficients of the third-order VCM model, Eq. 16.

    ``a2 = (Kv Km + R1 cv)/(m1 L1)`` [1/s^2], ``a3 = (m1 R1 + cv L1)/(m1 L1)`` [1/s],
    ``b = Kv/(m1 L1)`` [m/(s^3 V)].
    """
    return ((Kv * Km + R1 * cv) / (m1 * L1), (m1 * R1 + cv * L1) / (m1 * L1), Kv / (m1 * L1))


def plant_model_coefficients(p: VCMPlantParams, moving_mass: float | None = None
                             ) -> tuple[float, float, float]:
    """Eq. 16 coefficients for a plant parameter set (``moving_mass`` default ``p.m_total``) ."""
    m = p.m_total if moving_mass is None else moving_mass
    return model_coefficients(m, p.c_v, p.L1, p.R1, p.Kv, p.Km)


def gains_from_poles(poles) -> tuple[float, float, float]:
    """Switching-plane and integral gains from three closed-loop poles (Eq. 29).

    ``c1 = l1 l2 + l2 l3 + l3 l1``, ``c2 = -(l1 + l2 + l3)``, ``KI = -l1 l2 l3 / c1``
    so that ``s^3 + c2 s^2 + c1 s + c1 KI`` (Eq. 28) has the given roots.

    Parameters
    ----------
    poles : sequence of 3 complex  [rad/s]

    Returns
    -------
    c1 : float  [1/s^2]
    c2 : float  [1/s]
    KI : float  [1/s]
    """
    l1, l2, l3 = (complex(p) for p in poles)
    c1 = (l1 * l2 + l2 * l3 + l3 * l1).real
    c2 = -(l1 + l2 + l3).real
    KI = (-(l1 * l2 * l3) / c1).real
    return c1, c2, KI


def closed_loop_step(c1: float, c2: float, KI: float, t_end: float = 2.0, n: int = 40001
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], y [-]) of H(s) = c1 KI / (s^3 + c2 s^2 + c1 s + c1 KI) of Eq. 27 for a unit step, on a grid
    of ``n`` points over ``[0, t_end]``."""
    from scipy import signal

    t = np.linspace(0, t_end, n)
    # the step response on the grid by its zero-order-hold discretization (exact for a step, to 1.3e-6 of
    # the final value through the polynomial form; the 440/450 crossing is the same sample as lsim's), one
    # lfilter pass: `signal.step`'s lsim loops over the 40 000 points in Python (0.28 s a call, 1.1 s in all)
    num, den, _ = signal.cont2discrete(([c1 * KI], [1, c2, c1, c1 * KI]), t[1] - t[0], method="zoh")
    return t, signal.lfilter(np.ravel(num), den, np.ones_like(t))


def poles_from_gains(c1: float, c2: float, KI: float) -> np.ndarray:
    """Roots of Eq. 28, ``s^3 + c2 s^2 + c1 s + c1 KI`` [rad/s]."""
    return np.roots([1.0, c2, c1, c1 * KI])


#: The two readings of the equivalent control: Eq. 20 as printed, and sigma_dot = 0 solved with the measured X3.
UEQ_FORMS = ("eq20", "measured-x3")


@dataclass(frozen=True)
class IVSCDesign:
    """An IVSC design (Eq. 16-25), SI units.

    Attributes
    ----------
    a2 : float  [1/s^2]  controller's model coefficient â2
    a3 : float  [1/s]  â3
    b : float  [m/(s^3 V)]  b̂
    c1 : float  [1/s^2]
    c2 : float  [1/s]
    KI : float  [1/s]
    phi : tuple of 4 floats  switching gains [V/m, V s/m, V s^2/m, V] (negative)
    delta0 : float  [m/s^2]  chattering-function constant δ0 (Eq. 25)
    delta1 : float  [1/s^2]  δ1 (Eq. 25; unit-invariant)
    u_max : float  [V]  VCM amplifier saturation
    u_ff : float  [V]  friction feed-forward added to Ueq as ``u_ff sgn(r - X1)``: the nominal part
        of the disturbance d of Eq. 16 (``d/b = R1 Ft / Kv``) put into the equivalent control
        (0 in the paper's design; used by the suite's loaded-plant design for Fig. 15)
    ueq_form : str  which equivalent control (`UEQ_FORMS`): ``'eq20'`` Eq. 20 as printed (X3
        eliminated with sigma = 0, so ``sigma_dot = (c2 - a3) sigma`` off the surface) or
        ``'measured-x3'`` the solution of sigma_dot = 0 with the measured X3 (Eq. 19's definition,
        ``sigma_dot = 0`` on the nominal plant everywhere)
    """

    a2: float
    a3: float
    b: float
    c1: float
    c2: float
    KI: float
    phi: tuple[float, float, float, float]
    delta0: float
    delta1: float
    u_max: float = VCM_LIMIT_V
    u_ff: float = 0.0
    ueq_form: str = "eq20"

    def __post_init__(self):
        if self.ueq_form not in UEQ_FORMS:
            raise ValueError(f"unknown equivalent-control form '{self.ueq_form}'; choose one of: {', '.join(UEQ_FORMS)}")

    def poles(self) -> np.ndarray:
        return poles_from_gains(self.c1, self.c2, self.KI)

    @cached_property
    def law_vector(self) -> np.ndarray:
        """The design as the float vector `ivsc_law` takes: â2, â3, b̂, c1, c2, KI, phi1..4, δ0, δ1, u_max,
        u_ff, 1.0 for Eq. 20 (0.0 for the measured X3), in SI units as the attributes."""
        return np.array([self.a2, self.a3, self.b, self.c1, self.c2, self.KI, *self.phi, self.delta0, self.delta1,
                         self.u_max, self.u_ff, 1.0 if self.ueq_form == "eq20" else 0.0], dtype=np.float64)

    def reaching_rate(self) -> float:
        """``c2 - â3`` [1/s] for Eq. 20, 0 for ``'measured-x3'``: on the nominal plant without ΔU
        ``sigma_dot = (c2 - a3) sigma`` (Eq. 20) or 0 (measured X3), so a positive value means the
        switching function itself is unstable unless ΔU dominates."""
        return self.c2 - self.a3 if self.ueq_form == "eq20" else 0.0


@numba.njit(cache=True, error_model="numpy")
def chattering_function(sigma, e, delta0, delta1):
    """Modified sign function M_delta of Eq. 25: ``sigma / (|sigma| + delta0 + delta1 |e|)`` [-].

    Parameters
    ----------
    sigma : float  [m/s^2]
    e : float  position error X1 - r [m]
    """
    return sigma / (abs(sigma) + delta0 + delta1 * abs(e))


@numba.njit(cache=True, error_model="numpy")
def ivsc_law(X1, X2, X3, Z, r, g):
    """`ivsc_control` for the design's `IVSCDesign.law_vector` ``g`` (compiled: the sampled loops call it)."""
    a2, a3, b, c1, c2, KI = g[0], g[1], g[2], g[3], g[4], g[5]
    p1, p2, p3, p4, delta0, delta1, u_max, u_ff = g[6], g[7], g[8], g[9], g[10], g[11], g[12], g[13]
    s_int = X1 - KI * Z
    sigma = c1 * s_int + c2 * X2 + X3
    x3_term = (c2 - a3) * (c1 * s_int + c2 * X2) if g[14] > 0.5 else (a3 - c2) * X3
    ueq = (c1 * KI * (r - X1) - c1 * X2 + a2 * X2 + x3_term) / b
    if u_ff != 0.0:
        ueq += u_ff * np.sign(r - X1)
    du = (p1 * abs(s_int) + p2 * abs(X2) + p3 * abs(X3) + p4) * chattering_function(sigma, X1 - r, delta0, delta1)
    u = ueq + du
    if -u_max > u:          # min(max(u, -u_max), u_max), NaN passed through as Python's min/max do
        u = -u_max
    if u_max < u:
        u = u_max
    return u, ueq, du, sigma


def ivsc_control(X1: float, X2: float, X3: float, Z: float, r: float, d: IVSCDesign
                 ) -> tuple[float, float, float, float]:
    """IVSC control law (Eq. 17, 19-21, 25).

    Parameters
    ----------
    X1 : float  [m]  position
    X2 : float  [m/s]  velocity
    X3 : float  [m/s^2]  acceleration
    Z : float  [m s]  integral of r - X1
    r : float  [m]  reference
    d : IVSCDesign

    Returns
    -------
    U : float  [V]  Ueq + ΔU, saturated to ±u_max
    Ueq : float  [V]  equivalent control: Eq. 20 (X3 eliminated on sigma = 0) or, with
        ``d.ueq_form == 'measured-x3'``, sigma_dot = 0 solved with the measured X3 (Eq. 19)
    dU : float  [V]  ΔU, Eq. 21
    sigma : float  [m/s^2]  switching function, Eq. 17
    """
    return ivsc_law(X1, X2, X3, Z, r, d.law_vector)


def switching_gain_bounds(d: IVSCDesign, a2: float, a3: float, b: float) -> tuple[float, float, float]:
    """Smallest admissible |phi1|, |phi2|, |phi3| of Eq. 22-23 with exact model coefficients.

    Eq. 22 (i = 1, 2; c0 = 0, a1 = 0, no stiffness) and Eq. 23 as printed:
    ``phi_i < -|a_i - â_i b/b̂ + c_{i-1} - c_i (c2 - â3) b/b̂| / b`` and
    ``phi3 < -|a3 + â3 - c2| / b`` (the sup over M_delta, |M_delta| < 1, taken as 1).

    Parameters
    ----------
    d : IVSCDesign  controller (its â2, â3, b̂, c1, c2)
    a2 : float  [1/s^2]  plant's a2
    a3 : float  [1/s]  plant's a3
    b : float  [m/(s^3 V)]  plant's b

    Returns
    -------
    (|phi1| [V/m], |phi2| [V s/m], |phi3| [V s^2/m]) lower bounds
    """
    rb = b / d.b
    reach = d.c2 - d.a3
    phi1 = abs(0.0 - 0.0 * rb + 0.0 - d.c1 * reach * rb) / b
    phi2 = abs(a2 - d.a2 * rb + d.c1 - d.c2 * reach * rb) / b
    phi3 = abs(a3 + d.a3 - d.c2) / b
    return phi1, phi2, phi3
