"""Drawn parts for the closed-loop Monte Carlo and the worst-case corners, and the loop they build.

A `Draw` holds every R and C of every block, drawn from a `circuits.parts.Board` (each part's
tolerance and distribution, matched groups as one common factor and a small ratio spread) and,
per op-amp, a GBW and an input offset within the datasheet spread of the chosen model
(`circuits.opamps.SPREADS`, sources stated there; the ideal model and a vendor model's GBW do
not vary). `realized_poles` closes the loop built from the drawn parts' *realized block
transfer functions* (`Block.realize`, ideal op-amps, wired as `circuits.blocks.WIRING`) around
the linear plant of `laws.smc_dob.linear_plant` on a hysteresis bracket; the op-amps' GBW
enters the ngspice `.ac` and transients instead (`circuits.loop_gain`, `compare.run.verification`).

`part_sensitivities`: each part's effect per % on M_s and on the 1 Hz tracking error, in seconds, no draws.

Corners (`corners`), every part at an end of its range (an unmatched part at +-tolerance, a matched
network's member at +-half its ratio tolerance: the common factor cancels in its ratios), every
op-amp at its lowest GBW and its largest positive offset:
- the *M_s corner*: each part at the end that raises the peak sensitivity M_s of the realized loop
  (the sign of a +-range difference, worst bracket);
- the two *tracking corners*: each part at the end that makes the realized loop's 1 Hz tracking error
  |1 - T| (`tracking_error`, complex: gain and phase) largest to first order, from each part's
  finite-difference sensitivity (the best of 72 directions of the complex error, worst bracket), and
  from every part at its opposite end; each then refined by flipping one part at a time while the
  error grows (it is not linear in the PI's and the observer's unity positive-feedback pairs): the
  largest pp error the parts allow on a slow reference, as far as this search finds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from piezo_smc.circuits.blocks import WIRING, Block
from piezo_smc.circuits.opamps import SPREADS
from piezo_smc.circuits.parts import Board, draw_values
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.smc_dob import linear_plant
from piezo_smc.plants.pea import PlantParams

#: Frequencies of the realized loop's sensitivity peak search [Hz] (the crossovers sit at 2-4 kHz).
MS_GRID_HZ = np.logspace(1, 5, 300)


@dataclass(frozen=True)
class Draw:
    """One set of parts. values: block -> part -> [ohm] or [F]; gbw: block -> [Hz]; offset: block -> [V]."""

    label: str
    values: dict[str, dict[str, float]]
    gbw: dict[str, float] = field(default_factory=dict)
    offset: dict[str, float] = field(default_factory=dict)

    def opamps(self, opamp_name: str) -> dict:
        """block -> its op-amp model with this draw's GBW and offset (empty for the ideal model)."""
        base = resolve_opamp(opamp_name)
        return {b: base.variant(f"{b}", self.gbw.get(b, getattr(base, "gbw", 0.0)), self.offset.get(b, 0.0))
                for b in self.values if b in self.gbw or b in self.offset}

    def deviations(self, blocks: list[Block]) -> list[tuple[str, str, float, float]]:
        """(block, part, drawn value, relative deviation [1]) of every part."""
        return [(b.name, p.ref, self.values[b.name][p.ref], self.values[b.name][p.ref] / p.value - 1)
                for b in blocks for p in b.parts]


def nominal(blocks: list[Block]) -> Draw:
    return Draw("nominal", {b.name: b.values() for b in blocks})


def draw_parts(blocks: list[Block], n: int, seed: int, board: Board, opamp_name: str) -> list[Draw]:
    """`n` seeded draws of `board`'s parts (and op-amp GBW/offset within `SPREADS[opamp_name]`)."""
    rng = np.random.default_rng(seed)
    spread = SPREADS.get(opamp_name) if ":" not in opamp_name else None
    typ_gbw = getattr(resolve_opamp(opamp_name), "gbw", math.nan)
    draws = []
    for k in range(n):
        values = draw_values(board, rng)
        gbw, offset = {}, {}
        for b in blocks if spread is not None else ():
            gbw[b.name] = typ_gbw * rng.uniform(*spread.gbw_range)
            offset[b.name] = float(np.clip(rng.normal(0, spread.offset_sigma), -spread.offset_max,
                                           spread.offset_max))
        draws.append(Draw(f"draw {k + 1}", values, gbw, offset))
    return draws


def realized_controller(blocks: list[Block], values: dict[str, dict[str, float]]) -> control.StateSpace:
    """The controller built from `values`' realized block TFs: inputs xd, xm [V], output u [V]."""
    systems = []
    for b in blocks:
        conn, out = WIRING[b.name]
        tfs = b.realize(values[b.name])
        parts = [control.ss(tfs[i]) for i in b.inputs]        # one SISO per input, summed (no slycot)
        n = [p.nstates for p in parts]
        A = np.zeros((sum(n), sum(n)))
        B = np.zeros((sum(n), len(parts)))
        C = np.zeros((1, sum(n)))
        k = 0
        for j, p in enumerate(parts):
            A[k:k + n[j], k:k + n[j]], B[k:k + n[j], j:j + 1], C[:, k:k + n[j]] = p.A, p.B, p.C
            k += n[j]
        D = np.array([[float(p.D[0, 0]) for p in parts]])
        systems.append(control.ss(A, B, C, D, inputs=[conn[i] for i in b.inputs], outputs=[out], name=b.name))
    return control.interconnect(systems, inplist=["xd", "xm"], outlist=["u"], inputs=["xd", "xm"], outputs=["u"],
                                name="realized")


def _plant_volts(plant: PlantParams, a: float) -> control.StateSpace:
    return control.ss(plant.sensor.sensitivity * linear_plant(plant, a), inputs=["u"], outputs=["xm"], name="plant")


def realized_poles(plant: PlantParams, blocks: list[Block], values: dict, a: float) -> np.ndarray:
    """Closed-loop poles [1/s] of the realized controller around the linear plant, hysteresis slope `a`."""
    ctl = realized_controller(blocks, values)
    loop = control.interconnect([ctl, _plant_volts(plant, a)], inplist=["xd"], outlist=["xm"])
    return np.asarray(control.poles(loop))


def realized_response(blocks: list[Block], values: dict, f: np.ndarray, source: str = "xm") -> np.ndarray:
    """u/`source` (j 2 pi f) [V/V] of the realized controller (the other input 0), solving the wiring's
    node equations frequency by frequency from the blocks' polynomials (no state space)."""
    s = 2j * math.pi * np.asarray(f, float)
    nodes = [WIRING[b.name][1] for b in blocks]
    index = {n: k for k, n in enumerate(nodes)}
    M = np.zeros((len(s), len(nodes), len(nodes)), complex)
    rhs = np.zeros((len(s), len(nodes)), complex)
    for b in blocks:
        conn, out = WIRING[b.name]
        for inp, tf in b.realize(values[b.name]).items():
            h = np.polyval(tf.num[0][0], s) / np.polyval(tf.den[0][0], s)
            src = conn[inp]
            if src == source:
                rhs[:, index[out]] += h
            elif src in index:
                M[:, index[out], index[src]] += h
    x = np.linalg.solve(np.eye(len(nodes))[None] - M, rhs[..., None])[..., 0]
    return x[:, index["u"]]


def _plant_response(plant: PlantParams, a: float, f: np.ndarray) -> np.ndarray:
    P = plant.sensor.sensitivity * linear_plant(plant, a)
    return np.asarray(P(2j * math.pi * f), complex).ravel()


def realized_ms(plant: PlantParams, blocks: list[Block], values: dict, slopes: tuple[float, ...]) -> float:
    """Peak sensitivity max |1/(1+L)| [1] of the realized loop on `MS_GRID_HZ`, worst of the
    hysteresis slopes `slopes`."""
    c = realized_response(blocks, values, MS_GRID_HZ)
    return max(float(np.max(1 / np.abs(1 - c * _plant_response(plant, a, MS_GRID_HZ)))) for a in slopes)


def tracking_error(plant: PlantParams, blocks: list[Block], values: dict, a: float = 0.0, f: float = 1.0) -> complex:
    """(x_d - x) / x_d = 1 - T(j 2 pi f) [1] of the realized closed loop (linear plant, hysteresis slope `a`):
    on a slow sine its modulus times the reference's pp is the pp error, its real part the gain error."""
    grid = np.array([f])
    P = _plant_response(plant, a, grid)
    T = P * realized_response(blocks, values, grid, "xd") / (1 - P * realized_response(blocks, values, grid))
    return complex(1 - T[0])


def gain_error_parts(plant: PlantParams, blocks: list[Block], values: dict, groups=(), top: int = 4) -> list[tuple]:
    """The `top` parts whose return to nominal moves |`tracking_error`| (a = 0, 1 Hz) most: (block, part,
    change [1]). A member of a matched group (`groups`: lists of (block, part)) returns to the group's common
    factor (the mean ratio of its members), not to nominal: its own mismatch is what it adds."""
    base = abs(tracking_error(plant, blocks, values))
    nominal_values = {b.name: b.values() for b in blocks}
    common = {}
    for members in groups:
        mean = float(np.mean([values[b][r] / nominal_values[b][r] for b, r in members]))
        common.update({m: mean for m in members})
    moves = []
    for b in blocks:
        for p in b.parts:
            back = {**values, b.name: {**values[b.name], p.ref: p.value * common.get((b.name, p.ref), 1.0)}}
            moves.append((b.name, p.ref, base - abs(tracking_error(plant, blocks, back))))
    return sorted(moves, key=lambda m: -abs(m[2]))[:top]


#: Directions of the complex tracking error that the tracking corners try [rad], and the passes of
#: one-part flips that refine them.
CORNER_ANGLES = np.linspace(0, 2 * np.pi, 72, endpoint=False)
CORNER_PASSES = 3


def part_range(board: Board, block: str, ref: str) -> float:
    """Half-width [1] of a part's range in the corners: its tolerance, or half its group's ratio tolerance."""
    s = board.specs[(block, ref)]
    return 0.5 * s.ratio if s.match else s.tolerance


def _extreme_opamps(blocks: list[Block], opamp_name: str) -> tuple[dict, dict]:
    spread = SPREADS.get(opamp_name) if ":" not in opamp_name else None
    if spread is None:
        return {}, {}
    typ = resolve_opamp(opamp_name).gbw
    return ({b.name: typ * spread.gbw_range[0] for b in blocks}, {b.name: spread.offset_max for b in blocks})


def corners(plant: PlantParams, blocks: list[Block], board: Board, opamp_name: str) -> list[Draw]:
    """The M_s corner and the two tracking corners of the module docstring, around `board`'s values."""
    base = board.values
    slopes = (0.0, plant.stage.bw_alpha)
    keys = [(b.name, p.ref) for b in blocks for p in b.parts]
    ms_corner: dict = {b.name: {} for b in blocks}
    sens = {a: [] for a in slopes}
    for blk, ref in keys:
        v, t = base[blk][ref], part_range(board, blk, ref)
        hi = {**base, blk: {**base[blk], ref: v * (1 + t)}}
        lo = {**base, blk: {**base[blk], ref: v * (1 - t)}}
        ms_corner[blk][ref] = v * (1 + t if realized_ms(plant, blocks, hi, slopes)
                                   >= realized_ms(plant, blocks, lo, slopes) else 1 - t)
        for a in slopes:
            sens[a].append(0.5 * (tracking_error(plant, blocks, hi, a) - tracking_error(plant, blocks, lo, a)))
    best = None                      # the signs that make |1 - T| largest to first order, worst bracket and direction
    for a in slopes:
        s_a, e0 = np.array(sens[a]), tracking_error(plant, blocks, base, a)
        for theta in CORNER_ANGLES:
            signs = np.where((s_a * np.exp(-1j * theta)).real >= 0, 1.0, -1.0)
            size = abs(e0 + np.sum(signs * s_a))
            if best is None or size > best[0]:
                best = (size, signs)

    def at(signs):
        out: dict = {b.name: {} for b in blocks}
        for (blk, ref), sg in zip(keys, signs):
            out[blk][ref] = base[blk][ref] * (1 + sg * part_range(board, blk, ref))
        return out

    def size(signs):
        return max(abs(tracking_error(plant, blocks, at(signs), a)) for a in slopes)

    def ascend(signs):
        """Flip one part at a time while that makes the error larger (the error is not linear in the
        unity-gain positive-feedback pairs of the PI and the observer)."""
        signs, now = signs.copy(), size(signs)
        for _ in range(CORNER_PASSES):
            better = False
            for k in range(len(signs)):
                signs[k] = -signs[k]
                trial = size(signs)
                if trial > now:
                    now, better = trial, True
                else:
                    signs[k] = -signs[k]
            if not better:
                break
        return signs

    gbw, offset = _extreme_opamps(blocks, opamp_name)
    return [Draw("M_s corner", ms_corner, gbw, offset), Draw("tracking corner +", at(ascend(best[1])), gbw, offset),
            Draw("tracking corner -", at(ascend(-best[1])), gbw, offset)]


#: Relative step of a part in `part_sensitivities` [1]: central differences over +-1 %.
SENSITIVITY_STEP = 0.01


@dataclass(frozen=True)
class PartSensitivity:
    """One part's effect on the realized loop per +1 % of its value: on M_s (worst bracket) [1/%], and the size
    of the change of the complex 1 Hz tracking error 1 - T (a = 0) [1/%] at the board's values and at its
    first-order tracking corner (every other part at the end of its range that makes |1 - T| largest)."""

    block: str
    part: str
    ms_per_pct: float
    tracking_per_pct: float
    tracking_per_pct_at_corner: float


def part_sensitivities(plant: PlantParams, blocks: list[Block], board: Board) -> list[PartSensitivity]:
    """`PartSensitivity` of every part of `board` (realized block TFs, no Monte Carlo, no ngspice). The corner is
    the first-order one of `corners` (its best of `CORNER_ANGLES`, a = 0, without the one-part flips): there a
    part of the PI's or the observer's unity positive-feedback pair sees its partner's mismatch, which its
    sensitivity at the board's own values (where the partner matches) does not show."""
    base = board.values
    slopes = (0.0, plant.stage.bw_alpha)
    keys = [(b.name, p.ref) for b in blocks for p in b.parts]

    def moved(values, blk, ref, factor):
        return {**values, blk: {**values[blk], ref: values[blk][ref] * factor}}

    def slope(values, blk, ref):
        hi, lo = moved(values, blk, ref, 1 + SENSITIVITY_STEP), moved(values, blk, ref, 1 - SENSITIVITY_STEP)
        return 0.5 * (tracking_error(plant, blocks, hi) - tracking_error(plant, blocks, lo))

    first = np.array([slope(base, blk, ref) for blk, ref in keys])
    e0 = tracking_error(plant, blocks, base)
    signs = max((np.where((first * np.exp(-1j * theta)).real >= 0, 1.0, -1.0) for theta in CORNER_ANGLES),
                key=lambda sg: abs(e0 + np.sum(sg * first * np.array([part_range(board, *k) for k in keys])
                                               / SENSITIVITY_STEP)))
    corner = {b: dict(v) for b, v in base.items()}
    for (blk, ref), sg in zip(keys, signs):
        corner[blk][ref] = base[blk][ref] * (1 + sg * part_range(board, blk, ref))
    out = []
    for k, (blk, ref) in enumerate(keys):
        ms = 0.5 * (realized_ms(plant, blocks, moved(base, blk, ref, 1 + SENSITIVITY_STEP), slopes)
                    - realized_ms(plant, blocks, moved(base, blk, ref, 1 - SENSITIVITY_STEP), slopes))
        out.append(PartSensitivity(blk, ref, ms / (100 * SENSITIVITY_STEP), abs(first[k]) / (100 * SENSITIVITY_STEP),
                                   abs(slope(corner, blk, ref)) / (100 * SENSITIVITY_STEP)))
    return out
