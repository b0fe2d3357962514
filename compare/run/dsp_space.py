"""The DSP design space: the derivative bandwidth and the discretization method as design variables.

At the paper's platform (10 kHz, the default compute delay), the design rule (`laws.design_rule`) is
applied for each method and each `differentiator_hz` of its grid (`GRID`); each design's sensor-noise
position RMS is read in the frequency domain (`laws.frequency.noise_readout`): the stiffness/noise
front. A second rule, written down before the front was computed (docs/dsp.md), picks "the best
10 kHz code" from it (`pick`).
"""

from __future__ import annotations

from dataclasses import dataclass

#: The second rule's factor: the best code's sensor-noise position RMS may be at most this many times the
#: circuit's (the 6 dB the design rule grants any disturbance, M_s <= 2; docs/dsp.md, written before the front).
NOISE_FACTOR = 2.0


@dataclass(frozen=True)
class Point:
    """One design of the front: its method and derivative pole [Hz] (None: a backward difference, no pole),
    the rule's error coefficient [s^2] and the sensor-noise position RMS [m] (a = 0, nominal loop gain)."""

    method: str
    differentiator_hz: float | None
    error_coefficient: float
    noise_position_rms: float


def pick(front: list[Point], circuit_noise_rms: float, factor: float = NOISE_FACTOR) -> tuple[Point, bool]:
    """(the best 10 kHz code, whether it meets the noise cap): the least error coefficient among the points
    whose noise position RMS is at most `factor` x `circuit_noise_rms` [m] (the quieter on a tie); when none
    does, the quietest point and False."""
    cap = factor * circuit_noise_rms
    within = [p for p in front if p.noise_position_rms <= cap]
    if not within:
        return min(front, key=lambda p: p.noise_position_rms), False
    return min(within, key=lambda p: (p.error_coefficient, p.noise_position_rms)), True
