"""Sampled (DSP) realization of the Liu et al. (2005) controllers.

The paper ran its controllers from MATLAB/Simulink through two 16-bit DACs, with a
capacitive gap sensor of 10 nm resolution read by a 16-bit ADC (Section 4).  The
sample rate is not printed; we choose **fs = 1 kHz**:

* the IVSC closed-loop poles are at most ~62 rad/s (10 Hz), so 1 kHz leaves a factor
  ~100 and the Euler integral/derivative filters are accurate;
* Eq. 36 issues each PZT pulse as one-sample impulse ``delta(n - T)``, so the pulse
  width is one sample: 1 ms is ~10 periods of the PZT-hammer mode (~9 kHz), i.e. the
  stack reaches its full stroke during the pulse as Eq. 32 assumes;
* 1 kHz was the usual rate of Simulink real-time boards of the time.

What is modelled: ZOH DACs (16 bit; VCM channel +-10 V, PZT channel 0-15 V), position
quantized to 10 nm inside a 500 um measuring window (the sensor's +-250 um range,
centred at 225 um so that both targets 200 and 450 um are inside), no compute delay,
velocity and acceleration from a third-order critically damped state-variable
filter (bandwidth 200 Hz) of the measured position.  The plant between samples is
either the exact ZOH discretization of the rigid VCM (Fig. 13, the paper's simulation
model) or the three-body plant of `plants.vcm` integrated at 1e-7 s (Fig. 14-15).
SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from laws.vcm_control import (DualSwitch, IFCController, IFCDesign, IVSCDesign, ivsc_control)
from plants.vcm import (DT_DEFAULT, ThreeBodyPlant, VCMPlantParams, vcm_rigid_matrices,
                        zoh_discretize)


@dataclass(frozen=True)
class SampledConfig:
    """DSP settings (see module docstring for the reasons).

    Attributes
    ----------
    fs : float  [Hz]  sample rate
    dac_bits : int  DAC resolution
    vcm_range : tuple  [V]  VCM DAC/amplifier output range
    pzt_range : tuple  [V]  PZT amplifier output range
    sensor_lsb : float  [m]  gap-sensor resolution (10 nm)
    sensor_window : tuple  [m]  measuring window (500 um span)
    deriv_bw : float  [Hz]  bandwidth of the derivative filter
    dt_plant : float  [s]  integrator step of the three-body plant
    """

    fs: float = 1000.0
    dac_bits: int = 16
    vcm_range: tuple[float, float] = (-10.0, 10.0)
    pzt_range: tuple[float, float] = (0.0, 15.0)
    sensor_lsb: float = 10e-9
    sensor_window: tuple[float, float] = (-25e-6, 475e-6)
    deriv_bw: float = 200.0
    dt_plant: float = DT_DEFAULT

    @property
    def T(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.fs


def dac(u: float, rng: tuple[float, float], bits: int) -> float:
    """Saturate and quantize a DAC command [V] (mid-tread, ``2**bits`` codes over ``rng``)."""
    lo, hi = rng
    lsb = (hi - lo) / (2 ** bits)
    u = min(max(u, lo), hi - lsb)
    return lo + round((u - lo) / lsb) * lsb


def sense(x: float, cfg: SampledConfig) -> float:
    """Gap-sensor reading [m]: clipped to the window and quantized to ``sensor_lsb``."""
    lo, hi = cfg.sensor_window
    return round(min(max(x, lo), hi) / cfg.sensor_lsb) * cfg.sensor_lsb


class DerivativeFilter:
    """Third-order critically damped state-variable filter giving (x, x', x'') [m, m/s, m/s^2].

    Transfer function ``w^3 / (s + w)^3`` from the measurement to x, discretized with the
    bilinear (Tustin) rule.  A ZOH discretization read at the sample instants catches the
    ringing of x'' after each input step and returns a biased acceleration when ``w T`` is
    not small; Tustin tracks polynomial inputs (a constant acceleration is returned
    exactly after the transient).

    Parameters
    ----------
    bw : float  [Hz]  filter bandwidth
    T : float  [s]  sample period
    """

    def __init__(self, bw: float, T: float):
        from scipy.signal import cont2discrete

        w = 2 * np.pi * bw
        # scaled states q = (p, p'/w, p''/w^2) keep the matrices well conditioned
        A = w * np.array([[0, 1, 0], [0, 0, 1], [-1, -3, -3]], dtype=float)
        B = w * np.array([[0.0], [0.0], [1.0]])
        C = np.diag([1.0, w, w * w])
        Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.zeros((3, 1))), T, method="bilinear")
        self.Ad, self.Bd, self.Cd, self.Dd = Ad, Bd[:, 0], Cd, Dd[:, 0]
        self.s = np.zeros(3)

    def reset(self, x0: float) -> None:
        """Start at rest at ``x0`` [m] (steady state of the discrete filter)."""
        self.s = np.linalg.solve(np.eye(3) - self.Ad, self.Bd * x0)

    def update(self, y: float) -> np.ndarray:
        """Feed one measurement [m]; returns the (x, v, a) estimate at this sample."""
        out = self.Cd @ self.s + self.Dd * y
        self.s = self.Ad @ self.s + self.Bd * y
        return out


class IVSCLoop:
    """Sampled IVSC (Eq. 17-25): Euler integral of r - X1, filtered derivatives.

    Parameters
    ----------
    design : IVSCDesign
    cfg : SampledConfig
    """

    def __init__(self, design: IVSCDesign, cfg: SampledConfig):
        self.d = design
        self.cfg = cfg
        self.filt = DerivativeFilter(cfg.deriv_bw, cfg.T)
        self.Z = 0.0

    def reset(self, x0: float) -> None:
        """Start at position ``x0`` [m] at rest; ``Z = x0/KI`` makes sigma = 0 there (bumpless,
        same as working in coordinates relative to ``x0``)."""
        self.filt.reset(x0)
        self.Z = x0 / self.d.KI

    def step(self, y: float, r: float) -> tuple[float, float, float, float]:
        """Control for the measurement ``y`` [m] and reference ``r`` [m]: (U, Ueq, dU, sigma)."""
        _, X2, X3 = self.filt.update(y)
        out = ivsc_control(y, X2, X3, self.Z, r, self.d)
        self.Z += self.cfg.T * (r - y)
        return out


@dataclass
class LoopTrace:
    """Sampled traces of one run (SI units; one row per sample)."""

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    ueq: np.ndarray
    du: np.ndarray
    extra: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- Fig. 13
def run_ivsc_design_model(design: IVSCDesign, plant: VCMPlantParams, cfg: SampledConfig,
                          t_end: float, steps: list[tuple[float, float]],
                          disturbance: list[tuple[float, float]], ideal: bool = False) -> LoopTrace:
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
        filtered derivatives, 16-bit DAC (the DSP realization)
    """
    A, B, _ = vcm_rigid_matrices(plant)
    Ad, Bd = zoh_discretize(A, B, cfg.T)
    m = plant.m_total
    n = int(round(t_end * cfg.fs))
    loop = IVSCLoop(design, cfg)
    loop.reset(0.0)
    xs = np.zeros(3)
    out = {k: np.zeros(n) for k in ("t", "r", "x", "y", "u", "ueq", "du", "v", "a", "I", "F",
                                    "sigma")}
    for k in range(n):
        t = k * cfg.T
        r = _piecewise(steps, t)
        F = _piecewise(disturbance, t)
        acc = (-plant.c_v * xs[1] + plant.Kv * xs[2] - F) / m
        if ideal:
            y = xs[0]
            U, ueq, du, sig = ivsc_control(y, xs[1], acc, loop.Z, r, design)
            loop.Z += cfg.T * (r - y)
        else:
            y = sense(xs[0], cfg)
            U, ueq, du, sig = loop.step(y, r)
            U = dac(U, cfg.vcm_range, cfg.dac_bits)
        xn = Ad @ xs + Bd @ np.array([U, F])
        for key, val in (("t", t), ("r", r), ("x", xs[0]), ("y", y), ("u", U), ("ueq", ueq),
                         ("du", du), ("v", xs[1]), ("a", acc), ("I", xs[2]), ("F", F),
                         ("sigma", sig)):
            out[key][k] = val
        xs = xn
    return LoopTrace(out["t"], out["r"], out["x"], out["y"], out["u"], out["ueq"], out["du"],
                     {"v": out["v"], "a": out["a"], "I": out["I"], "F": out["F"],
                      "sigma": out["sigma"]})


def _piecewise(steps: list[tuple[float, float]], t: float) -> float:
    val = 0.0
    for ts, v in steps:
        if t >= ts - 1e-12:
            val = v
    return val


# --------------------------------------------------------------------------- Fig. 11 data
def identification_data(plant: VCMPlantParams, cfg: SampledConfig, amplitude: float = 0.05,
                        f0: float = 0.9, f1: float = 3.8, duration: float = 40.0,
                        noise_x: float = 0.0, noise_i: float = 0.0,
                        rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
    """Chirp experiment of Section 5.1 on the free VCM (hammer not in contact).

    Parameters
    ----------
    plant : VCMPlantParams
    cfg : SampledConfig  (fs, DAC, sensor LSB used)
    amplitude : float  [V]  chirp amplitude (0.05 V)
    f0, f1 : float  [Hz]  start and end frequency (0.9 and 3.8 Hz)
    duration : float  [s]  (40 s)
    noise_x : float  [m]  RMS white noise added to the displacement before quantization
    noise_i : float  [A]  RMS white noise on the current measurement
    rng : numpy Generator  for the noise (required if a noise level is > 0)

    Returns
    -------
    dict with t [s], V [V] (the DAC output, known exactly), x_true [m], v_true [m/s],
    I_true [A], x_meas [m] (quantized to the sensor LSB), I_meas [A]
    """
    A, B, _ = vcm_rigid_matrices(plant)
    Ad, Bd = zoh_discretize(A, B, cfg.T)
    n = int(round(duration * cfg.fs))
    t = np.arange(n) * cfg.T
    phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / duration * t ** 2)
    V = np.array([dac(amplitude * np.sin(ph), cfg.vcm_range, cfg.dac_bits) for ph in phase])
    X = np.zeros((n, 3))
    s = np.zeros(3)
    for k in range(n):
        X[k] = s
        s = Ad @ s + Bd[:, 0] * V[k]
    x_meas = X[:, 0].copy()
    I_meas = X[:, 2].copy()
    if noise_x > 0 or noise_i > 0:
        if rng is None:
            raise ValueError("a seeded numpy Generator is required for measurement noise")
        x_meas = x_meas + noise_x * rng.standard_normal(n)
        I_meas = I_meas + noise_i * rng.standard_normal(n)
    x_meas = np.round(x_meas / cfg.sensor_lsb) * cfg.sensor_lsb
    return {"t": t, "V": V, "x_true": X[:, 0], "v_true": X[:, 1], "I_true": X[:, 2],
            "x_meas": x_meas, "I_meas": I_meas}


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
    """Rigid-VCM response (rows: xi1 [m], xi1_dot [m/s], Iv [A]) to a sampled voltage (ZOH)."""
    A, B, _ = vcm_rigid_matrices(plant)
    Ad, Bd = zoh_discretize(A, B, 1.0 / fs)
    X = np.zeros((len(V), 3))
    s = np.zeros(3)
    for k in range(len(V)):
        X[k] = s
        s = Ad @ s + Bd[:, 0] * V[k]
    return X


# --------------------------------------------------------------------------- Fig. 14
def run_staircase(plant: VCMPlantParams, amplitudes: np.ndarray, cfg: SampledConfig,
                  period: float = 0.1, v_vcm: float = 2.0, record_every: int = 0
                  ) -> dict[str, np.ndarray]:
    """Open-loop PZT pulse train under a constant VCM voltage (Fig. 14).

    Each period starts with a one-sample pulse (Eq. 36) of the next amplitude; the forward
    hammer starts in static contact with the stuck table.

    Parameters
    ----------
    plant : VCMPlantParams
    amplitudes : ndarray  [V]  pulse amplitudes, one per period
    cfg : SampledConfig  (fs gives the pulse width, dt_plant the integrator step)
    period : float  [s]  pulse period (0.1 s)
    v_vcm : float  [V]  held VCM voltage (2 V)
    record_every : int  if > 0, also return a fine trace every this many integrator steps

    Returns
    -------
    dict with t [s] and x [m] at the sample rate, V_pzt [V] per sample, x_before/x_after [m]
    per pulse (position at the start and at the end of each period).
    """
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    pl.contact_state(v_vcm)
    ns = int(round(period * cfg.fs))
    n = ns * len(amplitudes)
    t = np.arange(n) * cfg.T
    x = np.zeros(n)
    vp = np.zeros(n)
    xb = np.zeros(len(amplitudes))
    xa = np.zeros(len(amplitudes))
    fine = []
    u = np.array([v_vcm, 0.0, 0.0, 0.0, 0.0])
    k = 0
    for j, A in enumerate(amplitudes):
        xb[j] = pl.x
        for i in range(ns):
            u[1] = dac(A, cfg.pzt_range, cfg.dac_bits) if i == 0 else 0.0
            x[k] = pl.x
            vp[k] = u[1]
            rec = pl.advance(u, cfg.T, record_every)
            if record_every:
                fine.append(rec[:, 10].copy())
            k += 1
        xa[j] = pl.x
    out = {"t": t, "x": x, "V_pzt": vp, "x_before": xb, "x_after": xa}
    if record_every:
        out["x_fine"] = np.concatenate(fine)
    return out


# --------------------------------------------------------------------------- Fig. 15
@dataclass(frozen=True)
class DualConfig:
    """Settings of the dual switching controller run (Fig. 15).

    Attributes
    ----------
    eps : float  [m]  rough/fine switching error (10 um, Eq. 15)
    tol : float  [m]  final accuracy (10 nm)
    retract_v : float  [V]  voltage of the retract pulse given to the actuator that is released
    retract_t : float  [s]  duration of that pulse (choice: the paper does not say how the idle
        actuator is moved out of the way; -0.5 V for 30 ms backs the hammer off by ~2 mm)
    """

    eps: float = 10e-6
    tol: float = 10e-9
    retract_v: float = -0.5
    retract_t: float = 0.03
    rest_gate: float = 0.005
    correct_overshoot: bool = False
    brake_v: float = 0.0
    hold_ramp: float = 0.05
    approach_v: float = 0.006
    approach_timeout: float = 0.3
    max_handovers: int = 2


def run_dual(plant: VCMPlantParams, design: IVSCDesign, ifc: IFCDesign, cfg: SampledConfig,
             steps: list[tuple[float, float]], t_end: float, dual: DualConfig = DualConfig()
             ) -> LoopTrace:
    """Dual switching controller (Fig. 5, Eq. 14-15) on the two-sided three-body plant.

    The actuator on the side of the motion runs the IVSC (rough) on its VCM with the table
    position in its own coordinate, then the constant thrust ``ifc.v_hold`` plus IFC pulses
    (one sample each, every ``ifc.period``) until ``|r - y| <= tol``; the other actuator is
    given a retract pulse when it is released and otherwise 0 V.

    Parameters
    ----------
    plant, design, ifc, cfg : parameter objects
    steps : list of (t [s], r [m])
    t_end : float  [s]
    dual : DualConfig

    Returns
    -------
    LoopTrace with extra keys: mode (0 rough, 1 fine, 2 done), side (+1 forward, -1 backward),
    V_pzt [V], V_vcm_f / V_vcm_b [V], events (list of dicts: reference, t_contact, t_fine, t_done)
    """
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    n = int(round(t_end * cfg.fs))
    ivsc = IVSCLoop(design, cfg)
    sw = DualSwitch(dual.eps, dual.tol)
    rec = {k: np.zeros(n) for k in ("t", "r", "x", "y", "u", "ueq", "du", "mode", "side",
                                    "V_pzt", "V_vcm_f", "V_vcm_b")}
    ns_period = int(round(ifc.period * cfg.fs))
    lag = max(1, int(round(dual.rest_gate * cfg.fs)))
    since_pulse = 0
    r_prev = None
    side = 1
    ifc_ctl = None
    fine_k = 0
    retract_until = {1: -1.0, -1: -1.0}
    events: list[dict] = []
    u = np.zeros(5)
    for k in range(n):
        t = k * cfg.T
        r = _piecewise(steps, t)
        y = sense(pl.x, cfg)
        if r != r_prev:
            new_side = 1 if r >= y else -1
            if r_prev is not None and new_side != side:
                retract_until[side] = t + dual.retract_t
            side = new_side
            ivsc.reset(side * y)
            ifc_ctl = IFCController(ifc)
            r_prev = r
            events.append({"reference": r, "t_start": t, "t_contact": None, "t_fine": None,
                           "t_done": None})
        ev = events[-1]
        if ev["t_contact"] is None and pl.contact_forces()[0 if side > 0 else 1] > 0.0:
            ev["t_contact"] = t
        # in the active actuator's coordinate
        ys, rs = side * y, side * r
        mode = sw.update(rs, ys)
        at_rest = k >= lag and abs(y - rec["y"][k - lag]) <= 1.5 * cfg.sensor_lsb
        if (dual.correct_overshoot and mode != "rough" and rs - ys < -dual.tol and at_rest
                and ev.get("t_settled") is not None and since_pulse >= ns_period // 2
                and ev.get("handovers", 0) < dual.max_handovers):
            # overshoot with the table at rest: hand over to the opposite actuator (Fig. 1(5)).
            # Its hammer first closes the gap softly (approach_v, a few mm/s, until the coil
            # current reaches 80 % of the stall value approach_v/R1, i.e. the shaft has stopped
            # on the table), then the hold thrust is ramped in and the IFC starts afresh.
            side = -side
            ys, rs = side * y, side * r
            ifc_ctl = IFCController(ifc)
            sw.mode = "fine"
            mode = "fine"
            since_pulse = ns_period
            ev["handovers"] = ev.get("handovers", 0) + 1
            ev["t_settled"] = None
            ev["approach_from"] = t
        U = ueq = du = 0.0
        vpzt = 0.0
        if mode == "rough":
            U, ueq, du, _ = ivsc.step(ys, rs)
        elif ev.get("approach_from") is not None:
            U = dual.approach_v
            I_act = pl.y[4] if side > 0 else pl.y[9]
            if (t - ev["approach_from"] > 0.01 and I_act >= 0.8 * dual.approach_v / plant.R1) or \
                    t - ev["approach_from"] > dual.approach_timeout:
                ev["approach_from"] = None
                ev["t_settled"] = t
                ev["ramp_from_v"] = dual.approach_v
        else:
            if ev["t_fine"] is None:
                ev["t_fine"] = t
                ev["t_settled"] = None
                since_pulse = ns_period
            # entry of the fine stage: brake (VCM at brake_v) until the table rests, then raise
            # the thrust to the hold value along a smooth ramp (no hammer strike, no kick)
            if ev["t_settled"] is None and (at_rest or dual.rest_gate <= 0):
                ev["t_settled"] = t
            if ev["t_settled"] is None:
                U = dual.brake_v
                ramping = True
            else:
                q = 1.0 if dual.hold_ramp <= 0 else min(1.0, (t - ev["t_settled"]) / dual.hold_ramp)
                u0 = ev.get("ramp_from_v", dual.brake_v)
                U = u0 + (ifc.v_hold - u0) * q * q * (3.0 - 2.0 * q)
                ramping = q < 1.0
            if mode == "fine" and ramping:
                pass
            elif mode == "fine":
                if since_pulse >= ns_period and (at_rest or dual.rest_gate <= 0):
                    vpzt = ifc_ctl.next_pulse(rs - ys, ys)
                    since_pulse = 0
                else:
                    since_pulse += 1
            elif ev["t_done"] is None and at_rest:
                ev["t_done"] = t
        U = dac(U, cfg.vcm_range, cfg.dac_bits)
        vpzt = dac(vpzt, cfg.pzt_range, cfg.dac_bits) if vpzt > 0 else 0.0
        other = -side
        v_other = dual.retract_v if t < retract_until[other] else 0.0
        if side > 0:
            u[:] = (U, vpzt, v_other, 0.0, 0.0)
        else:
            u[:] = (v_other, 0.0, U, vpzt, 0.0)
        for key, val in (("t", t), ("r", r), ("x", pl.x), ("y", y), ("u", U), ("ueq", ueq),
                         ("du", du), ("mode", {"rough": 0, "fine": 1, "done": 2}[mode]),
                         ("side", side), ("V_pzt", vpzt), ("V_vcm_f", u[0]), ("V_vcm_b", u[2])):
            rec[key][k] = val
        pl.advance(u, cfg.T)
    extra = {key: rec[key] for key in ("mode", "side", "V_pzt", "V_vcm_f", "V_vcm_b")}
    extra["events"] = events
    return LoopTrace(rec["t"], rec["r"], rec["x"], rec["y"], rec["u"], rec["ueq"], rec["du"], extra)
