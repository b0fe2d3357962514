"""Op-amp models written for this project, as SPICE subcircuits ``(inp inn out)``.

`ideal`: a VCVS of gain 1e8, nothing else. The macromodel (`OpAmp.subckt`)::

    Rin  inp-inn differential input resistance
    G1   current Imax tanh(A0 vd / Imax) into R1 = 1 ohm || C1: open-loop gain A0
         with one pole at GBW/A0; the tanh limits dV1/dt to Imax/C1 = slew rate
    B2   output stage as its Norton equivalent: current clamp(v(n1), rails)/Rout into
         ``out``, Rout from ``out`` to ground. The same source (clamped V1 behind Rout)
         as a Thevenin B-source + series Rout, without its two extra unknowns per
         op-amp (internal node and voltage-source branch): 60 instead of 86 equations
         in the closed loop (scripts/bench_analog.py)
    Rout open-loop output resistance

Parameter sets are typical values of public datasheets (see `source`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class OpAmp:
    """An op-amp macromodel. gain [V/V], gbw [Hz], slew [V/s], rails [V], r_out/r_in [ohm]."""

    name: str
    gain: float
    gbw: float
    slew: float
    rail_low: float
    rail_high: float
    r_out: float
    r_in: float
    source: str

    @property
    def subckt_name(self) -> str:
        return f"oa_{self.name}"

    def subckt(self) -> str:
        if self.name == "ideal":
            return "\n".join([
                f".subckt {self.subckt_name} inp inn out",
                f"* ideal op-amp: VCVS gain {self.gain:.6g}",
                f"E1 out 0 inp inn {self.gain:.6g}",
                ".ends"])
        c1 = 1.0 / (2 * math.pi * self.gbw / self.gain)      # R1 = 1 ohm
        imax = self.slew * c1
        return "\n".join([
            f".subckt {self.subckt_name} inp inn out",
            f"* {self.name}: A0 {self.gain:.6g} V/V, GBW {self.gbw:.6g} Hz, SR {self.slew:.6g} V/s, "
            f"out {self.rail_low:g}..{self.rail_high:g} V, Rout {self.r_out:g} ohm. {self.source}",
            f"Rin inp inn {self.r_in:.6g}",
            f"B1 0 n1 I={imax:.6g}*tanh({self.gain / imax:.6g}*v(inp,inn))",
            "R1 n1 0 1",
            f"C1 n1 0 {c1:.6g}",
            f"B2 0 out I=min(max(v(n1),{self.rail_low:.6g}),{self.rail_high:.6g})*{1 / self.r_out:.6g}",
            f"Rout out 0 {self.r_out:.6g}",
            ".ends"])


OPAMP_MODELS: dict[str, OpAmp] = {m.name: m for m in (
    OpAmp("ideal", 1e8, math.inf, math.inf, -math.inf, math.inf, 0.0, math.inf,
          "ideal: very high gain, no pole, no limits"),
    OpAmp("tl07x", 2.0e5, 3.0e6, 13e6, -13.5, 13.5, 100.0, 1e12,
          "TI TL071/TL072 datasheet (SLOS080) typ. at +-15 V: AVD 200 V/mV, GBW 3 MHz, SR 13 V/us, "
          "VOM +-13.5 V (RL 10k), ri 1e12 ohm; Rout ~100 ohm (open-loop, est. from zo curve)"),
    OpAmp("op27", 1.8e6, 8.0e6, 2.8e6, -13.8, 13.8, 70.0, 4e6,
          "ADI OP27 datasheet typ. at +-15 V: AVO 1800 V/mV, GBW 8 MHz, SR 2.8 V/us, "
          "VO +-13.8 V (RL 2k), RIN 4 Mohm, RO 70 ohm"),
)}

#: The names accepted by `--opamp`.
OPAMPS = tuple(OPAMP_MODELS)


def opamp(name: str) -> OpAmp:
    """The model called `name`; a ValueError lists the known names."""
    try:
        return OPAMP_MODELS[name]
    except KeyError:
        raise ValueError(f"unknown op-amp {name!r}; choose from {', '.join(OPAMPS)}") from None
