"""The assembled analog controller (Fig. 2 + Fig. 4) around the ngspice plant: closed-loop transient.

Inputs are sensor volts: ``xd = S x_d`` and ``xm = S (x_s + n)`` with the seeded
noise `plants.pea.noise_sequence`. In the PySpice run both come from external
voltage sources (``Vxd xd 0 external``, ``Vnz nz 0 external``) whose callbacks
evaluate the reference and the noise's C2 cubic at whatever time ngspice asks
(`circuits.ngspice.Table`, served by C callbacks, `circuits.native_sources`; ngspice asks
once per Newton iteration). They stay because ngspice-native sources of the same samples
are slower and less accurate (measured for issue 23, docs/analog.md "Native sources instead
of the callbacks"): a PWL voltage source or XSPICE ``filesource`` puts a breakpoint at every
knot, after which ngspice cuts its step (0.2 s of yannier-fig8: 162 000 time points with the
filesource against 32 500 with the callbacks); behavioural ``I=pwl(time, ...)`` sources set
none, but ngspice parses a pwl in a time quadratic in its length and evaluates every source
at every load, so the noisy fig8 took 8.6 CPU-s against 4.5 with the C callbacks (`make bench`),
at 1.32 nm from a converged run against 0.61 nm: two knots a noise sample, whose chords are off the
cubic by up to 33 % of the noise rms; 8 knots (3.3 %) match the callbacks' run to 0.6 nm at 4x the
sources (`simulate_analog`'s ``drive``, scripts/benchmark.py `native_drive`). The standalone decks of `netlists/` use ngspice's seeded ``trrandom``
instead (same rms; a different realization of the noise) or none.
"""

from __future__ import annotations

import math
import time as _time
from typing import Callable

import numpy as np

from piezo_smc.circuits import ngspice
from piezo_smc.circuits.blocks import WIRING, CircuitSpec, Block, controller_blocks, scales
from piezo_smc.circuits.bom import netlist_names
from piezo_smc.circuits.opamps import BOARD_OPAMP, LINEAR_REGION, OpAmp
from piezo_smc.circuits.plant_circuit import plant_subckt
from piezo_smc.circuits.vendor import resolve_opamp
from piezo_smc.laws.result import OUTPUT_STEP, TrackingResult, required_design, run_info
from piezo_smc.laws.smc_dob import DesignSpec, SmcDobGains, design
from piezo_smc.plants.pea import NOISE_RATE, PlantParams, noise_sequence, noise_values

#: Default transient max step [s] while the sensor noise is on: with noise the truncation-error
#: control sets most steps, and 20 us keeps max |x - x_converged| < 1 nm (docs/analog.md).
MAX_STEP = 20e-6
#: Max step [s] of a noisy run's noise-free start-up (before the noise onset): the loop forgets
#: the start-up's step errors (up to 7 nm at the triangle's corners) long before the window.
QUIET_MAX_STEP = 100e-6
#: The fine `max_step` applies from this long [s] before the noise onset (five quiet steps).
QUIET_MARGIN = 5 * QUIET_MAX_STEP
#: The noisy window's step safety factor [1] (`circuits.ngspice.run`'s ``step_safety``): after each accepted
#: point ngspice's proposed step (its truncation error's, with no margin) is taken at 0.8 of itself, the classical
#: safety factor of step-size control. On the noisy fig8 (seed 1, reltol 5e-4) 33 % of ngspice's points were
#: rejected and solved again; at 0.8, 16 %: 15 % fewer Newton iterations (9-16 % over the six Yannier figures), max
#: |x - x_converged| 0.61 -> 0.55 nm, every analog row within 0.22 nm (docs/analog.md "The step's safety factor").
#: Noise-free runs (no window) keep ngspice's own control.
STEP_SAFETY = 0.8
#: Accepted max steps [s]: below 0.1 us a 2 s run needs > 20 million points; above 1 ms the
#: step is coarser than the loop (300 Hz surface, 2 kHz observer) and the reference.
MAX_STEP_RANGE = (1e-7, 1e-3)


def tran_options(reltol: float) -> str:
    """The closed-loop transient's `.options` line at `reltol` (chgtol the same)."""
    if not (isinstance(reltol, (int, float)) and 1e-7 <= reltol <= 1e-2):
        raise ValueError(f"reltol must be a number in [1e-7, 1e-2], got {reltol!r}")
    text = np.format_float_scientific(reltol, trim="-", exp_digits=1)          # 5e-4, 1e-3
    return f".options reltol={text} chgtol={text}"


#: ngspice tolerances of the closed-loop transient. 5e-4 (since 0.4, paid for by the linear twins):
#: the heartbeat's pp within 0.6 nm of a converged run (reltol 1e-5, 1 us) on seed 1, where 1e-3 read
#: 3.4 nm high on the steep QRS waves (docs/analog.md); 1.4x the points and CPU of 1e-3. An experiment may
#: set its own (`compare.cases.experiments.Experiment.reltol`, by the rule of scripts/bench_reltol.py).
TRAN_OPTIONS = tran_options(5e-4)

#: ngspice's current tolerance of a deck with ideal op-amps (each a VCVS of gain 1e8, `circuits.opamps`): at the
#: default abstol, 1e-12 A, Newton holds their output branch currents (0.1-1 mA) to ~1e-9 of themselves and needs
#: 3.1 iterations a point instead of 2.5. 1e-10 A (1e-7 of the currents, far below reltol) is the smallest decade
#: that drops them: fig8's ideal op-amps variant (seed 1) 466 568 -> 365 930 iterations, max |x - x_converged|
#: 1.38 -> 1.55 nm (docs/analog.md "The ideal op-amps' current tolerance"). The TL07x deck does not move (abstol
#: 1e-9: 548 847 -> 548 765 iterations, the same pp to 0.001 nm): its currents converge in two iterations anyway.
IDEAL_OPTIONS = ".options abstol=1e-10"

Reference = Callable[[np.ndarray], np.ndarray]


def controller_netlist(blocks: list[Block], opamp_name: str, values: dict[str, dict[str, float]] | None = None,
                       opamps: dict | None = None, linear: bool = False, observer: bool = True) -> str:
    """Op-amp model, every block's subcircuit and ``smc_dob xd xm u`` wiring them.

    `observer` False: the observer disconnected, the output summer's u_hat input (node ``uhn``) tied to
    ground instead, so it sums zero and u = u_smc (the observer's blocks stay, driving nothing).
    `values` (block -> part -> value) and `opamps` (block -> op-amp model) replace the sized
    parts and the one op-amp model per block (Monte Carlo draws, `circuits.montecarlo`). Elements are
    named by the BOM's designators (`circuits.bom.netlist_names`: R5, XU1A); `linear`: every op-amp as
    its `OpAmp.linear()` twin."""
    oa = resolve_opamp(opamp_name)
    models = {b.name: (opamps or {}).get(b.name, oa) for b in blocks}
    if linear:
        oa = oa.linear()
        models = {k: m.linear() for k, m in models.items()}
    text = [oa.subckt()] + [m.subckt() for m in dict.fromkeys(models.values()) if m is not oa]
    names = netlist_names(blocks, opamp_name)
    for b in blocks:
        text.append(b.subckt(models[b.name].subckt_name, (values or {}).get(b.name), names[b.name]))
    text.append(".subckt smc_dob xd xm u")
    text.append("* Fig. 2 controller + Fig. 4 observer; node signs in circuits/blocks.py")
    for b in blocks:
        conn, out = WIRING[b.name]
        if not observer and b.name == OBSERVER_SUM[0]:
            conn = {**conn, OBSERVER_SUM[1]: "0"}
        text.append(f"X{b.name} {' '.join(conn[i] for i in b.inputs)} {out} {b.name}")
    text.append(".ends")
    return "\n".join(text)


#: (block, input) where the observer's estimate enters the control: what "observer off" grounds.
OBSERVER_SUM = ("output_summer", "uhn")


def closed_loop_netlist(plant: PlantParams, gains: SmcDobGains, opamp_name: str, duration: float,
                        max_step: float, source: str, cs: CircuitSpec = CircuitSpec(),
                        tran_options: str = TRAN_OPTIONS, title: str = "piezo-smc analog closed loop",
                        values: dict | None = None, opamps: dict | None = None, linear: bool = False,
                        load: bool = False, observer: bool = True, blocks: list[Block] | None = None) -> str:
    """The full closed-loop deck (without .control). `source` is the lines driving nodes xd and nz (and
    ``fext``, the load force [N] as volts, with `load`); `values`, `opamps`: drawn parts and op-amps per block
    (`controller_netlist`); `linear`: the op-amps' and the HV amplifier's linear twins (`simulate_analog`
    checks that the run stayed linear); `observer` False: the observer disconnected (`controller_netlist`);
    `blocks`: ``controller_blocks(plant, gains, cs)`` when the caller has made them (sized again otherwise)."""
    blocks = controller_blocks(plant, gains, cs) if blocks is None else blocks
    return "\n".join([
        f"* {title}",
        controller_netlist(blocks, opamp_name, values, opamps, linear, observer),
        plant_subckt(plant, linear, load),
        source,
        "Xplant u xs xum fext pea_plant" if load else "Xplant u xs xum pea_plant",
        "Exm xm xs nz 0 1",
        "Xctl xd xm u smc_dob",
        tran_options,
        f".tran {max_step:.6g} {duration:.6g} 0 {max_step:.6g} uic",
    ])


EXTERNAL_SOURCES = "Vxd xd 0 external\nVnz nz 0 external"


def breakpoints(times: list[float]) -> str:
    """A dummy PWL source with a corner at each of `times` [s]: ngspice steps onto every corner, so a
    reference's kinks (a triangle's turns, which the external source cannot announce) are not stepped
    over (noise-free fig10 at 20 us: 2.4 nm off a converged run without, 0.15 nm with)."""
    if not times:
        return ""
    points = " ".join(f"{t:.9g} {k % 2}" for k, t in enumerate([0.0, *times]))
    return f"\nVbrk brk 0 PWL({points})\nRbrk brk 0 1"


def _opamp_nodes(block: Block) -> tuple[str, str]:
    """(non-inverting, inverting) input nodes of the block's op-amp X1, inside the block ("0": ground)."""
    line = next(ln for ln in block.lines if "OPAMP" in ln)
    return tuple(line.split()[1:3])


def _stage(block: Block, names: dict[str, dict[str, str]]) -> str:
    """The vector of the op-amp's internal stage node v(n1) in block `block` (its element named as in the BOM)."""
    return f"v(xctl.x{block.name}.{names[block.name]['X1'].lower()}.n1)"


def _probes(blocks: list[Block], names: dict[str, dict[str, str]], models: dict[str, OpAmp]) -> list[str]:
    """The vectors `linear_violations` reads: each op-amp's v(n1) and inputs (an ideal op-amp has neither rails
    nor an input stage: none), the HV amplifier's v' ."""
    out = ["v(xplant.vdot)"]
    for b in blocks:
        if models[b.name].name == "ideal":
            continue
        out.append(_stage(b, names))
        out += [f"v(xctl.x{b.name}.{n})" for n in _opamp_nodes(b) if n != "0"]
    return out


def linear_violations(vec: dict[str, np.ndarray], blocks: list[Block], models: dict[str, OpAmp],
                      plant: PlantParams, names: dict[str, dict[str, str]]) -> list[str]:
    """Why a run of the linear twins is not the nonlinear circuit's (empty: it is), from its trace:
    an op-amp's v(n1) within `LINEAR_REGION`'s margin of a rail, or its tanh argument past the limit;
    the HV amplifier's G u past a rail or |v'| past the slew rate."""
    out = []
    margin, limit = LINEAR_REGION["rail_margin"], LINEAR_REGION["tanh_limit"]
    for b in blocks:
        m = models[b.name]
        if m.name == "ideal":                          # no rails, no input stage: linear everywhere
            continue
        v1 = vec[_stage(b, names)]
        if v1.max() > m.rail_high - margin or v1.min() < m.rail_low + margin:
            out.append(f"{b.name}'s op-amp output at {v1.max():.3g}/{v1.min():.3g} V, within {margin:g} V of a rail")
        p, n = (np.zeros_like(v1) if x == "0" else vec[f"v(xctl.x{b.name}.{x})"] for x in _opamp_nodes(b))
        x = float(np.max(np.abs(p - n + m.offset))) * m.tanh_scale
        if x > limit:
            out.append(f"{b.name}'s op-amp input stage at tanh argument {x:.3g} (linear to 0.1 % below {limit:g})")
    a = plant.amplifier
    drive = a.gain * vec["v(u)"]
    if drive.max() > a.rail_high or drive.min() < a.rail_low:
        out.append(f"the HV amplifier's drive {drive.min():.4g}..{drive.max():.4g} V past its rails")
    if np.max(np.abs(vec["v(xplant.vdot)"])) > a.slew_rate:
        out.append(f"the HV amplifier's slew {np.max(np.abs(vec['v(xplant.vdot)'])):.4g} V/s past {a.slew_rate:g}")
    return out


#: The controller's internal nodes a run can return (`simulate_analog`'s ``nodes``): every block's op-amp output,
#: in sensor volts with the signs of `circuits.blocks` (``u`` is the control itself).
NODES = tuple(out for _, out in WIRING.values() if out != "u")


def node_signals(vec: dict[str, np.ndarray], at, plant: PlantParams, circuit: CircuitSpec) -> tuple[dict, dict]:
    """(signals, units) of a run's internal nodes (`NODES`, saved as ``v(xctl.NODE)``) on the output grid (`at`
    interpolates): each op-amp output ``v(NODE)`` [V], and in the law's terms ``phi`` = -v(phin) / (S Tp)
    [m/s^2] (the sliding variable's D C e + (D + C) e' + e''), ``u_smc`` = -v(usmcn) [V] and the observer's
    estimate ``u_hat`` = -v(uhn) [V]."""
    signals = {f"v({n})": at(vec[f"v(xctl.{n})"]) for n in NODES}
    sc = scales(plant, circuit)
    signals.update(phi=-signals["v(phin)"] / (sc.S * sc.Tp), u_smc=-signals["v(usmcn)"], u_hat=-signals["v(uhn)"])
    units = {name: "V" for name in signals}
    units["phi"] = "m/s^2"
    return signals, units


def simulate_analog(reference: Reference, duration: float, plant: PlantParams = PlantParams(),
                    spec: DesignSpec | None = None, *, opamp: str = BOARD_OPAMP,
                    max_step: float = MAX_STEP, circuit: CircuitSpec = CircuitSpec(),
                    tran_options: str = TRAN_OPTIONS, smooth_noise: bool = True,
                    quiet_max_step: float = QUIET_MAX_STEP,
                    values: dict | None = None, opamps: dict | None = None,
                    stages: str = "auto", drive: str | None = None, nodes: bool = False,
                    load: Reference | None = None, observer: bool = True,
                    step_safety: float = STEP_SAFETY) -> TrackingResult:
    """Closed loop of the op-amp controller and the behavioural plant in ngspice, from rest.

    reference : callable  t [s] -> x_d [m];  duration [s];  spec : the design figures, required
        (the frozen board's: `piezo_smc.design('analog')`; nothing is re-chosen or checked here);
    opamp : one of `OPAMPS`, or a vendor model ``FILE.lib:SUBCKT[:PINS]`` (`circuits.vendor`);
    max_step : transient max step [s]; in a noisy run only from `QUIET_MARGIN` before the noise
        onset (`SensorParams.noise_onset`) on, with max(`quiet_max_step`, max_step) before it.
        Traces on the `OUTPUT_STEP` grid from 0 to `duration`.
    tran_options, smooth_noise, quiet_max_step : solver options, the noise's interpolant (cubic;
        False: linear) and the start-up's max step, for convergence and speed studies
        (scripts/bench_analog.py, scripts/bench_noise.py); runs keep the defaults.
    values, opamps : drawn parts and op-amps per block (`controller_netlist`; default: as sized).
    drive : the lines that drive nodes xd and nz instead of the external sources (a benchmark's
        ngspice-native variant of the same reference and noise, scripts/benchmark.py); None: the runs'.
    stages : "auto" runs the op-amps and the HV amplifier as their linear twins first (~40 % less CPU)
        and keeps that run when the trace shows every one inside its linear region (`linear_violations`),
        else reruns with the nonlinear models and says why (metadata ``stages``); "nonlinear" runs
        those only. A vendor model is always run as it is.
    nodes : also return the controller's internal nodes as `signals` (`node_signals`: each op-amp's output,
        phi, u_smc, the observer's estimate u_hat): 15 traces, 18 MB more on a 1.5 s run
    load : t [s] -> the load force F_ext [N] on the stage, as the external source ``Vfx`` (node ``fext``) on the
        reference's grid, entering the stage's subcircuit (`circuits.plant_circuit`); its `kinks` (a step's
        corners) are breakpoints. None: none (the deck as before)
    observer : False disconnects the observer (`controller_netlist`)
    step_safety : the noisy window's step safety factor (`STEP_SAFETY`; 1: ngspice's own step control, as the
        converged runs of scripts/bench_reltol.py take it)
    """
    spec = required_design(spec, "simulate_analog")
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    lo, hi = MAX_STEP_RANGE
    if not (lo <= max_step <= hi):
        raise ValueError(f"max_step must be between {lo:g} and {hi:g} s, got {max_step!r}")
    resolve_opamp(opamp)          # a ValueError names the known models, or what is wrong with a vendor file
    gains = design(plant, spec)
    S = plant.sensor.sensitivity
    # reference on a grid 10x finer than the noise, so its interpolation error is < 1e-4 of pp at 200 Hz
    ref_rate = 10 * NOISE_RATE
    t_ref = np.arange(math.ceil(duration * ref_rate) + 2) / ref_rate
    noise = noise_sequence(plant.sensor, duration + 2 / NOISE_RATE, smooth=smooth_noise)
    sources = {"vxd": ngspice.Table(S * np.asarray(reference(t_ref), float), ref_rate),
               "vnz": ngspice.Table(S * noise, NOISE_RATE)}            # the noise's cubic table, in volts
    if load is not None:
        sources["vfx"] = ngspice.Table(np.asarray(load(t_ref), float), ref_rate)
    noisy_from = plant.sensor.noise_onset - QUIET_MARGIN if plant.sensor.noise_rms > 0 else math.inf
    quiet_step = max(quiet_max_step, max_step) if 0 < noisy_from < math.inf else max_step
    if stages not in ("auto", "nonlinear"):
        raise ValueError(f"stages must be 'auto' or 'nonlinear', got {stages!r}")
    deck = "closed_loop.cir (in memory; `piezo-smc netlists` writes its standalone twin)"
    blocks = controller_blocks(plant, gains, circuit)
    models = {b.name: (opamps or {}).get(b.name, resolve_opamp(opamp)) for b in blocks}
    linear = stages == "auto" and all(isinstance(m, OpAmp) for m in models.values())
    if any(getattr(m, "name", "") == "ideal" for m in models.values()):
        tran_options = f"{tran_options}\n{IDEAL_OPTIONS}"
    kinks = getattr(reference, "kinks", lambda d: [])(duration)
    if load is not None:
        kinks = sorted(set(kinks) | set(getattr(load, "kinks", lambda d: [])(duration)))
    corners = breakpoints(kinks)
    names = netlist_names(blocks, opamp)
    start = _time.perf_counter()
    for attempt in (True, False) if linear else (False,):
        lines = (drive or EXTERNAL_SOURCES) + ("" if load is None else "\nVfx fext 0 external") + corners
        text = closed_loop_netlist(plant, gains, opamp, duration, quiet_step, lines, circuit,
                                   tran_options, values=values, opamps=opamps, linear=attempt,
                                   load=load is not None, observer=observer, blocks=blocks)
        probes = (_probes(blocks, names, models) if attempt else []) + ([f"v(xctl.{n})" for n in NODES] if nodes else [])
        text += f"\n.save v(xs) v(xum) v(u) {' '.join(probes)}\n.end\n"
        stats: dict = {}
        try:
            vec = ngspice.run(text, ["time", "v(xs)", "v(xum)", "v(u)", *probes], deck=deck, sources=sources,
                              step_cap=(noisy_from, max_step), step_safety=step_safety, stats=stats)
        except ngspice.NgspiceError as exc:
            if not attempt:
                raise
            used = f"nonlinear models (the linear run failed: {str(exc).split(': ')[-1][:80]})"   # e.g. it diverged
            continue
        if not attempt:
            break
        outside = linear_violations(vec, blocks, models, plant, names)
        if not outside:
            used = "linear twins (every op-amp and the HV amplifier stayed in its linear region)"
            break
        used = f"nonlinear models (the linear run left the linear region: {outside[0]})"
    if not linear:
        used = "nonlinear models" if stages == "nonlinear" else "the vendor model as it is, the nonlinear HV amplifier"
    wall = _time.perf_counter() - start
    t = vec["time"]
    if t[-1] < duration * (1 - 1e-9):
        raise ngspice.NgspiceError(f"{deck}: ngspice stopped at t = {t[-1]:.6g} s of {duration:g} s")
    grid = np.arange(round(duration / OUTPUT_STEP) + 1) * OUTPUT_STEP
    grid = grid[grid <= t[-1] * (1 + 1e-9)]        # synchronized ngspice ends 1.1 delmin short of tstop

    def at(v):
        return np.interp(grid, t, v)

    # measured = x_s + n(t) as in the circuit (node xm), with n(t) evaluated on the grid exactly
    # (`plants.pea.noise_values`). Interpolating v(xm) between ngspice's time points would cut the
    # noise's extremes (which ngspice need not step on) and read the measured pp error low.
    n_grid = noise_values(noise, NOISE_RATE, grid)
    signals, units = node_signals(vec, at, plant, circuit) if nodes else ({}, {})
    return TrackingResult(
        time=grid, reference=np.asarray(reference(grid), float), position=at(vec["v(xum)"]) * 1e-6,
        measured=at(vec["v(xs)"]) / S + n_grid, control=at(vec["v(u)"]), signals=signals, units=units,
        info=run_info("analog", plant, spec, gains, f"{ngspice.solver_name()}, {used}", ("PySpice",),
                      ngspice=ngspice.version()),
        metadata={"realization": "analog", "solver": ngspice.solver_name(), "ngspice": ngspice.version(),
                  "opamp": opamp, "parts": "as sized" if values is None else "given (a board or a draw)",
                  "max_step_s": max_step, "quiet_max_step_s": quiet_step,
                  "fine_from_s": min(noisy_from, duration), "wall_s": wall, "time_points": int(len(t)),
                  "step_safety": step_safety if noisy_from < duration else 1.0, **stats,
                  "tran_options": tran_options, "stages": used, "noise": ("external source Vnz (noise_sequence's C2 cubic table)" if drive is None else "given sources")
                  + "; measured = v(xs) + noise_values",
                  "gains": gains.__dict__.copy(), "circuit": circuit.__dict__.copy(),
                  **({} if load is None and observer else {"load": repr(load), "observer": observer})})
