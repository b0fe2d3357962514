"""Tracking-error metrics, computed after a start-up window (`laws.result.tracking_metrics`, the
definition `TrackingResult.metrics` exposes), and the test of a row whose stage did not track.

The paper's percentages are peak-to-peak error over peak-to-peak reference
(110 nm / 4.5 um = 2.44 %, printed 2.5 %); the same definition is used here.
"""

from __future__ import annotations

from piezo_smc.laws.result import Metrics, tracking_metrics

#: The metrics live with the result type (`TrackingResult.metrics`); the runner and the report import them here.
__all__ = ["Metrics", "tracking_lost", "tracking_metrics"]


def tracking_lost(row: dict) -> bool:
    """True when a summary row's pp error exceeds the reference's own pp: the stage did not
    track (loop unstable or saturated), so the figure is not a tracking error."""
    err, ref = row.get("error_pp_m"), row.get("reference_pp_m")
    return err is None or ref is None or err > ref
