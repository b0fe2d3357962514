"""ADC and DAC models of the DSP board (dSpace DS1102: 16-bit +-10 V in, 12-bit +-10 V out).

Both converters are uniform mid-tread quantizers over ``[v_min, v_max]`` with
``2**bits`` codes, offset-binary numbered ``0 .. 2**bits - 1``::

    lsb   = (v_max - v_min) / 2**bits
    code  = clip(round((v - v_min) / lsb), 0, 2**bits - 1)
    value = v_min + code * lsb

so code 0 is exactly ``v_min``, code ``2**(bits-1)`` is exactly the mid-scale (0 V
for a symmetric range), and the top code is ``v_max - lsb`` — the usual
two's-complement bipolar converter, whose +full-scale is one LSB short. The
*coding range* is ``[v_min, v_max - lsb]``: inside it the error is at most
``lsb/2`` (rounding ``"nearest"``) or in ``[0, lsb)`` (``"truncate"``); outside it
the converter saturates at the end codes.

The DAC's zero-order hold is the loop's: its output is held over each sample
period (`discrete.loop`). ``None`` in place of a converter means ideal (no
quantization, no saturation).

The scalar kernel `quantize` is the one the numba loop uses, so the class
methods and the simulated hardware are the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from piezo_smc.support.config import ParameterError

ROUNDING = ("nearest", "truncate")


@numba.njit(cache=True)
def quantize(v, v_min, lsb, n_codes, truncate):
    """Code of voltage `v` [V] (as a float), saturated to ``0 .. n_codes - 1``."""
    x = (v - v_min) / lsb
    c = math.floor(x) if truncate else math.floor(x + 0.5)
    if c < 0.0:
        c = 0.0
    elif c > n_codes - 1.0:
        c = n_codes - 1.0
    return c


@numba.njit(cache=True)
def _quantize_array(v, v_min, lsb, n_codes, truncate):
    out = np.empty(v.shape[0])
    for i in range(v.shape[0]):
        out[i] = quantize(v[i], v_min, lsb, n_codes, truncate)
    return out


@dataclass(frozen=True)
class Converter:
    """A uniform quantizer over ``[v_min, v_max]`` [V] with ``2**bits`` codes."""

    bits: int = 16
    v_min: float = -10.0
    v_max: float = 10.0
    rounding: str = "nearest"
    name: str = "converter"

    def __post_init__(self) -> None:
        n = self.name
        if isinstance(self.bits, bool) or not isinstance(self.bits, (int, np.integer)) or self.bits < 1:
            raise ParameterError(f"{n}.bits: must be an integer >= 1, got {self.bits!r}")
        if self.bits > 52:
            raise ParameterError(f"{n}.bits: must be <= 52 (float resolution), got {self.bits!r}")
        for f in ("v_min", "v_max"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(f"{n}.{f}: must be a finite number [V], got {v!r}")
        if not self.v_max - self.v_min > 0:
            raise ParameterError(
                f"{n}.range: must be > 0 (v_max above v_min), got v_min={self.v_min!r}, v_max={self.v_max!r}")
        if self.rounding not in ROUNDING:
            raise ParameterError(f"{n}.rounding: must be one of {', '.join(ROUNDING)}, got {self.rounding!r}")

    @property
    def n_codes(self) -> int:
        return 2 ** int(self.bits)

    @property
    def lsb(self) -> float:
        """One code step [V]."""
        return (self.v_max - self.v_min) / self.n_codes

    @property
    def top(self) -> float:
        """Value of the highest code, ``v_max - lsb`` [V]."""
        return self.v_min + (self.n_codes - 1) * self.lsb

    def code(self, v) -> np.ndarray:
        """Integer codes of voltages `v` [V] (saturated)."""
        v = np.atleast_1d(np.asarray(v, dtype=float))
        return _quantize_array(v, float(self.v_min), self.lsb, float(self.n_codes),
                               self.rounding == "truncate").astype(np.int64)

    def value(self, code) -> np.ndarray:
        """Voltage [V] of integer `code`s."""
        return self.v_min + np.asarray(code, dtype=float) * self.lsb

    def __call__(self, v) -> np.ndarray:
        """Quantized voltage [V] of `v` [V]: what the DSP reads (ADC) or drives (DAC)."""
        return self.value(self.code(v))

    def packed(self) -> np.ndarray:
        """``[enabled, v_min, lsb, n_codes, truncate]`` for the numba loop."""
        return np.array([1.0, self.v_min, self.lsb, float(self.n_codes),
                         1.0 if self.rounding == "truncate" else 0.0])


def ADC(bits: int = 16, v_min: float = -10.0, v_max: float = 10.0, rounding: str = "nearest") -> Converter:
    """Sensor-side converter; default the DS1102's 16-bit +-10 V input."""
    return Converter(bits, v_min, v_max, rounding, "adc")


def DAC(bits: int = 12, v_min: float = -10.0, v_max: float = 10.0, rounding: str = "nearest") -> Converter:
    """Drive-side converter (zero-order hold in the loop); default the DS1102's 12-bit +-10 V output."""
    return Converter(bits, v_min, v_max, rounding, "dac")


#: ``packed()`` of an ideal (absent) converter.
IDEAL = np.array([0.0, 0.0, 1.0, 2.0, 0.0])


def packed(conv: Converter | None) -> np.ndarray:
    return IDEAL.copy() if conv is None else conv.packed()
