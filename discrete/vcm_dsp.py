"""The DSP of the Liu et al. (2005) positioner: converters, sensor, derivative filter, sampled IVSC.

The paper ran its controllers from MATLAB/Simulink through two 16-bit DACs, with a
capacitive gap sensor of 10 nm resolution read by a 16-bit ADC (Section 4).  The
sample rate is not printed; we choose **fs = 1 kHz**:

* the IVSC closed-loop poles are at most ~62 rad/s (10 Hz), so 1 kHz leaves a factor
  ~100 and the Euler integral/derivative filters are accurate;
* Eq. 36 issues each PZT pulse as one-sample impulse ``delta(n - T)``, so the pulse
  width is one sample: 1 ms is ~10 periods of the PZT-hammer mode (~9 kHz), i.e. the
  stack reaches its full stroke during the pulse as Eq. 32 assumes;
* 1 kHz was the usual rate of Simulink real-time boards of the time.

What is modelled: ZOH DACs (16 bit; VCM channel +-10 V, PZT channel 0-15 V), position
quantized to 10 nm inside a 500 um measuring window (the sensor's +-250 um range,
centred at 225 um so that both targets 200 and 450 um are inside), no compute delay and no
position noise unless set (`SampledConfig.delay_samples`, `noise_x`), velocity and acceleration
from a third-order critically damped state-variable filter (bandwidth 200 Hz) of the measured
position.  SI units throughout.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from piezo_smc.discrete.converters import quantize
from piezo_smc.laws.vcm_ivsc import IVSCDesign, ivsc_control
from piezo_smc.support.config import param
from piezo_smc.plants.liu_paper import CONVERTER_BITS, SENSOR_LSB_M, SENSOR_SPAN_M
from piezo_smc.plants.vcm import VCM_LIMIT_V
from piezo_smc.plants.vcm_threebody import DT_DEFAULT

#: Centre of the sensor's measuring window [m] (chosen: both targets, 200 and 450 um, inside).
SENSOR_CENTRE_M = 225e-6
#: Position noise of the seed ensembles [m] RMS (chosen, not printed): the RMS of the 10 nm quantization
#: itself, LSB/sqrt(12), so that the noise is as large as what the sensor cannot resolve.
SENSOR_NOISE_RMS_M = SENSOR_LSB_M / np.sqrt(12.0)


@dataclass(frozen=True)
class SampledConfig:
    """DSP settings (see the module docstring for the reasons); unit and source per field."""

    fs: float = param(1000.0, "Hz", "> 0", "chosen: not printed; poles <= 62 rad/s, one-sample PZT pulse")
    dac_bits: int = param(CONVERTER_BITS, "bit", "integer >= 0", "Section 4: 16-bit DACs")
    vcm_min: float = param(-VCM_LIMIT_V, "V", "any", "chosen: VCM amplifier range (IVSC saturation)")
    vcm_max: float = param(VCM_LIMIT_V, "V", "any", "chosen: VCM amplifier range")
    pzt_min: float = param(0.0, "V", "any", "chosen: PZT amplifier range")
    pzt_max: float = param(15.0, "V", "any", "chosen: PZT amplifier range (Fig. 14 uses 0-12 V)")
    sensor_lsb: float = param(SENSOR_LSB_M, "m", "> 0", "Section 4: gap-sensor resolution 10 nm")
    sensor_min: float = param(SENSOR_CENTRE_M - SENSOR_SPAN_M / 2, "m", "any",
                              "Section 4: +-250 um window, centred at 225 um (chosen)")
    sensor_max: float = param(SENSOR_CENTRE_M + SENSOR_SPAN_M / 2, "m", "any",
                              "Section 4: +-250 um window, centred at 225 um (chosen)")
    deriv_bw: float = param(200.0, "Hz", "> 0", "chosen: bandwidth of the derivative filter")
    dt_plant: float = param(DT_DEFAULT, "s", "> 0", "chosen: integrator step of the three-body plant")
    delay_samples: int = param(0, "1", "integer >= 0", "chosen: compute delay, the command computed from the "
                               "reading of sample k reaches the DAC at sample k + delay_samples (not printed)")
    noise_x: float = param(0.0, "m", ">= 0", "chosen: RMS white noise on the position before quantization "
                           "(not printed; 0 = the noise-free runs, the seed ensembles use `SENSOR_NOISE_RMS_M`)")
    noise_seed: int = param(0, "1", "integer >= 0", "chosen: seed of the position noise")

    @property
    def T(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.fs


def converter_output(u: float, lo: float, hi: float, bits: int) -> float:
    """A ``bits``-bit mid-tread converter over ``[lo, hi]`` [V or m]: saturated, quantized value."""
    lsb = (hi - lo) / (2 ** bits)
    return lo + quantize(u, lo, lsb, float(2 ** bits), False) * lsb


def vcm_dac(u: float, cfg: SampledConfig) -> float:
    """VCM DAC output [V] for the command ``u`` [V]."""
    return converter_output(u, cfg.vcm_min, cfg.vcm_max, cfg.dac_bits)


def pzt_dac(u: float, cfg: SampledConfig) -> float:
    """PZT DAC output [V] for the command ``u`` [V] (0 stays exactly 0)."""
    return converter_output(u, cfg.pzt_min, cfg.pzt_max, cfg.dac_bits) if u > 0 else 0.0


def sense(x: float, cfg: SampledConfig) -> float:
    """Gap-sensor reading [m]: clipped to the window and quantized to ``sensor_lsb``."""
    return round(min(max(x, cfg.sensor_min), cfg.sensor_max) / cfg.sensor_lsb) * cfg.sensor_lsb


def position_noise(cfg: SampledConfig, n: int) -> np.ndarray:
    """``n`` samples [m] of the position noise of ``cfg`` (zeros when ``noise_x`` is 0)."""
    if cfg.noise_x <= 0.0:
        return np.zeros(n)
    return cfg.noise_x * np.random.default_rng(cfg.noise_seed).standard_normal(n)


class CommandDelay:
    """The compute delay of `SampledConfig.delay_samples`: what goes in at sample k comes out at k + n
    (``initial`` before that).  The commands are kept as given (the callers pass a new one each sample).

    Parameters
    ----------
    n : int  delay [samples]
    initial : float or ndarray  the command [V] held before the first delayed one arrives
    """

    def __init__(self, n: int, initial):
        self.queue = deque([initial] * n)

    def __call__(self, u):
        """Push this sample's command, return the one to apply now."""
        if not self.queue:
            return u
        self.queue.append(u)
        return self.queue.popleft()


def sense_samples(x: np.ndarray, cfg: SampledConfig) -> np.ndarray:
    """`sense` of every sample of ``x`` [m] at once (the same values: both round half to even)."""
    return np.round(np.clip(x, cfg.sensor_min, cfg.sensor_max) / cfg.sensor_lsb) * cfg.sensor_lsb


def piecewise(steps, t: float) -> float:
    """Value of a step sequence ``[(t_i [s], value_i), ...]`` at ``t`` [s] (0 before the first)."""
    val = 0.0
    for ts, v in steps:
        if t >= ts - 1e-12:
            val = v
    return val


@lru_cache(maxsize=16)
def _filter_matrices(bw: float, T: float) -> tuple[np.ndarray, ...]:
    """(Ad, Bd, Cd, Dd) of `DerivativeFilter` for ``bw`` [Hz] and ``T`` [s], computed once per pair (read-only)."""
    from scipy.signal import cont2discrete

    w = 2 * np.pi * bw
    # scaled states q = (p, p'/w, p''/w^2) keep the matrices well conditioned
    A = w * np.array([[0, 1, 0], [0, 0, 1], [-1, -3, -3]], dtype=float)
    B = w * np.array([[0.0], [0.0], [1.0]])
    C = np.diag([1.0, w, w * w])
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.zeros((3, 1))), T, method="bilinear")
    out = (Ad, Bd[:, 0], Cd, Dd[:, 0])
    for m in out:
        m.flags.writeable = False
    return out


class DerivativeFilter:
    """Third-order critically damped state-variable filter giving (x, x', x'') [m, m/s, m/s^2].

    Transfer function ``w^3 / (s + w)^3`` from the measurement to x, discretized with the
    bilinear (Tustin) rule.  A ZOH discretization read at the sample instants catches the
    ringing of x'' after each input step and returns a biased acceleration when ``w T`` is
    not small; Tustin tracks polynomial inputs (a constant acceleration is returned
    exactly after the transient).

    Parameters
    ----------
    bw : float  [Hz]  filter bandwidth
    T : float  [s]  sample period
    """

    def __init__(self, bw: float, T: float):
        self.Ad, self.Bd, self.Cd, self.Dd = _filter_matrices(float(bw), float(T))
        self.s = np.zeros(3)

    def reset(self, x0: float) -> None:
        """Start at rest at ``x0`` [m] (steady state of the discrete filter)."""
        self.s = np.linalg.solve(np.eye(3) - self.Ad, self.Bd * x0)

    def update(self, y: float) -> np.ndarray:
        """Feed one measurement [m]; returns the (x, v, a) estimate at this sample."""
        out = self.Cd @ self.s + self.Dd * y
        self.s = self.Ad @ self.s + self.Bd * y
        return out


class IVSCLoop:
    """Sampled IVSC (Eq. 17-25): Euler integral of r - X1, filtered derivatives.

    Parameters
    ----------
    design : IVSCDesign
    cfg : SampledConfig
    """

    def __init__(self, design: IVSCDesign, cfg: SampledConfig):
        self.d = design
        self.cfg = cfg
        self.filt = DerivativeFilter(cfg.deriv_bw, cfg.T)
        self.Z = 0.0

    def reset(self, x0: float) -> None:
        """Start at position ``x0`` [m] at rest; ``Z = x0/KI`` makes sigma = 0 there (bumpless,
        same as working in coordinates relative to ``x0``)."""
        self.filt.reset(x0)
        self.Z = x0 / self.d.KI

    def step(self, y: float, r: float) -> tuple[float, float, float, float]:
        """Control for the measurement ``y`` [m] and reference ``r`` [m]: (U, Ueq, dU, sigma)."""
        _, X2, X3 = self.filt.update(y)
        out = ivsc_control(y, X2, X3, self.Z, r, self.d)
        self.Z += self.cfg.T * (r - y)
        return out
