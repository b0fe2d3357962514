"""RLS identification of the VCM of Liu et al. (2005), Eq. 8-12, and the Pearson check of Fig. 12.

As mathematics: no simulation loop, no plotting.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class RLS:
    """Recursive least squares with forgetting factor (Eq. 8-10).

    ``theta(k+1) = theta(k) + F(k+1) psi(k) e(k)``, ``e(k) = y(k) - theta(k)^T psi(k)``,
    ``F(k+1) = (F(k) - F psi psi^T F / (lam + psi^T F psi)) / lam``.

    Eq. 8 of the paper prints the gain as ``F(k) psi(k)``; we use the standard
    normalized gain ``F(k+1) psi(k) = F(k) psi(k) / (lam + psi^T F(k) psi)``, which is
    what Eq. 10's update of F belongs to (on the chirp data both forms converge to the
    same values with ``F(0) = 1e6 I``).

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


