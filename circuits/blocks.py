"""One builder per block of the paper's Fig. 2 (controller) and Fig. 4 (observer).

Signals are sensor volts: a position x [m] is ``S x`` [V] with S =
``plant.sensor.sensitivity`` (55.68 mV/um). Every op-amp stage is inverting
except the error subtractor, and the inversions are tracked so that the
assembled circuit has the law's signs (node, meaning)::

    e    = S e                      subtractor        xd - xm
    e1n  = -Td S e'                 diff_e1           first differentiator of e
    e2   = +Td^2 S e''              diff_e2           second differentiator
    e1   = +Td S e'                 inv_e1            unity inverter (phi needs all three with one sign)
    phin = -S Tp phi                phi_summer        phi = D C e + (D+C) e' + e''
    kphi = +K phi                   gain_k            K in V per (V/s^2) of sensor signal: K/(S Tp)
    usmcn= -(kphi + ut) = -u_smc    smc_summer
    ut   = +u_smc/(tau s+1)         tau_filter        u_tilde
    x1n  = -Td S x'                 diff_x1
    x2   = +Td^2 S x''              diff_x2
    mx   = -K x''                   dob_scale         m/T_N scaling (K = m_N/(T_N G_hv))
    uhn  = -g/(s+g) (u + mx)        dob_filter        = -u_hat (summation with u, first order)
    u    = -(usmcn + uhn)           output_summer     = u_smc + u_hat, to the HV amplifier

Differentiators are the practical circuit: input R in series with C, feedback
R || C. Their poles are explicit: R_in C_in = 1/w_d (the law's pole) and
R_f C_f = 1/w_f with w_f = `feedback_pole_ratio` w_d, a second pole that is
*not* in the law's block; the block's ideal transfer function (what `.ac` is
held to) is ``-Td s/(1+s/w_d) / (1+s/w_f)``.

Each `Block` carries its parts (sized from the gains, never typed in), its
ideal transfer functions (one per input, signs included) and a function giving
the transfer functions realized by any part values (for the BOM and Monte Carlo).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import control

from piezo_smc.circuits.sizing import Part, check_part, nearest, pick_ratio, pick_rc, CAPACITORS, RESISTORS
from piezo_smc.laws.smc_dob import SmcDobGains
from piezo_smc.support.config import ParameterError, param
from piezo_smc.plants.pea import PlantParams


@dataclass(frozen=True)
class CircuitSpec:
    """Choices of the analog realization that the law leaves open."""

    diff_time_scale: float = param(
        2.0e-4, "s", "> 0",
        "chosen: Td = R_f C_in of each differentiator; high-frequency gain Td w_d = 25 keeps a "
        "TL07x differentiator's closed-loop bandwidth (GBW/26 = 115 kHz) far above the band")
    feedback_pole_ratio: float = param(
        10.0, "1", "> 0", "chosen: differentiator feedback pole R_f C_f at 10 w_d (200 kHz)")
    unity_resistor: float = param(20.0e3, "ohm", "> 0", "chosen: resistor of unity-gain stages (E96)")


@dataclass(frozen=True)
class Gain:
    """One BOM line: what a block must realize and what its parts give."""

    quantity: str
    target: float
    realized: float
    unit: str

    @property
    def error(self) -> float:
        return self.realized / self.target - 1.0


@dataclass(frozen=True)
class Block:
    """A sized op-amp block as a subcircuit ``.subckt name <inputs> <output>``."""

    name: str
    title: str
    inputs: tuple[str, ...]
    output: str
    parts: tuple[Part, ...]
    lines: tuple[str, ...]                          # body; 'OPAMP' stands for the op-amp subckt name
    ideal: dict[str, control.TransferFunction]      # input -> output, the law's TF (signs included)
    realize: Callable[[dict[str, float]], dict[str, control.TransferFunction]] = field(repr=False)
    gains: Callable[[dict[str, float]], list[Gain]] = field(repr=False)
    opamps: int = 1

    def values(self) -> dict[str, float]:
        return {p.ref: p.value for p in self.parts}

    def subckt(self, opamp_name: str, values: dict[str, float] | None = None,
               names: dict[str, str] | None = None) -> str:
        """The subcircuit text; `values` replace the sized parts, `names` the element names (part ref ->
        the BOM's designator, e.g. ``Rin`` -> ``R5``, ``X1`` -> ``XU1A``)."""
        vals = self.values() if values is None else values
        out = [f".subckt {self.name} {' '.join(self.inputs)} {self.output}", f"* {self.title}"]
        for line in self.lines:
            ref, rest = line.split(" ", 1)
            line = f"{(names or {}).get(ref, ref)} {rest}"
            out.append(line.replace("OPAMP", opamp_name).format(**{k: f"{v:.6g}" for k, v in vals.items()}))
        out.append(".ends")
        return "\n".join(out)

    def bom(self) -> list[Gain]:
        return self.gains(self.values())


def _parts(block: str, **values: float) -> tuple[Part, ...]:
    return tuple(check_part(block, Part(ref, ref[0], v)) for ref, v in values.items())


S_ = control.tf("s")


def _lp(tc):
    return control.tf([1.0], [tc, 1.0])


# ---- builders ---------------------------------------------------------------------------------

def subtractor(cs: CircuitSpec) -> Block:
    """Difference amplifier e = xd - xm (four equal resistors, non-inverting for xd)."""
    r = nearest(RESISTORS, cs.unity_resistor)
    parts = _parts("subtractor", R1=r, R2=r, R3=r, R4=r)

    def realize(v):
        return {"xd": control.tf([v["R2"] / (v["R1"] + v["R2"]) * (1 + v["R4"] / v["R3"])], [1]),
                "xm": control.tf([-v["R4"] / v["R3"]], [1])}

    def gains(v):
        t = realize(v)
        return [Gain("gain xd", 1.0, float(t["xd"].dcgain()), "V/V"),
                Gain("gain xm", -1.0, float(t["xm"].dcgain()), "V/V")]

    return Block("subtractor", "error subtractor e = xd - xm (difference amplifier)", ("xd", "xm"), "out",
                 parts, ("R1 xd p {R1}", "R2 p 0 {R2}", "R3 xm n {R3}", "R4 n out {R4}", "X1 p n out OPAMP"),
                 {"xd": control.tf([1.0], [1]), "xm": control.tf([-1.0], [1])}, realize, gains)


def differentiator(name: str, title: str, gains_: SmcDobGains, cs: CircuitSpec) -> Block:
    """Practical inverting differentiator: -Td s/(1+s/w_d)/(1+s/w_f)."""
    td, wd = cs.diff_time_scale, gains_.w_d
    wf = cs.feedback_pole_ratio * wd
    best = None
    for c in CAPACITORS:                      # C_in sets R_in (pole) and R_f (scale); R_f sets C_f
        rin, rf = 1 / (wd * c), td / c
        if not (1e3 <= rin <= 1e6 and 1e3 <= rf <= 1e6):
            continue
        ri, rr = nearest(RESISTORS, rin), nearest(RESISTORS, rf)
        cf = nearest(CAPACITORS, 1 / (wf * rr))
        err = max(abs(ri * c * wd - 1), abs(rr * c / td - 1), 0.2 * abs(math.log(rr * cf * wf)))
        if best is None or err < best[0]:
            best = (err, c, ri, rr, cf)
    if best is None:
        caps = [c for c in CAPACITORS if 1e3 <= td / c <= 1e6]
        span = (f"{1 / (2 * math.pi * 1e6 * max(caps)):.3g}..{1 / (2 * math.pi * 1e3 * min(caps)):.3g} Hz"
                if caps else "none")
        raise ParameterError(f"{name}: design.differentiator_hz = {wd / (2 * math.pi):g} Hz needs an input resistor "
                             f"1/(w_d C) outside 1k..1M ohm for every E12 C that sets Td = {td:g} s; keep "
                             f"differentiator_hz within {span}")
    _, cin, rin, rf, cf = best
    parts = _parts(name, Rin=rin, Cin=cin, Rf=rf, Cf=cf)

    def realize(v):
        return {"in": -v["Rf"] * v["Cin"] * S_ / ((1 + S_ * v["Rin"] * v["Cin"]) * (1 + S_ * v["Rf"] * v["Cf"]))}

    def gains(v):
        return [Gain("Td = Rf Cin", td, v["Rf"] * v["Cin"], "s"),
                Gain("f_d = 1/(2 pi Rin Cin)", wd / (2 * math.pi), 1 / (2 * math.pi * v["Rin"] * v["Cin"]), "Hz"),
                Gain("f_f = 1/(2 pi Rf Cf)", wf / (2 * math.pi), 1 / (2 * math.pi * v["Rf"] * v["Cf"]), "Hz")]

    ideal = {"in": -td * S_ / ((1 + S_ / wd) * (1 + S_ / wf))}
    return Block(name, title, ("in",), "out", parts,
                 ("Rin in a {Rin}", "Cin a n {Cin}", "Rf n out {Rf}", "Cf n out {Cf}", "X1 0 n out OPAMP"),
                 ideal, realize, gains)


def inverting_summer(name: str, title: str, inputs: tuple[str, ...], weights: list[float],
                     lowpass: float | None = None, cs: CircuitSpec | None = None) -> Block:
    """out = -(sum w_i in_i) [/(1 + s tc)]; weights > 0; equal weights of 1 share one resistor value."""
    if all(w == 1.0 for w in weights) and lowpass is None:
        r = nearest(RESISTORS, (cs or CircuitSpec()).unity_resistor)
        rf, rins = r, [r] * len(weights)
        cf = None
    elif lowpass is not None and all(w == 1.0 for w in weights):
        rf, cf = pick_rc(lowpass, (10e3, 200e3))
        rins = [rf] * len(weights)
    else:
        rf, rins = pick_ratio(weights)
        cf = None if lowpass is None else nearest(CAPACITORS, lowpass / rf)
    vals = {f"R{i + 1}": r for i, r in enumerate(rins)}
    vals["Rf"] = rf
    if cf is not None:
        vals["Cf"] = cf
    parts = _parts(name, **vals)
    lines = [f"R{i + 1} {inp} n {{R{i + 1}}}" for i, inp in enumerate(inputs)] + ["Rf n out {Rf}"]
    if cf is not None:
        lines.append("Cf n out {Cf}")
    lines.append("X1 0 n out OPAMP")

    def realize(v):
        lp = control.tf([1.0], [1.0]) if "Cf" not in v else _lp(v["Rf"] * v["Cf"])
        return {inp: -v["Rf"] / v[f"R{i + 1}"] * lp for i, inp in enumerate(inputs)}

    def gains(v):
        g = [Gain(f"weight {inp}", -w, -v["Rf"] / v[f"R{i + 1}"], "V/V") for i, (inp, w) in
             enumerate(zip(inputs, weights))]
        if "Cf" in v:
            g.append(Gain("time constant Rf Cf", lowpass, v["Rf"] * v["Cf"], "s"))
        return g

    lp = control.tf([1.0], [1.0]) if lowpass is None else _lp(lowpass)
    ideal = {inp: -w * lp for inp, w in zip(inputs, weights)}
    return Block(name, title, inputs, "out", parts, tuple(lines), ideal, realize, gains)


@dataclass(frozen=True)
class Scales:
    """Volt scalings of the realization (see module docstring)."""

    S: float        # sensor sensitivity [V/m]
    Td: float       # differentiator time scale [s]
    Tp: float       # phi scale [s^2]: phin = -S Tp phi


def scales(plant: PlantParams, cs: CircuitSpec) -> Scales:
    td = cs.diff_time_scale
    return Scales(plant.sensor.sensitivity, td, td * td)


def controller_blocks(plant: PlantParams, gains: SmcDobGains, cs: CircuitSpec = CircuitSpec()) -> list[Block]:
    """Every op-amp block of the controller and observer, sized from the law's gains (a new list of the same
    frozen blocks for the same arguments: sizing them takes ~16 ms, a run's analog simulations share them)."""
    return list(_sized_blocks(plant, gains, cs))


@functools.lru_cache(maxsize=32)
def _sized_blocks(plant: PlantParams, gains: SmcDobGains, cs: CircuitSpec) -> tuple[Block, ...]:
    sc = scales(plant, cs)
    G = gains
    w_phi = [G.D * G.C * sc.Tp, (G.D + G.C) * sc.Tp / sc.Td, sc.Tp / (sc.Td * sc.Td)]
    k_volt = G.K / (sc.S * sc.Tp)           # K in V per (V/s^2) of sensor signal, phi scale Tp
    k_dob = G.K_obs / (sc.S * sc.Td * sc.Td)    # m/T_N in the same units, on x'' = Td^2 S x''
    return (
        subtractor(cs),
        differentiator("diff_e1", "first differentiator of e", G, cs),
        differentiator("diff_e2", "second differentiator of e", G, cs),
        inverting_summer("inv_e1", "unity inverter of the first derivative of e", ("in",), [1.0], cs=cs),
        inverting_summer("phi_summer", "phi summer D C e + (D + C) e' + e''", ("e", "e1", "e2"), w_phi),
        inverting_summer("gain_k", "gain K = (G B)^-1 on phi", ("in",), [k_volt]),
        inverting_summer("smc_summer", "u_smc = u_tilde + K phi (inverting)", ("kphi", "ut"), [1.0, 1.0], cs=cs),
        inverting_summer("tau_filter", "tau filter u_tilde = u_smc/(tau s + 1)", ("in",), [1.0],
                         lowpass=G.tau, cs=cs),
        differentiator("diff_x1", "first differentiator of x", G, cs),
        differentiator("diff_x2", "second differentiator of x", G, cs),
        inverting_summer("dob_scale", "observer scaling m/T_N on x''", ("in",), [k_dob]),
        inverting_summer("dob_filter", "observer summation with u and first-order g/(s+g)", ("u", "mx"),
                         [1.0, 1.0], lowpass=1 / G.g, cs=cs),
        inverting_summer("output_summer", "output summer u = u_smc + u_hat", ("usmcn", "uhn"), [1.0, 1.0], cs=cs),
    )


#: (block, {block input: controller node}, output node) - the wiring of Fig. 2 + Fig. 4.
WIRING = {
    "subtractor": ({"xd": "xd", "xm": "xm"}, "e"),
    "diff_e1": ({"in": "e"}, "e1n"),
    "diff_e2": ({"in": "e1n"}, "e2"),
    "inv_e1": ({"in": "e1n"}, "e1"),
    "phi_summer": ({"e": "e", "e1": "e1", "e2": "e2"}, "phin"),
    "gain_k": ({"in": "phin"}, "kphi"),
    "smc_summer": ({"kphi": "kphi", "ut": "ut"}, "usmcn"),
    "tau_filter": ({"in": "usmcn"}, "ut"),
    "diff_x1": ({"in": "xm"}, "x1n"),
    "diff_x2": ({"in": "x1n"}, "x2"),
    "dob_scale": ({"in": "x2"}, "mx"),
    "dob_filter": ({"u": "u", "mx": "mx"}, "uhn"),
    "output_summer": ({"usmcn": "usmcn", "uhn": "uhn"}, "u"),
}
