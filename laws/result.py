"""The one result type every realization (ideal, analog, DSP) returns."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

#: Common output grid of every realization [s]: 100 kHz, fine enough that the
#: pp of the sensor noise is read the same way everywhere.
OUTPUT_STEP = 1e-5


def sampled(reference, count: int, step: float) -> np.ndarray:
    """x_d [m] of `reference` (a function of time [s]) at k `step`, k = 0..`count` - 1, read-only.

    An ensemble's seeds share their reference: a hashable one (the experiments' frozen dataclasses)
    is evaluated once per process and grid (`_sampled`; the heartbeat's 13 Gaussians took 38 % of an
    ideal run), any other callable every time."""
    try:
        hash(reference)
    except TypeError:                     # not hashable: evaluate it here
        return np.asarray(reference(np.arange(count) * step), dtype=float)
    return _sampled(reference, int(count), float(step))


@lru_cache(maxsize=16)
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
class TrackingResult:
    """Traces of one closed-loop run on the uniform grid `time`.

    Attributes
    ----------
    time : ndarray  [s]
    reference : ndarray  x_d [m]
    position : ndarray  true stage position x [m]
    measured : ndarray  sensor reading x_s + noise [m] (what the paper's scope shows)
    control : ndarray  controller output u at the HV-amplifier input [V]
    metadata : dict  realization, solver and version, step, gains, parameters
    signals : dict  further named traces on the same grid (e.g. ``'ueq'`` [V], ``'V_pzt'`` [V]),
        units in the producer's docstring; empty for the Yannier realizations
    """

    time: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    control: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """Measured tracking error x_d - x_meas [m], the paper's error channel."""
        return self.reference - self.measured

    @property
    def true_error(self) -> np.ndarray:
        """Actual tracking error x_d - x [m] (no sensor noise or lag)."""
        return self.reference - self.position

    def to_csv(self, path: str | Path, every: int = 10) -> None:
        """Write every `every`-th sample as CSV in SI units (header names the units)."""
        sl = slice(None, None, every)
        columns = np.column_stack([self.time[sl], self.reference[sl], self.position[sl], self.measured[sl],
                                   self.error[sl], self.control[sl]])
        line = ",".join(["%.9g"] * columns.shape[1]) + "\r\n"        # the csv module's dialect, 2.6x faster
        with Path(path).open("w", newline="") as fh:
            fh.write("time_s,reference_m,position_m,measured_m,error_m,control_V\r\n")
            fh.write("".join([line % tuple(row) for row in columns.tolist()]))
