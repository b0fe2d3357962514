"""Mode logic of the dual switching controller of Liu et al. (2005), Eq. 14-15.

Eq. 15 switches between the IVSC on the VCM (``sw = 1``, |r - X1| >= eps) and the
constant thrust with IFC pulses (``sw = 0``).  The suite latches the fine stage (an IFC
step must not restart the rough stage; ``latch=False`` is Eq. 15 as printed, re-evaluated
every sample), and a move is *done* only when the error is within ``tol`` **and the table
is at rest**; a table that drifts out of the band again (|e| > tol) returns to the fine stage.
"""

from __future__ import annotations

from enum import Enum


class Mode(Enum):
    """Stage of one move of the dual controller."""

    ROUGH = 0   #: IVSC on the VCM (Eq. 15, sw = 1)
    FINE = 1    #: constant VCM thrust plus IFC pulses (sw = 0)
    DONE = 2    #: within tol and at rest: PZT idle, VCM holds


def switch_sw(r: float, X1: float, eps: float) -> int:
    """Eq. 15: 1 (IVSC) if |r - X1| >= eps [m], 0 (constant thrust + IFC) otherwise."""
    return 1 if abs(r - X1) >= eps else 0


class DualSwitch:
    """Mode of the current move: ROUGH until Eq. 15 first gives sw = 0, then FINE (latched),
    DONE while ``|r - X1| <= tol`` with the table at rest, FINE again when ``|r - X1| > tol``.
    Without the latch, ROUGH again whenever Eq. 15 gives sw = 1.

    Parameters
    ----------
    eps : float  [m]  rough/fine switching error (10 um, Eq. 15)
    tol : float  [m]  final accuracy (10 nm)
    latch : bool  keep the fine stage once entered (the suite) or follow Eq. 15 every sample (the paper)

    Attributes
    ----------
    latch_held : bool  True once the latch kept a fine or done mode where Eq. 15 gave sw = 1: until then
        a switch without the latch has returned the same modes from the same inputs
    """

    def __init__(self, eps: float, tol: float, latch: bool = True):
        self.eps = eps
        self.tol = tol
        self.latch = latch
        self.mode = Mode.ROUGH
        self._r: float | None = None
        self.latch_held = False

    def update(self, r: float, X1: float, at_rest: bool) -> Mode:
        """Mode for reference ``r`` [m], measured position ``X1`` [m] and whether the table rests."""
        if self._r is None or r != self._r:
            self._r = r
            self.mode = Mode.ROUGH
        e = abs(r - X1)
        sw = switch_sw(r, X1, self.eps)
        if sw == 1 and self.mode is not Mode.ROUGH:
            if self.latch:
                self.latch_held = True
            else:
                self.mode = Mode.ROUGH
        if self.mode is Mode.ROUGH and sw == 0:
            self.mode = Mode.FINE
        if self.mode is Mode.FINE and e <= self.tol and at_rest:
            self.mode = Mode.DONE
        elif self.mode is Mode.DONE and e > self.tol:
            self.mode = Mode.FINE
        return self.mode

    def force_fine(self) -> None:
        """Enter the fine stage now (a hand-over to the opposite actuator)."""
        self.mode = Mode.FINE
