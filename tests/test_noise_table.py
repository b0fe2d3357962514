"""The sensor noise's tables, compiled (`plants.pea._low_passed`, `plants.pea._spline`): the same numbers, to the
bit, as the numpy/scipy formulas they replace (scipy's lfilter, LAPACK's dgtsv), kept here as the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import lapack
from scipy.signal import lfilter

from piezo_smc.plants import pea


def _reference_table(samples: np.ndarray) -> np.ndarray:
    """`pea.noise_table` (smooth) as numpy and LAPACK's dgtsv compute it."""
    y = np.asarray(samples, dtype=float)
    out = np.zeros((len(y) - 1, 4))
    nonzero = np.flatnonzero(y)
    if not len(nonzero):
        return out
    lo = max(0, nonzero[0] - pea.SPLINE_LEAD)
    y, part = y[lo:], out[lo:]
    part[:, 0] = y[:-1]
    if len(y) < 3:
        part[:, 1] = np.diff(y)
        return out
    m = len(y) - 2
    M = np.zeros(len(y))
    *_, M[1:-1], info = lapack.dgtsv(np.ones(m - 1), np.full(m, 4.0), np.ones(m - 1),
                                     6.0 * (y[:-2] - 2.0 * y[1:-1] + y[2:]), overwrite_b=True)
    assert info == 0
    part[:, 1] = np.diff(y) - (2.0 * M[:-1] + M[1:]) / 6.0
    part[:, 2] = 0.5 * M[:-1]
    part[:, 3] = np.diff(M) / 6.0
    return out


def _reference_noise(rms, bandwidth_hz, seed, onset, n, rate):
    """`pea._noise`'s table as numpy, scipy's lfilter and dgtsv compute it."""
    white = np.random.default_rng(seed).standard_normal(n + 2000)
    a = math.exp(-2 * math.pi * bandwidth_hz / rate)
    samples = rms * lfilter([1 - a], [1, -a], white)[2000:] / math.sqrt((1 - a) / (1 + a))
    samples[np.arange(n) < onset * rate] = 0.0
    return _reference_table(samples)


@pytest.mark.parametrize("seed, onset, n, rate, bandwidth", [
    (1, 0.05, 75008, 10000.0, 1000.0), (7, 0.0, 30003, 10000.0, 1000.0), (3, 0.2, 3004, 100000.0, 300.0),
    (11, 0.0, 4, 10000.0, 5000.0), (2, 0.0, 5, 10000.0, 2000.0)])
def test_the_compiled_noise_is_the_numpy_and_lapack_one_to_the_bit(seed, onset, n, rate, bandwidth):
    got = pea._noise.__wrapped__(5.039e-9, bandwidth, seed, onset, n, rate, True)
    want = _reference_noise(5.039e-9, bandwidth, seed, onset, n, rate)
    assert got.shape == want.shape and np.array_equal(got, want)


@pytest.mark.parametrize("samples", [np.zeros(10), np.r_[np.zeros(60), 1e-9, -2e-9], np.r_[0.0, 1e-9, 3e-9, -1e-9],
                                     np.r_[1.0, 2.0], np.random.default_rng(4).standard_normal(1000)])
def test_the_compiled_spline_is_dgtsv_to_the_bit_at_the_edges(samples):
    assert np.array_equal(pea.noise_table(samples), _reference_table(samples))
