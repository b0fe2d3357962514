"""The disturbance experiments: a load force on the stage (Eq. 10's F_ext), at rest and while tracking,
each run with the disturbance observer on and off (what the observer buys).

A load force pushes on the stage's moving part: ``m x'' + c x' + k x = T (v - h) - F_ext``. Its level is
a stated fraction of the stage's blocked force (`force_level`): `FORCE_FRACTION` of k x stroke, so that
without control it would deflect the stage by that fraction of its stroke. Every run is noise-free: what is
measured is the force's response (the loaded run's true position minus the unloaded twin's, the twin being
0 at rest), and the sensor noise, which the tracking experiments measure, would only blur it.

Names: ``disturbance-step-rest``, ``disturbance-step-tracking`` (a load step), ``disturbance-sine-tracking``
(a sine force while tracking) and ``disturbance-sine`` (sine forces at rest at `SINE_FREQUENCIES`, the
points of the rejection curve |x/F_ext|(f); its rows are named ``disturbance-sine-<f>Hz``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from piezo_smc.compare.cases.references import Sine
from piezo_smc.support.config import ParameterError

#: Load-force level as a fraction of the blocked force k x stroke [1]: 1 % (0.33 N on the default
#: stage): without control it would deflect the stage by 1 % of its stroke (1.1 um); the loop holds it
#: with ~0.2 V of controller output (of +-10 V) and the piezo within a few volts, where the Bouc-Wen
#: hysteresis stays near its initial slope; its response is well above the DSP's 12-bit DAC step (52.6 nm).
FORCE_FRACTION = 0.01
#: Rise time of a load step [s]: a linear ramp, the same in every realization (ngspice steps onto its corners).
STEP_RISE = 20e-6
#: When the load is applied at rest [s] (the loops are at rest from t = 0: nothing to settle).
REST_ONSET = 5e-3
#: The tracking reference (yannier-fig6's 4.5 um pp 1 Hz sine) and when the load is applied [s]: at the
#: sine's steepest point (0.25 s, 14 um/s), the hysteresis on its first rise.
TRACKING = Sine(4.5e-6, 1.0)
TRACKING_ONSET = 0.25
#: How long a step is watched after it is applied [s]: the slowest closed-loop modes (the DSP's Euler design,
#: 26-37 1/s) decay by e^-4 within 0.15 s.
STEP_WINDOW = 0.15
#: Recovery band: the deviation back within this fraction of its peak for good [1].
RECOVERY_FRACTION = 0.1
#: Residual: the mean deviation over the last this long of the window [s].
RESIDUAL_SPAN = 0.02
#: Sine forces at rest of the default run [Hz] (the rejection curve's simulated points); more frequencies:
#: scripts/disturbance_sweep.py.
SINE_FREQUENCIES = (10.0, 30.0, 100.0, 300.0, 1000.0)
#: The sine force during tracking [Hz].
TRACKING_SINE_HZ = 50.0
#: A sine's fit window: whole periods, at least this long [s], after its start-up (`sine_timing`).
SINE_FIT_MIN = 0.02
#: A sine's start-up before the fit window [s]: at least `SINE_SETTLE` (the slow modes decay by e^-2.6 in
#: 0.07 s) and at least two periods.
SINE_SETTLE = 0.07


def _refuse(load, positive: tuple[str, ...], non_negative: tuple[str, ...]) -> None:
    """A `ParameterError` naming the field of `load` that is not a finite number, or not > 0 (`positive`) or
    >= 0 (`non_negative`): a load made in a script is checked when made, before any run."""
    for f in fields(load):
        value = getattr(load, f.name)
        name = f"{type(load).__name__}.{f.name}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{name}: must be a finite number, got {value!r}")
        if f.name in positive and not value > 0:
            raise ParameterError(f"{name}: must be > 0, got {value!r}")
        if f.name in non_negative and not value >= 0:
            raise ParameterError(f"{name}: must be >= 0 [s], got {value!r}")


@dataclass(frozen=True)
class Rest:
    """x_d = 0: the stage held at rest."""

    def __call__(self, t):
        return np.zeros_like(np.asarray(t, float))


@dataclass(frozen=True)
class LoadStep:
    """F_ext(t) [N]: 0 until `at` [s], then a linear ramp over `rise` [s] to `level` [N]."""

    level: float
    at: float
    rise: float = STEP_RISE

    def __post_init__(self) -> None:
        _refuse(self, positive=("rise",), non_negative=("at",))

    def __call__(self, t):
        return self.level * np.clip((np.asarray(t, float) - self.at) / self.rise, 0.0, 1.0)

    def kinks(self, duration: float) -> list[float]:
        """The ramp's corners from 0 to `duration` [s] (breakpoints for ngspice)."""
        return [k for k in (self.at, self.at + self.rise) if k <= duration]


@dataclass(frozen=True)
class LoadSine:
    """F_ext(t) = amplitude sin(2 pi f (t - at)) [N] from `at` [s] on, 0 before; f [Hz]."""

    amplitude: float
    frequency: float
    at: float

    def __post_init__(self) -> None:
        _refuse(self, positive=("frequency",), non_negative=("at",))

    def __call__(self, t):
        t = np.asarray(t, float)
        return np.where(t >= self.at, self.amplitude * np.sin(2 * np.pi * self.frequency * (t - self.at)), 0.0)

    def kinks(self, duration: float) -> list[float]:
        return [self.at] if self.at <= duration else []


@dataclass(frozen=True)
class Disturbance:
    """One disturbance run: a load of `kind` ('step' or 'sine', `frequency` [Hz]) applied at `onset` [s] to
    the stage held at rest or tracking `reference`, watched until `duration` [s]; for a sine the fundamental
    is fitted over [`fit_start`, `duration`] (whole periods)."""

    name: str
    description: str
    kind: str
    reference: object
    onset: float
    duration: float
    frequency: float | None = None
    fit_start: float | None = None

    @property
    def tracking(self) -> bool:
        return not isinstance(self.reference, Rest)

    def load(self, level: float):
        """The load force of this run at `level` [N] (a step's final value, a sine's amplitude)."""
        if self.kind == "step":
            return LoadStep(level, self.onset)
        return LoadSine(level, self.frequency, self.onset)


def sine_timing(frequency: float, onset: float) -> tuple[float, float]:
    """(fit start, duration) [s] of a sine force from `onset` [s]: a start-up of at least max(`SINE_SETTLE`,
    2 periods), then whole periods covering at least `SINE_FIT_MIN`, ending at the duration (rounded up to
    whole ms: the transient's end as ngspice is told it)."""
    period = 1.0 / frequency
    fit = math.ceil(SINE_FIT_MIN / period - 1e-9) * period
    duration = math.ceil((onset + max(SINE_SETTLE, 2 * period) + fit) * 1e3 - 1e-9) / 1e3
    return duration - fit, duration


def sine_at_rest(frequency: float) -> Disturbance:
    """The sine force of `frequency` [Hz] on the stage at rest (a point of the rejection curve)."""
    fit, end = sine_timing(frequency, REST_ONSET)
    return Disturbance(f"disturbance-sine-{frequency:g}Hz", f"{frequency:g} Hz sine force at rest", "sine", Rest(),
                       REST_ONSET, end, frequency, fit)


def _tracking_sine() -> Disturbance:
    fit, end = sine_timing(TRACKING_SINE_HZ, TRACKING_ONSET)
    return Disturbance("disturbance-sine-tracking", f"{TRACKING_SINE_HZ:g} Hz sine force while tracking the 4.5 um "
                       "1 Hz sine", "sine", TRACKING, TRACKING_ONSET, end, TRACKING_SINE_HZ, fit)


#: The disturbance runs by experiment name (`disturbance-sine` holds one run per `SINE_FREQUENCIES`).
DISTURBANCES: dict[str, tuple[Disturbance, ...]] = {
    "disturbance-step-rest": (Disturbance("disturbance-step-rest", "load step at rest", "step", Rest(), REST_ONSET,
                                          REST_ONSET + STEP_WINDOW),),
    "disturbance-step-tracking": (Disturbance("disturbance-step-tracking", "load step while tracking the 4.5 um 1 Hz "
                                              "sine", "step", TRACKING, TRACKING_ONSET,
                                              TRACKING_ONSET + STEP_WINDOW),),
    "disturbance-sine-tracking": (_tracking_sine(),),
    "disturbance-sine": tuple(sine_at_rest(f) for f in SINE_FREQUENCIES),
}


def force_level(plant) -> float:
    """The load-force level [N]: `FORCE_FRACTION` of the blocked force k x (stroke's span) (`plants.pea.stroke`)."""
    from piezo_smc.plants.pea import stroke
    lo, hi = stroke(plant)
    return FORCE_FRACTION * plant.stage.stiffness * (hi - lo)


def step_metrics(time: np.ndarray, deviation: np.ndarray, onset: float) -> dict[str, float | None]:
    """Peak |deviation| [m] after `onset` [s], its time [s after onset], the recovery time [s after onset]
    (from then on |deviation| <= `RECOVERY_FRACTION` x peak; None: not within the window) and the residual
    (mean deviation over the last `RESIDUAL_SPAN`) [m]."""
    after = time >= onset
    t, d = time[after], deviation[after]
    k = int(np.argmax(np.abs(d)))
    peak = float(abs(d[k]))
    outside = np.flatnonzero(np.abs(d) > RECOVERY_FRACTION * peak)
    last = outside[-1] if len(outside) else k
    recovery = None if last + 1 >= len(t) else float(t[last + 1] - onset)
    tail = time >= time[-1] - RESIDUAL_SPAN
    return {"peak_deviation_m": peak, "peak_time_s": float(t[k] - onset), "recovery_time_s": recovery,
            "residual_m": float(np.mean(deviation[tail]))}


def fundamental(time: np.ndarray, signal: np.ndarray, frequency: float) -> complex:
    """The complex amplitude of `signal`'s component at `frequency` [Hz] (a least-squares fit of
    a sin + b cos + c, a lock-in over whole periods): signal ~ Re(A e^{j w t}) + c, A returned."""
    w = 2 * np.pi * frequency
    basis = np.column_stack([np.cos(w * time), -np.sin(w * time), np.ones_like(time)])
    (re, im, _), *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return complex(re, im)
