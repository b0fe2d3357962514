"""The SMC + DOB law discretized at the DSP's sample period, its stability, and the retune rule.

Block mapping per ``method`` (T = sample period [s]; the wiring and static gains
are `laws.smc_dob.controller`'s, only the dynamic blocks change)::

    method     differentiators (e', e'', s x, s^2 x)      tau-filter 1/(tau s+1), g-filter g/(s+g)
    euler      backward difference (z-1)/(T z)            forward Euler  s -> (z-1)/T
    backward   backward difference (z-1)/(T z)            backward Euler s -> (z-1)/(T z)
    tustin     Tustin of s/(1+s/w_d) (keeps w_d)          Tustin         s -> (2/T)(z-1)/(z+1)

``euler`` is the paper's "discretization based on Euler's method": the
derivatives must be backward (a forward difference is not causal), the two
first-order filters are plain forward-Euler updates. The DSP differentiators
carry no w_d pole (that pole belongs to the op-amp circuit), except under
``tustin``, where a pure Tustin differentiator would put an undamped pole at
z = -1; there the practical differentiator of the design is mapped instead.

`SampledLoop` is the DSP's own loop model for the design rule of
`laws.design_rule` (the same rule as the circuit's): the law's difference
equations, the plant sampled by zero-order hold and the compute delay (in
samples, may be fractional) modelled exactly, linearized with hysteresis
h = a v (a = 0 and a = Bouc-Wen A bracket the small-signal gain).
"""

from __future__ import annotations

import functools
import math

import control
import numpy as np
import scipy.linalg
import scipy.signal

from piezo_smc.laws.smc_dob import (DesignSpec, SmcDobGains, controller, design, law_polynomials, linear_plant,
                                     without_observer)
from piezo_smc.support.config import ParameterError
from piezo_smc.support.kernels import zoh
from piezo_smc.plants.pea import PlantParams

METHODS = ("euler", "backward", "tustin")
#: Highest accepted sample rate [Hz]: a 2 s run is then 2 million samples, and the 16-bit
#: ADC's LSB through the Euler second difference (LSB / T^2) already swamps the loop
#: (yannier-fig6: 45 nm at 200 kHz, 2.6 um at 500 kHz; docs/dsp.md).
MAX_SAMPLE_RATE = 1e6


def check_rate(sample_rate: float) -> float:
    """Sample period [s] of `sample_rate` [Hz]; a `ParameterError` names the setting when unusable."""
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, float)) \
            or not math.isfinite(sample_rate) or not 0 < sample_rate <= MAX_SAMPLE_RATE:
        raise ParameterError(f"sample_rate: must be a number in (0, {MAX_SAMPLE_RATE:g}] [Hz], got {sample_rate!r}")
    return 1.0 / float(sample_rate)


def filter_rate_max(sample_rate: float) -> float:
    """The highest 1/tau and g [1/s] a first-order filter of the law runs stably as code at `sample_rate` [Hz]:
    forward Euler needs T / tau < 2, so 2/T."""
    return 2.0 / check_rate(sample_rate)


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
    return method


#: Longest compute delay [samples] a run may ask for: the DS1102's is 0.22; a loop designed at a
#: few samples of delay is already far outside the paper's platform (the report's band is 0..1).
MAX_DELAY = 10.0


def check_delay(delay: float) -> float:
    if isinstance(delay, bool) or not isinstance(delay, (int, float)) or not math.isfinite(delay) \
            or not 0 <= delay <= MAX_DELAY:
        raise ParameterError(f"delay: must be a number of samples in 0..{MAX_DELAY:g}, got {delay!r}")
    return float(delay)


def first_order_polynomials(tau: float, T: float, method: str) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of 1 / (tau s + 1) discretized by `method`; tau [s], T [s]."""
    if method == "euler":                       # tau (z-1)/T + 1
        a = T / tau
        return np.array([a]), np.array([1.0, a - 1.0])
    if method == "backward":                    # tau (z-1)/(T z) + 1  ->  T z / ((tau+T) z - tau)
        return np.array([T / (tau + T), 0.0]), np.array([1.0, -tau / (tau + T)])
    if method == "tustin":                      # T (z+1) / ((2 tau + T) z + (T - 2 tau))
        d = 2 * tau + T
        return np.array([T / d, T / d]), np.array([1.0, (T - 2 * tau) / d])
    raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")


def differentiator_polynomials(T: float, method: str, w_d: float) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of the DSP's derivative: (z-1)/(T z), or under 'tustin' the Tustin map of s/(1+s/w_d)."""
    if method in ("euler", "backward"):
        return np.array([1.0 / T, -1.0 / T]), np.array([1.0, 0.0])
    if method == "tustin":                      # (2/T)(z-1) / ((z+1) + (2/(T w_d))(z-1))
        q = 2.0 / (T * w_d)
        return np.array([2.0 / T / (1 + q), -2.0 / T / (1 + q)]), np.array([1.0, (1 - q) / (1 + q)])
    raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")


def first_order(tau: float, T: float, method: str) -> control.TransferFunction:
    """1 / (tau s + 1) discretized by `method` ('euler' forward, 'backward', 'tustin'); tau [s], T [s]."""
    return control.tf(*first_order_polynomials(tau, T, method), T)


def differentiator(T: float, method: str, w_d: float) -> control.TransferFunction:
    """The DSP's derivative as a transfer function (see `differentiator_polynomials`)."""
    return control.tf(*differentiator_polynomials(T, method, w_d), T)


def block_polynomials(gains: SmcDobGains, T: float, method: str = "euler") -> dict[str, tuple]:
    """`discrete_blocks` as (num, den) pairs in z (for `laws.smc_dob.law_polynomials`)."""
    check_method(method)
    return {"differentiator": differentiator_polynomials(T, method, gains.w_d),
            "tau_filter": first_order_polynomials(gains.tau, T, method),
            "observer_filter": first_order_polynomials(1.0 / gains.g, T, method)}


def discrete_blocks(gains: SmcDobGains, T: float, method: str = "euler") -> dict[str, control.TransferFunction]:
    """The law's dynamic blocks as difference equations with sample period `T` [s]."""
    return {name: control.tf(num, den, T) for name, (num, den) in block_polynomials(gains, T, method).items()}


def discrete_law(gains: SmcDobGains, T: float, method: str = "euler", observer: bool = True) -> control.StateSpace:
    """The whole discrete law, inputs ``xd, xm`` [m], output ``u`` [V], dt = `T`; `observer` False: without the
    disturbance observer (`laws.smc_dob.without_observer`: its filter's output u_hat is 0).

    The wiring is `laws.smc_dob.controller`'s. Under 'backward' and 'tustin' the
    two first-order filters have a direct term, which closes algebraic loops
    (u_smc -> u_tilde -> u_smc, u -> u_hat -> u) that python-control's
    `interconnect` refuses; then the same wiring (its connection maps, taken
    from a placeholder build) is closed here by solving the loop equations.
    """
    parts = discrete_blocks(gains, T, method)
    if not observer:
        parts = without_observer(parts)
    try:
        return controller(gains, parts=parts)
    except RuntimeError:                          # "algebraic loop detected"
        return _assemble(gains, parts, T)


def _assemble(gains: SmcDobGains, parts, T: float) -> control.StateSpace:
    """`controller`'s wiring with `parts`, algebraic loops solved: y = (I - D M)^-1 (C x + D N w)."""
    z1 = lambda k: control.tf([k], [1.0, 0.0], T)          # strictly proper, tagged by C B = k
    tags = {"differentiator": 1.0, "tau_filter": 2.0, "observer_filter": 3.0}
    ic = controller(gains, parts={name: z1(k) for name, k in tags.items()})
    by_tag = {k: name for name, k in tags.items()}
    subs = []
    for sub in ic.syslist:
        if sub.nstates == 1 and sub.ninputs == 1 and not np.any(sub.D):
            tag = float(np.round((np.asarray(sub.C) @ np.asarray(sub.B))[0, 0]))
            subs.append(control.ss(parts[by_tag[tag]]))
        else:
            subs.append(sub)
    A = scipy.linalg.block_diag(*[np.asarray(s.A).reshape(s.nstates, s.nstates) for s in subs])
    B = scipy.linalg.block_diag(*[np.asarray(s.B).reshape(s.nstates, s.ninputs) for s in subs])
    C = scipy.linalg.block_diag(*[np.asarray(s.C).reshape(s.noutputs, s.nstates) for s in subs])
    D = scipy.linalg.block_diag(*[np.asarray(s.D) for s in subs])
    M, N = ic.connect_map, ic.input_map
    ny = M.shape[1]
    L = np.linalg.inv(np.eye(ny) - D @ M)
    Cy, Dy = L @ C, L @ D @ N
    Cu, Du = M @ Cy, M @ Dy + N
    O1, O2 = ic.output_map[:, :ny], ic.output_map[:, ny:]
    return control.ss(A + B @ Cu, B @ Du, O1 @ Cy + O2 @ Cu, O1 @ Dy + O2 @ Du, T,
                      inputs=["xd", "xm"], outputs=["u"], name="smc_dob")


def sampled_plant(lin: control.StateSpace, T: float, delay: float) -> control.StateSpace:
    """ZOH-sampled plant whose input is the control computed at tick k, applied `delay` samples later.

    With delay = n + f (0 <= f < 1), over [t_k, t_k + f T) the held input is
    u_{k-n-1} and over [t_k + f T, t_{k+1}) it is u_{k-n}. State: plant state
    plus the n + 1 past controls.
    """
    A, B, C = np.asarray(lin.A), np.asarray(lin.B), np.asarray(lin.C)
    nx = A.shape[0]
    n = int(math.floor(delay + 1e-12))
    f = delay - n
    if f < 1e-12:
        f = 0.0

    def phi_gamma(h):
        return zoh(A, B, h) if h > 0 else (np.eye(nx), np.zeros_like(B))

    Phi, _ = phi_gamma(T)
    Phi_late, G_late = phi_gamma((1 - f) * T)      # the part after the switch (new input)
    _, G_early = phi_gamma(f * T)                  # the part before it (old input)
    G_early = Phi_late @ G_early
    m = n + 1                                      # past controls w_i = u_{k-i}, i = 1..m
    N = nx + m
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, 1))
    Ad[:nx, :nx] = Phi
    if n == 0:
        Bd[:nx] += G_late
    else:
        Ad[:nx, nx + n - 1:nx + n] += G_late
    Ad[:nx, nx + m - 1:nx + m] += G_early
    Bd[nx, 0] = 1.0
    for i in range(1, m):
        Ad[nx + i, nx + i - 1] = 1.0
    Cd = np.zeros((1, N))
    Cd[0, :nx] = C[0]
    return control.ss(Ad, Bd, Cd, np.zeros((1, 1)), T)


def closed_loop_poles(plant: PlantParams, gains: SmcDobGains, sample_rate: float, method: str = "euler",
                      delay: float = 1.0, hysteresis_slope: float = 0.0, gain_factor: float = 1.0
                      ) -> np.ndarray:
    """z-plane poles of the sampled loop (law `method`, compute `delay` [samples]).

    `gain_factor` multiplies the plant gain (a loop-gain margin check).
    """
    T = check_rate(sample_rate)
    law = discrete_law(gains, T, check_method(method))
    lin = gain_factor * linear_plant(plant, hysteresis_slope)
    P = sampled_plant(control.ss(lin), T, check_delay(delay))
    Ly = control.ss(law.A, law.B[:, 1:2], law.C, law.D[:, 1:2], T)   # u = Ly xm (+ xd part)
    loop = control.feedback(P, Ly, sign=+1)
    return np.asarray(control.poles(loop))


def is_stable(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
              delay: float = 1.0) -> bool:
    """Whether the linearized sampled loop is stable (all |z| < 1) for a = 0 and a = A (state-space path)."""
    gains = design(plant, spec)
    return all(np.max(np.abs(closed_loop_poles(plant, gains, sample_rate, method, delay, a))) < 1.0
               for a in (0.0, plant.stage.bw_alpha))


@functools.lru_cache(maxsize=64)
def _sampled_polynomials(plant: PlantParams, hysteresis_slope: float, T: float,
                         delay: float) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) in z of the ZOH plant behind the compute `delay` (`sampled_plant`), at slope a and
    period `T` [s]: one discretization per plant, a, T and delay in a process (~30 ms each; a run's designs share
    them), not one per loop model. Read-only arrays: every caller scales a copy."""
    P = sampled_plant(control.ss(linear_plant(plant, hysteresis_slope)), T, delay)
    num, den = scipy.signal.ss2tf(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), np.asarray(P.D))
    num, den = np.trim_zeros(np.asarray(num[0], float), "f"), np.asarray(den, float)
    num.flags.writeable = den.flags.writeable = False
    return num, den


class SampledLoop:
    """The DSP realization's loop model for `laws.design_rule`: Euler law (or `method`), ZOH plant,
    compute `delay` [samples], at `sample_rate` [Hz]. Polynomials in z; tested equal (pole sets)
    to `closed_loop_poles`. Each first-order filter must be stable on its own as code, which
    for forward Euler is T / tau < 2: 1/tau and g stay below `filter_rate_max` = 2/T."""

    def __init__(self, plant: PlantParams, sample_rate: float, method: str = "euler", delay: float = 1.0):
        self.dt = check_rate(sample_rate)
        self.filter_rate_max = filter_rate_max(sample_rate)
        self.method = check_method(method)
        self.delay = check_delay(delay)
        self._plant = plant
        self.name = f"DSP at {float(sample_rate):g} Hz ({method}, compute delay {self.delay:.3g} samples)"

    def law(self, gains: SmcDobGains):
        b = block_polynomials(gains, self.dt, self.method)
        Nl, Dl = law_polynomials(gains, b)
        dd_roots = np.roots(b["differentiator"][1])
        return Nl, Dl, np.concatenate([dd_roots, dd_roots])       # the e-chain's differentiators

    def plant(self, hysteresis_slope: float, gain_factor: float):
        num, den = _sampled_polynomials(self._plant, hysteresis_slope, self.dt, self.delay)
        return gain_factor * num, den

    def frequencies(self) -> np.ndarray:
        return np.logspace(0.0, math.log10(0.5 / self.dt), 600)[:-1]
