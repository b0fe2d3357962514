"""The Monte Carlo's verdict: the yield's exact lower bound against the target, "too few draws" when even
all passing cannot show it, and the tracking corners part of it."""

import pytest

from piezo_smc.compare.cases.acceptance import (FIXED_ROWS, TRACKING_CORNERS, YIELD_TARGET, MonteCarlo, draws_needed,
                                                yield_lower_bound)
from piezo_smc.compare.report.verification import monte_carlo_failures


def test_the_clopper_pearson_bound_is_exact():
    """All n passing: the bound solves p^n = 1 - confidence; 29 of 30 (the issue's 5 % integrator loop): 85.1 %,
    not the 96.7 % point estimate; 59 draws are the fewest whose bound can reach 95 %."""
    for n in (10, 30, 59, 100):
        assert yield_lower_bound(n, n) == pytest.approx(0.05 ** (1 / n), rel=1e-12)
    assert yield_lower_bound(29, 30) == pytest.approx(0.8514, abs=1e-4)
    assert yield_lower_bound(0, 30) == 0.0
    assert draws_needed() == 59 and yield_lower_bound(58, 58) < YIELD_TARGET <= yield_lower_bound(59, 59)


def _mc(n: int, failed: int, corners_ok: bool) -> MonteCarlo:
    rows = [{"label": "nominal", "ok": True}, {"label": "M_s corner", "ok": True}]
    rows += [{"label": f"tracking corner {s}", "ok": corners_ok} for s in "+-"]
    rows += [{"label": f"draw {k + 1}", "ok": k >= failed} for k in range(n)]
    assert len(rows) == FIXED_ROWS + n and all(rows[k]["label"].startswith("tracking") for k in TRACKING_CORNERS)
    return MonteCarlo(rows, [], 0.0, [], {})


def test_pass_needs_the_bound_and_both_tracking_corners():
    assert monte_carlo_failures(_mc(100, 0, True)) == []
    assert monte_carlo_failures(_mc(30, 0, True)) == ["yield not shown: too few draws"]
    assert monte_carlo_failures(_mc(100, 3, True)) == ["yield bound 92.4 % below the target 95 %"]
    assert monte_carlo_failures(_mc(100, 0, False)) == ["tracking corner + misses the tracking spec",
                                                        "tracking corner - misses the tracking spec"]
