"""The ideal continuous-time closed loop: plant + SMC/DOB law, the baseline.

The law is the continuous state-space system of `laws.smc_dob.controller`
(practical differentiators included, nothing else idealized away); the plant is
`plants.pea`. Both are integrated together by fixed-step RK4 (`IDEAL_STEP`, 5 us: the
fastest pole, the differentiators' 2 pi 20 kHz, gives w h = 0.63, inside RK4's stability
region of 2.78; a 2 us step moves the noise-free error trace by < 0.05 nm, see tests). The
sensor noise sequence is the same one the other realizations see. Each step evaluates the
joint derivative four times (the RK4 stages) and the control once more, for the record.

`loop_delay` [s] puts a pure delay between the law's output and the HV amplifier: the
continuous law behind the DSP's hold and compute delay (T/2 + d T), the decomposition's middle
step between the circuit and the sampled code. It is a whole number of RK4 steps; the delayed
drive is interpolated linearly between the accepted steps' controls (second order in the step).

The steps before the noise's first non-zero interval are the same for every seed: a process
simulates them once per experiment, gains, plant and delay and starts each seed from there
(`_start_up`; the same kernel and arithmetic, so the traces are the one-piece run's to the bit).
An ensemble's runs without their traces (`ideal_summaries`, what `piezo-smc run`'s batches take; several
experiments' ensembles of the same loop dynamics together) start from there together: `_lockstep` steps
them in lanes, the run the innermost index, and each run's metrics come from one compiled pass over its
records (`laws.result.summary`), the same numbers.
"""

from __future__ import annotations

import math
import time as _time
from functools import lru_cache
from typing import Callable, Sequence

import numba
import numpy as np

from piezo_smc.laws.result import (OUTPUT_STEP, StartUps, Summary, TrackingResult, output_grid, required_design,
                                   run_info, sampled, summary)
from piezo_smc.laws.smc_dob import DesignSpec, SmcDobGains, blocks, controller, design, without_observer
from piezo_smc.support.kernels import RK4_HALF_STEPS, RK4_NODES, rk4_stage
from piezo_smc.plants.pea import (N_STATES, NOISE_RATE, PlantParams, noise_at, noise_free_steps, noise_row_at,
                                  noise_sequence, plant_rhs, stacked_tables, unseeded)

Reference = Callable[[np.ndarray], np.ndarray]
#: The ideal loop's RK4 step [s] (a `loop_delay` is a whole number of it).
IDEAL_STEP = 5e-6


@numba.njit(cache=True, inline="always")
def _law_output(s, n, xd, C, D):
    """(the control u [V], the measured position x_m [m]) of the joint state `s` with the sensor noise `n` [m]."""
    npl = N_STATES
    xm = s[4] + n
    u = D[0, 0] * xd + D[0, 1] * xm
    for j in range(C.shape[1]):
        u += C[0, j] * s[npl + j]
    return u, xm


#: `plants.pea.plant_rhs` itself (its Python source), compiled to be inlined in `_loop_rhs`.
_plant_rhs = numba.njit(inline="always")(plant_rhs.py_func)


@numba.njit(cache=True, inline="always")
def _loop_rhs(s, u, xm, xd, f_ext, A, B, p, out, plant_out, drive):
    """Joint derivative of [plant state, law state] into `out` for the control `u` [V] and the measured position
    `xm` [m] of `s` (`_law_output`) under the load force `f_ext` [N].

    The plant is driven by u itself when `drive` is NaN, else by `drive` (the delayed u)."""
    npl = N_STATES
    nc = A.shape[0]
    _plant_rhs(s, u if math.isnan(drive) else drive, f_ext, p, plant_out)
    for j in range(npl):
        out[j] = plant_out[j]
    for i in range(nc):
        acc = B[i, 0] * xd + B[i, 1] * xm
        for j in range(nc):
            acc += A[i, j] * s[npl + j]
        out[npl + i] = acc


@numba.njit(cache=True)
def _simulate(s, A, B, C, D, p, xd_half, f_half, noise, rate, dt, n_steps, out_every, delay_steps, start, stop, rec,
              u_hist):
    """Steps `start` .. `stop` - 1 of the run from the joint state `s` at step `start` (advanced in place):
    each records its row into `rec` (x, xm, u, xd; every `out_every` steps) and its control into `u_hist`,
    then advances `s` by one step; step `n_steps` records only. Returns the rows written so far.

    The noise is read once per stage time (the two middle stages share theirs) and the first stage's control is
    the one recorded, computed once: the same values as one evaluation a use."""
    n = s.shape[0]
    k = np.empty((4, n))
    y = np.empty(n)
    po = np.empty(N_STATES)
    stage_noise = np.empty(4)
    r = (start + out_every - 1) // out_every
    phase = start % out_every                    # i % out_every, counted
    for i in range(start, stop):
        t = i * dt
        stage_noise[0] = noise_at(noise, rate, t + RK4_NODES[0] * dt)
        u, xm = _law_output(s, stage_noise[0], xd_half[2 * i], C, D)
        u_hist[i] = u
        if phase == 0:
            rec[r, 0] = s[0]
            rec[r, 1] = xm
            rec[r, 2] = u
            rec[r, 3] = xd_half[2 * i]
            r += 1
        phase += 1
        if phase == out_every:
            phase = 0
        if i == n_steps:
            break
        stage_noise[1] = noise_at(noise, rate, t + RK4_NODES[1] * dt)
        stage_noise[2] = stage_noise[1]
        stage_noise[3] = noise_at(noise, rate, t + RK4_NODES[3] * dt)
        y[:] = s
        for q in range(4):
            drive = math.nan
            if delay_steps > 0:                  # u at t + c dt - delay, c = 0, 1/2, 1/2, 1
                j = i - delay_steps
                lo = u_hist[j] if j >= 0 else 0.0
                hi = u_hist[j + 1] if j + 1 >= 0 else 0.0
                drive = lo + 0.5 * RK4_HALF_STEPS[q] * (hi - lo)
            half = 2 * i + RK4_HALF_STEPS[q]
            if q > 0:
                u, xm = _law_output(y, stage_noise[q], xd_half[half], C, D)
            _loop_rhs(y, u, xm, xd_half[half], f_half[half], A, B, p, k[q], po, drive)
            rk4_stage(q, s, dt, k, y)
    return r


@numba.njit(cache=True)
def _lockstep(s, A, B, C, D, p, xd, column, f_half, noises, lo, rate, dt, n_steps, out_every, delay_steps, start, rec,
              u_hist):
    """`_simulate` for the seeds q = 0..S-1 at once from step `start` to the end, the seed the last index of
    every array (its lane): joint states s[:, q], records rec[:, :, q], controls u_hist[:, q] (filled up to
    `start`: the noise-free start-up), noise tables noises[:, :, q] (their rows from `lo` on), references
    xd[:, column[q]] (`_simulate`'s xd_half: the lanes may run several experiments). The law's
    arithmetic runs lane by lane in the innermost loops (vector instructions: the same IEEE operations), the
    plant's `plants.pea.plant_rhs` seed by seed; each seed's operations are `_simulate`'s in its order, so its
    records are to the bit. Returns the rows written."""
    n, S = s.shape
    npl = N_STATES
    nc = A.shape[0]
    k = np.empty((4, n, S))
    y = np.empty((n, S))
    ys, po = np.empty(n), np.empty(N_STATES)
    sn = np.empty((4, S))
    u, xm, acc, drive, xdh = np.empty(S), np.empty(S), np.empty(S), np.empty(S), np.empty(S)
    r = (start + out_every - 1) // out_every
    phase = start % out_every
    for i in range(start, n_steps + 1):
        t = i * dt
        for st in range(4):
            if i == n_steps and st > 0:
                break
            if st == 2:                          # the two middle stages share their noise
                for q in range(S):
                    sn[2, q] = sn[1, q]
                continue
            pos = (t + RK4_NODES[st] * dt) * rate              # `noise_at`, every lane at one time
            m = int(pos)
            f = pos - m
            for q in range(S):
                sn[st, q] = noises[m - lo, 0, q] + f * (noises[m - lo, 1, q] + f * (noises[m - lo, 2, q]
                                                                                   + f * noises[m - lo, 3, q]))
        for q in range(S):                       # the first stage's control, recorded (`_law_output`)
            xm[q] = s[4, q] + sn[0, q]
            u[q] = D[0, 0] * xd[2 * i, column[q]] + D[0, 1] * xm[q]
        for j in range(nc):
            c = C[0, j]
            for q in range(S):
                u[q] += c * s[npl + j, q]
        for q in range(S):
            u_hist[i, q] = u[q]
        if phase == 0:
            for q in range(S):
                rec[r, 0, q] = s[0, q]
                rec[r, 1, q] = xm[q]
                rec[r, 2, q] = u[q]
                rec[r, 3, q] = xd[2 * i, column[q]]
            r += 1
        phase += 1
        if phase == out_every:
            phase = 0
        if i == n_steps:
            break
        for j in range(n):
            for q in range(S):
                y[j, q] = s[j, q]
        for st in range(4):
            half = 2 * i + RK4_HALF_STEPS[st]
            for q in range(S):
                xdh[q] = xd[half, column[q]]
            if st > 0:                           # `_law_output` of the stage's state
                for q in range(S):
                    xm[q] = y[4, q] + sn[st, q]
                    u[q] = D[0, 0] * xdh[q] + D[0, 1] * xm[q]
                for j in range(nc):
                    c = C[0, j]
                    for q in range(S):
                        u[q] += c * y[npl + j, q]
            if delay_steps > 0:                  # u at t + c dt - delay, c = 0, 1/2, 1/2, 1
                j = i - delay_steps
                for q in range(S):
                    lo_u = u_hist[j, q] if j >= 0 else 0.0
                    hi_u = u_hist[j + 1, q] if j + 1 >= 0 else 0.0
                    drive[q] = lo_u + 0.5 * RK4_HALF_STEPS[st] * (hi_u - lo_u)
            else:
                for q in range(S):
                    drive[q] = u[q]
            for q in range(S):                   # the plant, seed by seed (`_loop_rhs`)
                for j in range(npl):
                    ys[j] = y[j, q]
                _plant_rhs(ys, u[q] if math.isnan(drive[q]) else drive[q], f_half[half], p, po)
                for j in range(npl):
                    k[st, j, q] = po[j]
            for a in range(nc):                  # the law's derivative (`_loop_rhs`), lane by lane
                b0, b1 = B[a, 0], B[a, 1]
                for q in range(S):
                    acc[q] = b0 * xdh[q] + b1 * xm[q]
                for j in range(nc):
                    c = A[a, j]
                    for q in range(S):
                        acc[q] += c * y[npl + j, q]
                for q in range(S):
                    k[st, npl + a, q] = acc[q]
            if st < 3:                           # `rk4_stage`
                c = dt * RK4_NODES[st + 1]
                for j in range(n):
                    for q in range(S):
                        y[j, q] = s[j, q] + c * k[st, j, q]
            else:
                for j in range(n):
                    for q in range(S):
                        s[j, q] += dt / 6.0 * (k[0, j, q] + 2.0 * k[1, j, q] + 2.0 * k[2, j, q] + k[3, j, q])
    return r


#: Noise-free start-ups kept per process: the default run has 15 a seed (6 experiments, their 6 delayed
#: loops, 3 heartbeat variants), ~2 MB each (0.45 s of rows and controls).
_start_ups = StartUps(24)


def _start_up(reference, gains, p, args, quiet: int, load=None, observer: bool = True):
    """(joint state at step `quiet`, records and controls for the whole run with those of the steps before
    it filled in): the noise-free start-up, the same for every seed, simulated once per process when
    `reference` (and the `load` force) is hashable (else every time). The kernel does the same arithmetic
    either way."""
    A, n_steps, out_every = args[0], args[10], args[11]
    rec, u_hist = np.empty((n_steps // out_every + 1, 4)), np.zeros(n_steps + 1)
    parts = (gains, p.tobytes(), *args[9:13], quiet) + (() if load is None and observer else (load, observer))
    key = StartUps.key(reference, *parts)
    known = _start_ups.get(key)
    if known is None:
        s = np.zeros(N_STATES + A.shape[0])
        rows = _simulate(s, *args, 0, quiet, rec, u_hist)
        _start_ups.put(key, (s, rec[:rows], u_hist[:quiet]))
        return s, rec, u_hist
    s, before, controls = known
    rec[:len(before)], u_hist[:quiet] = before, controls
    return s.copy(), rec, u_hist


@lru_cache(maxsize=64)
def _law_matrices(gains: SmcDobGains, observer: bool = True) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of the continuous law (`observer` False: `without_observer`), once per gains (an
    ensemble's seeds share them)."""
    law = controller(gains, None if observer else without_observer(blocks(gains)))
    return tuple(np.ascontiguousarray(m, dtype=float) for m in (law.A, law.B, law.C, law.D))


def simulate_ideal(reference: Reference, duration: float, plant: PlantParams = PlantParams(),
                   spec: DesignSpec | None = None, gains: SmcDobGains | None = None,
                   step: float = IDEAL_STEP, loop_delay: float = 0.0, load: Reference | None = None,
                   observer: bool = True) -> TrackingResult:
    """Closed loop from rest over [0, duration] [s]; traces on the `OUTPUT_STEP` grid.

    `reference` maps times [s] to x_d [m]; `spec` the design figures (required: no default design;
    `gains` replaces the gains they give); `step` [s] must divide `OUTPUT_STEP`; `loop_delay` [s]
    (a whole number of steps, at least one) delays the drive. `load` maps times [s] to the load force
    F_ext [N] on the stage (Eq. 10; None: none), sampled at the RK4 nodes; `observer` False runs the law
    without its disturbance observer (`laws.smc_dob.without_observer`: the estimate u_hat is 0).
    """
    loop = _Loop(reference, duration, plant, required_design(spec, "simulate_ideal"), gains, step, loop_delay, load,
                 observer)
    rec, wall = loop.run(plant)
    t = output_grid(rec.shape[0])
    return TrackingResult(
        time=t, reference=rec[:, 3], position=rec[:, 0], measured=rec[:, 1], control=rec[:, 2],
        metadata=loop.metadata(wall), info=run_info("ideal", plant, loop.spec, loop.gains, loop.solver, ("numba",)))


def ideal_summaries(references: Sequence[Reference], duration: float, plants: Sequence[PlantParams],
                    spec: DesignSpec, startups: Sequence[float], gains: SmcDobGains | None = None,
                    step: float = IDEAL_STEP, loop_delay: float = 0.0, load: Reference | None = None,
                    observer: bool = True) -> list[Summary]:
    """`simulate_ideal`'s runs of each reference of `references` on its plant of `plants` (an ensemble's: another
    noise seed each) as `Summary`s over the window from its start of `startups` [s] on, without their traces:
    each loop set up once, the consecutive runs whose plants differ in their noise only (their references may
    differ: several experiments' ensembles) together in the lanes of one compiled call (`_lockstep`), each run's
    metrics in one compiled pass (`laws.result.summary`), the numbers of `simulate_ideal`'s traces to the bit.
    The other arguments as `simulate_ideal`'s."""
    spec = required_design(spec, "ideal_summaries")
    loops: dict[tuple, _Loop] = {}
    out = []
    i = 0
    while i < len(plants):
        j = i + 1
        while j < len(plants) and unseeded(plants[j]) == unseeded(plants[i]):
            j += 1
        members = []
        for k in range(i, j):
            key = (repr(references[k]), unseeded(plants[k]))
            if key not in loops:
                loops[key] = _Loop(references[k], duration, plants[k], spec, gains, step, loop_delay, load, observer)
            members.append((loops[key], plants[k]))
        for (loop, _), (rec, wall), startup in zip(members, _lanes(members), startups[i:j]):
            t = output_grid(rec.shape[0])
            out.append(summary(t, rec[:, 3], rec[:, 1], rec[:, 0], rec[:, 2], startup, loop.metadata(wall),
                               loop.work))
        i = j
    return out


def _lanes(members: list[tuple["_Loop", PlantParams]]) -> list[tuple[np.ndarray, float]]:
    """(records, the kernel's wall time [s]: the call's share) of each loop's run on its plant's noise, by
    `_lockstep` from each loop's noise-free start-up, the loops alike but in their reference; one by one when
    their noise starts at another step or their gains differ."""
    first = members[0][0]
    noises = [noise_sequence(plant.sensor, first.duration + first.step) for _, plant in members]
    quiet = noise_free_steps(noises[0], first.step, first.n_steps)
    if any(noise_free_steps(n, first.step, first.n_steps) != quiet for n in noises) or \
            any(loop.gains != first.gains for loop, _ in members):
        return [loop.run(plant) for loop, plant in members]
    start = _time.perf_counter()
    S, rows = len(members), (quiet + first.args[11] - 1) // first.args[11]     # the start-up's records
    distinct = list({id(loop): loop for loop, _ in members}.values())          # a reference column each
    column = np.array([next(c for c, d in enumerate(distinct) if d is loop) for loop, _ in members])
    xd = np.stack([loop.args[5] for loop in distinct], axis=-1)
    lo = max(0, int(quiet * first.step * NOISE_RATE) - 2)      # the rows the steps from `quiet` on read
    stacked = stacked_tables(noises, lo, -1)                              # the seed last: its lane
    s = np.empty((first.args[0].shape[0] + N_STATES, S))
    rec, u_hist = np.empty((first.n_steps // first.args[11] + 1, 4, S)), np.empty((first.n_steps + 1, S))
    for q, ((loop, _), noise) in enumerate(zip(members, noises)):
        args = loop.args[:7] + (noise,) + loop.args[8:]
        s0, rec0, u0 = _start_up(loop.reference, loop.gains, loop.p, args, quiet, loop.load, loop.observer)
        s[:, q], rec[:rows, :, q], u_hist[:quiet, q] = s0, rec0[:rows], u0[:quiet]   # the rest written before read
    r = _lockstep(s, *first.args[:5], xd, column, first.args[6], stacked, lo, *first.args[8:], quiet, rec, u_hist)
    wall = (_time.perf_counter() - start) / S
    return [(rec[:r, :, q], wall) for q in range(S)]


class _Loop:
    """One ideal loop (reference, duration, plant's dynamics, design, step, delay, load, observer) set up once
    for the runs on any sensor noise (`run`)."""

    def __init__(self, reference, duration, plant, spec, gains, step, loop_delay, load, observer):
        if not (duration > 0 and math.isfinite(duration)):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        out_every = round(OUTPUT_STEP / step)
        if out_every < 1 or not math.isclose(out_every * step, OUTPUT_STEP, rel_tol=1e-9):
            raise ValueError(f"step {step!r} s must divide the output step {OUTPUT_STEP} s")
        delay_steps = round(loop_delay / step)
        if not (math.isfinite(loop_delay) and loop_delay >= 0) or not math.isclose(
                delay_steps * step, loop_delay, rel_tol=1e-9, abs_tol=1e-15):
            raise ValueError(f"loop_delay {loop_delay!r} s must be >= 0 and a whole number of {step!r} s steps")
        self.reference, self.duration, self.spec, self.load, self.observer = reference, duration, spec, load, observer
        self.step, self.loop_delay = step, loop_delay
        self.gains = design(plant, spec) if gains is None else gains
        self.n_steps = n_steps = round(duration / step)
        xd_half = sampled(reference, 2 * n_steps + 1, step / 2)
        f_half = np.zeros(2 * n_steps + 1) if load is None else sampled(load, 2 * n_steps + 1, step / 2)
        A, B, C, D = _law_matrices(self.gains, observer)
        self.p = plant.packed()
        # the noise's place (index 7) is filled in per run
        self.args = (A, B, C, D, self.p, xd_half, f_half, None, NOISE_RATE, step, n_steps, out_every, delay_steps)
        self.solver = f"fixed-step RK4 (numba {numba.__version__})"
        self.work = np.empty(n_steps // out_every + 1)

    def run(self, plant: PlantParams) -> tuple[np.ndarray, float]:
        """(records x, xm, u, xd per output step, the kernel's wall time [s]) of the run on `plant`'s noise."""
        noise = noise_sequence(plant.sensor, self.duration + self.step)
        args = self.args[:7] + (noise,) + self.args[8:]
        start = _time.perf_counter()
        quiet = noise_free_steps(noise, self.step, self.n_steps)     # the start-up's steps
        s, rec, u_hist = _start_up(self.reference, self.gains, self.p, args, quiet, self.load, self.observer)
        r = _simulate(s, *args, quiet, self.n_steps + 1, rec, u_hist)
        return rec[:r], _time.perf_counter() - start

    def metadata(self, wall: float) -> dict:
        """The runs' `TrackingResult.metadata` (`wall` [s]: the run's kernel time)."""
        return {"realization": "ideal", "solver": self.solver, "step_s": self.step, "loop_delay_s": self.loop_delay,
                "wall_s": wall, "gains": self.gains.__dict__.copy(),
                **({} if self.load is None and self.observer else {"load": repr(self.load), "observer": self.observer})}
