"""The one result type every realization (ideal, analog, DSP) returns, and its tracking metrics.

`TrackingResult` holds the traces of one run on the common `OUTPUT_STEP` grid, each signal by name
with its unit (`result["position"]`, `result.units`), the run's uniform description (`RunInfo`:
realization, design, gains, solver, noise seed, versions), the realization's own settings
(`metadata`), and further named traces (`signals`: the analog circuit's op-amp outputs, phi, the
observer's estimate). `metrics(window)` is the runner's definition of the tracking error
(`tracking_metrics`); `plot()` and `to_pandas()` import matplotlib and pandas only when called.
"""

from __future__ import annotations

import math
import sys
import threading
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import metadata as _metadata
from pathlib import Path
from typing import Any

import numba
import numpy as np

from piezo_smc.support.config import ParameterError

#: Common output grid of every realization [s]: 100 kHz, fine enough that the
#: pp of the sensor noise is read the same way everywhere.
OUTPUT_STEP = 1e-5


def sampled(reference, count: int, step: float) -> np.ndarray:
    """x_d [m] of `reference` (a function of time [s]) at k `step`, k = 0..`count` - 1, read-only.

    An ensemble's seeds share their reference: a hashable one (the experiments' frozen dataclasses)
    is evaluated once per process and grid (`_sampled`, `SAMPLED_CACHE` of them; the heartbeat's 13 Gaussians
    took 38 % of an ideal run), any other callable every time."""
    try:
        hash(reference)
    except TypeError:                     # not hashable: evaluate it here
        return np.asarray(reference(np.arange(count) * step), dtype=float)
    return _sampled(reference, int(count), float(step))


@lru_cache(maxsize=8)
def output_grid(count: int) -> np.ndarray:
    """The times k `OUTPUT_STEP` [s], k = 0..`count` - 1, read-only: once per process and length (an ensemble's
    runs share their time axis)."""
    out = np.arange(int(count)) * OUTPUT_STEP
    out.setflags(write=False)
    return out


#: Sampled references `sampled` keeps per process. The default run's ideal and DSP runs need 27 (9 references
#: on the ideal's 2.5 us grid, 4.8 MB each, and on the DSP's two grids, 1.3 MB together: ~55 MB); a worker meets
#: a seed's runs in turn, so a smaller memo misses every time (16: 156 evaluations, ~0.9 ms a DSP run).
SAMPLED_CACHE = 32


@lru_cache(maxsize=SAMPLED_CACHE)
def _sampled(reference, count: int, step: float) -> np.ndarray:
    out = np.array(reference(np.arange(count) * step), dtype=float)
    out.setflags(write=False)
    return out


class StartUps:
    """A process's memo of noise-free start-ups (the steps before a run's sensor noise, the same for every
    seed): key -> arrays, at most `size` of them, the oldest out first; safe under Dask's threads."""

    def __init__(self, size: int):
        self.size, self._known, self._lock = size, {}, threading.Lock()

    @staticmethod
    def key(reference, *parts) -> tuple | None:
        """The memo key of a run on `reference` with `parts` (hashables), None when `reference` is not hashable."""
        try:
            key = (reference, *parts)
            hash(key)
        except TypeError:
            return None
        return key

    def get(self, key) -> tuple | None:
        return None if key is None else self._known.get(key)

    def put(self, key, arrays: tuple) -> None:
        """Keep copies of `arrays` under `key` (nothing for a None key)."""
        if key is None:
            return
        with self._lock:
            while len(self._known) >= self.size:
                self._known.pop(next(iter(self._known)))
            self._known[key] = tuple(np.array(a, copy=True) for a in arrays)

    def clear(self) -> None:
        with self._lock:
            self._known.clear()

    def __len__(self) -> int:
        return len(self._known)


@dataclass(frozen=True)
class Metrics:
    """Error figures over the evaluation window. All in [m] except `error_pct` [%]."""

    reference_pp: float
    error_pp: float
    error_pct: float
    error_rms: float
    error_max_abs: float


@numba.njit(cache=True)
def _window(t, ref, err, start, stop):
    """One pass over the samples with `start` <= t <= `stop` [s]: (their count, the first one's index, whether
    they are one contiguous run, min and max of `ref`, min and max of `err`, max |err|; NaN where a NaN is
    among them, as numpy's reductions give)."""
    n, first, last = 0, -1, -1
    r_lo, r_hi, e_lo, e_hi, e_abs = np.inf, -np.inf, np.inf, -np.inf, 0.0
    r_nan, e_nan = False, False
    for i in range(t.shape[0]):
        if not (t[i] >= start and t[i] <= stop):
            continue
        if first < 0:
            first = i
        last = i
        n += 1
        r, e = ref[i], err[i]
        r_nan |= r != r
        e_nan |= e != e
        r_lo, r_hi = min(r_lo, r), max(r_hi, r)
        e_lo, e_hi, e_abs = min(e_lo, e), max(e_hi, e), max(e_abs, abs(e))
    nan = np.nan
    return (n, first, n == last - first + 1, nan if r_nan else r_lo, nan if r_nan else r_hi,
            nan if e_nan else e_lo, nan if e_nan else e_hi, nan if e_nan else e_abs)


def tracking_metrics(time: np.ndarray, reference: np.ndarray, error: np.ndarray,
                     startup: float, stop: float | None = None) -> Metrics:
    """Metrics of `error` [m] against `reference` [m] for the samples with `startup` <= `time` [s]
    (and `time` <= `stop` [s] when given). The percentage is pp error over pp reference, the
    papers' definition (110 nm / 4.5 um = 2.44 %, printed 2.5 %).

    The extremes in one compiled pass (`_window`; min and max are exact, so the numbers are numpy's
    ``ptp`` and ``max(abs)`` to the bit), the RMS by numpy's pairwise sum over the same samples."""
    t = np.asarray(time, dtype=float)
    ref, err = np.asarray(reference, dtype=float), np.asarray(error, dtype=float)
    n, first, contiguous, r_lo, r_hi, e_lo, e_hi, e_abs = _window(
        t, ref, err, float(startup), np.inf if stop is None else float(stop))
    if not n:
        raise ValueError(f"the window from {startup} s{'' if stop is None else f' to {stop} s'} leaves no samples "
                         f"(the run covers {t[0]}..{t[-1]} s)")
    if contiguous:
        window = err[first:first + n]
    else:
        window = err[(t >= startup) if stop is None else (t >= startup) & (t <= stop)]
    ref_pp = float(r_hi - r_lo)
    err_pp = float(e_hi - e_lo)
    return Metrics(
        reference_pp=ref_pp,
        error_pp=err_pp,
        error_pct=100.0 * err_pp / ref_pp if ref_pp > 0 else float("nan"),
        error_rms=float(np.sqrt(np.mean(window**2))),
        error_max_abs=float(e_abs),
    )


@numba.njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n] for n <= 128: 8 running sums (n < 8: one), then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a, lo, n):
    """The sum of a[lo:lo + n] as numpy's ``add.reduce`` takes it on a contiguous float64 array, so to the bit:
    its pairwise summation, a range above 128 split in two at a multiple of 8 below its half, each half summed
    the same way, a range of at most 128 by `_block_sum`. Without recursion (a cached recursive numba function
    crashed on loading): the tree walked depth first on a stack of (start, length, whether its left half is done,
    that half's sum)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los, ns = np.empty(64, np.int64), np.empty(64, np.int64)
    right, left = np.zeros(64, np.bool_), np.empty(64)
    los[0], ns[0], sp = lo, n, 1
    while True:
        i = sp - 1
        if ns[i] > 128:                              # descend into the left half
            half = ns[i] // 2
            half -= half % 8
            los[sp], ns[sp], right[sp] = los[i], half, False
            sp += 1
            continue
        val = _block_sum(a, los[i], ns[i])
        sp -= 1
        while sp > 0:                                # hand the sum up: a left half's waits for its right half
            i = sp - 1
            if not right[i]:
                left[i], right[i] = val, True
                half = ns[i] // 2
                half -= half % 8
                los[sp], ns[sp], right[sp] = los[i] + half, ns[i] - half, False
                sp += 1
                break
            val = left[i] + val
            sp -= 1
        if sp == 0:
            return val


@numba.njit(cache=True)
def _summary(t, ref, measured, position, control, start, work):
    """`tracking_metrics` of the measured and the true error (from `start` [s] to the end) and the finiteness
    check of a run in one pass over its traces, the squared errors into `work` (as long as `t`) for the RMS:
    (the first non-finite sample's index or -1, `_window`'s tuple of the measured error, the sum of its squares,
    min and max of the true error)."""
    bad = -1
    for i in range(t.shape[0]):
        if not (math.isfinite(position[i]) and math.isfinite(measured[i]) and math.isfinite(control[i])):
            bad = i
            break
    n, first, last = 0, -1, -1
    r_lo, r_hi, e_lo, e_hi, e_abs, x_lo, x_hi = np.inf, -np.inf, np.inf, -np.inf, 0.0, np.inf, -np.inf
    r_nan, e_nan, x_nan = False, False, False
    for i in range(t.shape[0]):
        if not t[i] >= start:
            continue
        if first < 0:
            first = i
        last = i
        r = ref[i]
        e = r - measured[i]
        x = r - position[i]
        work[n] = e * e
        n += 1
        r_nan |= r != r
        e_nan |= e != e
        x_nan |= x != x
        r_lo, r_hi = min(r_lo, r), max(r_hi, r)
        e_lo, e_hi, e_abs = min(e_lo, e), max(e_hi, e), max(e_abs, abs(e))
        x_lo, x_hi = min(x_lo, x), max(x_hi, x)
    nan = np.nan
    window = (n, first, n == last - first + 1, nan if r_nan else r_lo, nan if r_nan else r_hi,
              nan if e_nan else e_lo, nan if e_nan else e_hi, nan if e_nan else e_abs)
    return bad, window, _pairwise_sum(work, 0, n), nan if x_nan else x_lo, nan if x_nan else x_hi


@dataclass(frozen=True)
class Summary:
    """A run without its traces: what its summary row takes (`compare.run.runner.row`).

    metrics : `Metrics` of the measured error from the window's start on (as `tracking_metrics` gives them)
    true_error_pp : float  [m] the pp of the true error x_d - x over the same window
    diverged_at : float or None  [s] the first time with a non-finite position, measurement or control
    metadata : dict  the realization's settings, as its `TrackingResult.metadata`
    """

    metrics: Metrics | None
    true_error_pp: float | None
    diverged_at: float | None
    metadata: dict[str, Any]


def summary(time: np.ndarray, reference: np.ndarray, measured: np.ndarray, position: np.ndarray,
            control: np.ndarray, startup: float, metadata: dict[str, Any], work: np.ndarray) -> Summary:
    """The `Summary` of a run's traces (times [s], x_d, x_meas, x [m], u [V]) over the window from `startup`
    [s] on: in one compiled pass (`_summary`), the same numbers as `tracking_metrics` of the run's error and
    true error to the bit (the RMS by numpy's pairwise sum). `work`: scratch of at least len(`time`) floats.
    A diverged run (a non-finite sample) has no metrics; an empty window is `tracking_metrics`' ValueError."""
    t = np.asarray(time, dtype=float)
    bad, window, squares, x_lo, x_hi = _summary(t, reference, measured, position, control, float(startup), work)
    if bad >= 0:
        return Summary(None, None, float(t[bad]), metadata)
    n, _, _, r_lo, r_hi, e_lo, e_hi, e_abs = window
    if not n:
        raise ValueError(f"the window from {startup} s leaves no samples (the run covers {t[0]}..{t[-1]} s)")
    ref_pp, err_pp = float(r_hi - r_lo), float(e_hi - e_lo)
    metrics = Metrics(reference_pp=ref_pp, error_pp=err_pp,
                      error_pct=100.0 * err_pp / ref_pp if ref_pp > 0 else float("nan"),
                      error_rms=float(np.sqrt(squares / n)), error_max_abs=float(e_abs))
    return Summary(metrics, float(x_hi - x_lo), None, metadata)


@lru_cache(maxsize=None)
def versions(*packages: str) -> dict[str, str]:
    """Python's and each installed distribution's version (``'piezo-smc'``, ``'numpy'``, ...) for `RunInfo`;
    a package that is not installed reads ``'not installed'``."""
    out = {"python": sys.version.split()[0]}
    for name in packages:
        try:
            out[name] = _metadata.version(name)
        except _metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass(frozen=True)
class RunInfo:
    """What every realization's run says about itself, with the same fields for all.

    realization : str  ``'ideal'``, ``'analog'`` or ``'dsp'``
    design : dict  the design figures it ran (`laws.smc_dob.DesignSpec`'s fields: surface_hz [Hz], ...)
    gains : dict  the law's gains from them (`laws.smc_dob.SmcDobGains`, SI)
    solver : str  the integrator or simulator and its settings
    seed : int  the sensor-noise seed (`plants.pea.SensorParams.noise_seed`)
    noise_rms : float  [m] the sensor noise (0: a noise-free run)
    versions : dict  python, piezo-smc and the numerical packages that computed it
    """

    realization: str
    design: dict[str, float]
    gains: dict[str, float]
    solver: str
    seed: int
    noise_rms: float
    versions: dict[str, str]


def run_info(realization: str, plant, spec, gains, solver: str, packages: tuple[str, ...] = (),
             **programs: str) -> RunInfo:
    """The `RunInfo` of a run of `realization` on `plant` (`plants.pea.PlantParams`) with the figures `spec`
    (`laws.smc_dob.DesignSpec`) and their `gains`; `packages`: the distributions whose versions it records
    besides piezo-smc and numpy; `programs`: other versions by name (``ngspice='39'``)."""
    return RunInfo(realization, {k: getattr(spec, k) for k in spec.__dataclass_fields__}, dict(gains.__dict__), solver,
                   int(plant.sensor.noise_seed), float(plant.sensor.noise_rms),
                   {**versions("piezo-smc", "numpy", *packages), **programs})


def required_design(spec, where: str):
    """`spec` itself; a `TypeError` when it is None. A simulation has no silent default design: the field
    defaults of `laws.smc_dob.DesignSpec` are the design rule's starting point (hand-picked gains on which
    the 10 kHz DSP loop limit-cycles), not a design."""
    if spec is None:
        raise TypeError(f"{where}: give the design figures `spec` (a laws.smc_dob.DesignSpec): the frozen designs "
                        "are piezo_smc.design('analog').spec and piezo_smc.design('dsp').spec, and "
                        "piezo_smc.simulate runs them (and checks any other) for you")
    return spec


#: The unit of each of `TrackingResult`'s own signals.
UNITS = {"time": "s", "reference": "m", "position": "m", "measured": "m", "error": "m", "true_error": "m",
         "control": "V"}


@dataclass(frozen=True)
class TrackingResult:
    """Traces of one closed-loop run on the uniform grid `time`.

    Attributes
    ----------
    time : ndarray  [s]
    reference : ndarray  x_d [m]
    position : ndarray  true stage position x [m]
    measured : ndarray  sensor reading x_s + noise [m] (what the paper's scope shows)
    control : ndarray  controller output u at the HV-amplifier input [V]
    metadata : dict  the realization's own settings (step, converters, op-amp, tolerances...); the
        fields every realization shares are `info`
    signals : dict  further named traces on the same grid (the analog circuit's internal nodes, a C law's
        Python twin; the Liu loops' ``'ueq'``, ``'V_pzt'``), their units in `units`
    info : RunInfo or None  realization, design, gains, solver, seed, versions (None: a Liu loop's run)
    units : dict  the unit of each of `signals` (a missing one: see its producer's docstring)
    """

    time: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    control: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    info: RunInfo | None = None
    units: dict[str, str] = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Measured tracking error x_d - x_meas [m], the paper's error channel."""
        return self.reference - self.measured

    @property
    def true_error(self) -> np.ndarray:
        """Actual tracking error x_d - x [m] (no sensor noise or lag)."""
        return self.reference - self.position

    @property
    def names(self) -> list[str]:
        """Every signal by name: the traces of `UNITS` (time first), then `signals`."""
        return list(UNITS) + list(self.signals)

    def unit(self, name: str) -> str:
        """The unit of signal `name` (``''`` when its producer gave none)."""
        self[name]                                   # a KeyError names the known signals
        return UNITS.get(name) or self.units.get(name, "")

    def __getitem__(self, name: str) -> np.ndarray:
        """The signal `name` (one of `names`), e.g. ``result["position"]`` [m]."""
        if name in UNITS:
            return getattr(self, name)
        if name in self.signals:
            return self.signals[name]
        raise KeyError(f"no signal {name!r}; this run has {', '.join(self.names)}")

    def metrics(self, window: float | tuple[float, float], true_error: bool = False) -> Metrics:
        """The tracking metrics over `window` [s]: a start time (to the end of the run) or ``(start, stop)``;
        of the measured error (the paper's channel), or of the true error with `true_error`. The papers'
        experiments are evaluated from their start-up on (`compare.cases.experiments.Experiment.startup`).
        A `ParameterError` (a `ValueError`) naming `window` when it starts before 0 s, ends before it starts, or
        leaves fewer than 2 samples (no pp error to speak of)."""
        start, stop = (window, None) if np.isscalar(window) else window
        start, stop = float(start), None if stop is None else float(stop)
        span = f"the run covers {self.time[0]:g}..{self.time[-1]:g} s"
        ends = math.isfinite(start) and start >= 0 and (stop is None or math.isfinite(stop) and stop > start)
        if not ends:
            raise ParameterError(f"window {window!r}: give a start >= 0 [s], or (start, stop) with stop > start; "
                                 f"{span}")
        t = np.asarray(self.time)
        n = int(np.count_nonzero((t >= start) if stop is None else (t >= start) & (t <= stop)))
        if n < 2:
            raise ParameterError(f"window {window!r}: leaves {n} sample(s) of the run, fewer than the 2 a pp error "
                                 f"needs; {span}: start it earlier")
        return tracking_metrics(self.time, self.reference, self.true_error if true_error else self.error, start, stop)

    def to_pandas(self):
        """The signals as a `pandas.DataFrame` indexed by time [s], a column per signal, the units in
        ``frame.attrs["units"]``. Needs pandas (the ``test`` extra installs it)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("TrackingResult.to_pandas needs pandas: pip install pandas") from None
        columns = {n: self[n] for n in self.names if n != "time" and np.shape(self[n]) == np.shape(self.time)}
        frame = pandas.DataFrame(columns, index=pandas.Index(self.time, name="time"))
        frame.attrs["units"] = {n: self.unit(n) for n in ["time", *columns]}
        return frame

    def plot(self, signals: tuple[str, ...] = ("reference", "position", "error", "control")):
        """A matplotlib figure of `signals`, one axis per unit (positions in um, volts as they are);
        returns the figure (matplotlib is imported here)."""
        import matplotlib.pyplot as plt
        units = list(dict.fromkeys(self.unit(n) for n in signals))
        fig, axes = plt.subplots(len(units), 1, sharex=True, squeeze=False, figsize=(7, 2.2 * len(units)))
        for ax, unit in zip(axes[:, 0], units):
            scale, label = (1e6, "um") if unit == "m" else (1.0, unit)
            for n in signals:
                if self.unit(n) == unit:
                    ax.plot(self.time, self[n] * scale, label=n, linewidth=0.8)
            ax.set_ylabel(f"[{label}]")
            ax.legend(loc="upper right", fontsize="small")
        axes[-1, 0].set_xlabel("time [s]")
        if self.info is not None:
            axes[0, 0].set_title(f"{self.info.realization}: {self.info.solver}", fontsize="small")
        return fig

    def to_csv(self, path: str | Path, every: int = 10) -> None:
        """Write every `every`-th sample as CSV in SI units (header names the units)."""
        sl = slice(None, None, every)
        columns = np.column_stack([self.time[sl], self.reference[sl], self.position[sl], self.measured[sl],
                                   self.error[sl], self.control[sl]])
        line = ",".join(["%.9g"] * columns.shape[1]) + "\r\n"        # the csv module's dialect, 2.6x faster
        with Path(path).open("w", newline="") as fh:
            fh.write("time_s,reference_m,position_m,measured_m,error_m,control_V\r\n")
            fh.write("".join([line % tuple(row) for row in columns.tolist()]))
