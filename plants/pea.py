"""The piezoelectric (PEA) stage of Yannier & Sabanovic, its HV amplifier and its sensor.

Stage (paper Eq. 10)::

    m x'' + c x' + k x = T (v - h) - F_ext
    h' = A v' - B |v'| h - G v' |h|          (Bouc-Wen, h in volts)

with ``v`` the piezo voltage from the high-voltage amplifier::

    v' = clip(w_a (clip(G_hv u, rails) - v), +-slew)

and the strain-gauge amplifier ``x_s' = w_s (x - x_s)``, read as
``x_meas = x_s + n(t)`` (band-limited white noise, seeded).

State vector (the order used by every kernel): ``[x, x', h, v, x_s]``
in [m, m/s, V, V, m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import numba
import numpy as np

from piezo_smc.support.config import ParameterError, from_mapping, param, read_toml, validate
from piezo_smc.support.kernels import rk4_stage

#: Sample rate of the generated sensor-noise sequence [Hz]: 5x the sensor's
#: 10 kHz bandwidth. Every realization evaluates the same interpolant of it
#: (`noise_table`, `noise_at`), so all see the same n(t).
NOISE_RATE = 50e3

N_STATES = 5
X, XDOT, H, V, XS = range(N_STATES)


@dataclass(frozen=True)
class StageParams:
    """Flexure-amplified piezo stage, Eq. 10, with Bouc-Wen hysteresis."""

    stiffness: float = param(
        3.0e5, "N/m", "1e3..1e10",
        "chosen: 0.3 N/um, a 100 um flexure-amplified stage class (e.g. PI P-621.1); the paper gives no values")
    resonance_hz: float = param(
        800.0, "Hz", "10..2e4", "chosen: unloaded first resonance of that stage class (range: the 5 us fixed "
        "step of the loops resolves it)")
    damping_ratio: float = param(
        0.05, "1", "1e-4..10", "chosen: lightly damped flexure (typ. 0.02-0.1)")
    gain: float = param(
        1.0773e-6, "m/V", "1e-9..1e-4",
        "Flores & Rakotondrabe, IEEE L-CSS 2023: Bouc-Wen d_p = T/k = 1.0773 um/V")
    bw_alpha: float = param(0.40648, "1", "0..1", "Flores & Rakotondrabe 2023: Bouc-Wen A")
    bw_beta: float = param(0.00833, "1/V", "0..10", "Flores & Rakotondrabe 2023: Bouc-Wen B")
    bw_gamma: float = param(0.00833, "1/V", "0..10", "Flores & Rakotondrabe 2023: Bouc-Wen Gamma")

    def __post_init__(self) -> None:
        validate(self, "stage.")          # the parameter file's checks, for a plant made in a script too

    @property
    def mass(self) -> float:
        """Effective mass m = k / w_n^2 [kg]."""
        return self.stiffness / (2 * math.pi * self.resonance_hz) ** 2

    @property
    def damping(self) -> float:
        """Effective damping c = 2 zeta sqrt(k m) [N s/m]."""
        return 2 * self.damping_ratio * math.sqrt(self.stiffness * self.mass)

    @property
    def transformation_ratio(self) -> float:
        """Electromechanical transformation ratio T = d_p k [N/V]."""
        return self.gain * self.stiffness


@dataclass(frozen=True)
class AmplifierParams:
    """High-voltage amplifier (an MP108 stage; the paper: 'limited with a low pass filter')."""

    gain: float = param(10.0, "V/V", "0.1..1e3", "chosen: +-10 V controller output to the piezo range")
    bandwidth_hz: float = param(
        3.0e3, "Hz", "10..1e6",
        "chosen: first-order roll-off that keeps the MP108 stable into the piezo capacitance, above the stage resonance")
    slew_rate: float = param(
        5.0e6, "V/s", "1..1e10", "chosen: MP108 10 A output current into ~2 uF of piezo (I/C)")
    rail_low: float = param(-20.0, "V", "-1e4..1e4", "chosen: usual -20 V .. +120 V piezo drive range")
    rail_high: float = param(120.0, "V", "-1e4..1e4", "chosen: usual -20 V .. +120 V piezo drive range")

    def __post_init__(self) -> None:
        validate(self, "amplifier.")          # the parameter file's checks, for a plant made in a script too


@dataclass(frozen=True)
class SensorParams:
    """Strain gauge with SCM5B38 wide-band strain-gauge amplifier."""

    sensitivity: float = param(55.68e3, "V/m", "1..1e9", "paper Sec. IV.1: 55.68 mV/um (17.96 um/V)")
    bandwidth_hz: float = param(10.0e3, "Hz", "10..1e6", "SCM5B38 wide-band versions: 10 kHz (-3 dB)")
    noise_rms: float = param(
        5.039e-9, "m", "0..1e-6",
        "calibrated on the 8-seed ensemble mean of yannier-fig8 (analog circuit as designed by the rule, "
        "35.69 um sine) to the paper's 50 nm pp (`piezo-smc calibrate`, docs/calibration.md); the default of every run, a --params file may set another")
    noise_seed: float = param(1, "1", "integer 0..4294967295", "seed of the noise generator (reproducible "
                                   "runs); an ensemble of N uses noise_seed .. noise_seed + N - 1")
    noise_onset: float = param(
        0.0, "s", ">= 0",
        "time the noise is switched on (zero before it); the runner sets each experiment's evaluation "
        "start minus `NOISE_SETTLE` (the loop forgets its noise history within a few ms)")

    def __post_init__(self) -> None:
        validate(self, "sensor.")          # the parameter file's checks, for a plant made in a script too


@dataclass(frozen=True)
class PlantParams:
    """Everything between controller output [V] and measured position [m]."""

    stage: StageParams = field(default_factory=StageParams)
    amplifier: AmplifierParams = field(default_factory=AmplifierParams)
    sensor: SensorParams = field(default_factory=SensorParams)

    def __post_init__(self) -> None:
        if not self.amplifier.rail_low < self.amplifier.rail_high:
            raise ParameterError(
                f"amplifier.rail_low: must be below rail_high, got {self.amplifier.rail_low} >= {self.amplifier.rail_high}")

    def packed(self) -> np.ndarray:
        """The parameters as the float array the numba kernels take."""
        s, a, n = self.stage, self.amplifier, self.sensor
        return np.array([
            s.mass, s.damping, s.stiffness, s.transformation_ratio,
            s.bw_alpha, s.bw_beta, s.bw_gamma,
            a.gain, 2 * math.pi * a.bandwidth_hz, a.slew_rate, a.rail_low, a.rail_high,
            2 * math.pi * n.bandwidth_hz,
        ])

    def without_hysteresis(self) -> "PlantParams":
        """The same plant with the Bouc-Wen term switched off (for tests and budgets)."""
        from dataclasses import replace
        return replace(self, stage=replace(self.stage, bw_alpha=0.0, bw_beta=0.0, bw_gamma=0.0))


@lru_cache(maxsize=4096)
def unseeded(plant: PlantParams) -> PlantParams:
    """`plant` with its noise seed and onset at 0: what an ensemble's plants (one a seed) share (once per plant:
    the parameter checks of `replace` took ~0.6 ms)."""
    from dataclasses import replace
    return replace(plant, sensor=replace(plant.sensor, noise_seed=0, noise_onset=0.0))


def plant_params(mapping: Mapping[str, Any] | None = None) -> PlantParams:
    """Default plant, overridden by a mapping with tables ``stage``, ``amplifier``, ``sensor``."""
    return from_mapping(PlantParams, mapping or {})


def load_plant(path: str | Path) -> PlantParams:
    """The plant tables of a TOML parameter file (other top-level tables are left to their owners)."""
    data = read_toml(path)
    return plant_params({k: v for k, v in data.items() if k in ("stage", "amplifier", "sensor")})


@numba.njit(cache=True)
def plant_rhs(s, u, f_ext, p, out):
    """Time derivative of the plant state `s` for controller output `u` [V] and force `f_ext` [N]."""
    m, c, k, T = p[0], p[1], p[2], p[3]
    alpha, beta, gamma = p[4], p[5], p[6]
    g_hv, w_a, slew, lo, hi, w_s = p[7], p[8], p[9], p[10], p[11], p[12]
    target = min(max(g_hv * u, lo), hi)
    vdot = min(max(w_a * (target - s[3]), -slew), slew)
    h = s[2]
    out[0] = s[1]
    out[1] = (T * (s[3] - h) - c * s[1] - k * s[0] - f_ext) / m
    out[2] = alpha * vdot - beta * abs(vdot) * h - gamma * vdot * abs(h)
    out[3] = vdot
    out[4] = w_s * (s[0] - s[4])


@numba.njit(cache=True)
def _open_loop(s0, u, f_ext, substeps, dt, p, out_every):
    n = u.shape[0]
    s = s0.copy()
    k = np.empty((4, N_STATES))
    y = np.empty(N_STATES)
    rec = np.empty((n // out_every + 1, N_STATES))
    r = 0
    for i in range(n):
        if i % out_every == 0:
            rec[r] = s
            r += 1
        for _ in range(substeps):
            y[:] = s
            for q in range(4):
                plant_rhs(y, u[i], f_ext[i], p, k[q])
                rk4_stage(q, s, dt, k, y)
    return rec[:r]


def simulate_open_loop(params: PlantParams, u: np.ndarray, dt_u: float, step: float = 1e-6,
                       f_ext: np.ndarray | None = None) -> np.ndarray:
    """Drive the plant from rest with controller voltages `u` [V], held for `dt_u` [s] each.

    Fixed-step RK4 at `step` [s] (rounded so that it divides `dt_u`). Returns the
    state at the start of every hold, shape (len(u), 5), noise-free.
    """
    u = np.asarray(u, dtype=float)
    substeps = max(1, round(dt_u / step))
    f = np.zeros_like(u) if f_ext is None else np.asarray(f_ext, dtype=float)
    return _open_loop(np.zeros(N_STATES), u, f, substeps, dt_u / substeps, params.packed(), 1)


#: Shortest full-rail cycle of `stroke` [s], and its length in amplifier time constants
#: (1 / (2 pi bandwidth)): slow enough that the drive reaches each rail (a 50 Hz amplifier needs ~2 s).
STROKE_CYCLE_S, STROKE_CYCLE_TAUS = 0.4, 600.0


def stroke(params: PlantParams, cycle_s: float | None = None) -> tuple[float, float]:
    """(lowest, highest) position [m] the stage reaches on the amplifier's rails, hysteresis included:
    the extremes of a slow full-rail cycle (0 -> top -> bottom -> top rail, `cycle_s` [s]; default
    `STROKE_CYCLE_S`, or `STROKE_CYCLE_TAUS` amplifier time constants when that is longer)."""
    a = params.amplifier
    if cycle_s is None:
        cycle_s = max(STROKE_CYCLE_S, STROKE_CYCLE_TAUS / (2 * math.pi * a.bandwidth_hz))
    lo, hi = a.rail_low / a.gain, a.rail_high / a.gain
    n = 1000
    u = np.concatenate([np.linspace(0.0, hi, n), np.linspace(hi, lo, 2 * n), np.linspace(lo, hi, 2 * n),
                        np.full(n // 2, hi)])
    x = simulate_open_loop(params, u, cycle_s / len(u), step=1e-5)[:, X]
    settled = x[n:]                       # after the first rise: the major loop
    return float(settled.min()), float(settled.max())


@numba.njit(cache=True)
def noise_at(table, rate, t):
    """n(t) [m] from a `noise_table` (cubic per sample interval) at time `t` [s] (every realization's n(t))."""
    pos = t * rate
    i = int(pos)
    f = pos - i
    c = table[i]
    return c[0] + f * (c[1] + f * (c[2] + f * c[3]))


@numba.njit(cache=True, inline="always")
def noise_row_at(tables, q, lo, rate, t):
    """`noise_at` of the table `tables[q]` (an ensemble's tables stacked, each from its row `lo` on) at `t` [s]:
    the same value."""
    pos = t * rate
    i = int(pos)
    f = pos - i
    c = tables[q, i - lo]
    return c[0] + f * (c[1] + f * (c[2] + f * c[3]))


#: Zero samples before the first non-zero one through which `noise_table` solves the spline. Where the
#: samples are 0 the spline's second derivatives decay by 2 - sqrt(3) = 0.268 per sample away from the
#: noise, so 40 samples leave 0.268^40 = 1e-23 of them: the natural spline from t = 0, to rounding, at
#: the cost of the noisy part only (a run's noise starts 50 ms before its window).
SPLINE_LEAD = 40


def noise_table(samples: np.ndarray, smooth: bool = True) -> np.ndarray:
    """Per-interval coefficients (c0, c1, c2, c3) of the C2 cubic spline through `samples`
    (`smooth` False: of the linear interpolant, c2 = c3 = 0, as before 0.2; benchmarks only).

    n(t) = c0 + c1 f + c2 f^2 + c3 f^3 with f the fraction of the interval (natural end
    conditions). Smooth to its second derivative, so the circuit's two cascaded
    differentiators see no slope corners at the samples (a linear interpolant puts one
    every 1/`NOISE_RATE`, which the ngspice step control must resolve; docs/analog.md).
    Shape (len(samples) - 1, 4).
    """
    y = np.asarray(samples, dtype=float)
    out = np.zeros((len(y) - 1, 4))
    nonzero = np.flatnonzero(y)
    if not len(nonzero):
        return out
    lo = max(0, nonzero[0] - SPLINE_LEAD)      # before it the spline is 0 to far below rounding
    y, part = y[lo:], out[lo:]
    if not smooth or len(y) < 3:
        part[:, 0] = y[:-1]
        part[:, 1] = np.diff(y)
        return out
    _spline(np.ascontiguousarray(y), part)
    return out


@numba.njit(cache=True)
def _spline(y, part):
    """`noise_table`'s coefficients of the natural C2 spline through `y` (unit spacing) into `part` (len(y) - 1, 4).

    The second derivatives M at the samples (M = 0 at both ends) solve the tridiagonal
    M[i-1] + 4 M[i] + M[i+1] = 6 (y[i-1] - 2 y[i] + y[i+1]) by LAPACK dgtsv's elimination and back
    substitution, its operations in its order (it never interchanges rows here: |4| > |1|), so the same numbers
    as `scipy.linalg.lapack.dgtsv` and numpy's formulas (tests/test_noise_table.py) in one pass: 0.4 ms
    instead of 6 ms for a 7.5 s run's 75 000 samples (scipy's CubicSpline solves the same spline at 3x the
    cost of dgtsv).
    """
    n = y.shape[0]
    m = n - 2
    d = np.full(m, 4.0)
    M = np.zeros(n)
    b = M[1:-1]
    for i in range(m):
        b[i] = 6.0 * (y[i] - 2.0 * y[i + 1] + y[i + 2])
    for i in range(m - 1):                         # elimination (dl = du = 1)
        fact = 1.0 / d[i]
        d[i + 1] = d[i + 1] - fact * 1.0
        b[i + 1] = b[i + 1] - fact * b[i]
    b[m - 1] = b[m - 1] / d[m - 1]                 # back substitution (the eliminated dl is 0)
    if m > 1:
        b[m - 2] = (b[m - 2] - 1.0 * b[m - 1]) / d[m - 2]
    for i in range(m - 3, -1, -1):
        b[i] = (b[i] - 1.0 * b[i + 1] - 0.0 * b[i + 2]) / d[i]
    for i in range(n - 1):
        part[i, 0] = y[i]
        part[i, 1] = (y[i + 1] - y[i]) - (2.0 * M[i] + M[i + 1]) / 6.0
        part[i, 2] = 0.5 * M[i]
        part[i, 3] = (M[i + 1] - M[i]) / 6.0


def noise_values(table: np.ndarray, rate: float, t: np.ndarray) -> np.ndarray:
    """`noise_at` for an array of times [s] (vectorized)."""
    pos = np.asarray(t, dtype=float) * rate
    i = np.minimum(pos.astype(np.int64), len(table) - 1)
    f = pos - i
    c = table[i]
    return c[:, 0] + f * (c[:, 1] + f * (c[:, 2] + f * c[:, 3]))


def noise_sequence(sensor: SensorParams, duration: float, rate: float = NOISE_RATE, smooth: bool = True) -> np.ndarray:
    """The seeded sensor noise of a run as a `noise_table`, covering [0, duration + 1/rate] [s].

    White Gaussian samples passed through a first-order low-pass at the sensor
    bandwidth (the strain-gauge amplifier's own), scaled to `noise_rms`, zero before
    `noise_onset`. The samples do not depend on `duration` or `noise_onset`: a longer
    run or a later onset sees the same noise where both have it. Read-only: one table per process
    for the runs that share it (a seed's DSP runs of every experiment, delay and impairment; the
    noise was ~40 % of a DSP run's CPU), at most `NOISE_CACHE` tables (2.4 MB each for 1.5 s).
    """
    n = int(math.ceil(duration * rate)) + 3
    return _noise(float(sensor.noise_rms), float(sensor.bandwidth_hz), int(sensor.noise_seed),
                  float(sensor.noise_onset), n, float(rate), bool(smooth))


#: Noise tables `noise_sequence` keeps per process (least recently used go first): a batch of the run's queue holds
#: up to 16 seeds of one loop (`compare.run.comparison.BATCH`) and the batches after it mostly the same seeds of
#: another loop of the same noise (every experiment's DSP loops share one table a seed, the ideal loops another),
#: so two batches' worth (~75 MB at 2.4 MB a table); 8 rebuilt most tables at every batch.
NOISE_CACHE = 32


@lru_cache(maxsize=NOISE_CACHE)
def _noise(noise_rms: float, bandwidth_hz: float, seed: int, onset: float, n: int, rate: float,
           smooth: bool) -> np.ndarray:
    """`noise_sequence`'s table of `n` - 1 intervals (read-only)."""
    if noise_rms == 0:
        return _read_only(np.zeros((n - 1, 4)))
    rng = np.random.default_rng(seed)
    white = rng.standard_normal(n + 2000)                      # a longer run draws the same prefix
    a = math.exp(-2 * math.pi * bandwidth_hz / rate)
    samples = _low_passed(white, a, 2000, noise_rms, math.sqrt((1 - a) / (1 + a)), onset * rate)
    return _read_only(noise_table(samples, smooth))


@numba.njit(cache=True)
def _low_passed(white, a, skip, rms, own_rms, first):
    """`white` through the sensor's first-order low-pass y[k] = a y[k-1] + (1 - a) x[k] (scipy's
    ``lfilter([1 - a], [1, -a])``: its direct form II transposed, its operations in its order, the same numbers),
    without its first `skip` samples (the filter's start-up), scaled to `rms` [m] by the low-pass's `own_rms`,
    zero before the sample index `first` (the noise onset)."""
    out = np.empty(white.shape[0] - skip)
    b0, a1, z = 1 - a, -a, 0.0
    for k in range(white.shape[0]):
        x = white[k]
        y = z + b0 * x
        z = x * 0.0 - y * a1
        if k >= skip:
            i = k - skip
            out[i] = 0.0 if i < first else rms * y / own_rms
    return out


#: Stacks `stacked_tables` keeps (least recently used go first): a batch's lockstep groups (4 of them) for
#: the next batch of the same seeds, another loop of the same experiment.
STACK_CACHE = 4
_STACKS: list[tuple[tuple[np.ndarray, ...], int, int, np.ndarray]] = []


def stacked_tables(tables: Sequence[np.ndarray], lo: int, axis: int) -> np.ndarray:
    """``np.stack([t[lo:] for t in tables], axis)``, the same array again for the same `tables` (by identity:
    `noise_sequence`'s, shared by the loops of one experiment and seed) from the same row `lo`. Not to be
    written to (the ensembles' compiled loops read it)."""
    for i, (held, first, along, out) in enumerate(_STACKS):
        if first == lo and along == axis and len(held) == len(tables) and all(a is b for a, b in zip(held, tables)):
            _STACKS.append(_STACKS.pop(i))
            return out
    out = np.stack([t[lo:] for t in tables], axis=axis)
    _STACKS.append((tuple(tables), lo, axis, out))
    del _STACKS[:-STACK_CACHE]
    return out


def noise_free_steps(table: np.ndarray, step: float, most: int, rate: float = NOISE_RATE) -> int:
    """How many first steps of `step` [s] (at most `most`) end before `table` (a `noise_table`) turns
    non-zero, with two steps to spare: every seed's run agrees up to there (all of it for a noise-free one)."""
    first = _first_nonzero_row(table)
    if first < 0:
        return most
    return int(min(most, max(0, math.floor(first / rate / step) - 2)))


@numba.njit(cache=True)
def _first_nonzero_row(table):
    """The index of `table`'s first row with a non-zero entry (-1: none), scanning no further."""
    for i in range(table.shape[0]):
        for j in range(table.shape[1]):
            if table[i, j] != 0.0:
                return i
    return -1


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
