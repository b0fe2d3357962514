"""Tracking-error metrics, computed after a start-up window (`laws.result.tracking_metrics`, the
definition `TrackingResult.metrics` exposes; whether a row's stage tracked: `compare.cases.rows.RunRow.tracking_lost`).

The paper's percentages are peak-to-peak error over peak-to-peak reference
(110 nm / 4.5 um = 2.44 %, printed 2.5 %); the same definition is used here.
"""

from __future__ import annotations

from piezo_smc.laws.result import Metrics, tracking_metrics

#: The metrics live with the result type (`TrackingResult.metrics`); the runner and the report import them here.
__all__ = ["Metrics", "tracking_metrics"]

