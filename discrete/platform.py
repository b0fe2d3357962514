"""The paper's DSP platform, a dSPACE DS1102, and the compute delay it implies.

The paper (Sec. IV) gives: TMS320C31 at 40 MHz, 50 ns cycle; two 16-bit ADCs and four
12-bit DACs, +-10 V; the law at 10 kHz. The converter times below are the DS1102's
data-sheet figures as dSPACE published them (the board is long discontinued; no copy of the
data sheet is among the stored sources, so they are stated here, not checked against it).
The schedule of `discrete.loop`: the ADC samples at t_k, the law runs when the conversion
is done, the DAC is written when the law is done and settles; u_k acts on the plant from
t_k + delay T. Anything from 0 to 1 sample is plausible for other code layouts, so the
report shows the DSP over that band.
"""

from __future__ import annotations

from dataclasses import dataclass

from piezo_smc.laws.ideal import IDEAL_STEP
from piezo_smc.support.config import param


@dataclass(frozen=True)
class DS1102Timing:
    """Latency from sampling to a settled DAC output on the DS1102 [s]."""

    adc_conversion_s: float = param(
        10e-6, "s", "> 0", "DS1102 data sheet: 16-bit ADC conversion time 10 us (sample-and-hold at t_k)")
    law_instructions: float = param(
        160, "1", "> 0",
        "estimate: the law's ~40 floating-point operations (4 differences, 2 first-order filters, 5 summers, "
        "saturation) plus I/O reads/writes and the interrupt entry/exit of the C31, ~4 instructions each")
    instruction_s: float = param(50e-9, "s", "> 0", "paper Sec. IV: TMS320C31 at 40 MHz, 50 ns cycle")
    dac_settling_s: float = param(
        4e-6, "s", "> 0", "DS1102 data sheet: 12-bit DAC settling time to +-1/2 LSB, 4 us")

    @property
    def latency_s(self) -> float:
        """Sampling to settled output [s]."""
        return self.adc_conversion_s + self.law_instructions * self.instruction_s + self.dac_settling_s


#: The paper's sample rate [Hz].
PAPER_SAMPLE_RATE = 10e3
#: The DSP loop's plant sub-step at the paper's rate [samples]: the DAC switch falls on it.
SUB_STEP = 0.1
#: Default compute delay [samples] of the DSP loop: the DS1102 latency over the paper's period
#: (10 + 8 + 4 = 22 us of 100 us), to the 10 us sub-step that places the DAC switch: 0.2.
#: At other sample rates the same fraction is kept (a platform scaled to its rate).
DEFAULT_DELAY = round(round(DS1102Timing().latency_s * PAPER_SAMPLE_RATE / SUB_STEP) * SUB_STEP, 6)
#: The band of compute delays the report shows for the DSP [samples].
DELAY_BAND = (0.0, DEFAULT_DELAY, 0.5, 1.0)


def hold_and_delay(sample_rate: float = PAPER_SAMPLE_RATE, delay: float = DEFAULT_DELAY) -> float:
    """The zero-order hold's mean lag T/2 plus the compute delay [s], on the ideal loop's step: the pure
    delay behind which the continuous law sees the plant as the DSP does (70 us at 10 kHz, 0.2 sample)."""
    return round(round((0.5 + delay) / sample_rate / IDEAL_STEP) * IDEAL_STEP, 12)


#: `hold_and_delay` at the paper's rate and the DS1102's delay [s].
HOLD_AND_DELAY = hold_and_delay()
