"""Tracking-error metrics, computed after a start-up window.

The paper's percentages are peak-to-peak error over peak-to-peak reference
(110 nm / 4.5 um = 2.44 %, printed 2.5 %); the same definition is used here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metrics:
    """Error figures over the evaluation window. All in [m] except `error_pct` [%]."""

    reference_pp: float
    error_pp: float
    error_pct: float
    error_rms: float
    error_max_abs: float


def tracking_metrics(time: np.ndarray, reference: np.ndarray, error: np.ndarray,
                     startup: float) -> Metrics:
    """Metrics of `error` [m] against `reference` [m] for samples with `time` >= `startup` [s]."""
    sel = np.asarray(time) >= startup
    if not np.any(sel):
        raise ValueError(f"start-up window {startup} s leaves no samples (run ends at {time[-1]} s)")
    ref, err = np.asarray(reference)[sel], np.asarray(error)[sel]
    ref_pp = float(np.ptp(ref))
    err_pp = float(np.ptp(err))
    return Metrics(
        reference_pp=ref_pp,
        error_pp=err_pp,
        error_pct=100.0 * err_pp / ref_pp if ref_pp > 0 else float("nan"),
        error_rms=float(np.sqrt(np.mean(err**2))),
        error_max_abs=float(np.max(np.abs(err))),
    )


def tracking_lost(row: dict) -> bool:
    """True when a summary row's pp error exceeds the reference's own pp: the stage did not
    track (loop unstable or saturated), so the figure is not a tracking error."""
    err, ref = row.get("error_pp_m"), row.get("reference_pp_m")
    return err is None or ref is None or err > ref
