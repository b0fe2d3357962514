"""Every loop model in the frequency domain: L, S, T, margins, delay margin, and the sensor noise they pass.

L is the loop broken at the controller output, as the design rule's (`laws.design_rule`):
``L = -P L_y`` with P the plant u [V] -> x_s [m] and L_y the law's x_m -> u [V/m], in s
(continuous models) or in z = e^{j w T} (sampled ones). ``S = 1/(1 + L)``, ``T = L/(1 + L)``.

Margins come from python-control (`control.stability_margins` on the frequency-response data
of L, interpolated between the grid points, every crossing returned): a loop may cross |L| = 1
several times (the DSP's sampled loop crosses three times: ~30 Hz, ~700 Hz, ~1 kHz), so every
gain crossover is kept with its phase margin (the distance of arg L to -180 deg, either side) and
its delay margin PM / w_c [s]; the loop's delay margin is the smallest. Stability and M_s are the
rule's own (`laws.design_rule.case_margins`: closed-loop roots, M_s refined between grid points).

Sensor noise: the measured position is x_m = x_s + n, so the *measured* error's noise part is
-S n and the stage position's is x = (P_x / P_s) T n, with P_x the plant to the stage position
(the continuous loops: P_x / P_s = 1 + s / w_s, the sensor's low-pass undone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from piezo_smc.laws.design_rule import LoopModel, case_margins
from piezo_smc.laws.smc_dob import SmcDobGains
from piezo_smc.plants.pea import NOISE_RATE, SensorParams


def evaluation_points(model: LoopModel, f: np.ndarray) -> np.ndarray:
    """s = j w (continuous) or z = e^{j w T} (sampled) at frequencies `f` [Hz]."""
    w = 2j * math.pi * np.asarray(f, float)
    return w if model.dt is None else np.exp(w * model.dt)


def loop_gain(model: LoopModel, gains: SmcDobGains, hysteresis_slope: float, gain_factor: float,
              f: np.ndarray) -> np.ndarray:
    """L at frequencies `f` [Hz] (complex, [1]) of one case: hysteresis h = a v, loop gain x `gain_factor`."""
    x = evaluation_points(model, f)
    Nl, Dl, _ = model.law(gains)
    Np, Dp = model.plant(hysteresis_slope, gain_factor)
    return -(np.polyval(Np, x) / np.polyval(Dp, x)) * (np.polyval(Nl, x) / np.polyval(Dl, x))


@dataclass(frozen=True)
class LoopFigures:
    """One case's frequency-domain figures. crossovers [Hz] with their phase margins [deg] and delay
    margins [s]; gm_up / gm_down [1]: the smallest factor above 1 (inf: none) and the largest below 1
    (0: none) by which the loop gain may move before a phase crossover reaches -1; ms [1] at ms_hz [Hz]."""

    hysteresis_slope: float
    gain_factor: float
    stable: bool
    crossovers_hz: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    delay_margins_s: tuple[float, ...]
    gm_up: float
    gm_down: float
    ms: float
    ms_hz: float
    decay: float

    @property
    def phase_margin_deg(self) -> float:
        """The smallest phase margin [deg] (inf: |L| never crosses 1)."""
        return min(self.phase_margins_deg, default=math.inf)

    @property
    def delay_margin_s(self) -> float:
        """The smallest delay margin [s]: the extra loop delay that first brings a crossover to -1."""
        return min(self.delay_margins_s, default=math.inf)


def loop_figures(model: LoopModel, gains: SmcDobGains, hysteresis_slope: float, gain_factor: float,
                 f: np.ndarray | None = None) -> LoopFigures:
    """Margins of one case (module docstring) on the model's own grid, or on `f` [Hz]."""
    f = np.asarray(model.frequencies() if f is None else f, float)
    L = loop_gain(model, gains, hysteresis_slope, gain_factor, f)
    gms, pms, _, _, wgcs, _ = control.stability_margins(control.frd(L, 2 * math.pi * f), returnall=True)
    gms = [float(g) for g in np.atleast_1d(gms) if np.isfinite(g) and g > 0]
    crossings = [(float(w) / (2 * math.pi), abs((float(p) + 180.0) % 360.0 - 180.0))
                 for p, w in zip(np.atleast_1d(pms), np.atleast_1d(wgcs)) if np.isfinite(p) and w > 0]
    rule = case_margins(model, gains, hysteresis_slope, gain_factor, classical=False)
    return LoopFigures(
        hysteresis_slope, gain_factor, rule.stable,
        tuple(fc for fc, _ in crossings), tuple(pm for _, pm in crossings),
        tuple(math.radians(pm) / (2 * math.pi * fc) for fc, pm in crossings),
        min((g for g in gms if g > 1), default=math.inf), max((g for g in gms if g < 1), default=0.0),
        rule.sensitivity_peak, rule.peak_hz, rule.decay)


def noise_psd(sensor: SensorParams, f: np.ndarray, rate: float = NOISE_RATE) -> np.ndarray:
    """One-sided PSD [m^2/Hz] at `f` [Hz] of the sensor noise as a sequence sampled at `rate` [Hz].

    `plants.pea.noise_sequence` draws white noise at `NOISE_RATE`, filters it by the first-order
    low-pass ``(1 - a) / (1 - a z^-1)``, a = exp(-2 pi f_s / NOISE_RATE), and scales it to
    `noise_rms`: an AR(1) sequence of variance sigma^2 and correlation a per sample. Read every
    NOISE_RATE / `rate` samples (an integer: the DSP's ADC at 10 kHz) it is again AR(1), with
    b = a^(NOISE_RATE / rate): PSD = 2 sigma^2 (1 - b^2) / (rate |1 - b e^{-j w / rate}|^2),
    which integrates to sigma^2 over 0 .. rate / 2 (periodic in f: its images above rate / 2 are
    what an interpolant between the samples shapes, `spline_response`).
    """
    ratio = NOISE_RATE / rate
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"noise_psd: the rate {rate:g} Hz must divide the noise sequence's {NOISE_RATE:g} Hz")
    b = math.exp(-2 * math.pi * sensor.bandwidth_hz / NOISE_RATE) ** round(ratio)
    z = np.exp(-2j * math.pi * np.asarray(f, float) / rate)
    return 2 * sensor.noise_rms ** 2 * (1 - b * b) / (rate * np.abs(1 - b * z) ** 2)


#: The continuous loops read the noise's natural cubic spline through the samples (`plants.pea.noise_table`):
#: the cardinal cubic spline's response sinc^4(f/r) 3/(2 + cos(2 pi f/r)), r = `NOISE_RATE`, shapes the
#: sequence's (periodic) PSD, images included up to this many r (beyond, < 1e-5 of the power).
SPLINE_IMAGES = 3


def spline_response(f: np.ndarray) -> np.ndarray:
    """|H(f)| [1] of the cardinal cubic spline interpolating samples at `NOISE_RATE` (f [Hz])."""
    x = np.asarray(f, float) / NOISE_RATE
    return np.sinc(x) ** 4 * 3.0 / (2.0 + np.cos(2 * math.pi * x))


#: Points of the linear grid over 0 .. rate / 2 on which the noise integrals are taken (trapezoid; the
#: integrands are smooth on it: 1.25 Hz steps for the continuous loops, a few Hz wide at their narrowest peak).
NOISE_POINTS = 60001


@dataclass(frozen=True)
class NoiseReadout:
    """The sensor noise alone, through one case of the loop: RMS [m] of the measured error (-S n, what a
    row's ``error_rms_m`` holds), and of the stage position ((P_x / P_s) T n)."""

    measured_rms: float
    position_rms: float


def noise_readout(model: LoopModel, gains: SmcDobGains, sensor: SensorParams, hysteresis_slope: float,
                  position_plant=None) -> NoiseReadout:
    """`NoiseReadout` of one case at the model's nominal loop gain.

    The continuous models read the noise's cubic spline (`spline_response`) and have P_x / P_s = 1 + s / w_s;
    a sampled model reads it at its own rate, and `position_plant` gives its (num, den) in z of
    u -> x (`discrete.frequency.position_plant`): figures at the sample instants, the measured error's
    with the spline's variance deficit (its variance below the samples') added, as the scope sees n(t)."""
    rate = NOISE_RATE if model.dt is None else 1.0 / model.dt
    top = SPLINE_IMAGES * NOISE_RATE if model.dt is None else rate / 2
    f = np.linspace(0.0, top, NOISE_POINTS)[1:]            # L is infinite at 0 Hz (the integrators), S = 0
    L = loop_gain(model, gains, hysteresis_slope, 1.0, f)
    S = 1.0 / (1.0 + L)
    if model.dt is None:
        ratio = 1.0 + 1j * f / sensor.bandwidth_hz
    else:
        x = evaluation_points(model, f)
        Np, Dp = model.plant(hysteresis_slope, 1.0)
        ratio = (np.polyval(position_plant[0], x) / np.polyval(position_plant[1], x)) / (np.polyval(Np, x)
                                                                                        / np.polyval(Dp, x))
    psd = noise_psd(sensor, f, rate) * (spline_response(f) ** 2 if model.dt is None else 1.0)
    measured = np.trapezoid(np.abs(S) ** 2 * psd, f)
    if model.dt is not None:             # the scope reads n(t) between the samples too: the spline's own variance
        fc = np.linspace(0.0, SPLINE_IMAGES * NOISE_RATE, NOISE_POINTS)
        measured += np.trapezoid(noise_psd(sensor, fc) * spline_response(fc) ** 2, fc) - sensor.noise_rms ** 2
    return NoiseReadout(math.sqrt(measured), math.sqrt(np.trapezoid(np.abs(ratio * L * S) ** 2 * psd, f)))
