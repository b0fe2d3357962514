"""Every loop in the frequency domain, its sensor noise, its step response and its error against frequency.

What `piezo-smc run` adds for the default comparison (`frequency_jobs`, on the run's executor beside its
ensembles, then `finish`):

- **Frequency domain of every frozen design** (`compare.run.design.FROZEN`, the default plant and rule,
  whatever the run's): L, S, T
  on both hysteresis brackets (a = 0, a = Bouc-Wen A) and the rule's loop-gain band (x 1/h .. x h),
  crossovers, margins, M_s and delay margin (`laws.frequency.loop_figures`). The circuit's model beside
  ngspice `.ac` of the circuit (`circuits.loop_gain.circuit_loop_gain`, both brackets); the DSP's sampled
  loop checked by simulated sines (`sine_check`).
- **Noise read-out** per design (`laws.frequency.noise_readout`), beside the run's rows.
- **Step**: a `STEP_HEIGHT` position step per realization, NOISE-FREE (noise is not what it measures):
  rise time, overshoot, 1 % settling time.
- **Sweep**: the circuit's and the DSP's error against reference frequency, `compare.run.sweep`'s
  machinery at `SWEEP_HZ` (1 Hz is the main table's), NOISE-FREE (the error of tracking, not of noise).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.compare.cases.experiments import Experiment
from piezo_smc.compare.cases.rows import RunRow
from piezo_smc.compare.report.build import SWEEP_FOLDER
from piezo_smc.compare.run import sweep as sw
from piezo_smc.compare.run.design import FROZEN_DIR, _get, _model, at_search_bound, code_digest, frozen_keys, resolve
from piezo_smc.compare.run.runner import Task, _plain, run_task
from piezo_smc.laws.design_rule import DesignRule, cases
from piezo_smc.laws.frequency import LoopFigures, loop_figures, loop_gain, noise_readout
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import NOISE_RATE, PlantParams
from piezo_smc.support import cache_entries

#: The designs drawn (the others are tabulated): the circuit's and the DSP's of the default run.
CIRCUIT_DESIGN = "analog-tl07x"
DSP_DESIGN = "dsp-10kHz-euler-delay0.2"
#: Bode grid [Hz]: 1 Hz .. 1 MHz for the continuous loops, to the Nyquist frequency for a sampled one.
BODE_POINTS = 600

#: The small step [m]: 100 nm, ~1 % of the Fig. 7 sine, where the op-amps and the HV amplifier stay linear.
STEP_HEIGHT = 100e-9
#: When the step comes [s] (the loop at rest before it) and how long the run lasts [s]: the Euler DSP's
#: slowest mode (37 1/s on the a = A bracket) needs ln(100) / 37 = 0.12 s to come within 1 %.
STEP_AT = 0.01
STEP_RUN = 0.25
#: The DSP's step runs with ideal converters: its 16-bit ADC and DAC steps alone kick the loop into bursts of
#: +-20 nm about the 100 nm step (the error budget's impairments; seen 2026-12-22), which would hide the loop's
#: own 1 % settling.
STEP_OPTIONS = {"dsp": {"adc": None, "dac": None}}
#: The settling band [1] of the step.
SETTLING_BAND = 0.01

#: Reference frequencies [Hz] of the sweep's points (noise-free, analog and DSP; 1 Hz is the main table's, and its
#: noise-free 2 s analog run alone would cost 1.7 CPU-s, the other ten together ~2).
SWEEP_HZ = (5.0, 20.0, 50.0, 100.0, 200.0)

#: The DSP sine check: a 1 um pp sine on the linear plant (a = 0, no noise, ideal converters) at these
#: frequencies [Hz], fitted after `SINE_SETTLE` [s] at the sample instants.
SINE_CHECK_HZ = (20.0, 200.0, 1000.0)
SINE_PP = 1e-6
SINE_SETTLE = 0.1
#: Tolerance [1] on |measured / predicted - 1|: the start-up's slowest mode (73 1/s on a = 0) has decayed
#: to e^-7.3 = 7e-4 of its size by `SINE_SETTLE`; the least-squares fit on the sample instants is exact
#: for a sine (no converters, a linear plant), so 2e-3 holds that residual with room (measured: <= 2.2e-4).
SINE_TOLERANCE = 2e-3


@dataclass(frozen=True)
class Step:
    """x_d = `height` [m] from `at` [s] on, 0 before."""

    height: float
    at: float

    def __call__(self, t):
        return np.where(np.asarray(t, float) >= self.at, self.height, 0.0)


def step_experiment() -> Experiment:
    return Experiment("step-100nm", "-", f"a {STEP_HEIGHT * 1e9:g} nm position step at {STEP_AT:g} s, noise-free "
                      "(the DSP: ideal converters)",
                      Step(STEP_HEIGHT, STEP_AT), "-", None, None, duration=STEP_RUN, startup=STEP_AT)


def step_figures(t: np.ndarray, x: np.ndarray, height: float = STEP_HEIGHT, at: float = STEP_AT) -> dict[str, float]:
    """Rise time 10-90 % [s], overshoot [%] and `SETTLING_BAND` settling time [s] (from the step) of x(t) [m]."""
    after = t >= at
    t, x = t[after] - at, x[after]
    rise = t[np.argmax(x >= 0.9 * height)] - t[np.argmax(x >= 0.1 * height)]
    outside = np.nonzero(np.abs(x - height) > SETTLING_BAND * height)[0]
    settled = outside.size == 0 or outside[-1] < len(t) - 1
    return {"rise_s": float(rise), "overshoot_pct": float(max(0.0, (x.max() - height) / height * 100)),
            "settling_s": float(t[outside[-1] + 1]) if outside.size and settled else (0.0 if settled else None)}


def _bode_grid(model) -> np.ndarray:
    top = 1e6 if model.dt is None else 0.5 / model.dt
    return np.logspace(0.0, math.log10(top), BODE_POINTS)[:-1 if model.dt else None]


def design_frequency(stem: str, key: tuple, rule: DesignRule) -> tuple[dict, dict]:
    """(summary, curves) of one frozen design: its searched figures at a search bound (`at_search_bound`, e.g.
    ["gain_scale"]), every case's `LoopFigures`, the noise read-out on both brackets, and the curves L(f) of both
    brackets at the nominal gain for the figures."""
    from piezo_smc.discrete.frequency import position_plant
    from piezo_smc.discrete.law import SampledLoop
    d = _get(key)
    model, plant = _model(key), key[1]
    gains = design(plant, d.spec)
    figures = [loop_figures(model, gains, a, k) for a, k in cases(plant, rule)]
    noisy = PlantParams().sensor
    noise = {}
    for a in (0.0, plant.stage.bw_alpha):
        if isinstance(model, SampledLoop):
            ratio = NOISE_RATE * model.dt
            if abs(ratio - round(ratio)) > 1e-9:
                noise = {"no_readout": f"the {1 / model.dt:g} Hz rate does not divide the noise sequence's "
                                       f"{NOISE_RATE:g} Hz"}
                break
            r = noise_readout(model, gains, noisy, a, position_plant(plant, model, a))
        else:
            r = noise_readout(model, gains, noisy, a)
        noise[f"a={a:.4g}"] = {"measured_error_rms_m": r.measured_rms, "position_rms_m": r.position_rms}
    f = _bode_grid(model)
    summary = {"design": stem, "loop": model.name, "at_bound": at_search_bound(d), "cases": [{
        "hysteresis_slope": c.hysteresis_slope, "gain_factor": c.gain_factor, "stable": c.stable,
        "crossovers_hz": list(c.crossovers_hz), "phase_margins_deg": list(c.phase_margins_deg),
        "delay_margins_s": list(c.delay_margins_s), "phase_margin_deg": c.phase_margin_deg,
        "delay_margin_s": c.delay_margin_s, "gain_margin_up": c.gm_up, "gain_margin_down": c.gm_down,
        "ms": c.ms, "ms_hz": c.ms_hz, "decay_per_s": c.decay} for c in figures], "noise": noise}
    curves = {"f": f, "L": {a: loop_gain(model, gains, a, 1.0, f) for a in (0.0, plant.stage.bw_alpha)},
              "figures": figures, "loop": model.name}
    return summary, curves


def slowest_modes() -> dict[str, float]:
    """realization -> the slowest closed-loop mode's decay rate [1/s] of its loop at the nominal gain on the
    a = A bracket (a step from rest: Bouc-Wen's h' = A v' there): the ideal law's loop with the circuit's
    design, the circuit's model, the DSP's sampled loop."""
    from piezo_smc.laws.design_rule import ContinuousLoop, case_margins
    keys = dict(frozen_keys())
    out = {}
    for name, stem in (("ideal", CIRCUIT_DESIGN), ("analog", CIRCUIT_DESIGN), ("dsp", DSP_DESIGN)):
        key = keys[stem]
        plant = key[1]
        model = ContinuousLoop(plant) if name == "ideal" else _model(key)
        out[name] = case_margins(model, design(plant, _get(key).spec), plant.stage.bw_alpha, 1.0,
                                 classical=False).decay
    return out


def circuit_ac(plant: PlantParams, spec: DesignSpec, opamp: str = BOARD_OPAMP) -> dict[float, tuple]:
    """ngspice `.ac` of the circuit as designed, both brackets: a -> (f [Hz], L)."""
    from piezo_smc.circuits.loop_gain import brackets, circuit_loop_gain
    gains = design(plant, spec)
    return {pl.stage.bw_alpha: circuit_loop_gain(pl, gains, opamp) for pl in brackets(plant).values()}


def sine_check(plant: PlantParams, spec: DesignSpec, sample_rate: float, method: str, delay: float,
               f: float) -> dict[str, float]:
    """A `SINE_PP` sine at `f` [Hz] through the DSP loop simulation (linear plant a = 0, no noise, ideal
    converters): the measured x / x_d at the sample instants by least squares, and the sampled loop's
    prediction (`discrete.frequency.reference_response`)."""
    from piezo_smc.compare.cases.references import Sine
    from piezo_smc.discrete.frequency import reference_response
    from piezo_smc.discrete.law import SampledLoop
    from piezo_smc.discrete.loop import simulate_dsp
    linear = replace(plant, stage=replace(plant.stage, bw_alpha=0.0), sensor=replace(plant.sensor, noise_rms=0.0))
    periods = max(2, round(0.02 * f))
    r = simulate_dsp(Sine(SINE_PP, f), SINE_SETTLE + periods / f, linear, spec, sample_rate=sample_rate,
                     method=method, delay=delay, adc=None, dac=None)
    T = 1.0 / sample_rate
    k = np.round(r.time / T)
    at = (np.abs(r.time - k * T) < 1e-3 * T) & (r.time >= SINE_SETTLE)
    w = 2 * math.pi * f
    basis = np.column_stack([np.cos(w * r.time[at]), np.sin(w * r.time[at]), np.ones(int(at.sum()))])
    c, *_ = np.linalg.lstsq(basis, r.position[at], rcond=None)
    measured = complex(-c[0], c[1]) / (0.5 * SINE_PP)       # x_d = pp/2 (1 - cos w t)
    predicted = complex(reference_response(linear, design(linear, spec), SampledLoop(linear, sample_rate, method,
                                                                                     delay), 0.0, np.array([f]))[0])
    return {"frequency_hz": f, "measured_gain": abs(measured), "predicted_gain": abs(predicted),
            "measured_phase_deg": math.degrees(np.angle(measured)), "predicted_phase_deg": math.degrees(np.angle(predicted)),
            "relative_error": abs(measured / predicted - 1), "tolerance": SINE_TOLERANCE, "pp_m": SINE_PP,
            "settle_s": SINE_SETTLE,
            "agrees": bool(abs(measured / predicted - 1) <= SINE_TOLERANCE)}


def _frequency_domain() -> tuple[list[dict], dict[str, dict]]:
    """Every frozen design's `design_frequency` on the cases of the rule they were made by (the default
    `DesignRule`, like the plant: `frozen_keys`); a job, one worker, ~4 CPU-s; from the cache when the frozen
    designs and the code that computes them are those of a run before (`tables_key`, ~0.1 CPU-s)."""
    stems = [stem for stem, _ in frozen_keys()]
    key = tables_key()
    kept = cache_entries.kept(CACHE_KIND, key, [TABLES_FILE])
    if kept is not None:
        try:
            return _decoded(kept[TABLES_FILE], stems)
        except (ValueError, TypeError, KeyError, AttributeError):     # a well-formed file of another shape
            pass
    out = [design_frequency(stem, key_, key_[3]) for stem, key_ in frozen_keys()]
    tables, curves = [s for s, _ in out], {s["design"]: c for s, c in out}
    cache_entries.keep(CACHE_KIND, key, {TABLES_FILE: _encoded(tables, curves)})
    return tables, curves


#: The cache folder of the frozen designs' tables (`support.cache_entries`), its file and the layout it is keyed on.
CACHE_KIND, TABLES_FILE, CACHE_SCHEMA = "frequency", "tables.json", 2


def tables_key() -> str:
    """SHA-256 of everything `_frequency_domain` computes from: the frozen design files and keys, the source of
    the layers that compute the tables (`design.code_digest`, the design cache's) and of this module, and numpy's,
    scipy's and python-control's versions."""
    import control
    import scipy
    h = hashlib.sha256(repr((CACHE_SCHEMA, np.__version__, scipy.__version__, control.__version__,
                             frozen_keys(), code_digest())).encode())
    h.update(Path(__file__).read_bytes())
    for path in sorted(FROZEN_DIR.glob("*.toml")):
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _number(x):
    """A numpy scalar as the Python number JSON writes (float repr: read back to the bit)."""
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not a number")


def _encoded(tables: list[dict], curves: dict[str, dict]) -> bytes:
    """`_frequency_domain`'s result as JSON (every float to the bit; L as its real and imaginary parts)."""
    return json.dumps({"tables": tables, "curves": {stem: {
        "f": c["f"].tolist(), "L": [[a, L.real.tolist(), L.imag.tolist()] for a, L in c["L"].items()],
        "figures": [dataclasses.asdict(x) for x in c["figures"]], "loop": c["loop"]} for stem, c in curves.items()}},
        default=_number).encode()


def _decoded(data: bytes, stems: list[str]) -> tuple[list[dict], dict[str, dict]]:
    """`_encoded`'s JSON read back, checked against the frozen designs `stems` (a ValueError, TypeError or
    KeyError when it is not of that shape)."""
    entry = json.loads(data.decode("utf-8"))
    tables, curves = entry["tables"], entry["curves"]
    if [t["design"] for t in tables] != stems or sorted(curves) != sorted(stems):
        raise ValueError("not the frozen designs' tables")
    out = {}
    for stem, c in curves.items():
        f = np.array(c["f"], float)
        L = {float(a): np.array(re, float) + 1j * np.array(im, float) for a, re, im in c["L"]}
        if f.ndim != 1 or any(v.shape != f.shape for v in L.values()):
            raise ValueError("curves of unequal lengths")
        figures = [LoopFigures(**{k: tuple(v) if isinstance(v, list) else v for k, v in x.items()})
                   for x in c["figures"]]
        out[stem] = {"f": f, "L": L, "figures": figures, "loop": str(c["loop"])}
    return tables, out


@dataclass(frozen=True)
class Work:
    """The section's work as items for the run's executor (`jobs`: (label, function, arguments), the
    `compare.run.comparison.Job` form), and what `finish` needs to read their results back."""

    sweep: sw.SweepPlan
    sweep_tasks: list[Task]
    steps: list[Task]
    jobs: list[tuple]
    default_plant: bool          # the run's plant is the frozen designs' (its rows are compared with the read-out)


def frequency_jobs(plant: PlantParams, rule: DesignRule, options: dict[str, dict[str, Any]], executor) -> Work:
    """Every simulation and analysis of the module docstring as jobs, to share the run's executor with its
    ensembles (no pool of its own). The designs are the run's (resolved already: `executor` only searches
    one the run has not)."""
    quiet = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
    analog_options = options.get("analog", {})
    sweep = sw.plan(SWEEP_HZ, (), ["analog", "dsp"], quiet, DesignSpec(), options, rule)
    sweep_tasks = resolve(sweep.frequency_tasks, rule, analog_options, executor)
    steps = resolve([Task(step_experiment(), r, quiet, DesignSpec(), {**options.get(r, {}), **STEP_OPTIONS.get(r, {})})
                     for r in ("ideal", "analog", "dsp")], rule, analog_options, executor)
    default = PlantParams()
    circuit = _get(dict(frozen_keys())[CIRCUIT_DESIGN]).spec
    dsp_key = dict(frozen_keys())[DSP_DESIGN]
    dsp = _get(dsp_key).spec
    rate, method, delay = dsp_key[4]
    jobs = [(f"{t.key}", run_task, (t,)) for t in sweep_tasks + steps]
    jobs += [("frequency domain", _frequency_domain, ()), ("ngspice .ac", circuit_ac, (default, circuit))]
    jobs += [(f"sine check {f:g} Hz", sine_check, (default, dsp, rate, method, delay, f)) for f in SINE_CHECK_HZ]
    seedless = replace(plant, sensor=replace(plant.sensor, noise_seed=default.sensor.noise_seed))
    return Work(sweep, sweep_tasks, steps, jobs, seedless == default)


def finish(work: Work, results: list, stage: Path, rows: list[RunRow]) -> dict[str, Any]:
    """The section's summary (for summary.json: JSON-safe, None for an infinite margin) from the results of
    `work.jobs` (in order) and the sweep `sweep_job` wrote into `stage`/`SWEEP_FOLDER`. `rows`: the run's."""
    n, m = len(work.sweep_tasks), len(work.steps)
    sweep_rows = [RunRow.from_dict(r) for r in json.loads((stage / SWEEP_FOLDER / "sweep.json").read_text())["rows"]]
    step_runs, (tables, _), ac, checks = results[n:n + m], results[n + m], results[n + m + 1], results[n + m + 2:]
    decay = slowest_modes()
    step_rows = [{"realization": t.realization, **step_figures(res.time, res.position),
                  "slowest_mode_per_s": decay[t.realization],
                  "settling_predicted_s": math.log(1 / SETTLING_BAND) / decay[t.realization]}
                 for t, (_, res) in zip(work.steps, step_runs)]
    summary = {"designs": tables, "ngspice_ac": ac_check(ac), "sine_check": list(checks),
               "noise": noise_against_rows(tables + [ideal_noise()], rows) if work.default_plant else [], "step": step_rows,
               "sensor_noise": sensor_noise(PlantParams().sensor), "step_height_m": STEP_HEIGHT, "sweep_pp_m": sw.SWEEP_PP, "sweep": [{"realization": r.realization,
                                                         "frequency_hz": r.variant.frequency_hz,
                                                         "error_pp_m": r.error_pp_m, "error_pct": r.error_pct}
                                                        for r in sweep_rows]}
    return _plain(summary)


def sweep_needs(work: Work) -> list[tuple]:
    """The jobs of `work.jobs` the sweep's files are written from (`sweep_job`): its runs."""
    return work.jobs[:len(work.sweep_tasks)]


def sweep_job(work: Work, outputs: list, stage: Path) -> tuple:
    """The job (`compare.run.comparison.Job`) writing the sweep's files into `stage`/`SWEEP_FOLDER` from the
    `outputs` of `sweep_needs` (`run_task`'s (row, traces), in their order): `compare.run.sweep.sweep_files`."""
    return ("frequency sweep", sw.sweep_files, (work.sweep, work.sweep_tasks, [row for row, _ in outputs],
                                                stage / SWEEP_FOLDER))


def curve_jobs(work: Work) -> list[tuple]:
    """The jobs of `work.jobs` the section's figures are drawn from (`figures_job`): the steps, the tables, the `.ac`."""
    n = len(work.sweep_tasks)
    return work.jobs[n:n + len(work.steps) + 2]


def figures_job(work: Work, outputs: list, folder: Path) -> tuple:
    """The job (`compare.run.comparison.Job`) drawing the section's figures into `folder`, from the `outputs` of
    `curve_jobs` (in their order); its result: (caption, PNG) of each figure."""
    from piezo_smc.compare.report import frequency as words
    *step_runs, (_, curves), ac = outputs
    traces = {t.realization: (res.time, res.position) for t, (_, res) in zip(work.steps, step_runs)}
    frozen = DesignRule()                                  # the frozen designs' rule
    band = (1.0 / frozen.gain_headroom, frozen.gain_headroom)
    return ("frequency figures", words.figures, ({"designs": curves, "ac": ac, "steps": traces},
                                                 {"step_height_m": STEP_HEIGHT}, (CIRCUIT_DESIGN, DSP_DESIGN), band,
                                                 frozen.max_sensitivity, folder, STEP_AT))


#: Frequency [Hz] at which the circuit's model is compared with ngspice `.ac`: inside the band where the
#: loop gain is shaped (|L| ~ 6), below the crossover (~2 kHz).
AC_CHECK_HZ = 1000.0
#: Tolerance of that comparison: |L| within 5 % and arg L within 2 deg. The model leaves out the summers'
#: and filters' op-amp poles and finite open-loop gain (`circuits.loop_model`), and the circuit runs the sized
#: parts (E96 resistors, E12 capacitors: a few % off the exact figures); measured 1.4 % and 0.23 deg.
AC_GAIN_TOLERANCE = 0.05
AC_PHASE_TOLERANCE_DEG = 2.0


def ac_check(ac: dict[float, tuple]) -> list[dict]:
    """The circuit's model against ngspice `.ac` (`circuit_ac`) at `AC_CHECK_HZ`, per bracket (interpolated in log f)."""
    from piezo_smc.circuits.loop_gain import margins
    key = dict(frozen_keys())[CIRCUIT_DESIGN]
    model, plant = _model(key), key[1]
    gains = design(plant, _get(key).spec)
    out = []
    for a, (f, L) in ac.items():
        spice_margins, mine_margins = margins(f, L), loop_figures(model, gains, a, 1.0)
        spice = complex(np.interp(math.log(AC_CHECK_HZ), np.log(f), L.real)
                        + 1j * np.interp(math.log(AC_CHECK_HZ), np.log(f), L.imag))
        mine = complex(loop_gain(model, gains, a, 1.0, np.array([AC_CHECK_HZ]))[0])
        gain_err, phase_err = abs(abs(mine) / abs(spice) - 1), abs(math.degrees(np.angle(mine / spice)))
        out.append({"hysteresis_slope": a, "frequency_hz": AC_CHECK_HZ, "ngspice_gain": abs(spice),
                    "model_gain": abs(mine), "gain_error": gain_err, "phase_error_deg": phase_err,
                    "ngspice_pm_deg": spice_margins.pm, "ngspice_crossover_hz": spice_margins.crossover,
                    "ngspice_ms": spice_margins.ms, "model_pm_deg": mine_margins.phase_margin_deg,
                    "model_crossover_hz": mine_margins.crossovers_hz[int(np.argmin(mine_margins.phase_margins_deg))],
                    "model_ms": mine_margins.ms, "gain_tolerance": AC_GAIN_TOLERANCE, "phase_tolerance_deg": AC_PHASE_TOLERANCE_DEG,
                    "agrees": bool(gain_err <= AC_GAIN_TOLERANCE and phase_err <= AC_PHASE_TOLERANCE_DEG)})
    return out


#: The evaluation window [s] the expected pp is read over (the reference runs' 1 s after their start-up).
EVALUATION_WINDOW = 1.0


def sensor_noise(sensor) -> dict[str, float]:
    """The noise's figures for the section, and the expected pp / RMS over `EVALUATION_WINDOW`: E[max - min]
    ~ 2 sqrt(2 ln n) of n = 2 B T_w independent Gaussian samples (B the noise's band [Hz]): 8.9 for 10 kHz and
    1 s (a read-out, not a bound: a |T| narrower than B leaves fewer independent samples; the noise-dominated
    fig6 ideal row has 48.8 nm / 5.57 nm = 8.8)."""
    n = 2 * sensor.bandwidth_hz * EVALUATION_WINDOW
    return {"noise_rms_m": sensor.noise_rms, "bandwidth_hz": sensor.bandwidth_hz, "sequence_rate_hz": NOISE_RATE,
            "window_s": EVALUATION_WINDOW, "pp_per_rms": 2 * math.sqrt(2 * math.log(n))}


#: Which loop each realization's rows run on: the ideal law has the circuit's design on the law's own loop.
IDEAL_LOOP = "ideal law (the circuit's design)"
ROW_DESIGNS = {"ideal": IDEAL_LOOP, "analog": CIRCUIT_DESIGN, "dsp": DSP_DESIGN}


def ideal_noise() -> dict:
    """The noise read-out of the ideal law's loop (`ContinuousLoop`) with the circuit's design, both brackets."""
    from piezo_smc.laws.design_rule import ContinuousLoop
    key = dict(frozen_keys())[CIRCUIT_DESIGN]
    plant = key[1]
    gains = design(plant, _get(key).spec)
    out = {}
    for a in (0.0, plant.stage.bw_alpha):
        r = noise_readout(ContinuousLoop(plant), gains, PlantParams().sensor, a)
        out[f"a={a:.4g}"] = {"measured_error_rms_m": r.measured_rms, "position_rms_m": r.position_rms}
    return {"design": IDEAL_LOOP, "noise": out}


def noise_against_rows(tables: list[dict], rows: list[RunRow]) -> list[dict]:
    """Per main row of the run: its measured-error RMS beside the noise read-out of its loop (both brackets).
    The row also holds the tracking error (uncorrelated with the noise: the two add in quadrature), so
    sqrt(row^2 - noise^2), the upper bracket's, is the tracking part it implies (0 when the row is at or
    below the read-out: a noise-dominated row)."""
    by = {t["design"]: t["noise"] for t in tables}
    out = []
    for r in rows:
        design_ = ROW_DESIGNS.get(r.name)
        rms = r.error_rms_m
        if design_ is None or rms is None or r.ensemble is None:
            continue
        noise = by[design_]
        low, high = sorted(v["measured_error_rms_m"] for v in noise.values())
        out.append({"experiment": r.experiment, "realization": r.name, "design": design_,
                    "row_rms_m": rms, "noise_rms_low_m": low, "noise_rms_high_m": high,
                    "tracking_rms_implied_m": math.sqrt(max(rms ** 2 - high ** 2, 0.0))})
    return out
