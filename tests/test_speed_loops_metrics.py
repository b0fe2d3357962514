"""`laws.result.tracking_metrics` in one compiled pass: numpy's masked reductions to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_smc.laws.result import Metrics, tracking_metrics


def _numpy_metrics(time, reference, error, startup, stop=None) -> Metrics:
    """The metrics by numpy's reductions over the masked samples (the definition before the compiled pass)."""
    sel = time >= startup if stop is None else (time >= startup) & (time <= stop)
    ref, err = reference[sel], error[sel]
    ref_pp, err_pp = float(np.ptp(ref)), float(np.ptp(err))
    return Metrics(ref_pp, err_pp, 100.0 * err_pp / ref_pp if ref_pp > 0 else float("nan"),
                   float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err))))


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_pass_gives_numpys_numbers_to_the_bit(seed):
    """Windows from a start time, start and stop, on a sorted grid and on shuffled times (a mask that is not one
    run of samples): every field equal to the masked numpy reductions'."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(10, 200_000))
    time = np.arange(n) * 1e-5
    reference = 1e-5 * np.sin(2 * np.pi * 5 * time) + rng.normal(0, 1e-9, n)
    error = rng.normal(0, 5e-9, n) * (1 + rng.random())
    start = float(time[int(rng.integers(0, n - 1))])
    for t in (time, rng.permutation(time)):
        for stop in (None, float(t.max()) * rng.random() + start):
            assert tracking_metrics(t, reference, error, start, stop) == _numpy_metrics(t, reference, error, start,
                                                                                        stop)


def test_a_nan_in_the_window_gives_nan_as_numpy_does():
    """A NaN among the window's samples makes the figures it enters NaN (numpy's ptp and max do); outside the
    window it changes nothing."""
    time = np.arange(100) * 1e-3
    reference, error = np.sin(time), np.cos(time)
    error[80] = np.nan
    inside = tracking_metrics(time, reference, error, 0.05)
    assert np.isnan(inside.error_pp) and np.isnan(inside.error_max_abs) and np.isnan(inside.error_rms)
    assert inside.reference_pp == _numpy_metrics(time, reference, error, 0.05).reference_pp
    assert tracking_metrics(time, reference, error, 0.0, 0.07) == _numpy_metrics(time, reference, error, 0.0, 0.07)


def test_an_empty_window_is_refused():
    time = np.arange(10) * 1e-3
    with pytest.raises(ValueError, match="leaves no samples"):
        tracking_metrics(time, time, time, 1.0)
