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

`OpAmp.linear()` is the same part without its two nonlinearities (a G-source A0 vd into R1 || C1,
a G-source output stage): ~40 % less CPU per transient point, and the same circuit while every
op-amp stays inside `LINEAR_REGION` (`circuits.closed_loop` checks that on the run's trace and
reruns with the macromodel when not).

Parameter sets are typical values of public datasheets (see `source`). `offset` [V] is an
input offset voltage added to v(inp, inn) (0 for the typical part; the Monte Carlo draws it
within `SPREADS`). `circuits.vendor.resolve_opamp` turns an ``--opamp`` name (these, or a vendor's
model by path ``FILE.lib:SUBCKT``) into a model; this module knows nothing of vendor models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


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
    offset: float = 0.0
    linear_stage: bool = False      # True: `linear()`'s subcircuit (no tanh, no clamp)

    def linear(self) -> "OpAmp":
        """The same part with a linear input and output stage, as subckt ``oa_<name>_linear``."""
        return self if self.linear_stage or self.name == "ideal" else \
            replace(self, name=f"{self.name}_linear", linear_stage=True)

    @property
    def tanh_scale(self) -> float:
        """[1/V] the macromodel's tanh argument per volt of input difference: A0 / Imax = 2 pi GBW / SR."""
        return 2 * math.pi * self.gbw / self.slew

    def variant(self, suffix: str, gbw: float, offset: float) -> "OpAmp":
        """The same part with another GBW [Hz] and input offset [V], as subckt ``oa_<name>_<suffix>``."""
        return replace(self, name=f"{self.name}_{suffix}", gbw=gbw, offset=offset)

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
        if self.linear_stage:
            return "\n".join([
                f".subckt {self.subckt_name} inp inn out",
                f"* {self.name}: A0 {self.gain:.6g} V/V, GBW {self.gbw:.6g} Hz, Rout {self.r_out:g} ohm, linear "
                f"(no slew limit, no rails). {self.source}",
                f"Rin inp inn {self.r_in:.6g}",
                f"G1 0 n1 inp inn {self.gain:.6g}",
                *([f"I1 0 n1 {self.gain * self.offset:.6g}"] if self.offset else []),
                "R1 n1 0 1",
                f"C1 n1 0 {c1:.6g}",
                f"G2 0 out n1 0 {1 / self.r_out:.6g}",
                f"Rout out 0 {self.r_out:.6g}",
                ".ends"])
        return "\n".join([
            f".subckt {self.subckt_name} inp inn out",
            f"* {self.name}: A0 {self.gain:.6g} V/V, GBW {self.gbw:.6g} Hz, SR {self.slew:.6g} V/s, "
            f"out {self.rail_low:g}..{self.rail_high:g} V, Rout {self.r_out:g} ohm. {self.source}",
            f"Rin inp inn {self.r_in:.6g}",
            f"B1 0 n1 I={imax:.6g}*tanh({self.gain / imax:.6g}*{self._vd()})",
            "R1 n1 0 1",
            f"C1 n1 0 {c1:.6g}",
            f"B2 0 out I=min(max(v(n1),{self.rail_low:.6g}),{self.rail_high:.6g})*{1 / self.r_out:.6g}",
            f"Rout out 0 {self.r_out:.6g}",
            ".ends"])


    def _vd(self) -> str:
        return "v(inp,inn)" if self.offset == 0 else f"(v(inp,inn)+{self.offset:.6g})"


#: Where the linear op-amp is the macromodel (`circuits.closed_loop` checks it on the trace): the output
#: stage's v(n1) at least `rail_margin` [V] inside both rails, and the tanh argument below `tanh_limit`,
#: where tanh(x) is within 0.1 % of x (|x| < 0.0548; far below the slew limit, which is x = 1).
LINEAR_REGION = {"rail_margin": 0.5, "tanh_limit": 0.0548}


@dataclass(frozen=True)
class Spread:
    """Datasheet spread of one op-amp part: GBW uniform within `gbw_range` x typical [1], input offset
    normal with `offset_sigma` [V] clipped at `offset_max` [V], input bias current at most `bias_max` [A]
    (the macromodel has no input currents: `compare.run.verification.static_error` adds it as
    bias_max x the block's feedback resistance, referred to the input); `source` says where the figures are from."""

    gbw_range: tuple[float, float]
    offset_sigma: float
    offset_max: float
    bias_max: float
    source: str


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

#: Part-to-part spreads for the Monte Carlo (the `ideal` model has none).
SPREADS: dict[str, Spread] = {
    "tl07x": Spread((0.7, 1.3), 3e-3, 10e-3, 200e-12,
                    "TI SLOS080 (TL07xC, 25 C): VIO typ 3 mV, max 10 mV; IIB typ 65 pA, max 200 pA; GBW typ 3 MHz with no min/max, so "
                    "+-30 % is assumed from the slew-rate spread (SR min 8 of typ 13 V/us)"),
    "op27": Spread((5.0 / 8.0, 1.1), 30e-6, 100e-6, 80e-9,
                   "ADI OP27 (OP27G, 25 C): VOS typ 30 uV, max 100 uV; IB typ +-15 nA, max +-80 nA; GBW min 5 MHz, typ 8 MHz "
                   "(upper end +10 % assumed)"),
}

#: The built-in names accepted by `--opamp` (besides a vendor model ``FILE.lib:SUBCKT``).
OPAMPS = tuple(OPAMP_MODELS)
#: The op-amp of the paper's board (TL07x): every default of the circuits, the frozen board's and the runs'.
BOARD_OPAMP = "tl07x"
