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

Stability is judged on the loop linearized as in `laws.smc_dob.loop_poles`
(hysteresis h = a v, a = 0 and a = Bouc-Wen A bracket the small-signal gain),
with the plant sampled by zero-order hold and the compute delay (in samples,
may be fractional) modelled exactly. See `retune` for the rule used when the
analog gains are unstable at the sample rate; a retuned spec carries its
factor on K in `DesignSpec.gain_scale`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import control
import numpy as np
import scipy.linalg

from laws.smc_dob import DesignSpec, SmcDobGains, controller, design, linear_plant
from plants.config import ParameterError
from plants.pea import PlantParams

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


def _no_retune(sample_rate: float, method: str, delay: float) -> ParameterError:
    return ParameterError(
        f"sample_rate: no stable retune of the design at {sample_rate!r} Hz (method {method}, delay {delay}); "
        "raise the sample rate or lower the design's bandwidths")


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
    return method


def check_delay(delay: float) -> float:
    if isinstance(delay, bool) or not isinstance(delay, (int, float)) or not math.isfinite(delay) or delay < 0:
        raise ParameterError(f"delay: must be a number of samples >= 0, got {delay!r}")
    return float(delay)


def first_order(tau: float, T: float, method: str) -> control.TransferFunction:
    """1 / (tau s + 1) discretized by `method` ('euler' forward, 'backward', 'tustin'); tau [s], T [s]."""
    if method == "euler":                       # tau (z-1)/T + 1
        a = T / tau
        return control.tf([a], [1.0, a - 1.0], T)
    if method == "backward":                    # tau (z-1)/(T z) + 1  ->  T z / ((tau+T) z - tau)
        return control.tf([T / (tau + T), 0.0], [1.0, -tau / (tau + T)], T)
    if method == "tustin":                      # T (z+1) / ((2 tau + T) z + (T - 2 tau))
        d = 2 * tau + T
        return control.tf([T / d, T / d], [1.0, (T - 2 * tau) / d], T)
    raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")


def differentiator(T: float, method: str, w_d: float) -> control.TransferFunction:
    """The DSP's derivative: (z-1)/(T z), or under 'tustin' the Tustin map of s/(1+s/w_d)."""
    if method in ("euler", "backward"):
        return control.tf([1.0 / T, -1.0 / T], [1.0, 0.0], T)
    if method == "tustin":                      # (2/T)(z-1) / ((z+1) + (2/(T w_d))(z-1))
        q = 2.0 / (T * w_d)
        return control.tf([2.0 / T / (1 + q), -2.0 / T / (1 + q)], [1.0, (1 - q) / (1 + q)], T)
    raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")


def discrete_blocks(gains: SmcDobGains, T: float, method: str = "euler") -> dict[str, control.TransferFunction]:
    """The law's dynamic blocks as difference equations with sample period `T` [s]."""
    check_method(method)
    return {
        "differentiator": differentiator(T, method, gains.w_d),
        "tau_filter": first_order(gains.tau, T, method),
        "observer_filter": first_order(1.0 / gains.g, T, method),
    }


def discrete_law(gains: SmcDobGains, T: float, method: str = "euler") -> control.StateSpace:
    """The whole discrete law, inputs ``xd, xm`` [m], output ``u`` [V], dt = `T`.

    The wiring is `laws.smc_dob.controller`'s. Under 'backward' and 'tustin' the
    two first-order filters have a direct term, which closes algebraic loops
    (u_smc -> u_tilde -> u_smc, u -> u_hat -> u) that python-control's
    `interconnect` refuses; then the same wiring (its connection maps, taken
    from a placeholder build) is closed here by solving the loop equations.
    """
    parts = discrete_blocks(gains, T, method)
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
        M = np.zeros((nx + 1, nx + 1))
        M[:nx, :nx] = A * h
        M[:nx, nx:] = B * h
        E = scipy.linalg.expm(M)
        return E[:nx, :nx], E[:nx, nx:]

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


def max_pole_radius(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                    delay: float = 1.0, gain_margin: float = 1.0) -> float:
    """Largest |z| over both hysteresis brackets (a = 0, a = A) and plant gains 1 and `gain_margin`."""
    return _max_radius(plant, spec, float(sample_rate), method, float(delay), float(gain_margin))


@lru_cache(maxsize=512)
def _max_radius(plant, spec, sample_rate, method, delay, gain_margin):
    gains = design(plant, spec)
    r = 0.0
    for a in (0.0, plant.stage.bw_alpha):
        for k in {1.0, gain_margin}:
            p = closed_loop_poles(plant, gains, sample_rate, method, delay, a, k)
            r = max(r, float(np.max(np.abs(p))))
    return r


def is_stable(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
              delay: float = 1.0, gain_margin: float = 1.0) -> bool:
    """Whether the linearized sampled loop is stable (all |z| < 1) for a = 0 and a = A.

    With `gain_margin` > 1 it must also stay stable with the plant gain multiplied by it.
    """
    return max_pole_radius(plant, spec, sample_rate, method, delay, gain_margin) < 1.0


# --------------------------------------------------------------------------- loop polynomials
# The search of `retune` evaluates thousands of loops; building each law by `interconnect`
# (~11 ms) would dominate. The same loop as a characteristic polynomial (~0.3 ms): the
# x_m -> u transfer of the wiring in closed form from the block polynomials, times the
# ZOH/delay plant. Tested equal (pole sets) to `closed_loop_poles` for every method.

def _tf_poly(tf: control.TransferFunction) -> tuple[np.ndarray, np.ndarray]:
    num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[0][0], dtype=float)), "f")
    return (num if num.size else np.zeros(1)), np.atleast_1d(np.asarray(tf.den[0][0], dtype=float))


def law_polynomials(gains: SmcDobGains, T: float, method: str = "euler") -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of the law's x_m -> u transfer [V/m] (x_d = 0), `controller`'s wiring.

    With Dz = dn/dd (differentiator), F_tau = tn/td, F_g = gn/gd::

        phi   = -(C D + (C+D) Dz + Dz^2) x_m        u_smc = K phi / (1 - F_tau)
        u     = (u_smc - F_g K Dz^2 x_m) / (1 - F_g)
        u/x_m = -K [Phi_n td gd + gn dn^2 (td - tn)] / [dd^2 (td - tn)(gd - gn)]

    where Phi_n = C D dd^2 + (C+D) dn dd + dn^2.
    """
    b = discrete_blocks(gains, T, method)
    dn, dd = _tf_poly(b["differentiator"])
    tn, td = _tf_poly(b["tau_filter"])
    gn, gd = _tf_poly(b["observer_filter"])
    pm, pa = np.convolve, _polyadd
    G = gains
    phi_n = pa(pa(G.C * G.D * pm(dd, dd), (G.C + G.D) * pm(dn, dd)), pm(dn, dn))
    num = pa(pm(pm(phi_n, td), gd), pm(pm(gn, pm(dn, dn)), pa(td, -tn)))
    den = pm(pm(pm(dd, dd), pa(td, -tn)), pa(gd, -gn))
    return -G.K * num, den


def _polyadd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum of two coefficient arrays (highest power first) of any lengths."""
    n = max(len(a), len(b))
    return np.pad(a, (n - len(a), 0)) + np.pad(b, (n - len(b), 0))


@lru_cache(maxsize=256)
def _plant_polynomials(plant: PlantParams, hysteresis_slope: float, gain_factor: float, T: float,
                       delay: float) -> tuple[np.ndarray, np.ndarray]:
    import scipy.signal
    P = sampled_plant(control.ss(gain_factor * linear_plant(plant, hysteresis_slope)), T, delay)
    num, den = scipy.signal.ss2tf(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), np.asarray(P.D))
    return np.trim_zeros(np.asarray(num[0], dtype=float), "f"), np.asarray(den, dtype=float)


def loop_poles_fast(plant: PlantParams, gains: SmcDobGains, sample_rate: float, method: str = "euler",
                    delay: float = 1.0, hysteresis_slope: float = 0.0, gain_factor: float = 1.0) -> np.ndarray:
    """`closed_loop_poles` from the characteristic polynomial den_P den_L - num_P num_L.

    The law's e-chain differentiators (not in the x_m -> u transfer, poles of dd) are
    appended, so the pole set is `closed_loop_poles`'s (up to extra poles at z = 0).
    """
    T = check_rate(sample_rate)
    return _loop_roots(plant, _law_parts(gains, T, check_method(method)), T, check_delay(delay),
                       float(hysteresis_slope), float(gain_factor))


def _law_parts(gains: SmcDobGains, T: float, method: str):
    """(num, den, e-chain differentiator poles) of the law for `_loop_roots`."""
    Nl, Dl = law_polynomials(gains, T, method)
    dd_roots = np.roots(_tf_poly(differentiator(T, method, gains.w_d))[1])
    return Nl, Dl, np.concatenate([dd_roots, dd_roots])


def _loop_roots(plant, law_parts, T, delay, a, k):
    Nl, Dl, extra = law_parts
    Np, Dp = _plant_polynomials(plant, a, k, T, delay)
    char = _polyadd(np.convolve(Dp, Dl), -np.convolve(Np, Nl))
    return np.concatenate([np.roots(char), extra])


def decay_rates(poles: np.ndarray, sample_rate: float) -> np.ndarray:
    """Decay rate -ln|z| fs [1/s] of each z-plane pole (inf for z = 0)."""
    r = np.abs(np.asarray(poles))
    with np.errstate(divide="ignore"):
        return -np.log(r) * float(sample_rate)


def slowest_decay(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                  delay: float = 1.0) -> float:
    """Slowest decay rate [1/s] of the sampled loop at the nominal plant gain, over a = 0 and a = A.

    The smallest -ln|z| fs over all closed-loop poles: the envelope of the slowest
    transient is exp(-rate t). Negative when unstable.
    """
    gains = design(plant, spec)
    return float(min(np.min(decay_rates(loop_poles_fast(plant, gains, sample_rate, method, delay, a), sample_rate))
                     for a in (0.0, plant.stage.bw_alpha)))


def slowest_mode(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                 delay: float = 1.0) -> tuple[float, float]:
    """(decay rate [1/s], frequency [Hz]) of the slowest closed-loop pole, nominal gain, a = 0 and a = A."""
    gains = design(plant, spec)
    best = (math.inf, 0.0)
    for a in (0.0, plant.stage.bw_alpha):
        p = loop_poles_fast(plant, gains, sample_rate, method, delay, a)
        d = decay_rates(p, sample_rate)
        i = int(np.argmin(d))
        if d[i] < best[0]:
            best = (float(d[i]), float(abs(np.angle(p[i]))) * sample_rate / (2 * math.pi))
    return best


def margins_met(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                delay: float = 1.0, gain_margin: float = 1.0, delay_margin: float = 0.0) -> bool:
    """Stable (all |z| < 1) for a = 0 and a = A with plant gain x1 and x `gain_margin`, and with
    `delay_margin` more samples of delay at the nominal gain (the polynomial path; `is_stable`'s
    state-space path checks the gain part of it independently)."""
    T = check_rate(sample_rate)
    law = _law_parts(design(plant, spec), T, check_method(method))
    cases = [(check_delay(delay), k) for k in {1.0, float(gain_margin)}]
    if delay_margin > 0:
        cases.append((delay + delay_margin, 1.0))
    for d, k in cases:
        for a in (0.0, plant.stage.bw_alpha):
            if np.max(np.abs(_loop_roots(plant, law, T, d, a, float(k)))) >= 1.0:
                return False
    return True


def sensitivity_peak(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                     delay: float = 1.0, n_freq: int = 4000) -> float:
    """Peak sensitivity M_s = max |1 / (1 - P L_y)| on the unit circle, a = 0 and a = A (nominal gain).

    Log-spaced frequencies from 0.1 Hz to Nyquist. Meaningful for a stable loop only.
    1/M_s is the shortest distance of the loop's Nyquist curve to -1 (M_s <= 2 would
    guarantee 6 dB of gain margin and 29 deg of phase margin). Reported, not used by `retune`.
    """
    T = check_rate(sample_rate)
    f = np.logspace(-1.0, math.log10(0.5 * float(sample_rate)), n_freq)[:-1]
    z = np.exp(2j * math.pi * f * T)
    Nl, Dl = law_polynomials(design(plant, spec), T, check_method(method))
    Ly = np.polyval(Nl, z) / np.polyval(Dl, z)
    peak = 0.0
    for a in (0.0, plant.stage.bw_alpha):
        Np, Dp = _plant_polynomials(plant, a, 1.0, T, check_delay(delay))
        peak = max(peak, float(np.max(np.abs(1.0 / (1.0 - np.polyval(Np, z) / np.polyval(Dp, z) * Ly)))))
    return peak


# --------------------------------------------------------------------------- retune rules
#: Loop-gain margin of the retune rules: stable with the plant gain x1 and x2 (6 dB).
RETUNE_GAIN_MARGIN = 2.0
#: Delay margin of the `retune` rule [samples]: also stable with half a sample more compute delay.
RETUNE_DELAY_MARGIN = 0.5
#: The `retune` grid: each bandwidth figure lowered (tau raised) in steps of sqrt(2) ...
RETUNE_STEP = math.sqrt(2.0)
#: ... by at most this many steps (2^-6 = 1/64 of the design's value).
RETUNE_STEPS = 12
#: Lowest K factor (gain_scale multiplier) the rules try; below it the rate is declared unusable.
RETUNE_MIN_K = 1e-3
#: The bandwidth figures of the `retune` family, in lattice-index order; tau is the one that rises.
RETUNE_FIGURES = ("surface_hz", "reaching_hz", "observer_hz", "tau")


def scaled_spec(spec: DesignSpec, factor: float) -> DesignSpec:
    """`spec` with every gain x `factor`: K, C, D, g x factor and tau / factor.

    The differentiator pole w_d is left alone (only the 'tustin' mapping uses it).
    """
    return replace(spec, surface_hz=spec.surface_hz * factor, reaching_hz=spec.reaching_hz * factor,
                   observer_hz=spec.observer_hz * factor, tau=spec.tau / factor,
                   gain_scale=spec.gain_scale * factor)


def lattice_spec(spec: DesignSpec, index: tuple[int, int, int, int], k: float = 1.0) -> DesignSpec:
    """The `retune` family member: surface_hz, reaching_hz, observer_hz / sqrt(2)^i, tau x sqrt(2)^i,
    gain_scale x `k` (index = (i_surface, i_reaching, i_observer, i_tau))."""
    i_s, i_r, i_o, i_t = index
    q = RETUNE_STEP
    return replace(spec, surface_hz=spec.surface_hz / q ** i_s, reaching_hz=spec.reaching_hz / q ** i_r,
                   observer_hz=spec.observer_hz / q ** i_o, tau=spec.tau * q ** i_t,
                   gain_scale=spec.gain_scale * k)


def largest_k(ok, lo: float = RETUNE_MIN_K, hi: float = 1.0, rel: float = 1.01) -> float | None:
    """Largest factor in [lo, hi] with ok(factor), by geometric bisection to `rel`; None if ok(lo) fails."""
    if ok(hi):
        return hi
    if not ok(lo):
        return None
    while hi / lo > rel:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def retune_uniform(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                   delay: float = 1.0, gain_margin: float = RETUNE_GAIN_MARGIN) -> DesignSpec:
    """The earlier rule: one factor lambda on every gain (`scaled_spec`), the largest with the gain margin.

    lambda: geometric grid 1, 0.8, 0.64 ... down to 1e-3, then bisection to 0.5 %;
    stable (state-space path, `is_stable`) for a = 0 and a = A with the plant gain x1
    and x `gain_margin`. Kept for comparison: it leaves a slow, lightly damped mode
    (see docs/dsp.md).
    """
    check_rate(sample_rate)

    def ok(lam):
        return is_stable(plant, scaled_spec(spec, lam), sample_rate, method, delay, gain_margin)

    if ok(1.0):
        return spec
    hi, lam = 1.0, 1.0
    while True:
        lam *= 0.8
        if lam < 1e-3:
            raise _no_retune(sample_rate, method, delay)
        if ok(lam):
            lo = lam
            break
        hi = lam
    while hi / lo > 1.005:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return scaled_spec(spec, lo)


@dataclass(frozen=True)
class RetuneSearch:
    """What `retune_search` found: the lattice point, its K factor and slowest decay, every point visited."""

    index: tuple[int, int, int, int]
    k: float
    decay: float                                    # [1/s], nominal gain, a = 0 and a = A
    spec: DesignSpec
    visited: dict                                   # index -> (k or None, decay or -inf)


def retune_search(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
                  delay: float = 1.0, gain_margin: float = RETUNE_GAIN_MARGIN,
                  delay_margin: float = RETUNE_DELAY_MARGIN) -> RetuneSearch:
    """The `retune` search (see there); returns the chosen point and the points it evaluated."""
    check_rate(sample_rate)
    check_method(method)
    check_delay(delay)
    visited: dict = {}

    def value(index):
        if index not in visited:
            k = largest_k(lambda k: margins_met(plant, lattice_spec(spec, index, k), sample_rate, method, delay,
                                                gain_margin, delay_margin))
            d = -math.inf if k is None else slowest_decay(plant, lattice_spec(spec, index, k), sample_rate,
                                                          method, delay)
            visited[index] = (k, d)
        return visited[index][1]

    here = (0, 0, 0, 0)
    value(here)
    while True:
        best, best_val = here, value(here)
        for axis in range(4):
            for step in (1, -1):
                n = list(here)
                n[axis] += step
                n = tuple(n)
                if 0 <= n[axis] <= RETUNE_STEPS and value(n) > best_val * (1 + 1e-6) + 1e-12:
                    best, best_val = n, value(n)
        if best == here:
            break
        here = best
    k, d = visited[here]
    if k is None:
        raise _no_retune(sample_rate, method, delay)
    return RetuneSearch(here, k, d, lattice_spec(spec, here, k), visited)


@lru_cache(maxsize=64)
def retune(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str = "euler",
           delay: float = 1.0, gain_margin: float = RETUNE_GAIN_MARGIN,
           delay_margin: float = RETUNE_DELAY_MARGIN) -> DesignSpec:
    """The spec the sampled loop carries: fastest slowest mode with a 6 dB gain and 0.5-sample delay margin.

    Returns `spec` itself when it already has the margins (`margins_met`). Otherwise:

    Family: the bandwidth figures lowered independently on a sqrt(2) lattice,
    surface_hz, reaching_hz, observer_hz / sqrt(2)^i and tau x sqrt(2)^i,
    i = 0 .. 12 each (never above the design's bandwidths, down to 1/64), and K
    lowered by a continuous factor k in [1e-3, 1] (gain_scale x k; the
    observer's m/T_N scaling is the same K).

    Margins: the linearized sampled loop (hysteresis slope a = 0 and a = A, ZOH,
    compute `delay`) stable with the plant gain x1 and x `gain_margin` (6 dB),
    and at the nominal gain with `delay` + `delay_margin` samples.

    Rule: at each lattice point k is the largest with the margins (bisection to
    1 %); choose the lattice point whose loop has the fastest slowest mode, i.e.
    maximizes min over poles and a in {0, A} of -ln|z| fs at the nominal gain.
    The search is an ascent on the lattice from the design (all i = 0): move to
    the best of the 8 neighbours while it improves; the result has no better
    neighbour (a local maximum; a full scan of the coarse grid, every second
    lattice point, found no better point at 10 kHz: `scripts/bench_dsp.py --scan`).
    """
    if margins_met(plant, spec, sample_rate, method, delay, gain_margin, delay_margin):
        return spec
    return retune_search(plant, spec, sample_rate, method, delay, gain_margin, delay_margin).spec
