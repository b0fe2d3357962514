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

This module: the parameters (`VCMPlantParams`, declared with `param`), the named plants,
friction (Eq. 6-7) and the rigid-VCM design model; the integrated three-body plant is
`plants.vcm_threebody`.

All quantities SI (m, s, V, N, A).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from piezo_smc.support.config import param
from piezo_smc.plants.liu_paper import G_PAPER, PRELOAD_N

#: VCM amplifier range +-VCM_LIMIT_V [V] (chosen: not printed): the IVSC saturates there and the
#: DSP's VCM DAC spans it.
VCM_LIMIT_V = 10.0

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

    def with_damping_ratios(self, zeta_s: float, zeta_c: float) -> "VCMPlantParams":
        """Same plant with damping ratios for the PZT and the contact (`DAMPED_PLANT`: Table 2's cs, cc).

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


#: The paper's plant: Table 1 + Table 2 (Fn = table weight only).
TABLE_PLANT = VCMPlantParams()
#: The Fig. 14 text's condition: 12 N spring preload on top of the weight (Fn = 20.634 N).
PRELOAD_PLANT = TABLE_PLANT.with_preload(PRELOAD_N)
#: Table 2's cs = 0.550, cc = 0.280 read as damping ratios (cs = 531 N s/m, cc = 153 N s/m).
DAMPED_PLANT = TABLE_PLANT.with_damping_ratios(TABLE_PLANT.cs, TABLE_PLANT.cc)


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
