"""Impact force control (IFC) of Liu et al. (2005), Eq. 30-36, as mathematics.

The energy-balance step law of Eq. 33-35, its inverse (Eq. 36), the suite's breakaway
threshold and the pulse-amplitude logic that learns the step law online.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from piezo_smc.support.config import param
from piezo_smc.plants.liu_paper import IFC_HOLD_V, SENSOR_LSB_M, STAIRCASE_PERIOD_S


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
    """IFC settings: Eq. 30-36 plus the suite's documented choices (unit and source per field).

    ``IFCDesign(c, ks, xi, adapt=False, aim=1.0)`` with the other fields at their defaults
    is the paper's IFC as printed: the fixed c of Eq. 35 and the inverse of Eq. 36 for the
    whole remaining error.
    """

    c: float = field(metadata={"unit": "m/J", "source": "Eq. 35 from the plant (set by the parameter set)"})
    ks: float = field(metadata={"unit": "N/m", "source": "the plant's ks (f(V) of Eq. 35)"})
    xi_per_volt: float = field(metadata={"unit": "m/V", "source": "the plant's xi_s (f(V) of Eq. 35)"})
    v_hold: float = param(IFC_HOLD_V, "V", ">= 0", "Fig. 14-15: constant VCM voltage during IFC")
    period: float = param(STAIRCASE_PERIOD_S, "s", "> 0", "Fig. 14: pulse period")
    aim: float = param(0.4, "1", "0..1",
                       "chosen: fraction of the remaining error each pulse aims at (0.5 overshoots in 'stated')")
    v_max: float = param(12.0, "V", "> 0", "Fig. 14: 0-12 V pulse range")
    v_min: float = param(0.05, "V", ">= 0", "chosen: smallest pulse issued")
    adapt: bool = field(default=True, metadata={"source": "chosen: re-learn the step law after each "
                                                "pulse (the paper keeps the fixed c of Eq. 35)"})
    v0: float = param(0.0, "V", ">= 0", "initial breakaway-threshold estimate (0 = Eq. 34 without threshold)")
    step_max: float = param(np.inf, "m", "> 0", "largest step one pulse aims at (inf = Eq. 36)")
    lsb: float = param(SENSOR_LSB_M, "m", "> 0", "Section 4: sensor resolution; steps < 2 lsb do not re-learn g")
    ratchet: float = param(np.inf, "V", "> 0",
                           "after a pulse that did not move the table, the next is at most this much larger")
    fit_v0: bool = field(default=False, metadata={"source": "chosen: also fit V0 from several pulses "
                                                  "(off: the sqrt(step)-vs-V curve is concave)"})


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


