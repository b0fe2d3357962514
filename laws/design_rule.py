"""One design rule for every realization of the SMC + DOB law (derivation: docs/design.md).

The rule, fixed before any tracking result was looked at, and applied alike to the
analog loop (continuous, with the circuit's own poles) and the DSP loop (sampled,
ZOH plant, Euler law, compute delay)::

    maximise   the low-frequency tracking stiffness  k g C D / tau
    subject to M_s = max |1 / (1 + L)| <= max_sensitivity   and closed-loop stability
               for every case: hysteresis slope a in {0, A} x loop gain in {1/h, 1, h}

with L the loop broken at the controller output, h = `gain_headroom` and k the factor on
the SMC gain K (the observer's m/T_N stays the nominal plant's). Below the stage resonance
the tracking error is e ~ w_n^2 tau / ((1 - a) k g C D) x_d'' (docs/design.md), so the
objective is the reciprocal of that error coefficient; nothing else of the references,
and none of the paper's error figures, enters. The searched figures are surface_hz,
reaching_hz, tau, observer_hz and gain_scale; differentiator_hz is the circuit's and stays.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Protocol

import numpy as np
import scipy.optimize
import scipy.stats

from piezo_smc.laws.smc_dob import DesignSpec, SmcDobGains, design, polyadd
from piezo_smc.support.config import ParameterError, from_mapping, param, validate
from piezo_smc.plants.pea import PlantParams


@dataclass(frozen=True)
class DesignRule:
    """The rule's two constants (the only numbers a designer sets), each within a stated range."""

    max_sensitivity: float = param(
        2.0, "1", "1.1..10",
        "rule: M_s <= 2 (6 dB): at least 6 dB of gain margin and 29 deg of phase margin in every case. Range: "
        "1.1 asks for 21 dB and 54 deg in every case (hardly any loop gain is left), beyond 10 (0.9 dB, 5.7 deg) "
        "the bound is no robustness at all")
    gain_headroom: float = param(
        1.25, "1", "1..10",
        "rule: every case holds with the loop gain x 1/1.25 .. x 1.25 (component tolerances, the piezo's "
        "T and the amplifier gain spread). Range: 1 is the nominal gain only, 10 a decade each way, beyond "
        "any spread of the parts")

    def __post_init__(self) -> None:
        validate(self, "rule.")


def design_rule(mapping: Mapping[str, Any] | None = None) -> DesignRule:
    """Default rule constants overridden by a mapping (the ``[rule]`` table of a TOML file)."""
    return from_mapping(DesignRule, mapping or {}, "rule.")


#: The searched figures of `DesignSpec` and their bounds (tau's are a time [s], the others as the spec).
#: The reaching rate is tied to the surface: D = C (for a given product C D, the one that
#: minimizes the derivative weight C + D of phi, i.e. the noise on the drive).
SEARCHED = ("surface_hz = reaching_hz", "tau", "observer_hz", "gain_scale")
#: k stays within a decade of 1: K = k (G B)^-1 is the law's equivalent control, its inverse of the
#: nominal plant; far below it the e'' path vanishes and the law is no longer the paper's SMC (with
#: k down to 1e-3 the search ran to that bound at 0.5-1 sample of delay, trading k for C D / tau).
BOUNDS = {"surface_hz": (1.0, 20e3), "tau": (1e-6, 1.0), "observer_hz": (1.0, 20e3), "gain_scale": (0.1, 10.0)}
#: Points of the global stage (a scrambled Sobol sequence over the log bounds, seed 0).
GLOBAL_POINTS = 512
#: How many of the best points of the global stage are refined by SLSQP (2 missed the optimum by
#: 1400x at M_s <= 1.6, headroom 1.25; 5 and 8 agree on the rules 1.6/1.25, 2/1.25 and 2.5/1).
REFINED = 5
#: The tie-break: the optimum of the stiffness is a flat ridge (inputs perturbed by 1e-12 moved
#: SLSQP 0.2 % along it at the same stiffness), so the rule gives up this fraction of the best
#: error coefficient and, among the designs within it, takes the one farthest from the M_s bound
#: (largest worst-case ln(bound / M_s)): a well-posed problem with one answer.
TIE_FRACTION = 0.0025
#: The target coefficient is rounded up onto a log grid of this step (so it does not move with the
#: search's last digits), the chosen figures to `FIGURE_DIGITS` significant digits (a round,
#: reviewable number): at most 0.25 + 0.5 + ~0.1 % above the search's best in all.
TARGET_STEP = 0.005
FIGURE_DIGITS = 4


class LoopModel(Protocol):
    """A realization's linearized loop as polynomials: in s (`dt` None) or in z (`dt` = T [s])."""

    name: str
    dt: float | None
    filter_rate_max: float          # [1/s] highest 1/tau and g the realization can run (inf: continuous)

    def law(self, gains: SmcDobGains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(num, den, extra closed-loop roots) of the law's x_m -> u transfer [V/m]."""

    def plant(self, hysteresis_slope: float, gain_factor: float) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of u [V] -> x_m [m], hysteresis h = a v, loop gain x `gain_factor`."""

    def frequencies(self) -> np.ndarray:
        """Frequencies [Hz] on which M_s and the margins are evaluated."""


@dataclass(frozen=True)
class CaseMargins:
    """One case of the rule: stability, M_s and the classical margins of L = -P L_y."""

    hysteresis_slope: float
    gain_factor: float
    stable: bool
    decay: float                 # slowest closed-loop mode's decay rate [1/s] (negative: unstable)
    sensitivity_peak: float      # M_s (inf when unstable)
    peak_hz: float
    gain_margin: float           # [1] (inf: phase never crosses -180 deg)
    phase_margin_deg: float
    crossover_hz: float

    @property
    def label(self) -> str:
        return f"a = {self.hysteresis_slope:.3g}, loop gain x{self.gain_factor:.3g}"


def case_margins(model: LoopModel, gains: SmcDobGains, a: float, k: float, law=None,
                 classical: bool = True, refine: bool = True) -> CaseMargins:
    """Stability (closed-loop roots) and frequency-response margins of one case.

    `law` is `model.law(gains)` when the caller already has it (one law, many cases);
    `classical` False skips the gain and phase margins; `refine` False takes M_s as the largest
    value on the frequency grid, True (the rule's) as the true maximum between the grid points
    beside it (a smooth function of the gains, which the search and the tie-break need)."""
    law = model.law(gains) if law is None else law
    Nl, Dl, extra = law
    Np, Dp = model.plant(a, k)
    roots = np.concatenate([np.roots(polyadd(np.convolve(Dp, Dl), -np.convolve(Np, Nl))), extra])
    if model.dt is None:
        decay = float(-np.max(roots.real))
    else:
        with np.errstate(divide="ignore"):
            decay = float(np.min(-np.log(np.abs(roots)))) / model.dt
    f, x = _grid(model)
    L = -_plant_response(model, a, k, Np, Dp, x) * _law_response(model, law, x)
    S = np.abs(1.0 / (1.0 + L))
    i = int(np.argmax(S))
    stable = decay > 0
    peak, peak_hz = float(S[i]), float(f[i])
    if refine and stable:
        peak, peak_hz = _refined_peak(model, law, Np, Dp, f, i, peak)
    gm, pm, wc = _classical(f, L) if classical else (math.nan, math.nan, math.nan)
    return CaseMargins(a, k, stable, decay, peak if stable else math.inf, peak_hz, gm, pm, wc)


#: Points of the fine grid between the grid points beside a peak (then a parabola through the best three).
_FINE = 17


def _refined_peak(model: LoopModel, law, Np, Dp, f: np.ndarray, i: int, peak: float) -> tuple[float, float]:
    """(max |S|, at [Hz]) between the grid points beside the grid's peak `i`: a fine grid, then the
    vertex of the parabola through its three best points in ln f (error ~1e-8 of M_s)."""
    log_f = np.linspace(math.log(f[max(i - 1, 0)]), math.log(f[min(i + 1, len(f) - 1)]), _FINE)
    w = 2j * np.pi * np.exp(log_f)
    x = w if model.dt is None else np.exp(w * model.dt)
    L = -(np.polyval(Np, x) / np.polyval(Dp, x)) * (np.polyval(law[0], x) / np.polyval(law[1], x))
    S = np.abs(1.0 / (1.0 + L))
    j = int(np.clip(np.argmax(S), 1, _FINE - 2))
    y0, y1, y2 = S[j - 1], S[j], S[j + 1]
    curve = y0 - 2 * y1 + y2
    if curve >= 0:                                    # not a maximum inside: the fine grid's best
        k = int(np.argmax(S))
        return max(float(S[k]), peak), float(math.exp(log_f[k]))
    shift = 0.5 * (y0 - y2) / curve                   # in fine-grid steps, within (-1, 1)
    h = log_f[1] - log_f[0]
    return max(float(y1 - 0.25 * (y0 - y2) * shift), peak), float(math.exp(log_f[j] + shift * h))


def _grid(model: LoopModel) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], s = j w or z = e^{j w T}) of `model`, computed once per model."""
    cache = model.__dict__.setdefault("_rule_cache", {})
    if "grid" not in cache:
        f = np.asarray(model.frequencies(), dtype=float)
        cache["grid"] = (f, 2j * math.pi * f if model.dt is None else np.exp(2j * math.pi * f * model.dt))
    return cache["grid"]


def _plant_response(model: LoopModel, a: float, k: float, num, den, x) -> np.ndarray:
    """The plant's response on the grid, computed once per case and model."""
    cache = model.__dict__.setdefault("_rule_cache", {})
    if (a, k) not in cache:
        cache[(a, k)] = np.polyval(num, x) / np.polyval(den, x)
    return cache[(a, k)]


def _law_response(model: LoopModel, law, x) -> np.ndarray:
    """The law's response on the grid, reused while the same `law` object is evaluated."""
    cache = model.__dict__.setdefault("_rule_cache", {})
    held = cache.get("law")
    if held is None or held[0] is not law:
        held = cache["law"] = (law, np.polyval(law[0], x) / np.polyval(law[1], x))
    return held[1]


def _classical(f: np.ndarray, L: np.ndarray) -> tuple[float, float, float]:
    """(worst gain margin, worst phase margin [deg], its crossover [Hz]) from L on the grid."""
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    gm, pm, fc = math.inf, math.inf, math.nan
    for j in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:            # |L| crosses 1
        margin = 180.0 - abs(math.degrees((ph[j] + math.pi) % (2 * math.pi) - math.pi))   # distance to -180 deg
        if margin < pm:
            pm, fc = margin, float(f[j])
    wrapped = (ph + math.pi) % (2 * math.pi)                         # -180 deg at 0 / 2 pi
    for j in np.nonzero(np.abs(np.diff(wrapped)) > math.pi)[0]:
        gm = min(gm, 1.0 / float(mag[j]))
    return gm, pm, fc


def cases(plant: PlantParams, rule: DesignRule) -> list[tuple[float, float]]:
    """(hysteresis slope, loop-gain factor) of every case the rule must hold for."""
    h = rule.gain_headroom
    return [(a, k) for a in (0.0, plant.stage.bw_alpha) for k in sorted({1.0 / h, 1.0, h})]


def assess(model: LoopModel, plant: PlantParams, spec: DesignSpec, rule: DesignRule) -> list[CaseMargins]:
    """Every case of the rule for `spec` on `model`."""
    gains = design(plant, spec)
    law = model.law(gains)
    return [case_margins(model, gains, a, k, law) for a, k in cases(plant, rule)]


def error_coefficient(plant: PlantParams, spec: DesignSpec, hysteresis_slope: float = 0.0) -> float:
    """Low-frequency tracking error per unit reference acceleration [s^2]: e ~ this x x_d''.

    w_n^2 tau / ((1 - a) k g C D): the reciprocal of the rule's stiffness objective.
    """
    g = design(plant, spec)
    w_n = 2 * math.pi * plant.stage.resonance_hz
    return w_n ** 2 * g.tau / ((1.0 - hysteresis_slope) * spec.gain_scale * g.g * g.C * g.D)


@dataclass(frozen=True)
class Design:
    """What the rule chose on one loop model, and why it stopped there."""

    model: str
    spec: DesignSpec
    rule: DesignRule
    margins: list[CaseMargins]
    error_coefficient: float        # [s^2] at a = 0
    binding: str                    # the constraint(s) that stop a further gain increase
    evaluations: int
    searched_coefficient: float = math.nan   # [s^2] the search's best, before the tie-break
    target_coefficient: float = math.nan     # [s^2] the tie-break's bound on the coefficient
    source: str = "searched"                 # "searched", or the frozen file / cache entry it was read from


def _spec(base: DesignSpec, theta: np.ndarray) -> DesignSpec:
    """The spec at search point theta = ln(C = D [Hz], 1/tau [1/s], g [Hz], k)."""
    v = np.exp(theta)
    return replace(base, surface_hz=float(v[0]), reaching_hz=float(v[0]), tau=float(1.0 / v[1]),
                   observer_hz=float(v[2]), gain_scale=float(v[3]))


def _log_bounds(filter_rate_max: float = math.inf) -> np.ndarray:
    """ln-bounds of theta; `filter_rate_max` [1/s] caps 1/tau and g (a sampled filter's own stability)."""
    b = BOUNDS
    inv_tau = (1.0 / b["tau"][1], min(1.0 / b["tau"][0], filter_rate_max))
    observer = (b["observer_hz"][0], min(b["observer_hz"][1], filter_rate_max / (2 * math.pi)))
    return np.log([b["surface_hz"], inv_tau, observer, b["gain_scale"]])


def choose(model: LoopModel, plant: PlantParams, base: DesignSpec = DesignSpec(),
           rule: DesignRule = DesignRule()) -> Design:
    """The rule on `model`: the most stiffness k g C D / tau with every case within M_s, made unique.

    Search on theta = ln(C = D, 1/tau, g, k) within `BOUNDS`: a global stage (`GLOBAL_POINTS`
    scrambled Sobol points, seeded), then SLSQP from each of the `REFINED` best points that hold
    every case (M_s refined between the grid points): the best error coefficient. The tie-break (`TIE_FRACTION`) then takes, among the
    designs whose coefficient is within that fraction of the best (the target, rounded up
    onto `TARGET_STEP`), the one with the largest worst-case distance to the M_s bound, and rounds its
    figures to `FIGURE_DIGITS`. `base` gives the figures not searched (differentiator_hz). Raises
    `ParameterError` when no point holds the cases (the loop cannot be made robust at all, e.g. too
    slow a sample rate or amplifier).
    """
    todo = cases(plant, rule)
    log_m = math.log(rule.max_sensitivity)
    count = [0]

    def distances(theta):
        """ln(bound / M_s) of every case (negative when past it; -1 - ln(1 - decay) when unstable)."""
        count[0] += 1
        gains = design(plant, _spec(base, theta))
        law = model.law(gains)
        out = []
        for a, k in todo:
            c = case_margins(model, gains, a, k, law, classical=False)
            if not c.stable:
                return np.full(len(todo), -1.0 - math.log1p(-c.decay))
            out.append(log_m - math.log(c.sensitivity_peak))
        return np.array(out)

    def constraint(theta):
        return float(np.min(distances(theta)))

    bounds = _log_bounds(getattr(model, "filter_rate_max", math.inf))
    unit = scipy.stats.qmc.Sobol(d=len(bounds), scramble=True, seed=0).random(GLOBAL_POINTS)
    points = bounds[:, 0] + unit * (bounds[:, 1] - bounds[:, 0])
    feasible = [th for th in points if constraint(th) >= 0]
    if not feasible:
        raise ParameterError(
            f"design: no gains make the {model.name} loop hold M_s <= {rule.max_sensitivity:g} on every case "
            "(check the plant parameters, the amplifier bandwidth or the sample rate)")
    best = None
    for start in sorted(feasible, key=lambda th: -float(np.sum(th)))[:REFINED]:
        res = scipy.optimize.minimize(_objective, start, jac=_gradient, method="SLSQP", bounds=bounds,
                                      constraints=[{"type": "ineq", "fun": constraint}],
                                      options={"maxiter": 200, "ftol": 1e-5})
        theta = res.x if constraint(res.x) >= -1e-4 else start
        if best is None or _objective(theta) < _objective(best):
            best = theta
    searched = error_coefficient(plant, _spec(base, best))
    target = _round_up(searched * (1.0 + TIE_FRACTION), TARGET_STEP)
    chosen = _tie_break(best, bounds, distances, _objective(best) + math.log(target / searched))
    return _canonical(model, plant, base, rule, chosen, target, count[0], searched)


def _canonical(model: LoopModel, plant: PlantParams, base: DesignSpec, rule: DesignRule, theta: np.ndarray,
               target: float, evaluations: int, searched: float) -> Design:
    """The design at `theta` with its figures rounded to `FIGURE_DIGITS`: of the 16 roundings (each figure
    down or up), those that hold the rule within the `target` coefficient, the farthest from the M_s
    bound (else the least coefficient that holds; else the exact figures). The choice depends on the
    candidates only, and they do not move while the figures stay between the same four-digit values."""
    spec = _spec(base, theta)
    figures = (spec.surface_hz, spec.tau, spec.observer_hz, spec.gain_scale)
    found = []
    for c, tau, g, k in itertools.product(*({_round_digits(v, math.floor), _round_digits(v, math.ceil)}
                                            for v in figures)):
        d = evaluate(model, plant, replace(spec, surface_hz=c, reaching_hz=c, tau=tau, observer_hz=g, gain_scale=k),
                     rule, evaluations, searched, target)
        if holds(d):
            found.append(d)
    capped = [d for d in found if d.error_coefficient <= target]
    if capped:
        return max(capped, key=lambda d: (min(math.log(rule.max_sensitivity / c.sensitivity_peak) for c in d.margins),
                                          -d.error_coefficient))
    if found:
        return min(found, key=lambda d: d.error_coefficient)
    return evaluate(model, plant, spec, rule, evaluations, searched, target)


def evaluate(model: LoopModel, plant: PlantParams, spec: DesignSpec, rule: DesignRule, evaluations: int = 0,
             searched: float = math.nan, target: float = math.nan, source: str = "searched") -> Design:
    """The `Design` of `spec` on `model`: every case's margins, the coefficient, what binds."""
    margins = assess(model, plant, spec, rule)
    return Design(model.name, spec, rule, margins, error_coefficient(plant, spec),
                  _binding(margins, rule, spec, getattr(model, "filter_rate_max", math.inf)),
                  evaluations, searched, target, source)


def holds(d: Design) -> bool:
    """True when every case of `d` is stable with M_s within the rule's bound."""
    return all(c.stable and c.sensitivity_peak <= d.rule.max_sensitivity for c in d.margins)


def _tie_break(start: np.ndarray, bounds: np.ndarray, distances, max_objective: float) -> np.ndarray:
    """theta with `_objective` <= `max_objective` and the largest smallest of `distances(theta)`.

    The epigraph form: maximise t subject to every distance >= t (SLSQP on (theta, t))."""
    x0 = np.append(start, float(np.min(distances(start))))
    res = scipy.optimize.minimize(
        lambda x: -x[-1], x0, jac=lambda x: np.append(np.zeros(len(start)), -1.0), method="SLSQP",
        bounds=np.vstack([bounds, [[-10.0, 10.0]]]),
        constraints=[{"type": "ineq", "fun": lambda x: distances(x[:-1]) - x[-1]},
                     {"type": "ineq", "fun": lambda x: max_objective - _objective(x[:-1]),
                      "jac": lambda x: np.append(-_gradient(x[:-1]), 0.0)}],
        options={"maxiter": 300, "ftol": 1e-12})
    theta = res.x[:-1]
    return theta if np.min(distances(theta)) >= 0 and _objective(theta) <= max_objective + 1e-9 else start


def _round_up(value: float, step: float) -> float:
    """`value` > 0 rounded up onto the grid (1 + step)^n, shown to 4 significant digits."""
    n = math.ceil(math.log(value) / math.log1p(step))
    return float(f"{(1.0 + step) ** n:.4g}")


def _round_digits(value: float, direction) -> float:
    """`value` > 0 rounded to `FIGURE_DIGITS` significant digits by `direction` (math.floor or math.ceil)."""
    exp = math.floor(math.log10(value)) - FIGURE_DIGITS + 1
    return float(f"{direction(value / 10.0 ** exp)}e{exp}")


def _theta(spec: DesignSpec) -> np.ndarray:
    return np.log([spec.surface_hz, 1.0 / spec.tau, spec.observer_hz, spec.gain_scale])


def _objective(theta: np.ndarray) -> float:
    """-ln(k g C D / tau) up to a constant (C = D counts twice)."""
    return -float(2 * theta[0] + theta[1] + theta[2] + theta[3])


def _gradient(theta: np.ndarray) -> np.ndarray:
    return -np.array([2.0, 1.0, 1.0, 1.0])


#: How `Design.binding` names a searched figure at its search bound ("gain_scale" + this).
BOUND_SUFFIX = " at its search bound"
#: A constraint is active ("binds") within this share of its limit: M_s above (1 - this) x its bound, a searched
#: figure within this distance of a search bound in ln (a factor 1.0202), the one definition of "at a search bound".
BINDING_SHARE = 0.02


def bounds_hit(spec: DesignSpec, filter_rate_max: float = math.inf) -> list[tuple[str, str]]:
    """The searched figures of `spec` at a bound of the rule's search: (name as in `SEARCHED`, "lower" or
    "upper") for each within `BINDING_SHARE` of its bound in ln, e.g. [("gain_scale", "lower")]. The bounds are
    `BOUNDS`, with 1/tau and g capped by the loop's `filter_rate_max` [1/s] (a sampled filter's own limit, 2/T
    for the DSP: `discrete.law.SampledLoop`; inf for a continuous loop). `Design.binding` names exactly these."""
    hit = []
    for name, value, (lo, hi) in zip(SEARCHED, _theta(spec), _log_bounds(filter_rate_max)):
        sides = ("upper", "lower") if name == "tau" else ("lower", "upper")     # the search runs on 1/tau
        if value <= lo + BINDING_SHARE:
            hit.append((name, sides[0]))
        elif value >= hi - BINDING_SHARE:
            hit.append((name, sides[1]))
    return hit


def _binding(margins: list[CaseMargins], rule: DesignRule, spec: DesignSpec,
             filter_rate_max: float = math.inf) -> str:
    """Which constraints are active at the chosen point (within `BINDING_SHARE`, 2 %, of their limit)."""
    active = [f"M_s = {c.sensitivity_peak:.2f} at {c.peak_hz:.4g} Hz ({c.label})"
              for c in margins if c.sensitivity_peak >= rule.max_sensitivity * (1.0 - BINDING_SHARE)]
    active += [name + BOUND_SUFFIX for name, _ in bounds_hit(spec, filter_rate_max)]
    return "; ".join(active) if active else "none within 2 % (the optimizer stopped on its tolerance)"


def plant_polynomials(plant: PlantParams, hysteresis_slope: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in s of `laws.smc_dob.linear_plant`: amplifier, stage (h = a v), sensor; u [V] -> x_s [m]."""
    st, amp, sen = plant.stage, plant.amplifier, plant.sensor
    w_a = 2 * math.pi * amp.bandwidth_hz
    w_s = 2 * math.pi * sen.bandwidth_hz
    num = np.array([amp.gain * w_a * st.transformation_ratio * (1.0 - hysteresis_slope) * w_s])
    den = np.convolve(np.convolve([1.0, w_a], [st.mass, st.damping, st.stiffness]), [1.0, w_s])
    return num, den


#: Order of the Pade approximant of a loop delay (exact phase to ~5 rad: 11 kHz at 70 us, where |L| << 1).
PADE_ORDER = 5


def pade_polynomials(delay: float, order: int = PADE_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in s of the [order/order] Pade approximant of e^{-s delay}, delay [s]."""
    c = [math.factorial(2 * order - k) * math.factorial(order)
         / (math.factorial(2 * order) * math.factorial(k) * math.factorial(order - k)) for k in range(order + 1)]
    num = np.array([c[k] * (-delay) ** k for k in range(order, -1, -1)])
    den = np.array([c[k] * delay ** k for k in range(order, -1, -1)])
    return num, den


class ContinuousLoop:
    """The continuous loop of the law's blocks (or a realization's, via `parts`) and the linear plant.

    `parts(gains)` gives the blocks as (num, den) pairs like `laws.smc_dob.block_polynomials`;
    the default is the law itself (the ideal loop). The circuit passes its realized blocks
    (`circuits.loop_model`). `delay` [s] puts a pure delay before the plant (`pade_polynomials`):
    the continuous law behind a DSP's hold and compute delay.
    """

    dt = None
    filter_rate_max = math.inf

    def __init__(self, plant: PlantParams, parts=None, name: str = "ideal law", delay: float = 0.0):
        from piezo_smc.laws.smc_dob import block_polynomials
        self._plant = plant
        self._parts = parts or block_polynomials
        self._delay = pade_polynomials(delay) if delay > 0 else (np.array([1.0]), np.array([1.0]))
        self.name = name if delay == 0 else f"{name} behind a {delay * 1e6:.4g} us delay"

    def law(self, gains):
        from piezo_smc.laws.smc_dob import law_polynomials
        b = self._parts(gains)
        Nl, Dl = law_polynomials(gains, b)
        dd_roots = np.roots(b["differentiator"][1])
        return Nl, Dl, np.concatenate([dd_roots, dd_roots])         # the e-chain's differentiators

    def plant(self, hysteresis_slope, gain_factor):
        num, den = plant_polynomials(self._plant, hysteresis_slope)
        return gain_factor * np.convolve(num, self._delay[0]), np.convolve(den, self._delay[1])

    def frequencies(self):
        return np.logspace(0.0, 6.0, 600)
