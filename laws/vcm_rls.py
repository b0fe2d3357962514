"""RLS identification of the VCM of Liu et al. (2005), Eq. 8-12, and the Pearson check of Fig. 12.

As mathematics: no simulation loop, no plotting.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np


@numba.njit(cache=True)
def _rls_step(F, theta, psi, y, lam, literal, Fpsi):
    """One RLS step (`RLS.update`) on `F` and `theta` in place; returns the estimate.

    ``literal``: the gain F(k) psi(k) of Eq. 8 as printed instead of the normalized F(k+1) psi(k);
    ``Fpsi``: work array of theta's length (overwritten with F psi)."""
    n = theta.shape[0]
    for i in range(n):
        Fpsi[i] = 0.0
        for j in range(n):
            Fpsi[i] += F[i, j] * psi[j]
    quad = 0.0                      # psi^T F psi and theta^T psi, summed first as numpy's dot does
    pred = 0.0
    for i in range(n):
        quad += psi[i] * Fpsi[i]
        pred += theta[i] * psi[i]
    den = lam + quad
    e = y - pred
    g = e if literal else e / den
    for i in range(n):
        theta[i] += Fpsi[i] * g
        for j in range(n):
            F[i, j] = (F[i, j] - Fpsi[i] * Fpsi[j] / den) / lam
    return theta


@numba.njit(cache=True)
def _identify(V, I, dI, v, a, lam, f0, use, km_fixed, literal):
    """The two estimators of `identify_vcm` over the samples with ``use[k]`` (the others are skipped):
    the (N, 5) history.  ``km_fixed > 0``: the mass fit's Fv = km_fixed Iv instead of the running Km."""
    F1, th1 = np.eye(3) * f0, np.zeros(3)
    F2, th2 = np.eye(2) * f0, np.zeros(2)
    psi1, psi2 = np.empty(3), np.empty(2)
    w1, w2 = np.empty(3), np.empty(2)
    hist = np.empty((len(V), 5))
    for k in range(len(V)):
        if use[k]:
            psi1[0], psi1[1], psi1[2] = dI[k], I[k], v[k]
            _rls_step(F1, th1, psi1, V[k], lam, literal, w1)
            psi2[0], psi2[1] = a[k], v[k]
            _rls_step(F2, th2, psi2, (km_fixed if km_fixed > 0.0 else th1[2]) * I[k], lam, literal, w2)
        hist[k, :3] = th1
        hist[k, 3:] = th2
    return hist


class RLS:
    """Recursive least squares with forgetting factor (Eq. 8-10).

    ``theta(k+1) = theta(k) + F(k+1) psi(k) e(k)``, ``e(k) = y(k) - theta(k)^T psi(k)``,
    ``F(k+1) = (F(k) - F psi psi^T F / (lam + psi^T F psi)) / lam``.

    Eq. 8 of the paper prints the gain as ``F(k) psi(k)``; we use the standard
    normalized gain ``F(k+1) psi(k) = F(k) psi(k) / (lam + psi^T F(k) psi)``, which is
    what Eq. 10's update of F belongs to (``identify_vcm(literal=True)`` runs the printed
    one; liu-fig11's sensitivity table shows where the two agree).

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
        _rls_step(self.F, self.theta, np.asarray(psi, dtype=float), float(y), self.lam, False,
                  np.empty(len(self.theta)))
        return self.theta.copy()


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


#: How the mass fit of Eq. 9 gets Kv: the running estimate Km(k) (the paper's sequential form) or a
#: second pass with the final Km.
KM_MODES = ("running", "final")


def identify_vcm(V: np.ndarray, I: np.ndarray, dI: np.ndarray, v: np.ndarray, a: np.ndarray,
                 lam: float = 1.0, f0: float = 1e6, use: np.ndarray | None = None, km: str = "running",
                 literal: bool = False) -> tuple[VCMEstimate, np.ndarray]:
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
    use : bool ndarray or None  samples the estimators update on (None: all); the others are skipped,
        e.g. those a clipped sensor reading has made wrong
    km : str  `KM_MODES`: the mass fit's Fv = Km Iv with the running Km(k) or, in a second pass, the final Km
    literal : bool  the gain F(k) psi(k) of Eq. 8 as printed (default: the normalized gain)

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
    if km not in KM_MODES:
        raise ValueError(f"unknown Km mode '{km}'; choose one of: {', '.join(KM_MODES)}")
    signals = tuple(np.ascontiguousarray(x, dtype=float) for x in (V, I, dI, v, a))
    use = np.ones(len(V), dtype=np.bool_) if use is None else np.ascontiguousarray(use, dtype=np.bool_)
    hist = _identify(*signals, float(lam), float(f0), use, 0.0, literal)
    if km == "final":
        hist[:, 3:] = _identify(*signals, float(lam), float(f0), use, float(hist[-1, 2]), literal)[:, 3:]
    L1, R1, Km, m1, cv = hist[-1]
    return VCMEstimate(L1=L1, R1=R1, Km=Km, Kv=Km, m1=m1, cv=cv), hist


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation coefficient r_pcc of two equally long series [-]."""
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


