"""Control laws of Liu et al. (2005) for the piezo-VCM positioner, as mathematics.

* RLS identification of the VCM (Eq. 8-12);
* the VCM design model and the IVSC (integral variable structure control, Eq. 16-29);
* the impact force control IFC (Eq. 30-36);
* the switching logic of the dual controller (Eq. 14-15).

No plotting, no simulation loop (that is `discrete/vcm_loop.py`).  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from plants.vcm import VCMPlantParams


# =========================================================================== RLS (Eq. 8-12)
class RLS:
    """Recursive least squares with forgetting factor (Eq. 8-10).

    ``theta(k+1) = theta(k) + F(k+1) psi(k) e(k)``, ``e(k) = y(k) - theta(k)^T psi(k)``,
    ``F(k+1) = (F(k) - F psi psi^T F / (lam + psi^T F psi)) / lam``.

    Eq. 8 of the paper prints the gain as ``F(k) psi(k)``; we use the standard
    normalized gain ``F(k+1) psi(k) = F(k) psi(k) / (lam + psi^T F(k) psi)``, which is
    what Eq. 10's update of F belongs to (the un-normalized form diverges for
    large ``F(0)``).

    Parameters
    ----------
    n : int  number of parameters
    lam : float  forgetting factor (0 < lam <= 1)
    f0 : float  initial covariance scale ``F(0) = f0 I``
    theta0 : ndarray or None  initial estimate (zeros if None)
    """

    def __init__(self, n: int, lam: float = 1.0, f0: float = 1e6, theta0: np.ndarray | None = None):
        self.lam = float(lam)
        self.F = np.eye(n) * f0
        self.theta = np.zeros(n) if theta0 is None else np.array(theta0, dtype=float)

    def update(self, psi: np.ndarray, y: float) -> np.ndarray:
        """One RLS step with regressor ``psi`` and measurement ``y``; returns the new estimate."""
        psi = np.asarray(psi, dtype=float)
        Fpsi = self.F @ psi
        den = self.lam + psi @ Fpsi
        e = y - self.theta @ psi
        self.theta = self.theta + Fpsi * (e / den)
        self.F = (self.F - np.outer(Fpsi, Fpsi) / den) / self.lam
        return self.theta


@dataclass(frozen=True)
class VCMEstimate:
    """Identified VCM parameters (the quantities of Table 1), SI.

    Attributes
    ----------
    L1 : float  [H]
    R1 : float  [ohm]
    Km : float  [V s/m]
    Kv : float  [N/A]  taken equal to Km (SI identity of an ideal VCM; Table 1 prints both as 4.029)
    m1 : float  [kg]  total moving mass
    cv : float  [N s/m]
    """

    L1: float
    R1: float
    Km: float
    Kv: float
    m1: float
    cv: float

    def as_dict(self) -> dict[str, float]:
        return {"L1": self.L1, "R1": self.R1, "Km": self.Km, "Kv": self.Kv, "m1": self.m1, "cv": self.cv}


def identify_vcm(V: np.ndarray, I: np.ndarray, dI: np.ndarray, v: np.ndarray, a: np.ndarray,
                 lam: float = 1.0, f0: float = 1e6) -> tuple[VCMEstimate, np.ndarray]:
    """Run the two RLS estimators of Eq. 8-12 over sampled data.

    Parameters
    ----------
    V : ndarray  coil voltage V(k) [V]
    I : ndarray  coil current Iv(k) [A]
    dI : ndarray  dIv/dt [A/s]
    v : ndarray  shaft velocity xi1_dot [m/s]
    a : ndarray  shaft acceleration xi1_ddot [m/s^2]
    lam : float  forgetting factor
    f0 : float  initial covariance scale

    Returns
    -------
    estimate : VCMEstimate  final values
    history : ndarray (N, 5)  columns L1, R1, Km, m1, cv after each sample

    Notes
    -----
    Eq. 9: ``e1 = V - theta1^T psi1`` with ``psi1 = [dIv, Iv, xi1_dot]``,
    ``theta1 = [L1, R1, Km]``; ``e2 = Fv - theta2^T psi2`` with ``psi2 = [xi1_ddot, xi1_dot]``,
    ``theta2 = [m1, cv]`` and ``Fv = Kv Iv`` computed with the current estimate ``Kv = Km``.
    """
    n = len(V)
    r1 = RLS(3, lam, f0)
    r2 = RLS(2, lam, f0)
    hist = np.empty((n, 5))
    for k in range(n):
        th1 = r1.update(np.array([dI[k], I[k], v[k]]), V[k])
        Fv = th1[2] * I[k]
        th2 = r2.update(np.array([a[k], v[k]]), Fv)
        hist[k, :3] = th1
        hist[k, 3:] = th2
    L1, R1, Km, m1, cv = hist[-1]
    return VCMEstimate(L1=L1, R1=R1, Km=Km, Kv=Km, m1=m1, cv=cv), hist


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation coefficient r_pcc of two equally long series [-]."""
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


# =========================================================================== IVSC (Eq. 16-29)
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


def disturbance_to_d(F: float, dF_dt: float, p: VCMPlantParams, moving_mass: float | None = None) -> float:
    """Disturbance d of Eq. 16 for a load force F [N]: ``d = R1/(m1 L1) F + dF/dt / m1`` [m/s^3]."""
    m = p.m_total if moving_mass is None else moving_mass
    return p.R1 / (m * p.L1) * F + dF_dt / m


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


def poles_from_gains(c1: float, c2: float, KI: float) -> np.ndarray:
    """Roots of Eq. 28, ``s^3 + c2 s^2 + c1 s + c1 KI`` [rad/s]."""
    return np.roots([1.0, c2, c1, c1 * KI])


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
    u_max: float = 10.0
    u_ff: float = 0.0

    def poles(self) -> np.ndarray:
        return poles_from_gains(self.c1, self.c2, self.KI)

    def reaching_rate(self) -> float:
        """``c2 - â3`` [1/s]: with the paper's Eq. 20, ``sigma_dot = (c2 - a3) sigma + ...`` on the
        nominal plant without ΔU, so a positive value means the switching function itself is
        unstable unless ΔU dominates."""
        return self.c2 - self.a3


def chattering_function(sigma: float, e: float, delta0: float, delta1: float) -> float:
    """Modified sign function M_delta of Eq. 25: ``sigma / (|sigma| + delta0 + delta1 |e|)`` [-].

    Parameters
    ----------
    sigma : float  [m/s^2]
    e : float  position error X1 - r [m]
    """
    return sigma / (abs(sigma) + delta0 + delta1 * abs(e))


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
    Ueq : float  [V]  equivalent control, Eq. 20 (the paper's form, X3 eliminated on sigma = 0)
    dU : float  [V]  ΔU, Eq. 21
    sigma : float  [m/s^2]  switching function, Eq. 17
    """
    s_int = X1 - d.KI * Z
    sigma = d.c1 * s_int + d.c2 * X2 + X3
    ueq = (d.c1 * d.KI * (r - X1) - d.c1 * X2 + d.a2 * X2
           + (d.c2 - d.a3) * (d.c1 * s_int + d.c2 * X2)) / d.b
    if d.u_ff:
        ueq += d.u_ff * np.sign(r - X1)
    p1, p2, p3, p4 = d.phi
    du = (p1 * abs(s_int) + p2 * abs(X2) + p3 * abs(X3) + p4) * \
        chattering_function(sigma, X1 - r, d.delta0, d.delta1)
    u = min(max(ueq + du, -d.u_max), d.u_max)
    return u, ueq, du, sigma


def phi4_bound(d_max: float, b: float, margin: float = 1.0) -> float:
    """Smallest admissible |φ4| of Eq. 24 for a disturbance bound (other terms neglected) [V].

    Eq. 24 requires ``φ4 < -sup|... - d| / b``; here ``|φ4| >= margin * d_max / b``.
    Note that Eq. 21 multiplies φ4 by ``M_delta``, |M_delta| < 1, so inside the boundary
    layer the delivered ΔU is smaller still.

    Parameters
    ----------
    d_max : float  [m/s^3]  bound of |d(t)|
    b : float  [m/(s^3 V)]
    """
    return -margin * d_max / b


# =========================================================================== IFC (Eq. 30-36)
def ifc_f(V: float | np.ndarray, ks: float, xi_per_volt: float) -> np.ndarray:
    """Strain energy f(V) = ks xi_s(V)^2 / 2 of Eq. 35 [J].

    Parameters
    ----------
    V : float or ndarray  [V]
    ks : float  [N/m]
    xi_per_volt : float  [m/V]
    """
    return 0.5 * ks * (xi_per_volt * np.asarray(V, dtype=float)) ** 2


def ifc_c(m1: float, m2_total: float, Ft: float, Fv: float) -> float:
    """Step-size constant c of Eq. 35 [m/J]: ``(m1/(m1 + m2'))/(Ft - Fv)``.

    Parameters
    ----------
    m1 : float  [kg]  VCM moving-shaft mass
    m2_total : float  [kg]  hammer + table, ``m2' = m2 + M`` (Eq. 31)
    Ft : float  [N]  friction force to overcome
    Fv : float  [N]  constant VCM thrust, must satisfy ``Ft > Fv >= 0`` (Eq. 30, 33)
    """
    if not Ft > Fv >= 0.0:
        raise ValueError(f"Eq. 33 needs Ft > Fv >= 0 (Ft={Ft:.4g} N, Fv={Fv:.4g} N)")
    return (m1 / (m1 + m2_total)) / (Ft - Fv)


def ifc_step(V: float | np.ndarray, c: float, ks: float, xi_per_volt: float) -> np.ndarray:
    """Predicted single-pulse step x = c f(V) of Eq. 34 [m]."""
    return c * ifc_f(V, ks, xi_per_volt)


def ifc_inverse(x: float, c: float, ks: float, xi_per_volt: float) -> float:
    """Pulse amplitude V = f^-1(x / c) of Eq. 36 [V] for a wanted step ``x`` [m] (x >= 0)."""
    x = max(float(x), 0.0)
    return float(np.sqrt(2.0 * x / (c * ks)) / xi_per_volt)


@dataclass(frozen=True)
class IFCDesign:
    """IFC settings (Eq. 30-36 plus the suite's documented choices).

    Attributes
    ----------
    c : float  [m/J]  Eq. 35 constant used by the inverse
    ks : float  [N/m]
    xi_per_volt : float  [m/V]
    v_hold : float  [V]  constant VCM voltage during IFC (2 V -> 2.2 N, Fig. 14-15)
    period : float  [s]  pulse period (0.1 s, Fig. 14)
    aim : float  [-]  fraction of the remaining error each pulse aims at (choice, < 1 against overshoot)
    v_max : float  [V]  PZT pulse limit (12 V, the Fig. 14 range)
    v_min : float  [V]  smallest pulse issued
    adapt : bool  re-estimate the step law from each measured step (suite's addition;
        the paper uses the fixed c of Eq. 35)
    v0 : float  [V]  initial estimate of the threshold amplitude below which a pulse does not
        break the table loose (0 = the paper's Eq. 34 without threshold)
    step_max : float  [m]  largest step a single pulse aims at (the step law is only learned
        near the amplitudes actually used; a first pulse from Eq. 33 alone can be far off)
    lsb : float  [m]  sensor resolution; measured steps below 2 lsb do not update the gain
    ratchet : float  [V]  after a pulse that did not move the table, the next amplitude exceeds
        it by at most this much (near the threshold the step grows like (V - V0)^2, so the law
        learned on larger steps is unreliable there; cf. the 0.13 V increments of Fig. 14)
    """

    c: float
    ks: float
    xi_per_volt: float
    v_hold: float = 2.0
    period: float = 0.1
    aim: float = 0.7
    v_max: float = 12.0
    v_min: float = 0.05
    adapt: bool = True
    v0: float = 0.0
    step_max: float = np.inf
    lsb: float = 10e-9
    ratchet: float = np.inf
    fit_v0: bool = False


def ifc_threshold(Fs: float, Fv: float, ks: float, kc: float, xi_per_volt: float,
                  amplification: float = 2.0) -> float:
    """Pulse amplitude [V] at which the contact force first reaches the breakaway friction.

    The PZT extension ``xi V`` compresses the PZT and contact springs in series, adding
    ``k_ser xi V`` (``k_ser = ks kc/(ks + kc)``) times the dynamic amplification of a step on a
    lightly damped spring (2) to the held thrust ``Fv``; the table breaks loose when that
    reaches ``Fs = mu_s Fn``.  Eq. 33 has no such threshold (energy balance of a free impact).

    Parameters
    ----------
    Fs : float  [N]  static friction
    Fv : float  [N]  held VCM thrust
    ks, kc : float  [N/m]
    xi_per_volt : float  [m/V]
    amplification : float  [-]  peak/static contact force of the pulse (2 undamped, 1 overdamped)
    """
    k_ser = ks * kc / (ks + kc)
    return max(Fs - Fv, 0.0) / (amplification * k_ser * xi_per_volt)


class IFCController:
    """Pulse-amplitude logic of the IFC: inverse of Eq. 34 with an online-learned step law.

    Step law ``x = g (V - V0)^2`` for ``V > V0`` (0 below): with ``V0 = 0`` and
    ``g = c ks xi^2 / 2`` this is exactly Eq. 34-35, the initial model.  With ``adapt`` the
    controller learns ``(g, V0)`` from the measured steps: a pulse that left the table where it
    was raises ``V0`` to its amplitude; from the last moved pulses ``sqrt(step) = sqrt(g)(V - V0)``
    is fitted (one pulse: g only; two or more with different amplitudes: g and V0).

    Parameters
    ----------
    design : IFCDesign
    """

    def __init__(self, design: IFCDesign):
        self.d = design
        self.g = 0.5 * design.c * design.ks * design.xi_per_volt ** 2    # [m/V^2]
        self.v0 = float(design.v0)
        self.v_nomove = 0.0                 # largest amplitude that left the table in place [V]
        self.moved: list[tuple[float, float]] = []   # (V [V], step [m]) of visible steps
        self._last_V: float | None = None
        self._last_pos: float | None = None

    @property
    def gain(self) -> float:
        """Current g relative to Eq. 34-35's (1 = the paper's c) [-]."""
        return self.g / (0.5 * self.d.c * self.d.ks * self.d.xi_per_volt ** 2)

    def predict(self, V: float) -> float:
        """Predicted step [m] of a pulse of amplitude ``V`` [V]."""
        return self.g * max(V - self.v0, 0.0) ** 2

    def _learn(self, V: float, step: float) -> None:
        d = self.d
        if step < 0.5 * d.lsb:          # no visible motion: the threshold is at least V
            self.v_nomove = max(self.v_nomove, V)
            self.v0 = max(self.v0, V)
            return
        if step < 2.0 * d.lsb:          # one sensor code: too coarse to fit, keep the law
            return
        self.moved.append((V, step))
        pts = self.moved[-3:]
        Vs = np.array([p[0] for p in pts])
        rs = np.sqrt(np.array([p[1] for p in pts]))
        if self.d.fit_v0 and len(pts) >= 2 and np.ptp(Vs) > 0.05 * np.max(Vs):
            a, b = np.polyfit(Vs, rs, 1)
            if a > 0:
                v0 = -b / a
                lo = self.v_nomove
                hi = 0.95 * float(np.min(Vs))
                self.v0 = float(min(max(v0, lo, 0.0), hi))
        if V > self.v0:
            self.g = float(step / (V - self.v0) ** 2)
        else:                           # moved below the threshold estimate: lower it
            self.v0 = min(max(self.v_nomove, 0.5 * V), 0.9 * V)
            self.g = float(step / (V - self.v0) ** 2)

    def next_pulse(self, error: float, position: float) -> float:
        """Pulse amplitude [V] for the remaining ``error`` = r - x [m] (in the actuator's direction).

        Parameters
        ----------
        error : float  [m]  remaining error, positive in the actuator's pushing direction
        position : float  [m]  measured position in the actuator's coordinate
        """
        d = self.d
        if d.adapt and self._last_V is not None and self._last_pos is not None:
            self._learn(self._last_V, max(position - self._last_pos, 0.0))
        if error <= 0.0:
            self._last_V = None
            return 0.0
        want = min(d.aim * error, d.step_max)
        V = self.v0 + float(np.sqrt(want / self.g))
        if self.v_nomove > 0.0:
            V = min(V, self.v_nomove + d.ratchet)
        V = min(max(V, d.v_min), d.v_max)
        self._last_V = V
        self._last_pos = position
        return V


# =========================================================================== switching (Eq. 14-15)
def switch_sw(r: float, X1: float, eps: float = 10e-6) -> int:
    """Eq. 15: 1 (IVSC) if |r - X1| >= eps, 0 (constant thrust + IFC) otherwise."""
    return 1 if abs(r - X1) >= eps else 0


class DualSwitch:
    """Mode logic of the dual controller (Eq. 14-15), latched so that the rough stage does
    not resume because of an IFC step.

    Modes: ``"rough"`` (IVSC on the VCM), ``"fine"`` (constant thrust + IFC pulses), ``"done"``
    (within ``tol``; PZT idle, VCM holds).

    Parameters
    ----------
    eps : float  [m]  rough/fine switching error (10 um)
    tol : float  [m]  final accuracy (10 nm)
    """

    def __init__(self, eps: float = 10e-6, tol: float = 10e-9):
        self.eps = eps
        self.tol = tol
        self.mode = "rough"
        self._r: float | None = None

    def update(self, r: float, X1: float) -> str:
        """New mode for reference ``r`` [m] and measured position ``X1`` [m]."""
        if self._r is None or r != self._r:
            self._r = r
            self.mode = "rough"
        e = abs(r - X1)
        if self.mode == "rough" and switch_sw(r, X1, self.eps) == 0:
            self.mode = "fine"
        if self.mode == "fine" and e <= self.tol:
            self.mode = "done"
        elif self.mode == "done" and e > 3 * self.tol:
            self.mode = "fine"
        return self.mode


def with_gains(d: IVSCDesign, c1: float, c2: float, KI: float) -> IVSCDesign:
    """Copy of a design with other switching-plane/integral gains."""
    return replace(d, c1=c1, c2=c2, KI=KI)
