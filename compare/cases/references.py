"""Reference trajectories x_d(t) [m] of the paper's experiments, and a parser for user ones.

Every reference starts at rest at its lowest value (plus `offset`), so the stage
starts from x = 0 without a step: the sine is ``pp/2 (1 - cos 2 pi f t)``.
All are callables on arrays of times [s] returning metres.

`parse_reference("sine:pp=20e-6,f=10")` builds one from the CLI's text (SI values).
"""

from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, fields

import numpy as np

from piezo_smc.laws.result import OUTPUT_STEP


class ReferenceError(ValueError):
    """A reference specification is malformed; the message says how to write it."""


@dataclass(frozen=True)
class _Periodic:
    """A periodic wave: pp [m], f [Hz], offset [m]; period 1/f [s]."""

    pp: float
    f: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        _refuse_fields(self)

    @property
    def period(self) -> float:
        return 1.0 / self.f


@dataclass(frozen=True)
class Sine(_Periodic):
    """``offset + pp/2 (1 - cos(2 pi f t))``: pp [m], f [Hz], offset [m]."""

    def __call__(self, t):
        return self.offset + 0.5 * self.pp * (1.0 - np.cos(2 * np.pi * self.f * np.asarray(t, float)))


@dataclass(frozen=True)
class Triangle(_Periodic):
    """Symmetric triangle from `offset` up to `offset + pp` and back, frequency f [Hz]."""

    def kinks(self, duration: float) -> list[float]:
        """The corners from 0 to `duration` [s] (where the slope turns), for the solver's breakpoints."""
        half = 0.5 * self.period
        return [k * half for k in range(1, int(duration / half + 1e-9) + 1)]

    def __call__(self, t):
        phase = (np.asarray(t, float) * self.f) % 1.0
        return self.offset + self.pp * (1.0 - np.abs(2.0 * phase - 1.0))


@dataclass(frozen=True)
class Pulse:
    """One sinusoidal pulse (Fig. 9): ``pp/2 (1 - cos(2 pi (t - start)/period))`` on
    [start, start + period], `offset` elsewhere. pp [m], period [s], start [s]."""

    pp: float
    period: float = 1.0
    start: float = 0.5
    offset: float = 0.0

    def __post_init__(self) -> None:
        _refuse_fields(self)

    def __call__(self, t):
        t = np.asarray(t, float)
        inside = (t >= self.start) & (t <= self.start + self.period)
        wave = 0.5 * self.pp * (1.0 - np.cos(2 * np.pi * (t - self.start) / self.period))
        return self.offset + np.where(inside, wave, 0.0)


#: McSharry et al., IEEE TBME 50(3) 2003, Table 1: (theta_i [rad], a_i, b_i [rad]) of P, Q, R, S, T.
MCSHARRY_TABLE_1 = (
    (-math.pi / 3, 1.2, 0.25),     # P
    (-math.pi / 12, -5.0, 0.1),    # Q
    (0.0, 30.0, 0.1),              # R
    (math.pi / 12, -7.5, 0.1),     # S
    (math.pi / 2, 0.75, 0.4),      # T
)
#: Their ECG as a sum of Gaussians: (amplitude, centre, width), centre and width in fractions of
#: the beat period (theta / 2 pi, b / 2 pi), relative to the R peak. The model's dz/dtheta =
#: -sum a_i dtheta_i exp(-dtheta_i^2 / 2 b_i^2) integrates to z = sum a_i b_i^2 exp(...), so the
#: wave amplitudes are a_i b_i^2 (here normalized to R); the model's baseline relaxation
#: -(z - z0) (rate 1 1/s) and baseline wander are left out (a static, exactly periodic beat).
ECG_WAVES = tuple((a * b * b / (30.0 * 0.1 * 0.1), theta / (2 * math.pi), b / (2 * math.pi))
                  for theta, a, b in MCSHARRY_TABLE_1)
#: Which waves form the QRS complex (the R wave is what the loop lags on; `Heartbeat.qrs_width`).
QRS = (1, 2, 3)


def _ecg(phase, qrs_width: float = 1.0):
    """The beat at `phase` (fractions of a period); each wave's distance wrapped to [-0.5, 0.5), as
    McSharry's dtheta_i = (theta - theta_i) mod 2 pi, so the wide T wave does not step at the wrap."""
    total = 0.0
    for i, (a, mu, s) in enumerate(ECG_WAVES):
        d = (np.asarray(phase) - mu + 0.5) % 1.0 - 0.5
        total = total + a * np.exp(-0.5 * (d / (s * (qrs_width if i in QRS else 1.0))) ** 2)
    return total


@lru_cache(maxsize=16)
def _ecg_range(qrs_width: float) -> tuple[float, float]:
    grid = _ecg(np.linspace(-0.5, 0.5, 100001), qrs_width)
    return float(grid.min()), float(grid.max())


@dataclass(frozen=True)
class Heartbeat:
    """Human-heartbeat-like reference (Fig. 11): a periodic sum of Gaussians scaled to pp [m].

    f is the heart rate [Hz] (1 Hz = 60 beats/min: an assumption, the paper gives no rate);
    the first R peak is at 0.5/f. The lowest point of a beat is `offset`; a raised-cosine
    ramp over the first `ramp` [s] brings the baseline in from x = 0, so the start-up
    window must cover it. `qrs_width` scales the Q, R and S widths of McSharry's table.
    """

    pp: float
    f: float = 1.0
    offset: float = 0.0
    ramp: float = 0.2
    qrs_width: float = 1.0

    def __post_init__(self) -> None:
        _refuse_fields(self)

    @property
    def period(self) -> float:
        return 1.0 / self.f

    def _shape(self, phase):
        """Beat shape at phase in [-0.5, 0.5) of a beat (R at 0), min 0, max 1."""
        lo, hi = _ecg_range(self.qrs_width)
        return (_ecg(phase, self.qrs_width) - lo) / (hi - lo)

    def __call__(self, t):
        t = np.asarray(t, float)
        phase = (t * self.f) % 1.0 - 0.5
        ramp = np.where(t < self.ramp, 0.5 * (1 - np.cos(np.pi * np.clip(t / self.ramp, 0, 1))), 1.0)
        return self.offset + self.pp * self._shape(phase) * ramp


KINDS = {"sine": Sine, "triangle": Triangle, "pulse": Pulse, "heartbeat": Heartbeat}

USAGE = ("write KIND:key=value,... with KIND one of sine, triangle, pulse, heartbeat and SI values, "
         "e.g. sine:pp=20e-6,f=10 (defaults: f=1 Hz, offset=0; pulse: period=1 s, start=0.5 s)")

#: Highest reference frequency [Hz]: 20 points a period on the 10 us output grid.
F_MAX = 1.0 / (20 * OUTPUT_STEP)
#: Longest run a user reference may ask for [s] (two periods, or the pulse and a half).
MAX_DURATION = 20.0
#: Largest |offset| or pp [m]: beyond any piezo stroke (values are SI).
MAX_AMPLITUDE = 1e-3
#: smallest pp [m] accepted: 1 pm, a thousandth of the sensor noise (denormal values overflow the metrics)
MIN_AMPLITUDE = 1e-12


#: The fields of the references that are a length, a frequency or a time > 0 (the others, `start`, `offset`,
#: may be 0; `offset` negative).
POSITIVE = ("pp", "f", "period", "ramp", "qrs_width")


def field_problem(values: dict) -> str | None:
    """What is wrong with a reference's field `values` (name -> value, SI), in words naming the field, or None:
    the limits of `parse_reference` (``--reference``) and of every `Sine`, `Triangle`, `Pulse`, `Heartbeat`
    made in a script (each checks itself when made)."""
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{key} must be a number, got {value!r}"
        if not math.isfinite(value):
            return f"{key} must be finite, got {value!r}"
    for key in POSITIVE:
        if key in values and values[key] <= 0:
            return f"{key} must be > 0, got {values[key]!r}"
    if "pp" in values and values["pp"] < MIN_AMPLITUDE:
        return (f"pp={values['pp']:g} m is below {MIN_AMPLITUDE:g} m, far under any sensor's noise; values are SI "
                "(20 nm is 20e-9)")
    if "ramp" in values and values["ramp"] < OUTPUT_STEP:
        return (f"ramp={values['ramp']:g} s is shorter than the {OUTPUT_STEP:g} s output step; give 0.2 (the "
                f"default) or any ramp >= {OUTPUT_STEP:g}")
    for key in ("pp", "offset"):
        if abs(values.get(key, 0.0)) > MAX_AMPLITUDE:
            return f"{key}={values[key]} m is beyond any piezo stroke; values are SI (20 um is 20e-6)"
    if values.get("start", 0.0) < 0:
        return f"start must be >= 0, got {values['start']!r}"
    return None


def _refuse_fields(ref) -> None:
    """A `ReferenceError` naming the class and the field when `ref`'s fields are out of `field_problem`'s limits."""
    problem = field_problem({f.name: getattr(ref, f.name) for f in fields(ref)})
    if problem:
        raise ReferenceError(f"{type(ref).__name__}: {problem}")


def parse_reference(text: str):
    """Build a reference from ``KIND:key=value,...`` (e.g. ``sine:pp=20e-6,f=10``)."""
    kind, _, body = text.partition(":")
    cls = KINDS.get(kind.strip().lower())
    if cls is None:
        raise ReferenceError(f"--reference {text!r}: unknown kind {kind!r}; {USAGE}")
    names = [f.name for f in fields(cls)]
    values = {}
    items = [s.strip() for s in body.split(",")] if body.strip() else []
    for item in items:
        key, eq, raw = item.partition("=")
        if not eq or key.strip() not in names:
            raise ReferenceError(f"--reference {text!r}: bad item {item!r}; {kind} takes {', '.join(names)}")
        if key.strip() in values:
            raise ReferenceError(f"--reference {text!r}: {key.strip()} is given twice")
        try:
            value = float(raw)
        except ValueError:
            raise ReferenceError(f"--reference {text!r}: {key.strip()}={raw!r} is not a number") from None
        values[key.strip()] = value
    if "pp" not in values:
        raise ReferenceError(f"--reference {text!r}: pp (peak-to-peak amplitude [m]) is required; {USAGE}")
    problem = field_problem(values)
    if problem:
        raise ReferenceError(f"--reference {text!r}: {problem}")
    ref = cls(**values)
    check_timing(ref, f"--reference {text!r}")
    return ref


def _length_words(metres: float) -> str:
    """A length [m] as a reader writes it: "20 um", "500 nm", "1.5 mm" (4 significant digits)."""
    for factor, unit in ((1e-3, "mm"), (1e-6, "um"), (1e-9, "nm")):
        if abs(metres) >= factor:
            return f"{metres / factor:.4g} {unit}"
    return f"{metres / 1e-12:.4g} pm"


def describe(ref) -> str:
    """A reference in words, from its own fields: e.g. "triangle 20 um pp, 5 Hz", "pulse 10 um pp, 1 s period
    from 0.5 s", with every field the user set off its default (offset, ramp, QRS width) after the shape."""
    kind = next((k for k, cls in KINDS.items() if type(ref) is cls), type(ref).__name__.lower())
    text = f"{kind} {_length_words(ref.pp)} pp"
    if isinstance(ref, Pulse):
        text += f", {ref.period:g} s period from {ref.start:g} s"
    else:
        text += f", {ref.f:g} Hz" + (f" ({ref.f * 60:g} beats/min)" if isinstance(ref, Heartbeat) else "")
    defaults = {f.name: f.default for f in fields(ref)}
    if ref.offset != defaults["offset"]:
        text += f", offset {_length_words(ref.offset)}"
    if isinstance(ref, Heartbeat):
        text += "".join(f", {label} {getattr(ref, key):g}{unit}" for key, label, unit in
                        (("ramp", "ramp", " s"), ("qrs_width", "QRS width x", "")) if getattr(ref, key) != defaults[key])
    return text


def check_timing(ref, what: str, length: bool = True) -> None:
    """A `ReferenceError` naming `what` when `ref` is too fast for the output grid or (`length`: its own run
    length, `run_length`) too long to run."""
    f = 1.0 / ref.period
    if f > F_MAX:
        raise ReferenceError(f"{what}: frequency {f:g} Hz is above {F_MAX:g} Hz, "
                             "which the 10 us output grid cannot resolve")
    if length and run_length(ref) > MAX_DURATION:
        raise ReferenceError(f"{what}: the run would last {run_length(ref):g} s; "
                             f"keep it under {MAX_DURATION:g} s (f >= {2 / MAX_DURATION:g} Hz)")


#: Start-up before a user reference's evaluation window [s]: at least one period and
#: 0.1 s, five time constants of the slowest mode of the retuned 10 kHz DSP loop (45 1/s).
MIN_STARTUP = 0.1


def startup(ref) -> float:
    """Start-up window [s] of a user reference: before the pulse, else max(1 period, 0.1 s),
    and the heartbeat's whole ramp."""
    if isinstance(ref, Pulse):
        return ref.start / 2
    return max(ref.period, MIN_STARTUP, ref.ramp if isinstance(ref, Heartbeat) else 0.0)


def run_length(ref) -> float:
    """Run length [s] of a user reference: start-up plus one period (the pulse plus half a period)."""
    if isinstance(ref, Pulse):
        return ref.start + 1.5 * ref.period
    return startup(ref) + ref.period
