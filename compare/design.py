"""The design rule (`laws.design_rule`) applied to each realization's own loop model.

The ideal loop and the circuit share the circuit's design (the ideal loop is the
circuit's law without the circuit); the DSP gets its own at its sample rate and
compute delay. A task whose options say ``"gains": "fixed"`` keeps the spec it was
given (the `[design]` table of a parameters file, or another realization's design).
Designs are computed once per process (`prepare` computes the missing ones on the
executor, in parallel); the runner resolves every task here, in the main process,
before anything is simulated.

The search is deterministic, so a design is also kept on disk (`cache_dir`: one pickle per
design, named by the SHA-256 of its inputs and of the source code of the layers below
`compare`): a later run with the same plant, spec, rule and code loads it instead of
searching again (~12 s for the circuit, ~4 s per DSP design). Any edit of that code, or
``PIEZO_SMC_CACHE=off``, means a fresh search; an unreadable or unwritable cache is ignored.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from piezo_smc.circuits.blocks import CircuitSpec
from piezo_smc.circuits.loop_model import analog_loop
from piezo_smc.discrete.law import SampledLoop
from piezo_smc.discrete.platform import DEFAULT_DELAY
from piezo_smc.laws.design_rule import Design, DesignRule, choose
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

#: Option values that ask for the task's spec as given.
FIXED = "fixed"


_DESIGNS: dict[tuple, Design] = {}


def _compute(key: tuple) -> Design:
    """The design of a `_key` (a picklable job for the executor)."""
    kind, plant, base, rule, args = key
    if kind == "dsp":
        sample_rate, method, delay = args
        return choose(SampledLoop(plant, sample_rate, method, delay), plant, base, rule)
    opamp, circuit = args
    return choose(analog_loop(plant, circuit, opamp), plant, base, rule)


def _get(key: tuple) -> Design:
    if key not in _DESIGNS:
        _DESIGNS[key] = _loaded(key) or _stored(key, _compute(key))
    return _DESIGNS[key]


#: The layers whose code a design depends on (their source is part of the cache key).
_SOURCES = ("plants", "laws", "circuits", "discrete")


def cache_dir() -> Path | None:
    """Where designs are kept: $PIEZO_SMC_CACHE, else $XDG_CACHE_HOME/piezo-smc (~/.cache); None if 'off'."""
    env = os.environ.get("PIEZO_SMC_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env) / "designs"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "piezo-smc" / "designs"


@lru_cache(maxsize=1)
def _code_digest() -> str:
    """SHA-256 of the source of every module a design is computed by."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for d in _SOURCES for p in (root / d).rglob("*.py")) + [Path(__file__).resolve()]:
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _cache_file(key: tuple) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    return folder / (hashlib.sha256((_code_digest() + repr(key)).encode()).hexdigest()[:32] + ".pickle")


def _loaded(key: tuple) -> Design | None:
    """The cached design of `key`, or None (no cache, no file, or a file that does not load)."""
    path = _cache_file(key)
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            d = pickle.load(f)
        return d if isinstance(d, Design) else None
    except Exception:       # noqa: BLE001 - a missing or damaged entry only means: search again
        return None


def _stored(key: tuple, d: Design) -> Design:
    """`d`, written to the cache atomically (a failure to write is ignored: the cache is an optimization)."""
    path = _cache_file(key)
    if path is None:
        return d
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            pickle.dump(d, f)
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return d


def analog_design(plant: PlantParams, base: DesignSpec, rule: DesignRule, opamp: str = "tl07x",
                  circuit: CircuitSpec = CircuitSpec()) -> Design:
    """The rule on the circuit's loop (law + differentiator feedback pole + op-amp GBW + plant)."""
    return _get(("analog", plant, base, rule, (opamp, circuit)))


def dsp_design(plant: PlantParams, base: DesignSpec, rule: DesignRule, sample_rate: float = 10e3,
               method: str = "euler", delay: float = DEFAULT_DELAY) -> Design:
    """The rule on the sampled loop (Euler law, ZOH plant, compute `delay` [samples])."""
    return _get(("dsp", plant, base, rule, (float(sample_rate), method, float(delay))))


def _key(realization: str, plant: PlantParams, base: DesignSpec, rule: DesignRule, options: dict[str, Any],
         analog_options: dict[str, Any] | None = None) -> tuple:
    if realization == "dsp":
        return ("dsp", plant, base, rule, (float(options.get("sample_rate", 10e3)), options.get("method", "euler"),
                                           float(options.get("delay", DEFAULT_DELAY))))
    opts = options if realization == "analog" else (analog_options or {})
    return ("analog", plant, base, rule, (opts.get("opamp", "tl07x"), opts.get("circuit", CircuitSpec())))


def design_for(realization: str, plant: PlantParams, base: DesignSpec, rule: DesignRule,
               options: dict[str, Any], analog_options: dict[str, Any] | None = None) -> Design:
    """The design a run of `realization` with `options` uses (`analog_options`: the circuit's, for 'ideal')."""
    return _get(_key(realization, plant, base, rule, options, analog_options))


def _plant_of(task):
    """The plant a task's design is made for: its own, but the noise settings do not matter."""
    sensor = replace(task.plant.sensor, noise_seed=1, noise_onset=0.0, noise_rms=0.0)
    return replace(task.plant, sensor=sensor)


def prepare(tasks, rule: DesignRule, analog_options: dict[str, Any], executor) -> None:
    """Compute every design `tasks` need that is not yet known, on `executor` (in parallel)."""
    keys = []
    for t in tasks:
        if t.options.get("gains") != FIXED:
            k = _key(t.realization, _plant_of(t), t.spec, rule, t.options, analog_options)
            if k not in _DESIGNS and k not in keys:
                cached = _loaded(k)
                if cached is not None:
                    _DESIGNS[k] = cached
                else:
                    keys.append(k)
    if keys:
        for k, d in zip(keys, executor.map(_compute, keys, label=lambda k: f"design {k[0]}")):
            _DESIGNS[k] = _stored(k, d)


def designed(task, rule: DesignRule, analog_options: dict[str, Any] | None = None):
    """`task` with the spec the rule gives its realization (unchanged when its gains are fixed)."""
    options = dict(task.options)
    if options.pop("gains", None) == FIXED:
        return replace(task, options=options)
    d = design_for(task.realization, _plant_of(task), task.spec, rule, options, analog_options)
    return replace(task, spec=d.spec, options=options)


def design_text(d: Design, plant: PlantParams) -> str:
    """What `piezo-smc design` prints: the rule, the chosen figures and gains, every case, the binding constraint."""
    from piezo_smc.laws.design_rule import error_coefficient
    from piezo_smc.laws.smc_dob import design
    s, g = d.spec, design(plant, d.spec)
    lines = [f"design rule on the {d.model} loop (docs/design.md):",
             f"  maximise k g C D / tau subject to M_s <= {d.rule.max_sensitivity:g} and stability, for hysteresis "
             f"a in {{0, {plant.stage.bw_alpha:g}}} x loop gain x{1 / d.rule.gain_headroom:.3g}..x{d.rule.gain_headroom:g}",
             "",
             "chosen figures (piezo-smc params names):",
             f"  design.surface_hz = design.reaching_hz = {s.surface_hz:.4g} Hz    C = D = {g.C:.5g} 1/s",
             f"  design.tau        = {s.tau * 1e3:.4g} ms",
             f"  design.observer_hz = {s.observer_hz:.4g} Hz                g = {g.g:.5g} 1/s",
             f"  design.gain_scale = {s.gain_scale:.4g}                      K = {g.K:.4g} V s^2/m "
             f"(observer m/T_N {g.K_obs:.4g}, nominal)",
             f"  design.differentiator_hz = {s.differentiator_hz:.4g} Hz (not searched)",
             f"  error coefficient w_n^2 tau / (k g C D) = {d.error_coefficient:.3g} s^2 at a = 0, "
             f"{error_coefficient(plant, s, plant.stage.bw_alpha):.3g} s^2 at a = {plant.stage.bw_alpha:g} "
             "(pp error ~ this x pp of x_d'')",
             "",
             f"  {'case':<32} {'stable':>6} {'M_s':>5} {'at [Hz]':>8} {'GM':>6} {'PM [deg]':>8} "
             f"{'f_c [Hz]':>8} {'slowest [1/s]':>13}"]
    for c in d.margins:
        gm = "inf" if c.gain_margin == float("inf") else f"{c.gain_margin:.2f}"
        lines.append(f"  {c.label:<32} {'yes' if c.stable else 'NO':>6} {c.sensitivity_peak:>5.2f} {c.peak_hz:>8.4g} "
                     f"{gm:>6} {c.phase_margin_deg:>8.1f} {c.crossover_hz:>8.4g} {c.decay:>13.4g}")
    lines += ["", f"binding: {d.binding}", f"({d.evaluations} loop evaluations)"]
    return "\n".join(lines) + "\n"


def resolve(tasks, rule: DesignRule, analog_options: dict[str, Any], executor, fixed: bool = False):
    """`tasks` with the specs of the design rule (their own specs as given when `fixed`)."""
    if fixed:
        return [replace(t, options={k: v for k, v in t.options.items() if k != "gains"}) for t in tasks]
    prepare(tasks, rule, analog_options, executor)
    return [designed(t, rule, analog_options) for t in tasks]
