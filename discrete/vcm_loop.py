"""Sampled runs of Liu et al. (2005) on the rigid VCM and the open-loop PZT staircase.

* Fig. 13: the IVSC on the rigid VCM design model of Eq. 2-3 / 16, exact ZOH between
  samples (`support.kernels.zoh`), with exact states (the paper's simulation) or the DSP of
  `discrete.vcm_dsp`;
* Fig. 11-12: the chirp identification data and the regressors of Eq. 12;
* Fig. 14: the PZT pulse train under a held VCM voltage on the three-body plant.

Results are `laws.result.TrackingResult` with the named extra signals in ``signals``.
SI units throughout. The loops call the plant's `plants.vcm_threebody.advance_states`, which numba's
cache does not follow: a change there must come with a change of this file (or its cache deleted).
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

from piezo_smc.discrete import vcm_dual
from piezo_smc.discrete.converters import Converter, quantize
from piezo_smc.discrete.vcm_dsp import IVSCLoop, SampledConfig, piecewise, position_noise, pzt_dac, sense, sense_samples
from piezo_smc.discrete.vcm_dual import DualConfig, Phase
from piezo_smc.laws.result import TrackingResult
from piezo_smc.laws.vcm_ifc import IFCController, IFCDesign
from piezo_smc.laws.vcm_ivsc import IVSCDesign, ivsc_law
from piezo_smc.laws.vcm_switch import Mode
from piezo_smc.support.kernels import zoh
from piezo_smc.plants.liu_paper import (CHIRP_AMPLITUDE_V, CHIRP_DURATION_S, CHIRP_F0_HZ, CHIRP_F1_HZ, IFC_HOLD_V,
                                        STAIRCASE_PERIOD_S)
from piezo_smc.plants.vcm import IV, XI1, XI1_DOT, VCMPlantParams, vcm_rigid_matrices
from piezo_smc.plants.vcm_threebody import (I_B, I_F, S2_B, S2_F, U2_B, U2_F, V_TABLE, X_TABLE, ThreeBodyPlant,
                                            advance_states, contact_force, kernel_params)


# --------------------------------------------------------------------------- Fig. 13
def run_ivsc_design_model(design: IVSCDesign, plant: VCMPlantParams, cfg: SampledConfig,
                          t_end: float, steps: list[tuple[float, float]],
                          disturbance: list[tuple[float, float]], ideal: bool = False) -> TrackingResult:
    """IVSC on the rigid VCM design model of Eq. 2-3 / 16 (the paper's Fig. 13 simulation).

    Parameters
    ----------
    design : IVSCDesign
    plant : VCMPlantParams  (m_total, c_v, L1, R1, Kv, Km used)
    cfg : SampledConfig
    t_end : float  [s]
    steps : list of (t [s], r [m])  reference steps
    disturbance : list of (t [s], F [N])  load-force steps (F opposes the +x motion, the Ft of Eq. 2)
    ideal : bool  True: the controller sees the exact states (X2 velocity, X3 acceleration of the
        model) and the DAC only saturates -- the paper's simulation; False: quantized sensor,
        filtered derivatives, 16-bit DAC (the DSP realization). Both hold each command
        ``cfg.delay_samples`` samples before it reaches the coil.
    """
    Ad, Bd = rigid_zoh(plant, cfg.T)
    loop = IVSCLoop(design, cfg)
    loop.reset(0.0)
    f = loop.filt
    ts, rs = (np.array(v, dtype=np.float64).reshape(-1) for v in zip(*steps)) if steps else (np.zeros(0),) * 2
    td, Fd = (np.array(v, dtype=np.float64).reshape(-1) for v in zip(*disturbance)) if disturbance else (np.zeros(0),) * 2
    out = _design_model_kernel(
        Ad, Bd, np.array([plant.c_v, plant.Kv, plant.m_total]),
        design.law_vector, ideal, np.ascontiguousarray(f.Ad), np.ascontiguousarray(f.Bd), f.Cd,
        np.ascontiguousarray(f.Dd), f.s.copy(), loop.Z, cfg.T, int(round(t_end * cfg.fs)), ts, rs, td, Fd,
        cfg.delay_samples, _converters(cfg))
    rec = dict(zip(_DESIGN_MODEL_SIGNALS, out))
    return TrackingResult(rec["t"], rec["r"], rec["x"], rec["y"], rec["u"],
                          {"realization": "model" if ideal else "dsp", "fs_Hz": cfg.fs},
                          {k: rec[k] for k in ("ueq", "du", "v", "a", "I", "F", "sigma")})


#: The rows of `_design_model_kernel`'s output, in order.
_DESIGN_MODEL_SIGNALS = ("t", "r", "x", "y", "u", "ueq", "du", "v", "a", "I", "F", "sigma")


@numba.njit(cache=True, error_model="numpy")
def _step_value(ts, vals, t):
    """`discrete.vcm_dsp.piecewise` of the steps ``(ts[i] [s], vals[i])`` at ``t`` [s]."""
    val = 0.0
    for i in range(ts.shape[0]):
        if t >= ts[i] - 1e-12:
            val = vals[i]
    return val


@numba.njit(cache=True, error_model="numpy")
def _design_model_kernel(Ad, Bd, mech, law, ideal, fA, fB, fC, fD, fs0, Z, T, n, ts, rs, td, Fd, delay_n, conv):
    """The sample loop of `run_ivsc_design_model`, the same operations in the same order as its
    Python form (`vcm_dsp.IVSCLoop`, `sense`, `vcm_dac`, `CommandDelay`; see tests/test_vcm_compiled.py).

    ``mech`` = (c_v [N s/m], Kv [N/A], m [kg]); ``conv``: `_converters`; ``fA..fD``, ``fs0``: the derivative
    filter's matrices and state.  Returns the rows of `_DESIGN_MODEL_SIGNALS`, one column per sample.
    """
    cv, Kv, m = mech[0], mech[1], mech[2]
    v_lo, v_lsb, codes, s_min, s_max, s_lsb = conv[0], conv[1], conv[2], conv[3], conv[4], conv[5]
    out = np.zeros((12, n))
    xs = np.zeros(3)
    fs = fs0.copy()
    queue = np.zeros(max(delay_n, 1))
    head = 0
    for k in range(n):
        t = k * T
        r = _step_value(ts, rs, t)
        F = _step_value(td, Fd, t)
        acc = (-cv * xs[1] + Kv * xs[2] - F) / m
        if ideal:
            y = xs[0]
            U, ueq, du, sig = ivsc_law(y, xs[1], acc, Z, r, law)
        else:
            y = np.rint(min(max(xs[0], s_min), s_max) / s_lsb) * s_lsb
            est, fs = _filter_update(fA, fB, fC, fD, fs, y)
            U, ueq, du, sig = ivsc_law(y, est[1], est[2], Z, r, law)
            U = v_lo + quantize(U, v_lo, v_lsb, codes, False) * v_lsb
        Z += T * (r - y)
        applied = U
        if delay_n > 0:
            applied = queue[head]
            queue[head] = U
            head = (head + 1) % delay_n
        xn = np.dot(Ad, xs) + np.dot(Bd, np.array([applied, F]))
        out[0, k], out[1, k], out[2, k], out[3, k], out[4, k], out[5, k] = t, r, xs[0], y, U, ueq
        out[6, k], out[7, k], out[8, k], out[9, k], out[10, k], out[11, k] = du, xs[1], acc, xs[2], F, sig
        xs = xn
    return out


def run_ivsc_threebody(design: IVSCDesign, plant: VCMPlantParams, cfg: SampledConfig, t_end: float,
                       r: float) -> TrackingResult:
    """The IVSC alone (no fine stage) on the forward VCM of the three-body plant, table with friction.

    The forward hammer starts at its gap from the stuck table; the DSP reads the table position
    (`sense`) and runs `IVSCLoop`; the backward actuator stays at 0 V.  The sample loop is compiled
    (`_threebody_ivsc_kernel`: the Python loop's operations in its order, tests/test_vcm_compiled.py).

    Parameters
    ----------
    design : IVSCDesign
    plant : VCMPlantParams
    cfg : SampledConfig  (dt_plant: integrator step)
    t_end : float  [s]
    r : float  [m]  reference step at t = 0
    """
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    loop = IVSCLoop(design, cfg)
    loop.reset(0.0)
    f = loop.filt
    out = _threebody_ivsc_kernel(
        pl.y, kernel_params(plant), pl.dt, _substeps(cfg), design.law_vector, np.ascontiguousarray(f.Ad),
        np.ascontiguousarray(f.Bd), f.Cd, np.ascontiguousarray(f.Dd), f.s.copy(), loop.Z, cfg.T,
        int(round(t_end * cfg.fs)), float(r), _converters(cfg))
    rec = dict(zip(("t", "x", "y", "u", "ueq", "du"), out))
    return TrackingResult(rec["t"], np.full(len(rec["t"]), r), rec["x"], rec["y"], rec["u"],
                          {"realization": "dsp", "fs_Hz": cfg.fs}, {"ueq": rec["ueq"], "du": rec["du"]})


def _substeps(cfg: SampledConfig) -> int:
    """Integrator steps per sample, as `ThreeBodyPlant.advance` rounds them [-]."""
    return int(round(cfg.T / cfg.dt_plant))


def _converters(cfg: SampledConfig) -> np.ndarray:
    """(VCM DAC lo [V], lsb [V], codes, sensor min, max, lsb [m]) of ``cfg`` for the compiled loops."""
    lsb = (cfg.vcm_max - cfg.vcm_min) / (2 ** cfg.dac_bits)
    return np.array([cfg.vcm_min, lsb, float(2 ** cfg.dac_bits), cfg.sensor_min, cfg.sensor_max, cfg.sensor_lsb])


@numba.njit(cache=True, error_model="numpy")
def _filter_update(fA, fB, fC, fD, fs, y):
    """`vcm_dsp.DerivativeFilter.update` with numpy's arithmetic: the estimate (x, v, a) and the next state."""
    est = np.empty(3)           # numpy's C @ s for this F-ordered C: row sums left to right, not BLAS
    for i in range(3):
        est[i] = fC[i, 0] * fs[0] + fC[i, 1] * fs[1] + fC[i, 2] * fs[2] + fD[i] * y
    return est, np.dot(fA, fs) + fB * y


@numba.njit(cache=True, error_model="numpy")
def _threebody_ivsc_kernel(y, prm, dt, nsub, law, fA, fB, fC, fD, fs0, Z, T, n, r, conv):
    """The sample loop of `run_ivsc_threebody` (`sense`, `IVSCLoop.step`, `vcm_dac`, `ThreeBodyPlant.advance`
    in that order) on the plant state ``y`` (advanced in place; ``prm``: `kernel_params`, ``nsub`` steps of
    ``dt`` [s] a sample); ``conv``: `_converters`.  Returns the rows t, x, y, u, ueq, du, one column a sample."""
    v_lo, v_lsb, codes, s_min, s_max, s_lsb = conv[0], conv[1], conv[2], conv[3], conv[4], conv[5]
    out = np.zeros((6, n))
    u = np.zeros(5)
    fs = fs0.copy()
    no_rec = np.zeros((0, y.shape[0]))
    for k in range(n):
        x = y[X_TABLE]
        ym = np.rint(min(max(x, s_min), s_max) / s_lsb) * s_lsb
        est, fs = _filter_update(fA, fB, fC, fD, fs, ym)
        U, ueq, du, _ = ivsc_law(ym, est[1], est[2], Z, r, law)
        Z += T * (r - ym)
        u[0] = v_lo + quantize(U, v_lo, v_lsb, codes, False) * v_lsb
        out[0, k], out[1, k], out[2, k], out[3, k], out[4, k], out[5, k] = k * T, x, ym, u[0], ueq, du
        advance_states(y, u, prm, dt, nsub, no_rec, 0)
    return out


# --------------------------------------------------------------------------- Fig. 11 data
def identification_data(plant: VCMPlantParams, cfg: SampledConfig, amplitude: float = CHIRP_AMPLITUDE_V,
                        f0: float = CHIRP_F0_HZ, f1: float = CHIRP_F1_HZ, duration: float = CHIRP_DURATION_S,
                        noise_x: float = 0.0, noise_i: float = 0.0,
                        rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
    """Chirp experiment of Section 5.1 on the free VCM (hammer not in contact).

    Parameters
    ----------
    plant : VCMPlantParams
    cfg : SampledConfig  (fs, DAC, sensor LSB and window used: the reading is clipped to
        ``[sensor_min, sensor_max]`` as the paper's +-250 um sensor would clip it)
    amplitude : float  [V]  chirp amplitude (0.05 V)
    f0, f1 : float  [Hz]  start and end frequency (0.9 and 3.8 Hz)
    duration : float  [s]  (40 s)
    noise_x : float  [m]  RMS white noise added to the displacement before quantization
    noise_i : float  [A]  RMS white noise on the current measurement
    rng : numpy Generator  for the noise (required if a noise level is > 0)

    Returns
    -------
    dict with t [s], V [V] (the DAC output, known exactly), x_true [m], v_true [m/s],
    I_true [A], x_meas [m] (clipped to the window, quantized to the sensor LSB), I_meas [A],
    clipped (bool per sample: the true position is outside the window)
    """
    n = int(round(duration * cfg.fs))
    t = np.arange(n) * cfg.T
    phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / duration * t ** 2)
    V = Converter(cfg.dac_bits, cfg.vcm_min, cfg.vcm_max, name="VCM DAC")(amplitude * np.sin(phase))
    X = simulate_vcm(plant, V, cfg.fs)
    x_meas = X[:, XI1].copy()
    I_meas = X[:, IV].copy()
    if noise_x > 0 or noise_i > 0:
        if rng is None:
            raise ValueError("a seeded numpy Generator is required for measurement noise")
        x_meas = x_meas + noise_x * rng.standard_normal(n)
        I_meas = I_meas + noise_i * rng.standard_normal(n)
    x_meas = sense_samples(x_meas, cfg)
    clipped = (X[:, XI1] < cfg.sensor_min) | (X[:, XI1] > cfg.sensor_max)
    return {"t": t, "V": V, "x_true": X[:, XI1], "v_true": X[:, XI1_DOT], "I_true": X[:, IV],
            "x_meas": x_meas, "I_meas": I_meas, "clipped": clipped}


def regressors(data: dict[str, np.ndarray], fs: float, cutoff: float = 20.0
               ) -> dict[str, np.ndarray]:
    """Signals of Eq. 12 from the measurements: the same zero-phase low-pass on V, Iv and xi1
    (the linear relation of Eq. 3 and Eq. 2 is kept by filtering every signal alike), then
    central differences for dIv/dt, xi1_dot and xi1_ddot.

    Parameters
    ----------
    data : dict  from `identification_data`
    fs : float  [Hz]
    cutoff : float  [Hz]  low-pass corner (4th-order Butterworth, applied forward-backward)
    """
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, cutoff, fs=fs, output="sos")
    # the DAC holds V(k) over [kT, (k+1)T): the voltage centred on the sample instant kT is the
    # mean of V(k-1) and V(k) (without this the half-sample delay biases L1 by a few %)
    V = np.asarray(data["V"], dtype=float)
    Vc = np.concatenate(([V[0]], 0.5 * (V[1:] + V[:-1])))
    Vf = sosfiltfilt(sos, Vc)
    If = sosfiltfilt(sos, data["I_meas"])
    xf = sosfiltfilt(sos, data["x_meas"])
    T = 1.0 / fs
    v = np.gradient(xf, T)
    a = np.gradient(v, T)
    dI = np.gradient(If, T)
    return {"V": Vf, "I": If, "dI": dI, "x": xf, "v": v, "a": a}


def simulate_vcm(plant: VCMPlantParams, V: np.ndarray, fs: float) -> np.ndarray:
    """Rigid-VCM response (columns `plants.vcm.RIGID_NAMES`: xi1 [m], xi1_dot [m/s], Iv [A]) to a sampled voltage (ZOH)."""
    Ad, Bd = rigid_zoh(plant, 1.0 / fs)
    return _lti_run(Ad, np.ascontiguousarray(Bd[:, 0]), np.ascontiguousarray(V, dtype=float))


@lru_cache(maxsize=64)
def rigid_zoh(plant: VCMPlantParams, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of the rigid VCM (`plants.vcm.vcm_rigid_matrices`) under a ZOH of ``T`` [s] (`support.kernels.zoh`),
    computed once per (plant, T): C-contiguous and read-only (liu-fig11 runs the same plant ~40 times)."""
    A, B, _ = vcm_rigid_matrices(plant)
    out = tuple(np.ascontiguousarray(m) for m in zoh(A, B, T))
    for m in out:
        m.flags.writeable = False
    return out


@numba.njit(cache=True)
def _lti_run(Ad, b, V):
    """States of ``s(k+1) = Ad s(k) + b V(k)`` from rest, one row per sample (the state before V(k))."""
    n, m = V.shape[0], b.shape[0]
    X = np.zeros((n, m))
    s, nxt = np.zeros(m), np.zeros(m)
    for k in range(n):
        for i in range(m):
            X[k, i] = s[i]
        for i in range(m):
            acc = b[i] * V[k]
            for j in range(m):
                acc += Ad[i, j] * s[j]
            nxt[i] = acc
        s, nxt = nxt, s
    return X


# --------------------------------------------------------------------------- Fig. 14
def run_staircase(plant: VCMPlantParams, amplitudes: np.ndarray, cfg: SampledConfig,
                  period: float = STAIRCASE_PERIOD_S, v_vcm: float = IFC_HOLD_V) -> dict[str, np.ndarray]:
    """Open-loop PZT pulse train under a constant VCM voltage (Fig. 14).

    Each period starts with a one-sample pulse (Eq. 36) of the next amplitude; the forward
    hammer starts in static contact with the stuck table.  The sample loop is compiled
    (`_staircase_kernel`, tests/test_vcm_compiled.py).

    Parameters
    ----------
    plant : VCMPlantParams
    amplitudes : ndarray  [V]  pulse amplitudes, one per period
    cfg : SampledConfig  (fs gives the pulse width, dt_plant the integrator step)
    period : float  [s]  pulse period (0.1 s)
    v_vcm : float  [V]  held VCM voltage (2 V)

    Returns
    -------
    dict with t [s] and x [m] at the sample rate, V_pzt [V] per sample, x_before/x_after [m]
    per pulse (position at the start and at the end of each period).
    """
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    pl.contact_state(v_vcm)
    ns = int(round(period * cfg.fs))
    pulses = np.array([pzt_dac(A, cfg) for A in amplitudes], dtype=np.float64)
    x, vp, xb, xa = _staircase_kernel(pl.y, kernel_params(plant), pl.dt, _substeps(cfg),
                                      np.array([v_vcm, 0.0, 0.0, 0.0, 0.0]), pulses, ns)
    return {"t": np.arange(len(x)) * cfg.T, "x": x, "V_pzt": vp, "x_before": xb, "x_after": xa}


@numba.njit(cache=True)
def _staircase_kernel(y, prm, dt, nsub, u0, pulses, ns):
    """The sample loop of `run_staircase` on the plant state ``y`` (advanced in place): per period the DAC's
    pulse ``pulses[j]`` [V] for one sample, then ``ns - 1`` samples at 0 V, ``nsub`` steps of ``dt`` [s] a
    sample, inputs ``u0`` otherwise.  Returns x and V_pzt per sample, x before and after each period [m]."""
    m = pulses.shape[0]
    x, vp = np.zeros(ns * m), np.zeros(ns * m)
    xb, xa = np.zeros(m), np.zeros(m)
    u = u0.copy()
    no_rec = np.zeros((0, y.shape[0]))
    k = 0
    for j in range(m):
        xb[j] = y[X_TABLE]
        for i in range(ns):
            u[1] = pulses[j] if i == 0 else 0.0
            x[k] = y[X_TABLE]
            vp[k] = u[1]
            advance_states(y, u, prm, dt, nsub, no_rec, 0)
            k += 1
        xa[j] = y[X_TABLE]
    return x, vp, xb, xa


# --------------------------------------------------------------------------- Fig. 15
#: The phases of `discrete.vcm_dual.Phase` as the compiled loop numbers them.
_PHASES = (Phase.BRAKE, Phase.RAMP, Phase.HOLD, Phase.APPROACH)
_BRAKE, _RAMP, _HOLD, _APPROACH = range(4)
_ROUGH, _FINE, _DONE = Mode.ROUGH.value, Mode.FINE.value, Mode.DONE.value
#: The rows of `_dual_kernel`'s record, in order (`run_dual`'s signals after t, r, x, y, u).
_DUAL_SIGNALS = ("t", "r", "x", "y", "u", "ueq", "du", "mode", "side", "V_pzt", "V_vcm_f", "V_vcm_b")
#: The fields of a move in `_dual_kernel`'s move vector (`discrete.vcm_dual.Move`; NaN for None).
_MOVE_FIELDS = ("reference", "t_start", "side", "t_contact", "t_fine", "t_done", "handovers", "fine_entries",
                "phase", "t_phase", "ramp_from_v")
#: The state `_dual_kernel` carries from one move to the next: the switch's mode, its reference and whether it
#: has one, `DualSwitch.latch_held`, the previous mode, samples since the last pulse, the retract ends of the
#: forward and backward actuators [s], the compute delay's queue head, the integral Z [m s].
(_S_MODE, _S_REF, _S_HAS_REF, _S_LATCH_HELD, _S_PREV, _S_SINCE, _S_RETRACT_F, _S_RETRACT_B, _S_HEAD, _S_Z) = range(10)
#: The IFC's state (`laws.vcm_ifc.IFCController`: g, v0, v_nomove, the last pulse and position, NaN for None).
(_I_G, _I_V0, _I_VNOMOVE, _I_LAST_V, _I_LAST_POS) = range(5)


def run_dual(plant: VCMPlantParams, design: IVSCDesign, ifc: IFCDesign, cfg: SampledConfig,
             steps: list[tuple[float, float]], t_end: float, dual: DualConfig = DualConfig()) -> TrackingResult:
    """`discrete.vcm_dual.run_dual` with its sample loop compiled: one `_dual_kernel` call per move, the same
    operations in the same order (the same trace and moves bit for bit, tests/test_vcm_compiled.py).

    An IFC that fits its threshold (``ifc.fit_v0``: `numpy.polyfit`) runs the Python loop.  Parameters and
    result as `discrete.vcm_dual.run_dual`.
    """
    if ifc.fit_v0:
        return vcm_dual.run_dual(plant, design, ifc, cfg, steps, t_end, dual)
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    n = int(round(t_end * cfg.fs))
    lag = max(1, int(round(dual.rest_window * cfg.fs)))
    noise = position_noise(cfg, n)
    loop = IVSCLoop(design, cfg)
    f = loop.filt
    g0 = IFCController(ifc).g
    ts, rs = (np.array(v, dtype=np.float64).reshape(-1) for v in zip(*steps)) if steps else (np.zeros(0),) * 2
    pzt_lsb = (cfg.pzt_max - cfg.pzt_min) / (2 ** cfg.dac_bits)
    ctl = np.array([dual.eps, dual.tol, dual.retract_v, dual.rest_codes * cfg.sensor_lsb, dual.brake_v,
                    dual.hold_ramp, float(dual.correct_overshoot), dual.approach_v, dual.approach_min_t,
                    dual.approach_current, dual.approach_timeout, dual.settle_fraction, float(dual.max_handovers),
                    float(dual.latch), float(int(round(ifc.period * cfg.fs))), float(lag), cfg.T,
                    ifc.v_hold, ifc.aim, ifc.v_max, ifc.v_min, float(ifc.adapt), ifc.step_max, ifc.lsb, ifc.ratchet,
                    g0, float(ifc.v0), cfg.pzt_min, pzt_lsb])
    st = np.array([_ROUGH, 0.0, 0.0, 0.0, _ROUGH, ctl[14], -np.inf, -np.inf, 0.0, 0.0])
    queue = np.zeros((max(cfg.delay_samples, 1), 5))
    rec = np.zeros((len(_DUAL_SIGNALS), n))
    args = (kernel_params(plant), pl.dt, _substeps(cfg), design.law_vector, np.ascontiguousarray(f.Ad),
            np.ascontiguousarray(f.Bd), f.Cd, np.ascontiguousarray(f.Dd), ts, rs, noise, _converters(cfg), ctl,
            cfg.delay_samples)
    moves: list[np.ndarray] = []
    k = 0
    while k < n:                # `DualController.start_move`, then the samples of the move
        t = k * cfg.T
        r = piecewise(steps, t)
        y = sense(pl.x + noise[k], cfg)
        side = 1 if r >= y else -1
        if moves and moves[-1][2] != side:
            st[_S_RETRACT_F if moves[-1][2] > 0 else _S_RETRACT_B] = t + dual.retract_t
        moves.append(np.array([r, t, side, np.nan, np.nan, np.nan, 0.0, 0.0, _BRAKE, 0.0, 0.0]))
        loop.reset(side * y)
        st[_S_Z] = loop.Z
        ifs = np.array([g0, float(ifc.v0), 0.0, np.nan, np.nan])
        k = _dual_kernel(pl.y, f.s.copy(), ifs, st, moves[-1], queue, rec, k, n, *args)
    return TrackingResult(rec[0], rec[1], rec[2], rec[3], rec[4],
                          {"realization": "dsp", "fs_Hz": cfg.fs, "moves": [_move_dict(m) for m in moves],
                           "latch_held": bool(st[_S_LATCH_HELD])},
                          {key: rec[i] for i, key in enumerate(_DUAL_SIGNALS) if i >= 5})


def _move_dict(m: np.ndarray) -> dict:
    """A move vector of `_dual_kernel` as `discrete.vcm_dual.run_dual`'s ``metadata['moves']`` entry."""
    out: dict = dict(zip(_MOVE_FIELDS, (float(v) for v in m)))
    for key in ("t_contact", "t_fine", "t_done"):
        out[key] = None if np.isnan(out[key]) else out[key]
    for key in ("side", "handovers", "fine_entries"):
        out[key] = int(out[key])
    out["phase"] = _PHASES[int(m[8])].value
    return out


@numba.njit(cache=True)
def _py_max(a, b):
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return b if b > a else a


@numba.njit(cache=True)
def _py_min(a, b):
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@numba.njit(cache=True, error_model="numpy")
def _ifc_next_pulse(ifs, c, error, position):
    """`laws.vcm_ifc.IFCController.next_pulse` (without ``fit_v0``) on the state ``ifs`` (in place) [V]."""
    v_max, v_min, adapt, step_max, lsb, ratchet, aim = c[19], c[20], c[21], c[22], c[23], c[24], c[18]
    if adapt > 0.5 and not np.isnan(ifs[_I_LAST_V]) and not np.isnan(ifs[_I_LAST_POS]):
        V = ifs[_I_LAST_V]                                  # IFCController._learn
        step = _py_max(position - ifs[_I_LAST_POS], 0.0)
        if step < 0.5 * lsb:
            ifs[_I_VNOMOVE] = _py_max(ifs[_I_VNOMOVE], V)
            ifs[_I_V0] = _py_max(ifs[_I_V0], V)
        elif step < 2.0 * lsb:
            pass
        elif V > ifs[_I_V0]:
            ifs[_I_G] = step / (V - ifs[_I_V0]) ** 2
        else:
            ifs[_I_V0] = _py_min(_py_max(ifs[_I_VNOMOVE], 0.5 * V), 0.9 * V)
            ifs[_I_G] = step / (V - ifs[_I_V0]) ** 2
    if error <= 0.0:
        ifs[_I_LAST_V] = np.nan
        return 0.0
    want = _py_min(aim * error, step_max)
    V = ifs[_I_V0] + np.sqrt(want / ifs[_I_G])
    if ifs[_I_VNOMOVE] > 0.0:
        V = _py_min(V, ifs[_I_VNOMOVE] + ratchet)
    V = _py_min(_py_max(V, v_min), v_max)
    ifs[_I_LAST_V] = V
    ifs[_I_LAST_POS] = position
    return V


@numba.njit(cache=True, error_model="numpy")
def _dual_kernel(y, fs, ifs, st, mv, queue, rec, k0, n, prm, dt, nsub, law, fA, fB, fC, fD, ts, rs, noise, conv, c,
                 delay_n):
    """The samples of one move of `run_dual` from ``k0`` (whose move has just started) until the reference
    changes or ``n``; returns the next sample.  The plant state ``y``, the derivative filter's ``fs``, the IFC's
    ``ifs``, the controller's ``st``, the move ``mv``, the delay ``queue`` and the record ``rec`` (the rows of
    `_DUAL_SIGNALS`) are updated in place.  `discrete.vcm_dual.DualController.step`'s operations in its order;
    ``c``: the settings vector of `run_dual`, ``conv``: `_converters`."""
    v_lo, v_lsb, codes, s_min, s_max, s_lsb = conv[0], conv[1], conv[2], conv[3], conv[4], conv[5]
    eps, tol, retract_v, rest_thr, brake_v, hold_ramp = c[0], c[1], c[2], c[3], c[4], c[5]
    correct, approach_v, approach_min_t, approach_current, approach_timeout = c[6] > 0.5, c[7], c[8], c[9], c[10]
    settle_fraction, max_handovers, latch, period, lag, T = c[11], c[12], c[13] > 0.5, c[14], int(c[15]), c[16]
    v_hold, g0, v0_init, p_lo, p_lsb = c[17], c[25], c[26], c[27], c[28]
    R1, kc, cc, gf, gb = prm[5], prm[10], prm[11], prm[18], prm[19]
    u = np.zeros(5)
    no_rec = np.zeros((0, y.shape[0]))
    head = int(st[_S_HEAD])
    for k in range(k0, n):
        t = k * T
        r = _step_value(ts, rs, t)
        ym = np.rint(min(max(y[X_TABLE] + noise[k], s_min), s_max) / s_lsb) * s_lsb
        if k > k0 and r != mv[0]:
            st[_S_HEAD] = head
            return k
        at_rest = k >= lag and abs(ym - rec[3, k - lag]) <= rest_thr
        # DualController.step
        side = mv[2]
        if np.isnan(mv[3]):
            fc = (contact_force(y[S2_F] - y[X_TABLE] - gf, y[U2_F] - y[V_TABLE], kc, cc) if side > 0 else
                  contact_force(y[S2_B] + y[X_TABLE] - gb, y[U2_B] + y[V_TABLE], kc, cc))
            if fc > 0.0:
                mv[3] = t
        ys, rsd = side * ym, side * r
        # DualSwitch.update
        if st[_S_HAS_REF] < 0.5 or rsd != st[_S_REF]:
            st[_S_HAS_REF], st[_S_REF], st[_S_MODE] = 1.0, rsd, _ROUGH
        e = abs(rsd - ys)
        sw = 1 if abs(rsd - ys) >= eps else 0
        if sw == 1 and st[_S_MODE] != _ROUGH:
            if latch:
                st[_S_LATCH_HELD] = 1.0
            else:
                st[_S_MODE] = _ROUGH
        if st[_S_MODE] == _ROUGH and sw == 0:
            st[_S_MODE] = _FINE
        if st[_S_MODE] == _FINE and e <= tol and at_rest:
            st[_S_MODE] = _DONE
        elif st[_S_MODE] == _DONE and e > tol:
            st[_S_MODE] = _FINE
        mode = st[_S_MODE]
        # DualController._overshoot and _hand_over
        if (correct and mode != _ROUGH and rsd - ys < -tol and at_rest and (mv[8] == _RAMP or mv[8] == _HOLD)
                and mv[6] < max_handovers and st[_S_SINCE] >= settle_fraction * period):
            side = -side
            mv[2] = side
            mv[6] += 1.0
            mv[8], mv[9] = _APPROACH, t
            ifs[_I_G], ifs[_I_V0], ifs[_I_VNOMOVE], ifs[_I_LAST_V], ifs[_I_LAST_POS] = g0, v0_init, 0.0, np.nan, np.nan
            st[_S_MODE] = _FINE
            st[_S_SINCE] = period
            ys, rsd, mode = side * ym, side * r, st[_S_MODE]
        U = ueq = du = vpzt = 0.0
        if mode == _ROUGH:                                  # IVSCLoop.step
            est, fs = _filter_update(fA, fB, fC, fD, fs, ys)
            U, ueq, du, _ = ivsc_law(ys, est[1], est[2], st[_S_Z], rsd, law)
            st[_S_Z] += T * (rsd - ys)
        else:
            if np.isnan(mv[4]) or st[_S_PREV] == _ROUGH:    # (re-)entering the fine stage
                if np.isnan(mv[4]):
                    mv[4] = t
                mv[8], mv[7] = _BRAKE, mv[7] + 1.0
                st[_S_SINCE] = period
            U = _fine_voltage(mv, t, at_rest, y, side, R1, brake_v, hold_ramp, approach_v, approach_min_t,
                              approach_current, approach_timeout, v_hold)
            if mode == _FINE and mv[8] == _HOLD:
                if st[_S_SINCE] >= period and at_rest:
                    vpzt = _ifc_next_pulse(ifs, c, rsd - ys, ys)
                    st[_S_SINCE] = 0.0
                else:
                    st[_S_SINCE] += 1.0
        if mode == _DONE and np.isnan(mv[5]):
            mv[5] = t
        elif mode != _DONE:
            mv[5] = np.nan
        st[_S_PREV] = mode
        U = v_lo + quantize(U, v_lo, v_lsb, codes, False) * v_lsb
        vpzt = p_lo + quantize(vpzt, p_lo, p_lsb, codes, False) * p_lsb if vpzt > 0 else 0.0
        v_other = retract_v if t < (st[_S_RETRACT_B] if side > 0 else st[_S_RETRACT_F]) else 0.0
        if side > 0:
            u[0], u[1], u[2], u[3], u[4] = U, vpzt, v_other, 0.0, 0.0
        else:
            u[0], u[1], u[2], u[3], u[4] = v_other, 0.0, U, vpzt, 0.0
        rec[0, k], rec[1, k], rec[2, k], rec[3, k], rec[4, k], rec[5, k] = t, r, y[X_TABLE], ym, U, ueq
        rec[6, k], rec[7, k], rec[8, k], rec[9, k], rec[10, k], rec[11, k] = du, mode, side, vpzt, u[0], u[2]
        if delay_n > 0:                                     # CommandDelay
            for i in range(5):
                queue[head, i], u[i] = u[i], queue[head, i]
            head = (head + 1) % delay_n
        advance_states(y, u, prm, dt, nsub, no_rec, 0)
    st[_S_HEAD] = head
    return n


@numba.njit(cache=True, error_model="numpy")
def _fine_voltage(mv, t, at_rest, y, side, R1, brake_v, hold_ramp, approach_v, approach_min_t, approach_current,
                  approach_timeout, v_hold):
    """`discrete.vcm_dual.DualController._fine_voltage`: the VCM voltage [V] of the fine stage; advances the
    phase of the move ``mv`` (in place)."""
    if mv[8] == _APPROACH:
        stall = approach_v / R1
        elapsed = t - mv[9]
        if (elapsed > approach_min_t and y[I_F if side > 0 else I_B] >= approach_current * stall) \
                or elapsed > approach_timeout:
            mv[8], mv[9], mv[10] = _RAMP, t, approach_v
        return approach_v
    if mv[8] == _BRAKE:
        if not at_rest:
            return brake_v
        mv[8], mv[9], mv[10] = _RAMP, t, brake_v
    if mv[8] == _RAMP:
        q = 1.0 if hold_ramp <= 0 else (t - mv[9]) / hold_ramp
        if q < 1.0:
            q = _py_min(_py_max(q, 0.0), 1.0)
            return mv[10] + (v_hold - mv[10]) * (q * q * (3.0 - 2.0 * q))
        mv[8] = _HOLD
    return v_hold
