"""The sampled-data loop: DSP law at the sample rate, plant integrated finely between samples.

Schedule of one sample period k (T = 1/sample_rate, t_k = k T)::

    t_k          sensor x_s + n(t_k) -> volts (55.68 mV/um) -> ADC -> metres
                 x_d(t_k) computed in software (exact, no converter)
                 law difference equations -> u_k -> DAC code
    t_k + d T    DAC output changes to u_k (d = `delay` samples; 1 = the usual
                 DSP schedule: the value computed at tick k is written at tick k+1)
    [t_k, t_k+1) plant of `plants.pea` integrated by fixed-step RK4 at `plant_step`,
                 the DAC output held (zero-order hold) as the HV-amplifier input

The sensor noise is `plants.pea.noise_sequence` at `NOISE_RATE`, linearly
interpolated, added to x_s (the same n(t) as every realization). Traces are
recorded at the plant sub-steps that fall on the `OUTPUT_STEP` grid: true
position x, measured x_s + n(t) (the analog sensor reading the scope shows, not
the ADC codes), control = the DAC output then held.

Plant step: the largest T/m <= `plant_step` that also divides `OUTPUT_STEP`
(default 10 us: 10 sub-steps per 100 us sample, one per output point). The
default integrator is exact for the linear part (amplifier, stage, sensor; the
held target ZOH, the hysteresis h first-order-hold within a sub-step) and exact
for Bouc-Wen (v is monotone while u is held, so dh/dv = A - c h is solved in
closed form); it falls back to RK4 on `plants.pea.plant_rhs` in a period where
the slew limit could act. Against RK4 at 1 us (itself converged to 0.01 nm) it
agrees within 0.05 nm (measured 0.011 nm), see tests. When no sub-step
of T divides `OUTPUT_STEP` (e.g. 7 kHz), the step is T/ceil(T/plant_step), every
sub-step is recorded and the traces are linearly interpolated onto the output
grid (the control zero-order); metadata says "interpolated". A duration that is
not a whole number of periods is run for ceil(duration/T) periods and cut.

An ensemble's runs of one loop without their traces (`dsp_summaries`, what `piezo-smc run`'s batches take)
share the noise-free start-up and then run together (`_lockstep`: each tick and each exact sub-step takes the
seeds in turn, each seed's arithmetic that of `_simulate`), each run's metrics from one compiled pass over its
records (`laws.result.summary`): the numbers of the traced runs to the bit (tests/test_batched_ensembles.py).
"""

from __future__ import annotations

import math
import time as _time
from functools import lru_cache
from typing import Callable, Sequence

import numba
import numpy as np

from piezo_smc.discrete import firmware as fw_law
from piezo_smc.discrete.cbuild import compiled
from piezo_smc.discrete.codegen import LawTarget, dac_code_stats, describe_gains, law_sources
from piezo_smc.discrete.converters import ADC, DAC, Converter, packed, quantize
from piezo_smc.discrete.law import check_delay, check_method, check_rate, discrete_law
from piezo_smc.discrete.platform import DEFAULT_DELAY
from piezo_smc.laws.result import (OUTPUT_STEP, StartUps, Summary, TrackingResult, output_grid, required_design,
                                   run_info, sampled, summary)
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.support.config import ParameterError
from piezo_smc.support.kernels import rk4_stage
from piezo_smc.plants.pea import (N_STATES, NOISE_RATE, PlantParams, noise_at, noise_free_steps, noise_row_at,
                                  noise_sequence, plant_rhs, stacked_tables, unseeded)

Reference = Callable[[np.ndarray], np.ndarray]

INTEGRATORS = ("exact", "rk4")
#: Default plant step [s] per integrator (see the module docstring).
DEFAULT_PLANT_STEP = {"exact": 10e-6, "rk4": 2e-6}
_SOLVER = {"exact": "exact-linear (ZOH/FOH) + exact Bouc-Wen steps", "rk4": "fixed-step RK4"}
_DEFAULT_ADC = ADC()
_DEFAULT_DAC = DAC()
#: The law a DSP run computes with: the Python state space, or a generated C law (its precision).
LAWS = {"python": None, "c": "double", "c-float32": "float32", "c-q15": "q15", "c-q31": "q31"}


#: `plants.pea.plant_rhs` itself (its Python source), compiled to be inlined in the loop.
_rhs = numba.njit(inline="always")(plant_rhs.py_func)


@numba.njit(cache=True)
def _bw_advance(h, v0, v1, alpha, beta, gamma):
    """Bouc-Wen h after v moves monotonically from v0 to v1 [V] (exact: dh/dv = A - c h).

    With sigma = sign(v1 - v0): h' = v'(A - sigma B h - G |h|), so dh/dv = A - c h
    with c = sigma B + G sign(h), piecewise constant; split where h crosses 0.
    """
    rem = v1 - v0
    if rem == 0.0:
        return h
    sigma = 1.0 if rem > 0.0 else -1.0
    for _ in range(4):
        sh = (1.0 if h > 0.0 else -1.0) if h != 0.0 else sigma
        c = sigma * beta + gamma * sh
        if c == 0.0:
            hn = h + alpha * rem
        else:
            hin = alpha / c
            hn = hin + (h - hin) * math.exp(-c * rem)
        if h != 0.0 and hn * h < 0.0:         # crosses zero: advance to h = 0, continue
            if c == 0.0:
                sz = -h / alpha
            else:
                sz = -math.log(-hin / (h - hin)) / c
            rem -= sz
            h = 0.0
            continue
        return hn
    return h


@numba.njit(cache=True)
def _exact_steps(s, u, hs, n, p, Phi, G, e_a, i, out_every, n_total, rec, r, noise, rate, q0, f_sub, Gf):
    """`n` sub-steps of `hs` [s] with u held, by the exact linear map (ZOH target, FOH h) and
    exact Bouc-Wen, recording from global sub-step `i`; returns the record count r. A load force: `f_sub`
    [N] per global sub-step (held over it; empty: none), entering through the map's column `Gf`."""
    loaded = f_sub.shape[0] > 0
    target = min(max(p[7] * u, p[10]), p[11])
    phase = i % out_every                     # (i + j) % out_every, counted (no division a sub-step)
    for j in range(n):
        if phase == 0 and i + j <= n_total:
            rec[r, 0] = s[0]
            rec[r, 1] = s[4] + noise_at(noise, rate, (i + j) * hs)
            rec[r, 2] = u
            r += 1
        v0 = s[3]
        v1 = target + (v0 - target) * e_a
        h0 = s[2]
        h1 = _bw_advance(h0, v0, v1, p[4], p[5], p[6])
        q0[0] = s[0]
        q0[1] = s[1]
        q0[2] = s[3]
        q0[3] = s[4]
        slope = (h1 - h0) / hs
        for a in range(4):
            acc = G[a, 0] * target + G[a, 1] * h0 + G[a, 2] * slope
            for b in range(4):
                acc += Phi[a, b] * q0[b]
            if loaded:
                acc += Gf[a] * f_sub[i + j]
            if a == 0:
                s[0] = acc
            elif a == 1:
                s[1] = acc
            elif a == 2:
                s[3] = acc
            else:
                s[4] = acc
        s[2] = h1
        phase += 1
        if phase == out_every:
            phase = 0
    return r


@lru_cache(maxsize=64)
def _law_matrices(gains, T: float, method: str, observer: bool = True) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of `discrete_law` (`observer` False: without it), once per gains (an ensemble's seeds
    share them)."""
    law = discrete_law(gains, T, method, observer)
    return tuple(np.ascontiguousarray(m, dtype=float) for m in (law.A, law.B, law.C, law.D))


def exact_maps(plant: PlantParams, hs: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(Phi 4x4, Gamma 4x3, exp(-w_a hs)) of the linear part [x, x', v, x_s] over one sub-step `hs` [s].

    Inputs held as: target (ZOH), h = h0 + slope t (FOH): columns target, h0, slope. Once per
    stage, amplifier and sensor bandwidth (an ensemble's seeds share them; the arrays are shared,
    read only by the kernel): the 7x7 expm took ~10 ms of a 70 ms DSP run in a worker.
    """
    return _exact_maps(plant.stage, plant.amplifier, plant.sensor.bandwidth_hz, hs)


@lru_cache(maxsize=64)
def _exact_maps(st, amp, sensor_bandwidth_hz: float, hs: float) -> tuple[np.ndarray, np.ndarray, float]:
    import scipy.linalg
    m, c, k, Tr = st.mass, st.damping, st.stiffness, st.transformation_ratio
    w_a, w_s = 2 * math.pi * amp.bandwidth_hz, 2 * math.pi * sensor_bandwidth_hz
    M = np.zeros((7, 7))                       # [x, x', v, x_s, target, h, slope]
    M[0, 1] = 1.0
    M[1, 0], M[1, 1], M[1, 2], M[1, 5] = -k / m, -c / m, Tr / m, -Tr / m
    M[2, 2], M[2, 4] = -w_a, w_a
    M[3, 0], M[3, 3] = w_s, -w_s
    M[5, 6] = 1.0
    E = scipy.linalg.expm(M * hs)
    return np.ascontiguousarray(E[:4, :4]), np.ascontiguousarray(E[:4, 4:7]), math.exp(-w_a * hs)


def load_column(plant: PlantParams, hs: float) -> np.ndarray:
    """The column of a load force F_ext [N], held over one sub-step `hs` [s], in the exact map of
    [x, x', v, x_s] (`exact_maps`'s companion: m x'' = ... - F_ext)."""
    import scipy.linalg
    st = plant.stage
    w_s = 2 * math.pi * plant.sensor.bandwidth_hz
    M = np.zeros((5, 5))                       # [x, x', v, x_s, F]
    M[0, 1] = 1.0
    M[1, 0], M[1, 1], M[1, 4] = -st.stiffness / st.mass, -st.damping / st.mass, -1.0 / st.mass
    M[2, 2] = -2 * math.pi * plant.amplifier.bandwidth_hz
    M[3, 0], M[3, 3] = w_s, -w_s
    return np.ascontiguousarray(scipy.linalg.expm(M * hs)[:4, 4])


@numba.njit(cache=True)
def _simulate(p, A, B, C, D, xd, noise, rate, T, substeps, n_samples, n_total, out_every,
              adc, dac, sensitivity, n_delay, switch, exact, Phi, G, e_a, f_sub, Gf, fw, c_step,
              s, xc, uh, rec, adc_codes, dac_codes, start, stop, r):
    """Run periods `start` .. `stop` - 1 of `n_samples` from the plant state `s` and law state `xc` at tick
    `start` (both advanced in place), with `r` rows recorded so far; record every `out_every`-th of the
    first `n_total` + 1 sub-steps into `rec` (x, x_s + n, u_held) and return the rows written.

    Per tick: the DAC value into `uh`, the ADC and the DAC code into `adc_codes`, `dac_codes` (-1 for an
    ideal converter; packed converters, adc[0] == 0: ideal). `switch` = sub-step index at which the DAC
    takes the value computed `n_delay` ticks earlier (fractional delay). `f_sub`, `Gf`: the load force per
    sub-step [N] (empty: none) and its exact-map column (`load_column`). `c_step` None: the law
    (A, B, C, D), or where `fw` is not empty the firmware law of `discrete.firmware` (its coefficients `fw`,
    its state `xc`); else the compiled C law's ``dac_code = c_step(adc_code, x_ref)`` (both converters real).
    """
    h = T / substeps
    nc = A.shape[0]
    xn = np.zeros(nc)
    slopes = np.empty((4, N_STATES))
    y = np.empty(N_STATES)
    q0 = np.empty(4)
    i = start * substeps
    for k in range(start, stop):
        t = k * T
        v = (s[4] + noise_at(noise, rate, t)) * sensitivity
        xdk = xd[k]
        if adc[0] != 0.0:
            code = quantize(v, adc[1], adc[2], adc[3], adc[4] != 0.0)
            adc_codes[k] = np.int32(code)
            v = adc[1] + code * adc[2]                    # the code's value [V]
        if c_step is None and fw.size == 0:
            xm = v / sensitivity
            u = D[0, 0] * xdk + D[0, 1] * xm
            for a in range(nc):
                u += C[0, a] * xc[a]
            for a in range(nc):
                acc = B[a, 0] * xdk + B[a, 1] * xm
                for b in range(nc):
                    acc += A[a, b] * xc[b]
                xn[a] = acc
            for a in range(nc):
                xc[a] = xn[a]
            if dac[0] != 0.0:
                code = quantize(u, dac[1], dac[2], dac[3], dac[4] != 0.0)
                dac_codes[k] = np.int32(code)
                u = dac[1] + code * dac[2]
            uh[k] = u
        elif c_step is None:
            dac_codes[k] = fw_law.step(fw, xc, adc_codes[k], xdk)
            uh[k] = dac[1] + dac_codes[k] * dac[2]
        else:
            dac_codes[k] = c_step(adc_codes[k], xdk)
            uh[k] = dac[1] + dac_codes[k] * dac[2]
        new = uh[k - n_delay] if k - n_delay >= 0 else 0.0
        old = uh[k - n_delay - 1] if k - n_delay - 1 >= 0 else 0.0
        if exact:
            # no slew limit in this period: |w_a (target - v)| only shrinks while u is held
            t_old = min(max(p[7] * old, p[10]), p[11])
            t_new = min(max(p[7] * new, p[10]), p[11])
            if abs(p[8] * (t_old - s[3])) <= p[9] and abs(p[8] * (t_new - s[3])) <= 0.5 * p[9]:
                if switch > 0:
                    r = _exact_steps(s, old, h, switch, p, Phi, G, e_a, i, out_every, n_total, rec, r,
                                     noise, rate, q0, f_sub, Gf)
                    i += switch
                r = _exact_steps(s, new, h, substeps - switch, p, Phi, G, e_a, i, out_every, n_total, rec,
                                 r, noise, rate, q0, f_sub, Gf)
                i += substeps - switch
                continue
        for j in range(substeps):
            u_applied = new if j >= switch else old
            f_ext = f_sub[i] if f_sub.shape[0] > 0 else 0.0
            if i % out_every == 0 and i <= n_total:
                ti = i * h
                rec[r, 0] = s[0]
                rec[r, 1] = s[4] + noise_at(noise, rate, ti)
                rec[r, 2] = u_applied
                r += 1
            y[:] = s
            for q in range(4):
                _rhs(y, u_applied, f_ext, p, slopes[q])
                rk4_stage(q, s, h, slopes, y)
            i += 1
    if stop == n_samples and i % out_every == 0 and i <= n_total:
        rec[r, 0] = s[0]
        rec[r, 1] = s[4] + noise_at(noise, rate, i * h)
        rec[r, 2] = uh[n_samples - 1 - n_delay] if n_samples - 1 - n_delay >= 0 else 0.0
        r += 1
    return r


@numba.njit(cache=True)
def _lockstep(p, A, B, C, D, xd, noises, lo, rate, T, substeps, n_samples, n_total, out_every, adc, dac,
              sensitivity, n_delay, switch, Phi, G, e_a, f_sub, Gf, s, xc, uh, rec, start, r):
    """`_simulate` of the Python law with the exact integrator for the seeds q = 0..S-1 at once, from tick
    `start` (plant states s[q], law states xc[q], DAC values uh[q], records rec[q], `r` rows so far: the
    noise-free start-up) to the end: each seed's noise `noises[q]` (its table's rows from `lo` on). Every tick
    takes the seeds in turn, and each sub-step of the exact map the seeds in turn, so that their independent
    arithmetic overlaps; each seed's operations are `_simulate`'s in its order, so its records are to the bit.
    A seed whose period could slew takes `_simulate`'s RK4 sub-steps alone. Returns the rows written."""
    S = s.shape[0]
    h = T / substeps
    nc = A.shape[0]
    xn = np.zeros(nc)
    slopes = np.empty((4, N_STATES))
    y = np.empty(N_STATES)
    old_u, new_u, tgt = np.empty(S), np.empty(S), np.empty(S)
    exact = np.empty(S, np.bool_)
    loaded = f_sub.shape[0] > 0
    i = start * substeps
    for k in range(start, n_samples):
        t = k * T
        xdk = xd[k]
        for q in range(S):
            v = (s[q, 4] + noise_row_at(noises, q, lo, rate, t)) * sensitivity
            if adc[0] != 0.0:
                code = quantize(v, adc[1], adc[2], adc[3], adc[4] != 0.0)
                v = adc[1] + code * adc[2]
            xm = v / sensitivity
            u = D[0, 0] * xdk + D[0, 1] * xm
            for a in range(nc):
                u += C[0, a] * xc[q, a]
            for a in range(nc):
                acc = B[a, 0] * xdk + B[a, 1] * xm
                for b in range(nc):
                    acc += A[a, b] * xc[q, b]
                xn[a] = acc
            for a in range(nc):
                xc[q, a] = xn[a]
            if dac[0] != 0.0:
                code = quantize(u, dac[1], dac[2], dac[3], dac[4] != 0.0)
                u = dac[1] + code * dac[2]
            uh[q, k] = u
            new = uh[q, k - n_delay] if k - n_delay >= 0 else 0.0
            old = uh[q, k - n_delay - 1] if k - n_delay - 1 >= 0 else 0.0
            new_u[q], old_u[q] = new, old
            t_old = min(max(p[7] * old, p[10]), p[11])
            t_new = min(max(p[7] * new, p[10]), p[11])
            exact[q] = abs(p[8] * (t_old - s[q, 3])) <= p[9] and abs(p[8] * (t_new - s[q, 3])) <= 0.5 * p[9]
        r_tick = r
        for seg in range(2):
            n_seg = switch if seg == 0 else substeps - switch
            i0 = i if seg == 0 else i + switch
            for q in range(S):
                u = old_u[q] if seg == 0 else new_u[q]
                tgt[q] = min(max(p[7] * u, p[10]), p[11])
            for j in range(n_seg):
                ii = i0 + j
                record = ii % out_every == 0 and ii <= n_total
                for q in range(S):
                    if not exact[q]:
                        continue
                    target = tgt[q]
                    if record:
                        rec[q, r, 0] = s[q, 0]
                        rec[q, r, 1] = s[q, 4] + noise_row_at(noises, q, lo, rate, ii * h)
                        rec[q, r, 2] = old_u[q] if seg == 0 else new_u[q]
                    v0 = s[q, 3]
                    v1 = target + (v0 - target) * e_a
                    h0 = s[q, 2]
                    h1 = _bw_advance(h0, v0, v1, p[4], p[5], p[6])
                    x0, x1, x3, x4 = s[q, 0], s[q, 1], s[q, 3], s[q, 4]
                    slope = (h1 - h0) / h
                    for a in range(4):
                        acc = G[a, 0] * target + G[a, 1] * h0 + G[a, 2] * slope
                        acc += Phi[a, 0] * x0
                        acc += Phi[a, 1] * x1
                        acc += Phi[a, 2] * x3
                        acc += Phi[a, 3] * x4
                        if loaded:
                            acc += Gf[a] * f_sub[ii]
                        if a == 0:
                            s[q, 0] = acc
                        elif a == 1:
                            s[q, 1] = acc
                        elif a == 2:
                            s[q, 3] = acc
                        else:
                            s[q, 4] = acc
                    s[q, 2] = h1
                if record:
                    r += 1
        for q in range(S):                       # a period that could slew: RK4 sub-steps, as `_simulate`'s
            if exact[q]:
                continue
            sq = s[q]
            rq, iq = r_tick, i
            for j in range(substeps):
                u_applied = new_u[q] if j >= switch else old_u[q]
                f_ext = f_sub[iq] if loaded else 0.0
                if iq % out_every == 0 and iq <= n_total:
                    rec[q, rq, 0] = sq[0]
                    rec[q, rq, 1] = sq[4] + noise_row_at(noises, q, lo, rate, iq * h)
                    rec[q, rq, 2] = u_applied
                    rq += 1
                y[:] = sq
                for st in range(4):
                    _rhs(y, u_applied, f_ext, p, slopes[st])
                    rk4_stage(st, sq, h, slopes, y)
                iq += 1
            r = rq
        i += substeps
    if i % out_every == 0 and i <= n_total:
        for q in range(S):
            rec[q, r, 0] = s[q, 0]
            rec[q, r, 1] = s[q, 4] + noise_row_at(noises, q, lo, rate, i * h)
            rec[q, r, 2] = uh[q, n_samples - 1 - n_delay] if n_samples - 1 - n_delay >= 0 else 0.0
        r += 1
    return r


def plant_substeps(T: float, plant_step: float) -> tuple[int, bool]:
    """(sub-steps per period, whether the sub-step divides `OUTPUT_STEP`) for period `T` [s]."""
    m0 = max(1, math.ceil(T / plant_step * (1 - 1e-9)))
    for m in range(m0, m0 + 64):
        h = T / m
        q = OUTPUT_STEP / h
        if abs(q - round(q)) < 1e-6 and round(q) >= 1:
            return m, True
    return m0, False


def simulate_dsp(reference: Reference, duration: float, plant: PlantParams = PlantParams(),
                 spec: DesignSpec | None = None, *, sample_rate: float = 10e3, method: str = "euler",
                 adc: Converter | None = _DEFAULT_ADC, dac: Converter | None = _DEFAULT_DAC,
                 delay: float = DEFAULT_DELAY, plant_step: float | None = None, integrator: str = "exact",
                 law: str = "python", load: Reference | None = None, observer: bool = True,
                 firmware: bool = False) -> TrackingResult:
    """The DSP realization over [0, `duration`] [s]; traces on the `OUTPUT_STEP` grid.

    Parameters
    ----------
    reference : callable  t [s] -> x_d [m]
    sample_rate : float  [Hz], default 10 kHz (the paper's)
    method : 'euler' (paper), 'backward', 'tustin'; see `discrete.law`
    adc, dac : Converter or None  None = ideal (no quantization or saturation)
    spec : the design figures as given, required (`compare.run.design` chooses them by the design
        rule for this rate and delay, `piezo_smc.design('dsp')`; nothing is re-chosen or checked here)
    delay : float  [samples] from sampling to the DAC update, default
        `discrete.platform.DEFAULT_DELAY` (the DS1102's latency); 0 = instant. The switch
        falls on the nearest plant sub-step (metadata ``delay_samples`` is the one simulated)
    plant_step : float  [s] upper bound of the plant step between samples; default
        10 us for 'exact', 2 us for 'rk4'
    integrator : 'exact' (default: exact linear map + exact Bouc-Wen per sub-step, the
        RK4 fallback when the slew limit is active) or 'rk4' (`plants.pea.plant_rhs`
        by fixed-step RK4 everywhere, the reference it is checked against)
    law : 'python' (default: the law as the state space of `discrete.law.discrete_law`) or a
        generated C law of `LAWS` ('c': double, 'c-float32', 'c-q15', 'c-q31' fixed point),
        compiled by `discrete.cbuild`.
        A C run also runs the Python law on the same noise and reference: metadata
        ``law_check`` counts the DAC codes that differ in closed loop and on a replay of the
        Python run's ADC codes; ``signals["python_measured"]`` is the Python run's x_s + n [m]
    load : callable or None  t [s] -> the load force F_ext [N] on the stage (Eq. 10), held over each plant
        sub-step at its midpoint's value; None: none
    observer : False runs the law without its disturbance observer (`discrete.law.discrete_law`: the
        estimate u_hat is 0 in the difference equations); the Python law only
    firmware : the firmware law of `discrete.firmware` (anti-windup on the written DAC value, latched
        fault, bumpless start; both converters real) in Python and, for a C `law`, as generated C;
        default False: the paper's law, which `piezo-smc run` simulates
    """
    return _run(reference, duration, plant, required_design(spec, "simulate_dsp"), sample_rate, method, adc, dac,
                delay, plant_step, integrator, law, load, observer, firmware)[0]


def _run(reference, duration, plant, spec, sample_rate, method, adc, dac, delay, plant_step, integrator, law,
         load=None, observer=True, firmware=False):
    """`simulate_dsp`'s result and the Python law's per-sample ``adc`` and ``dac`` codes and ``x_ref`` [m]."""
    loop = _Loop(reference, duration, plant, spec, sample_rate, method, adc, dac, delay, plant_step, integrator, law,
                 load, observer, firmware)
    args = loop.args(plant)
    start = _time.perf_counter()
    rec, adc_codes, dac_codes = _python_law_run(reference, args, loop.nc)
    wall = _time.perf_counter() - start
    t = output_grid(loop.n_out)
    extra, signals = {}, {}
    if law != "python":
        g, T = loop.gains, loop.T
        c = c_law(g, T, method, LAWS[law], adc, dac, plant.sensor.sensitivity, firmware)
        python = _traces(rec, t, loop.h, loop.aligned)
        c.reset()
        start = _time.perf_counter()
        rec, c_adc, c_dac = _whole_run(args, loop.nc, c.step)
        wall = _time.perf_counter() - start
        extra["law_check"] = {"closed_loop": dac_code_stats(c_dac, dac_codes),
                              "replay": dac_code_stats(c.replay(adc_codes, loop.xd), dac_codes)}
        signals["python_measured"] = python[1]
    x, xm, u = _traces(rec, t, loop.h, loop.aligned)
    result = TrackingResult(
        time=t[:len(x)], reference=sampled(reference, len(x), OUTPUT_STEP), position=x, measured=xm,
        control=u, signals=signals, units={"python_measured": "m"} if signals else {},
        info=run_info("dsp", plant, spec, loop.gains, loop.solver, ("numba", "control")),
        metadata=loop.metadata(wall, extra))
    return result, {"adc": adc_codes, "x_ref": loop.xd, "dac": dac_codes}


def dsp_summaries(reference: Reference, duration: float, plants: Sequence[PlantParams], spec: DesignSpec,
                  startup: float, *, sample_rate: float = 10e3, method: str = "euler",
                  adc: Converter | None = _DEFAULT_ADC, dac: Converter | None = _DEFAULT_DAC,
                  delay: float = DEFAULT_DELAY, plant_step: float | None = None, integrator: str = "exact",
                  law: str = "python", load: Reference | None = None, observer: bool = True,
                  firmware: bool = False) -> list[Summary]:
    """`simulate_dsp`'s runs on each of `plants` (an ensemble's: the same loop, another noise seed each) as
    `Summary`s over the window from `startup` [s] on, without their traces: the loop set up once, each plant's
    run and its metrics in compiled code (`laws.result.summary`), the numbers of `simulate_dsp`'s traces to the
    bit. The arguments as `simulate_dsp`'s, the Python `law` only (a C law's check needs its traces); the plants
    differ in their sensor noise only."""
    if law != "python":
        raise ParameterError(f"law: dsp_summaries runs the Python law only, got {law!r}")
    out = []
    for group in _same_loops(plants):
        loop = _Loop(reference, duration, group[0], required_design(spec, "dsp_summaries"), sample_rate, method, adc,
                     dac, delay, plant_step, integrator, law, load, observer, firmware)
        ref, work = sampled(reference, loop.n_out, OUTPUT_STEP), np.empty(loop.n_out)
        t = output_grid(loop.n_out)
        out += [_summary_of(loop, rec, wall, t, ref, startup, work) for rec, wall in _runs(reference, loop, group)]
    return out


def _same_loops(plants: Sequence[PlantParams]) -> list[list[PlantParams]]:
    """`plants` in runs of consecutive ones that differ in their noise seed and onset only (`plants.pea.unseeded`)."""
    groups: list[list[PlantParams]] = []
    for plant in plants:
        if groups and unseeded(plant) == unseeded(groups[-1][0]):
            groups[-1].append(plant)
        else:
            groups.append([plant])
    return groups


def _runs(reference, loop: "_Loop", plants: list[PlantParams]) -> list[tuple[np.ndarray, float]]:
    """(records, kernel wall time [s]) of `loop`'s runs on `plants`' noise: `_lockstep_runs` for the Python law
    with the exact integrator, else `_python_law_run` one by one."""
    if loop.lockstep:
        return [run for i in range(0, len(plants), LOCKSTEP)
                for run in _lockstep_runs(reference, loop, plants[i:i + LOCKSTEP])]
    out = []
    for plant in plants:
        start = _time.perf_counter()
        rec = _python_law_run(reference, loop.args(plant), loop.nc)[0]
        out.append((rec, _time.perf_counter() - start))
    return out


def _summary_of(loop: "_Loop", rec, wall, t, ref, startup, work) -> Summary:
    """The `Summary` of a run of `loop` from its kernel records `rec` (`wall` [s]: the kernel's time)."""
    if loop.aligned:
        rec = rec[:t.size]
        x, xm, u = rec[:, 0], rec[:, 1], rec[:, 2]
    else:
        x, xm, u = _traces(rec, t, loop.h, loop.aligned)
    return summary(t[:len(x)], ref[:len(x)], xm, x, u, startup, loop.metadata(wall, {}), work)


class _Loop:
    """One DSP loop (`simulate_dsp`'s arguments but the sensor noise), checked and set up once for the runs on
    any noise seed (`args`)."""

    def __init__(self, reference, duration, plant, spec, sample_rate, method, adc, dac, delay, plant_step, integrator,
                 law, load, observer, firmware):
        T = check_rate(sample_rate)
        check_method(method)
        delay = check_delay(delay)
        if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        if integrator not in INTEGRATORS:
            raise ParameterError(f"integrator: must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
        if plant_step is None:
            plant_step = DEFAULT_PLANT_STEP[integrator]
        if not (isinstance(plant_step, (int, float)) and math.isfinite(plant_step) and plant_step > 0):
            raise ParameterError(f"plant_step: must be a number > 0 [s], got {plant_step!r}")
        for name, conv in (("adc", adc), ("dac", dac)):
            if conv is not None and not isinstance(conv, Converter):
                raise ParameterError(f"{name}: must be a discrete.converters.Converter or None, got {conv!r}")
        if law not in LAWS:
            raise ParameterError(f"law: must be one of {', '.join(LAWS)}, got {law!r}")
        if not observer and law != "python":
            raise ParameterError(f"law: the observer-off law runs as the Python law only, got {law!r}")
        if firmware and (adc is None or dac is None):
            raise ParameterError("firmware: the firmware law reads and writes converter codes; give both converters")
        if firmware and not observer:
            raise ParameterError("firmware: the firmware law always runs its observer; "
                                 "observer=False takes the paper's law")
        self.gains = g = design(plant, spec)
        substeps, self.aligned = plant_substeps(T, plant_step)
        h = T / substeps
        self.T, self.h = T, h
        n_samples = max(1, math.ceil(duration / T * (1 - 1e-12)))
        n_total = round(duration / h) if self.aligned else n_samples * substeps
        out_every = round(OUTPUT_STEP / h) if self.aligned else 1
        n_delay = int(math.floor(delay + 1e-12))
        switch = min(substeps, round((delay - n_delay) * substeps))
        self.xd = xd = sampled(reference, n_samples, T)
        self.noise_duration = n_samples * T + T
        A, B, C, D = _law_matrices(g, T, method, observer)
        Phi, Gam, e_a = exact_maps(plant, h)
        if load is None:
            f_sub, Gf = np.zeros(0), np.zeros(4)
        else:
            f_sub, Gf = np.asarray(load((np.arange(n_samples * substeps) + 0.5) * h), float), load_column(plant, h)
        fw = fw_law.packed(fw_law.coefficients(g, T, method, adc, dac, plant.sensor.sensitivity)) if firmware \
            else np.empty(0)
        self.nc = len(fw_law.STATE) if firmware else A.shape[0]
        # the noise's place (index 6) is filled in per run (`args`)
        self._args = (plant.packed(), A, B, C, D, xd, None, NOISE_RATE, T, substeps, n_samples, n_total,
                      out_every, packed(adc), packed(dac), plant.sensor.sensitivity, n_delay, switch,
                      integrator == "exact", Phi, Gam, e_a, f_sub, Gf, fw)
        self.n_out = int(math.floor(duration / OUTPUT_STEP * (1 + 1e-12))) + 1
        self.solver = f"sampled-data loop, plant {_SOLVER[integrator]} {h * 1e6:.4g} us (numba {numba.__version__})"
        self._metadata = {
            "law": law, **({"firmware": True} if firmware else {}), "realization": "dsp", "solver": self.solver,
            "sample_rate_hz": float(sample_rate), "method": method,
            "delay_samples": n_delay + switch / substeps,          # the switch falls on a plant sub-step
            "gains": g.__dict__.copy(),
            "spec": {k: getattr(spec, k) for k in spec.__dataclass_fields__},
            "adc_bits": None if adc is None else adc.bits, "dac_bits": None if dac is None else dac.bits,
            "adc": None if adc is None else adc.__dict__.copy(), "dac": None if dac is None else dac.__dict__.copy(),
            "plant_step_s": h, "substeps": substeps,
            "output_grid": "sub-steps on the grid" if self.aligned else "interpolated",
            "wall_s": None, "real_time_factor": None,
            **({} if load is None and observer else {"load": repr(load), "observer": observer})}
        self.duration = duration
        self.lockstep = law == "python" and not firmware and integrator == "exact"      # `_lockstep` runs it

    def args(self, plant: PlantParams) -> tuple:
        """The kernel's arguments (`_simulate`'s up to `c_step`) for the run on `plant`'s sensor noise."""
        noise = noise_sequence(plant.sensor, self.noise_duration)
        return self._args[:6] + (noise,) + self._args[7:]

    def metadata(self, wall: float, extra: dict) -> dict:
        """A run's `TrackingResult.metadata`: `extra` (a C law's check) after the law's name, `wall` [s] the
        kernel's time."""
        m = self._metadata
        head = {"law": m["law"], **({"firmware": True} if "firmware" in m else {})}
        return {**head, **extra, **{k: v for k, v in m.items() if k not in head},
                "wall_s": wall, "real_time_factor": self.duration / wall if wall > 0 else float("inf")}


def _arrays(args, nc: int) -> tuple[np.ndarray, ...]:
    """The kernel's state and records for a run of `args` from rest: s, xc, uh, rec, adc_codes, dac_codes."""
    n_samples, n_total, out_every = args[10], args[11], args[12]
    return (np.zeros(N_STATES), np.zeros(nc), np.zeros(n_samples), np.empty((n_total // out_every + 1, 3)),
            np.full(n_samples, -1, dtype=np.int32), np.full(n_samples, -1, dtype=np.int32))


def _whole_run(args, nc: int, c_step) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(records, ADC codes, DAC codes) of the run from rest (the C law keeps its own state: always whole)."""
    s, xc, uh, rec, adc_codes, dac_codes = _arrays(args, nc)
    r = _simulate(*args, c_step, s, xc, uh, rec, adc_codes, dac_codes, 0, args[10], 0)
    return rec[:r], adc_codes, dac_codes


#: Noise-free start-ups of the Python law's runs kept per process (`_python_law_run`; ~1 MB each: 0.45 s of rows).
_start_ups = StartUps(48)


def _python_law_run(reference, args, nc: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`_whole_run` of the Python law, its ticks before the sensor noise (`noise_free_steps`) simulated once
    per process for every seed of the same run when `reference` is hashable: the same kernel and
    arithmetic, so the same records and codes to the bit."""
    ticks, (s, xc, uh, rec, adc_codes, dac_codes), r = _start_up(reference, args, nc)
    r = _simulate(*args, None, s, xc, uh, rec, adc_codes, dac_codes, ticks, args[10], r)
    return rec[:r], adc_codes, dac_codes


def _start_up(reference, args, nc: int) -> tuple[int, tuple[np.ndarray, ...], int]:
    """(the ticks before the sensor noise, `_arrays` with their state after them, the rows recorded): the
    noise-free start-up of the Python law's run of `args`, from `_start_ups` when known."""
    n_samples = args[10]
    # the last tick stays for the second call, which records the end (a start-up never does)
    ticks = noise_free_steps(args[6], args[8], n_samples - 1)
    # everything but the reference's samples (the reference stands for them) and the noise (zero until then)
    key = StartUps.key(reference, ticks, *(a.tobytes() if isinstance(a, np.ndarray) else a
                                           for k, a in enumerate(args) if k not in (5, 6)))
    s, xc, uh, rec, adc_codes, dac_codes = _arrays(args, nc)
    known = _start_ups.get(key)
    if known is None:
        r = _simulate(*args, None, s, xc, uh, rec, adc_codes, dac_codes, 0, ticks, 0)
        _start_ups.put(key, (s, xc, uh[:ticks], rec[:r], adc_codes[:ticks], dac_codes[:ticks]))
    else:
        s0, xc0, uh0, rec0, adc0, dac0 = known
        s[:], xc[:], uh[:ticks], adc_codes[:ticks], dac_codes[:ticks] = s0, xc0, uh0, adc0, dac0
        r = len(rec0)
        rec[:r] = rec0
    return ticks, (s, xc, uh, rec, adc_codes, dac_codes), r


#: Seeds `_lockstep` runs together: 4 took 3.2-3.3 ms a 1.5 s run (fig8, 2 loaded cores), 2 and 8 3.6, 16 4.1-4.4
#: (their records and noise tables in as many memory streams), one alone 4.6 (`_simulate` one by one: 4.5-4.7).
LOCKSTEP = 4


def _lockstep_runs(reference, loop: "_Loop", plants: Sequence[PlantParams]) -> list[tuple[np.ndarray, float]]:
    """(records, kernel wall time [s]) of the Python law's runs of `loop` on each of `plants`' noise, by
    `_lockstep` from their common noise-free start-up: `_python_law_run`'s records to the bit. The wall time is
    the call's share."""
    args = [loop.args(plant) for plant in plants]
    start = _time.perf_counter()
    ticks, (s0, xc0, uh0, rec0, _, _), r = _start_up(reference, args[0], loop.nc)
    if any(noise_free_steps(a[6], a[8], a[10] - 1) != ticks for a in args):     # another onset: one by one
        return [(_python_law_run(reference, a, loop.nc)[0], 0.0) for a in args]
    S = len(plants)
    lo = max(0, int(ticks * loop.T * NOISE_RATE) - 2)         # the rows the ticks from `ticks` on read
    noises = stacked_tables([a[6] for a in args], lo, 0)
    s, xc = np.repeat(s0[None], S, 0), np.repeat(xc0[None], S, 0)
    uh, rec = np.empty((S,) + uh0.shape), np.empty((S,) + rec0.shape)       # written before they are read
    uh[:, :ticks], rec[:, :r] = uh0[:ticks], rec0[:r]
    x = args[0]
    r = _lockstep(*x[:6], noises, lo, *x[7:18], *x[19:24], s, xc, uh, rec, ticks, r)
    wall = (_time.perf_counter() - start) / S
    return [(rec[q, :r], wall) for q in range(S)]


def _traces(rec: np.ndarray, t: np.ndarray, h: float, aligned: bool) -> tuple[np.ndarray, ...]:
    """(x, x_s + n, u) of the kernel's rows on the output grid `t` [s] (sub-step `h` [s])."""
    if aligned:
        rec = rec[:t.size]
        return rec[:, 0], rec[:, 1], rec[:, 2]
    tf = np.arange(rec.shape[0]) * h
    return (np.interp(t, tf, rec[:, 0]), np.interp(t, tf, rec[:, 1]),
            rec[np.clip(np.searchsorted(tf, t, side="right") - 1, 0, rec.shape[0] - 1), 2])


def law_io(reference: Reference, duration: float, plant: PlantParams = PlantParams(),
           spec: DesignSpec | None = None, *, sample_rate: float = 10e3, method: str = "euler",
           adc: Converter = _DEFAULT_ADC, dac: Converter = _DEFAULT_DAC, delay: float = DEFAULT_DELAY,
           firmware: bool = False) -> dict[str, np.ndarray]:
    """The Python law's inputs and outputs per sample of a `simulate_dsp` run: ``adc`` codes,
    ``x_ref`` [m], ``dac`` codes (what a generated C law is checked on); `firmware`: the firmware law's."""
    if adc is None or dac is None:
        raise ParameterError("law_io: the codes need both converters (an ideal one has none)")
    return _run(reference, duration, plant, required_design(spec, "law_io"), sample_rate, method, adc, dac, delay, None,
                "exact", "python", firmware=firmware)[1]


def c_law(gains, T: float, method: str, precision: str, adc: Converter, dac: Converter, sensitivity: float,
          firmware: bool = False):
    """The generated C law of these figures (`firmware`: the firmware law), compiled (`discrete.cbuild.compiled`)."""
    target = LawTarget(gains, T, method, precision, adc, dac, sensitivity, describe_gains(gains, T, method),
                       firmware)
    files = law_sources(target, "loop")
    return compiled(files["piezo_law.h"], files["piezo_law.c"])
