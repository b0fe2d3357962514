"""`piezo-smc verify`: bill of materials, an ngspice `.ac` per block against its ideal
transfer function, and a seeded Monte Carlo over component tolerances.

Band and tolerances (`BAND_HZ`, `TOL_MAG`, `TOL_DEG`): the control band is 1 Hz
to 2 kHz (it holds the loop's poles, 300-700 Hz, and the observer's 2 kHz); a
block passes if, at every frequency of the band, its simulated response H
satisfies |H/H_ideal - 1| <= TOL_MAG and |arg(H/H_ideal)| <= TOL_DEG. The ideal
TF is the law's block with the design gains (the differentiators' explicit
feedback pole included, see circuits/blocks.py). TOL_MAG = 1 % covers the
E96/E12 rounding of the gains (worst in-band BOM error 0.53 %, phi summer;
the RC-pole roundings of 0.6-1.3 % move poles far outside the band or, for
tau, change |H| by < 0.2 %); TOL_DEG = 1 deg is the TL07x differentiator's
finite-GBW lag at the band edge, f NG/GBW = 2 kHz * 26 / 3 MHz = 1 deg
(measured 0.08 deg: the closed-loop pole is set by the noise gain at f, not its HF value).

A board's block quantities (`Block.gains`) are each held to what the loop sees of them
(`quantity_tolerance`, up to `LOOP_TOP_HZ`); a block beyond it is at fault, and `verify` fails.
Every value is checked against its E-series (`off_series`: a warning, not a failure).
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.blocks import Block, CircuitSpec, controller_blocks
from piezo_smc.circuits.bom import block_label, designators, differences, eng
from piezo_smc.circuits.opamps import BOARD_OPAMP, OPAMPS
from piezo_smc.circuits.parts import Board, draw_values, shipped_board
from piezo_smc.circuits.plant_circuit import hv_amp_subckt, strain_gauge_subckt
from piezo_smc.circuits.sizing import E12, E96
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

BAND_HZ = (1.0, 2.0e3)
POINTS_PER_DECADE = 10
TOL_MAG = 0.01
TOL_DEG = 1.0
#: The highest frequency at which the loop reads a block's response [Hz]: the loop gain's phase crossovers,
#: where its gain margins are read, sit at 5-20 kHz (circuit and ideal law, both brackets).
LOOP_TOP_HZ = 20e3

__all__ = ["verify", "OPAMPS", "ac_check", "ac_netlist", "BAND_HZ", "TOL_MAG", "TOL_DEG"]


@dataclass(frozen=True)
class AcResult:
    block: str
    input: str
    mag_err: float      # worst |H/H_ideal - 1| in band
    phase_err: float    # worst |arg(H/H_ideal)| in band [deg]

    @property
    def ok(self) -> bool:
        return self.mag_err <= TOL_MAG and self.phase_err <= TOL_DEG


def ac_netlist(block: Block, opamp_name: str, names: dict[str, str] | None = None) -> str:
    """An .ac bench: one copy of `block` per input, that input driven with ac 1, the others grounded;
    `names`: the elements' names (`Block.subckt`)."""
    oa = resolve_opamp(opamp_name)
    lines = [f"* .ac bench of {block.name}: {block.title}", oa.subckt(), block.subckt(oa.subckt_name, names=names)]
    for inp in block.inputs:
        nodes = [f"{inp}_{i}" if i == inp else "0" for i in block.inputs]
        lines.append(f"V{inp} {inp}_{inp} 0 dc 0 ac 1")
        lines.append(f"X{inp} {' '.join(nodes)} out_{inp} {block.name}")
    lines.append(f".ac dec {POINTS_PER_DECADE} {BAND_HZ[0]:g} {BAND_HZ[1]:g}")
    return "\n".join(lines)


def _compare(name, inputs, ideal, vec) -> list[AcResult]:
    f = vec["frequency"].real
    out = []
    for inp in inputs:
        h = vec[f"v(out_{inp})"]
        hi = np.array([complex(ideal[inp](2j * math.pi * fk)) for fk in f])
        r = h / hi
        out.append(AcResult(name, inp, float(np.max(np.abs(r - 1))), float(np.max(np.abs(np.degrees(np.angle(r)))))))
    return out


def ac_check(block: Block, opamp_name: str) -> list[AcResult]:
    """Simulate `block`'s bench and compare with its ideal TFs over `BAND_HZ`."""
    vec = ngspice.run(ac_netlist(block, opamp_name), ["frequency"] + [f"v(out_{i})" for i in block.inputs],
                      deck=f"{block.name}.ac")
    return _compare(block.name, block.inputs, block.ideal, vec)


def block_checks(blocks: list[Block], opamp_name: str) -> list[AcResult]:
    """`ac_check` of every block; an operating point that fails is an `ngspice.OperatingPointError` naming
    the block and its op-amp ('tau_filter (XU4A, U4): ...')."""
    results = []
    for b in blocks:
        try:
            results += ac_check(b, opamp_name)
        except ngspice.OperatingPointError as exc:
            raise ngspice.OperatingPointError(block_label(b.name, blocks, opamp_name), exc.words) from None
    return results


def plant_ac_checks(plant: PlantParams) -> list[AcResult]:
    """HV amplifier and strain-gauge amplifier (behavioural) against their first-order TFs."""
    import control
    a, n = plant.amplifier, plant.sensor
    wa, ws = 2 * math.pi * a.bandwidth_hz, 2 * math.pi * n.bandwidth_hz
    text = "\n".join([
        "* .ac bench of the HV amplifier and the strain-gauge amplifier",
        hv_amp_subckt(plant), strain_gauge_subckt(plant),
        "Vu u 0 dc 0 ac 1", "Xhv u out_u vd hv_amp",
        "Vx x 0 dc 0 ac 1", "Xsg x out_x strain_gauge",
        f".ac dec {POINTS_PER_DECADE} {BAND_HZ[0]:g} {BAND_HZ[1]:g}"])
    vec = ngspice.run(text, ["frequency", "v(out_u)", "v(out_x)"], deck="plant_amplifiers.ac")
    hv = _compare("hv_amplifier", ["u"], {"u": control.tf([a.gain * wa], [1, wa])}, vec)
    sg = _compare("strain_gauge", ["x"], {"x": control.tf([n.sensitivity * 1e-6 * ws], [1, ws])}, vec)
    return hv + sg


def monte_carlo(blocks: list[Block], n: int, seed: int, board: Board
                ) -> dict[str, list[tuple[str, float, float, float, float]]]:
    """Per block and BOM quantity: (quantity, mean, std, min, max) of the relative error [1] over `n`
    draws of `board` (its tolerances, distributions and matched groups)."""
    rng = np.random.default_rng(seed)
    samples: dict[str, list] = {b.name: [] for b in blocks}
    for _ in range(n):
        vals = draw_values(board, rng)
        for b in blocks:
            samples[b.name].append([g.realized / g.target - 1 for g in b.gains(vals[b.name])])
    out = {}
    for b in blocks:
        arr = np.array(samples[b.name])
        out[b.name] = [(g.quantity, float(arr[:, i].mean()), float(arr[:, i].std()), float(arr[:, i].min()),
                        float(arr[:, i].max())) for i, g in enumerate(b.bom())]
    return out


def print_bom(blocks: list[Block], board: Board, out: TextIO) -> None:
    refs = designators(blocks)
    print(f"Bill of materials ({board.source}; tolerances, distributions and matched groups: bom.csv)", file=out)
    n_r = n_c = 0
    for b in blocks:
        parts = ", ".join(f"{refs[(b.name, p.ref)]}={eng(p.value, 'ohm' if p.kind == 'R' else 'F')}" for p in b.parts)
        n_r += sum(p.kind == "R" for p in b.parts)
        n_c += sum(p.kind == "C" for p in b.parts)
        print(f"  {b.name:14s} {parts}", file=out)
        for g in b.bom():
            print(f"  {'':14s}   {g.quantity:24s} target {g.target:+.6g} realized {g.realized:+.6g} {g.unit:4s} "
                  f"error {100 * g.error:+.3f} %", file=out)
    print(f"  totals: {len(blocks)} op-amps, {n_r} resistors, {n_c} capacitors", file=out)


def quantity_tolerance(quantity: str, target: float, unit: str) -> float:
    """[1] How far a block quantity may move before the loop sees `TOL_MAG` of its block's response: a gain
    (weight, Td) moves the response by its own error; a pole at f_p (a quantity in Hz, or a time constant
    at 1/(2 pi tau)) by e x/sqrt(1 + x^2) at x = f/f_p, largest at `LOOP_TOP_HZ` (the differentiator's
    second pole f_f at 200 kHz: 10 %; its f_d at 20 kHz: 1.4 %; the filters' ~1 kHz poles: ~1 %)."""
    if unit == "Hz":
        pole = target
    elif quantity.startswith("time constant"):
        pole = 1 / (2 * math.pi * target)
    else:
        return TOL_MAG
    x = LOOP_TOP_HZ / abs(pole)
    return TOL_MAG * math.sqrt(1 + x * x) / x


def realized_vs_designed(sized: list[Block], board: Board, out: TextIO) -> list[str]:
    """Print the parts of `board` that differ from the sizing and the block quantities they move;
    return the blocks whose quantities moved beyond their tolerance (`quantity_tolerance`, beside each)."""
    moved = differences(sized, board)
    if not moved:
        print("\nRealized vs designed: every part as sized", file=out)
        return []
    print(f"\nRealized vs designed ({board.source}): {len(moved)} part(s) off the sizing", file=out)
    print(f"  {'part':6s} {'block.ref':22s} {'designed':>12s} {'board':>12s} {'change':>9s}", file=out)
    for designator, block, ref, was, now in moved:
        unit = "ohm" if ref[0] == "R" else "F"
        print(f"  {designator:6s} {block + '.' + ref:22s} {eng(was, unit):>12s} {eng(now, unit):>12s} "
              f"{100 * (now / was - 1):+8.3f} %", file=out)
    faults = []
    for b in sized:
        if b.name not in {m[1] for m in moved}:
            continue
        for g in b.gains(board.values[b.name]):
            tol = quantity_tolerance(g.quantity, g.target, g.unit)
            flag = abs(g.error) > tol
            print(f"  {'':6s} {b.name:22s} {g.quantity:24s} target {g.target:+.6g} realized {g.realized:+.6g} "
                  f"{g.unit:4s} {100 * g.error:+.3f} % (tolerance {100 * tol:.3g} %)"
                  f"{'  <- FAULT: beyond its tolerance' if flag else ''}", file=out)
            if flag and b.name not in faults:
                faults.append(b.name)
    return faults


#: IEC 60063's E24 (the 5 % series; it holds E12 and E6), beside `circuits.sizing`'s E12 and E96.
E24 = (1.0, 1.1, 1.2, 1.3, 1.5, 1.6, 1.8, 2.0, 2.2, 2.4, 2.7, 3.0, 3.3, 3.6, 3.9, 4.3, 4.7, 5.1, 5.6, 6.2, 6.8, 7.5,
       8.2, 9.1)
#: The E-series a part's value is checked against: the one its series text names, else the kind's own
#: (`circuits.parts.SERIES`: R E96, C E12).
E_SERIES = {"E12": E12, "E24": E24, "E96": E96}
DEFAULT_SERIES = {"R": "E96", "C": "E12"}


def in_series(value: float, series: tuple[float, ...]) -> bool:
    """True when `value` [ohm] or [F] is a decade multiple of a member of `series` (to 3 significant digits)."""
    mantissa = value / 10 ** math.floor(math.log10(value))
    return any(abs(mantissa / m - 1) < 5e-4 or abs(mantissa / (10 * m) - 1) < 5e-4 for m in series)


def off_series(blocks: list[Block], board: Board) -> list[str]:
    """A warning line per part of `board` whose value is in no E-series of its kind (`E_SERIES`), with the
    nearest values that are (7.0 kohm: not E96, nearest 6.98 kohm and 7.15 kohm)."""
    refs = designators(blocks)
    out = []
    for b in blocks:
        for p in b.parts:
            spec, value = board.specs[(b.name, p.ref)], board.values[b.name][p.ref]
            name = next((k for k in E_SERIES if re.search(rf"\b{k}\b", spec.series)), DEFAULT_SERIES[p.kind])
            if in_series(value, E_SERIES[name]):
                continue
            decade = 10 ** math.floor(math.log10(value))
            grid = [m * decade * f for f in (0.1, 1, 10) for m in E_SERIES[name]]
            below, above = max(v for v in grid if v < value), min(v for v in grid if v > value)
            unit = "ohm" if p.kind == "R" else "F"
            out.append(f"warning: {refs[(b.name, p.ref)]} ({b.name}.{p.ref}) {eng(value, unit)} is not an {name} value "
                       f"(nearest {eng(below, unit)}, {eng(above, unit)}): a part you can order?")
    return out


def verify(plant: PlantParams = PlantParams(), spec: DesignSpec = DesignSpec(), opamp: str = BOARD_OPAMP,
           monte_carlo: int = 0, seed: int = 1, out: TextIO | None = None,
           circuit: CircuitSpec = CircuitSpec(), board: Board | None = None) -> bool:
    """Print BOM, the realized-vs-designed table, per-block .ac table and (if `monte_carlo` > 0) the parts'
    spread of `board` (default: the shipped one), an E-series warning per value off its series; True when no
    block is at fault (every input's .ac and every quantity within its tolerance). (The closed loop built from drawn
    parts: `compare.run.verification`.) `out` defaults to the current sys.stdout."""
    out = sys.stdout if out is None else out
    resolve_opamp(opamp)          # a ValueError names the known models, or what is wrong with a vendor file
    sized = controller_blocks(plant, design(plant, spec), circuit)
    board = board or shipped_board(sized)
    blocks = board.blocks(sized)
    print_bom(blocks, board, out)
    faults = realized_vs_designed(sized, board, out)
    print(f"\n.ac per block, ngspice {ngspice.version()}, op-amp {opamp}: band {BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz, "
          f"tolerance |H/H_ideal - 1| <= {100 * TOL_MAG:g} % (complex), |arg(H/H_ideal)| <= {TOL_DEG:g} deg", file=out)
    results = block_checks(blocks, opamp) + plant_ac_checks(plant)
    print(f"  {'block':14s} {'input':6s} {'|H/Hi-1| %':>10s} {'phase deg':>10s}  result", file=out)
    for r in results:
        print(f"  {r.block:14s} {r.input:6s} {100 * r.mag_err:10.4f} {r.phase_err:10.4f}  {'ok' if r.ok else 'FAIL'}",
              file=out)
    failed = list(dict.fromkeys(r.block for r in results if not r.ok))
    if monte_carlo:
        mc = globals()["monte_carlo"](blocks, monte_carlo, seed, board)
        print(f"\nMonte Carlo of the parts: {monte_carlo} samples, seed {seed}, the board's tolerances; relative "
              "error of each block quantity", file=out)
        print(f"  {'block':14s} {'quantity':24s} {'mean %':>8s} {'std %':>8s} {'min %':>8s} {'max %':>8s}", file=out)
        for name, rows in mc.items():
            for q, mean, std, lo, hi in rows:
                print(f"  {name:14s} {q:24s} {100 * mean:8.3f} {100 * std:8.3f} {100 * lo:8.3f} {100 * hi:8.3f}",
                      file=out)
    for line in off_series(blocks, board):
        print(line, file=out)
    at_fault = list(dict.fromkeys(failed + faults))
    print(f"\nblocks: {'PASS' if not at_fault else 'FAIL'} ({sum(r.ok for r in results)}/{len(results)} block inputs "
          f"within tolerance, {len(faults)} block(s) with a quantity beyond its tolerance)", file=out)
    refs = designators(sized)
    for name in at_fault:
        parts = [f"{refs[(name, ref)]} ({ref} {100 * (now / was - 1):+.2f} %)"
                 for _, blk, ref, was, now in differences(sized, board) if blk == name]
        print(f"block at fault (a failure): {name}" + (f", from {', '.join(parts)}" if parts else " (as sized)"),
              file=out)
    return not at_fault
