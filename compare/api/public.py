"""The public API: the plant, the frozen designs, one simulation, an experiment's ensembles, verification
(`verify`: the blocks; `verify_board`: the whole of ``piezo-smc verify``, into a folder).

    import piezo_smc as ps
    plant = ps.plant()                                   # the default stage, amplifier and sensor
    design = ps.design("analog")                         # the frozen board (designs/analog-tl07x.toml)
    result = ps.simulate("dsp", ps.Sine(pp=10e-6, f=5), plant=plant)   # the frozen DSP design
    result.metrics(0.2).error_pp                         # [m] over the window from 0.2 s on
    fig8 = ps.experiment("yannier-fig8").run(realizations=("ideal", "dsp"), seeds=4)
    fig8["dsp"].error_pp.mean, fig8["dsp"].error_pp.se   # [m] the ensemble's mean and standard error
    ps.run("results")                                    # the whole of `piezo-smc run`, into a folder

Defaults are the designs `piezo-smc run` uses: the frozen ones for the default plant
(`compare.run.design`), the design rule's search for any other plant. A design given by hand is
checked on the loop it runs on (the rule's cases: stability and M_s, both hysteresis brackets, the
loop gain x0.8..x1.25) and refused with a `DesignRejected` naming the figures at fault; ``check=False``
runs it anyway. Every name in `__all__` is re-exported by ``piezo_smc``; SI units throughout.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence, TextIO

from piezo_smc.circuits.blocks import CircuitSpec
from piezo_smc.circuits.closed_loop import MAX_STEP
from piezo_smc.circuits.loop_model import analog_loop
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.compare.api.parameters import Parameter, Params, parameter_table
from piezo_smc.compare.api.parameters import read_params as read_parameter_file
from piezo_smc.compare.cases.disturbance import LoadSine, LoadStep, Rest
from piezo_smc.compare.cases.experiments import Experiment, Outcome, Scripted, custom
from piezo_smc.compare.cases.references import KINDS, Heartbeat, Pulse, Sine, Triangle, check_timing, run_length
from piezo_smc.compare.cases.rows import RunRow, Stat
from piezo_smc.compare.run import ensemble as ens
from piezo_smc.compare.run.board import FILES as PCB_FILES
from piezo_smc.compare.run.design import design_for, resolve
from piezo_smc.compare.run.ensemble import ANALOG_SEEDS, DSP_SEEDS, SEEDS
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.compare.run.preflight import DSP_METHOD, Unworkable, check_reach
from piezo_smc.compare.run.registry import REGISTRY, SYSTEMS
from piezo_smc.compare.run.runner import REALIZATIONS, Task, realization as simulate_function, run_tasks
from piezo_smc.discrete.law import SampledLoop
from piezo_smc.discrete.loop import LAWS
from piezo_smc.discrete.platform import DEFAULT_DELAY, PAPER_SAMPLE_RATE
from piezo_smc.laws.design_rule import ContinuousLoop, Design, DesignRule, assess
from piezo_smc.laws.result import Metrics, RunInfo, TrackingResult
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams
from piezo_smc.support.config import ParameterError

__all__ = ["REALIZATIONS", "BoardVerdict", "Design", "DesignRejected", "DesignRule", "DesignSpec", "EnsembleResult",
           "ExperimentResult", "ExperimentRunner", "Heartbeat", "LoadSine", "LoadStep", "Metrics", "Parameter",
           "Params", "PlantParams", "Pulse", "Rest", "RunInfo", "RunOptions", "Sine", "Statistic", "TrackingResult",
           "Triangle", "board_parts", "calibrate", "check_designs", "codegen", "design", "design_text", "executor",
           "experiment", "experiments", "params", "plant", "read_params", "run", "simulate", "stale_netlists", "sweep",
           "verify", "verify_board", "write_board", "write_designs", "write_netlists"]


@dataclass(frozen=True)
class RunOptions:
    """How the realizations run, beside the plant and the design; every default is the constant the
    command line's runs use (so `piezo-smc run` and a script agree).

    sample_rate : float  the DSP's [Hz] (`discrete.platform.PAPER_SAMPLE_RATE`, the paper's 10 kHz)
    method : str  the DSP law's discretization (`compare.run.preflight.DSP_METHOD`: the paper's Euler)
    delay : float  the DSP's compute delay [samples] (`discrete.platform.DEFAULT_DELAY`, the DS1102's)
    law : str  the DSP law's code, ``'python'`` or a generated C law (`discrete.loop.LAWS`)
    opamp : str  the circuit's op-amp model (the frozen board's, `circuits.opamps.BOARD_OPAMP`), or a vendor
        ``FILE.lib:SUBCKT``
    max_step : float  the ngspice transient's max step [s] (`circuits.closed_loop.MAX_STEP`)
    seeds : int  noise seeds of an experiment's ensembles (`compare.run.ensemble.SEEDS`)
    analog_seeds : int  of them simulated in ngspice, the rest by control variate (`ANALOG_SEEDS`)
    dsp_seeds : int or None  the DSP's seeds; None: from `DSP_SEEDS` on until the standard error of the
        mean is below 1 nm (as `run` does)

    A count of seeds that is not a whole number >= 1 is refused when made; the op-amp and the sample rate
    when a realization is to run on them (`simulate`, `design`, an experiment's ``run``), as the command
    line refuses them.
    """

    sample_rate: float = PAPER_SAMPLE_RATE
    method: str = DSP_METHOD
    delay: float = DEFAULT_DELAY
    law: str = next(iter(LAWS))
    opamp: str = BOARD_OPAMP
    max_step: float = MAX_STEP
    seeds: int = SEEDS
    analog_seeds: int = ANALOG_SEEDS
    dsp_seeds: int | None = None

    def __post_init__(self) -> None:
        for name in ("seeds", "analog_seeds", "dsp_seeds"):
            value = getattr(self, name)
            if not (name == "dsp_seeds" and value is None):
                _count(f"options.{name}", value, "noise seeds")

    def given(self) -> dict[str, dict[str, Any]]:
        """The options of each realization that differ from `RunOptions()`'s, by realization (what a run's plan
        carries: ``{"dsp": {"sample_rate": 20000.0}}``; an unchanged default is no option)."""
        default = RunOptions()
        out = {r: {k: v for k, v in self.realization_options(r).items() if v != default.realization_options(r)[k]}
               for r in REALIZATIONS}
        return {r: o for r, o in out.items() if o}

    def realization_options(self, realization: str) -> dict[str, Any]:
        """The keyword options of `realization`'s simulate function (and of its design's key)."""
        _known(realization)
        if realization == "dsp":
            return {"sample_rate": self.sample_rate, "method": self.method, "delay": self.delay, "law": self.law}
        if realization == "analog":
            return {"opamp": self.opamp, "max_step": self.max_step}
        return {}


class DesignRejected(ParameterError):
    """A design that the design rule's cases refuse on the loop it was to run on (the message names the
    figures and the case); ``simulate(..., check=False)`` runs it anyway. A `ValueError`, as every refusal of
    bad input by the API (`support.config.ParameterError`)."""


def _count(name: str, value: Any, what: str) -> None:
    """Refuse `value` unless it is a whole number >= 1 (a count of `what`), naming `name`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ParameterError(f"{name}: must be a whole number >= 1 (the {what}), got {value!r}")


def _known(realization: str) -> None:
    if realization not in REALIZATIONS:
        raise ParameterError(f"unknown realization {realization!r}; choose from {', '.join(REALIZATIONS)}")


def _check_options(realizations: Sequence[str], options: RunOptions, spec: DesignSpec | None = None,
                   rate: bool = True) -> None:
    """Refuse `options` that cannot run `realizations`, before anything is designed or simulated, as the
    command line refuses them: an unknown op-amp model for the circuit's loops (``'analog'``, and ``'ideal'``,
    which shares its design; `circuits.vendor.resolve_opamp`), and with `rate` a DSP sample rate outside the
    range `compare.run.preflight.check_rate` gives for `spec` (default `DesignSpec()`, the rule's start)."""
    from piezo_smc.circuits.vendor import resolve_opamp
    from piezo_smc.compare.run.preflight import check_rate
    if {"analog", "ideal"} & set(realizations):
        try:
            resolve_opamp(options.opamp)
        except ValueError as exc:
            raise ParameterError(f"options.opamp: {exc}") from None
    if rate and "dsp" in realizations:
        check_rate(spec or DesignSpec(), options.sample_rate, "options.sample_rate")


def plant(params: str | Path | None = None) -> PlantParams:
    """The stage, HV amplifier and sensor: the documented defaults, or those of the ``[stage]``,
    ``[amplifier]`` and ``[sensor]`` tables of the TOML file `params` (the keys of ``piezo-smc params``; the
    file checked as `read_params` checks it)."""
    return read_parameter_file(params).plant


def design(realization: str = "analog", *, plant: PlantParams | None = None, options: RunOptions | None = None,
           rule: DesignRule | None = None, base: DesignSpec | None = None) -> Design:
    """The design `run` uses for `realization` (``'ideal'`` shares the circuit's): for the default plant, rule
    and base the frozen one (`designs/*.toml`), else the design rule's search (cached). ``.spec`` holds the
    figures, ``.margins`` every case of the rule, ``.source`` where it came from. A `ValueError` when the
    rule finds none. `options`: the loop's sample rate, delay and method (``'dsp'``) or op-amp (``'analog'``);
    `base`: the rule's start and its fixed figures (default `DesignSpec()`; a parameter file's ``[design]``
    table, `piezo-smc params`)."""
    _known(realization)
    options = options or RunOptions()
    _check_options([realization], options, base, rate=False)      # the command's `design` has no rate check
    return _designed(realization, plant or PlantParams(), options, rule or DesignRule(), base)


def _designed(realization: str, plant: PlantParams, options: RunOptions, rule: DesignRule,
              base: DesignSpec | None = None) -> Design:
    """`design`'s answer (`compare.run.design.design_for` with `options`' keys; the ideal loop gets the circuit's)."""
    return design_for(realization, plant, base or DesignSpec(), rule, options.realization_options(realization),
                      options.realization_options("analog"))


def _loop_model(realization: str, plant: PlantParams, options: RunOptions):
    """The loop model the design rule judges `realization` on (its op-amp, or its rate, method and delay)."""
    if realization == "dsp":
        return SampledLoop(plant, options.sample_rate, options.method, options.delay)
    if realization == "analog":
        return analog_loop(plant, CircuitSpec(), options.opamp)
    return ContinuousLoop(plant)


def check_design(realization: str, spec: DesignSpec, *, plant: PlantParams | None = None,
                 options: RunOptions | None = None, rule: DesignRule | None = None) -> None:
    """Refuse `spec` for `realization` with a `DesignRejected` unless every case of the design rule holds on
    that realization's loop (stable, M_s within the rule's bound): the message names the worst case (an
    unstable one before any M_s past the bound), and the figures that differ from the realization's own design."""
    plant, options, rule = plant or PlantParams(), options or RunOptions(), rule or DesignRule()
    model = _loop_model(realization, plant, options)
    margins = assess(model, plant, spec, rule)
    bad = [c for c in margins if not (c.stable and c.sensitivity_peak <= rule.max_sensitivity)]
    if not bad:
        return
    worst = next((c for c in bad if not c.stable), None) or max(bad, key=lambda c: c.sensitivity_peak)
    why = (f"is unstable (its slowest mode grows at {-worst.decay:.4g} 1/s)" if not worst.stable else
           f"has M_s {worst.sensitivity_peak:.4g}, above the rule's bound {rule.max_sensitivity:g},")
    try:
        own = _designed(realization, plant, options, rule).spec
        differ = [f"design.{k} = {getattr(spec, k):.4g} (its design's {getattr(own, k):.4g})"
                  for k in DesignSpec.__dataclass_fields__ if getattr(spec, k) != getattr(own, k)]
    except ValueError:                                           # the rule finds no design here either
        differ = [f"design.{k} = {getattr(spec, k):.4g}" for k in DesignSpec.__dataclass_fields__]
    raise DesignRejected(
        f"the {realization} loop ({model.name}) {why} at {worst.label} ({len(bad)} of {len(margins)} cases of the "
        f"design rule fail) with {', '.join(differ) or 'these figures'}; use piezo_smc.design({realization!r}) for "
        "one that holds, or simulate(..., check=False) to watch it anyway")


def simulate(realization: str, reference: Callable, *, plant: PlantParams | None = None,
             design: Design | DesignSpec | None = None, duration: float | None = None,
             options: RunOptions | None = None, rule: DesignRule | None = None, check: bool = True,
             nodes: bool = True, load: Callable | None = None, observer: bool = True) -> TrackingResult:
    """One closed-loop run of `realization` (``'ideal'``, ``'analog'`` in ngspice, ``'dsp'``) on `reference`
    (t [s] -> x_d [m]; `Sine`, `Triangle`, `Pulse`, `Heartbeat` or any function), from rest.

    plant : default `plant()`;  design : a `Design` (`design(...)`) or a `DesignSpec` of figures; default the
        design `run` uses (`design(realization, ...)`).  duration : [s], default the reference's run length
        (a start-up of at least one period and 0.1 s, then one period: `compare.cases.references.run_length`).
    options : `RunOptions`;  rule : the design rule (default `DesignRule()`), of the default design and the check;
    check : refuse a given design that the rule's cases reject on this loop (`check_design`), and a reference
        that leaves the positions the stage reaches at the amplifier rails (`ValueError` naming the end of the
        stroke it passes and the fix, as `run` refuses it); False runs either as it is, to watch it diverge or
        saturate.
    nodes : the analog run also returns its op-amp outputs, phi, u_smc and the observer's estimate u_hat as
        ``result.signals`` (`circuits.closed_loop.node_signals`).
    load : t [s] -> the load force F_ext [N] on the stage (`LoadStep`, `LoadSine` or any function; None: none),
        as the disturbance experiments apply it (`Rest` holds the stage at x_d = 0 meanwhile).
    observer : False runs the law without its disturbance observer (its estimate u_hat is 0, u = u_smc; the
        circuit's observer disconnected), the disturbance experiments' "observer off".
    """
    _known(realization)
    plant, options, rule = plant or PlantParams(), options or RunOptions(), rule or DesignRule()
    given = design.spec if isinstance(design, Design) else design if isinstance(design, DesignSpec) else None
    _check_options([realization], options, given)
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, numbers.Real)
                                 or not math.isfinite(duration) or duration <= 0):
        raise ParameterError(f"duration: must be a finite time > 0 [s] (None: the reference's run length), "
                             f"got {duration!r}")
    if isinstance(reference, tuple(KINDS.values())):
        check_timing(reference, f"reference {reference!r}", length=duration is None)
    if design is None:
        spec = _designed(realization, plant, options, rule).spec                 # holds the rule by its making
    elif isinstance(design, (Design, DesignSpec)):
        spec = design.spec if isinstance(design, Design) else design
        if check:
            check_design(realization, spec, plant=plant, options=options, rule=rule)
    else:
        raise TypeError(f"design must be a Design (piezo_smc.design) or a DesignSpec, got {type(design).__name__}")
    if duration is None:
        if not hasattr(reference, "period"):
            raise ParameterError("duration: give the run's length [s] for a reference that is not Sine, Triangle, Pulse "
                             "or Heartbeat")
        duration = run_length(reference)
    if check:
        _check_reach(reference, duration, plant)
    kwargs = options.realization_options(realization)
    if realization == "analog" and nodes:
        kwargs["nodes"] = True
    if load is not None or not observer:
        kwargs.update(load=load, observer=observer)
    return simulate_function(realization)(reference, duration, plant, spec, **kwargs)


def _check_reach(reference: Callable, duration: float, plant: PlantParams) -> None:
    """`run`'s reach check (`compare.run.preflight.check_reach`) of `reference` from 0 to `duration` [s], its
    way out said for a script (``check=False``, not the command line's option)."""
    try:
        check_reach([replace(custom(reference), duration=duration) if hasattr(reference, "period") else
                     Experiment("custom", "-", f"reference {reference!r}", reference, "none", None, None,
                                duration=duration, startup=0.0)], plant, anyway="simulate(..., check=False)")
    except Unworkable as exc:                     # its message begins with the experiment's name, "custom"
        raise ParameterError(f"the reference{str(exc).removeprefix('custom')}") from None


@dataclass(frozen=True)
class Statistic:
    """One figure over an ensemble of noise seeds, in the figure's unit: mean, sample standard deviation
    (the spread), standard error of the mean, min and max (None where a seed's figure was not finite)."""

    mean: float | None
    std: float | None
    se: float | None
    min: float | None
    max: float | None

    @classmethod
    def of(cls, stats: Stat) -> "Statistic":
        return cls(stats.mean, stats.std, stats.se, stats.min, stats.max)


@dataclass(frozen=True)
class EnsembleResult:
    """One realization of an experiment over its noise seeds, as `run` reports it.

    error_pp : Statistic [m];  error_pct : Statistic [%];  true_error_pp : Statistic [m]
    seeds : the seeds of the ensemble;  method : how the mean was made (every seed, or the analog's control
        variate: ngspice on `RunOptions.analog_seeds` seeds plus the ideal loop's ensemble)
    paper_error_pp : [m] the paper's figure for this realization (None: none printed)
    trace : the first seed's `TrackingResult`;  row : the summary row (`compare.cases.rows.RunRow`; its
        `to_dict()` is what `run` writes into summary.json)
    """

    experiment: str
    realization: str
    seeds: tuple[int, ...]
    method: str
    error_pp: Statistic
    error_pct: Statistic
    true_error_pp: Statistic
    paper_error_pp: float | None
    trace: TrackingResult
    row: RunRow = field(repr=False)


@dataclass(frozen=True)
class ExperimentResult:
    """Every realization's `EnsembleResult` of one reference experiment, by realization name."""

    experiment: str
    realizations: dict[str, EnsembleResult]

    def __getitem__(self, realization: str) -> EnsembleResult:
        return self.realizations[realization]


class ExperimentRunner:
    """One experiment of the registry (`experiment(name)`): ``.run(...)`` simulates it as `run` does."""

    def __init__(self, entry: Experiment | Scripted):
        self.entry = entry
        self.name = entry.name

    def __repr__(self) -> str:
        return f"experiment({self.name!r})"

    def run(self, realizations: Sequence[str] = REALIZATIONS, seeds: int | None = None, *,
            plant: PlantParams | None = None, options: RunOptions | None = None, rule: DesignRule | None = None,
            out: str | Path | None = None, executor=None, jobs: int | None = None) -> ExperimentResult | Outcome:
        """A reference experiment (Yannier Fig. 6-11): each realization's ensemble over noise seeds, with the
        designs `run` uses, as an `ExperimentResult`. `seeds` N runs every realization on N seeds (the analog
        on `RunOptions.analog_seeds` of them); None keeps `run`'s defaults (`RunOptions`).
        A scripted experiment (Liu et al.): runs once into the folder `out` (its figures) and returns its
        `Outcome` (rows, figures, report section); `options`, `seeds` and `realizations` do not apply.
        `executor`: a `compare.run.executors` executor; default local processes (`jobs`, one per core)."""
        if seeds is not None:
            _count("seeds", seeds, "noise seeds of each ensemble")
        if jobs is not None:
            _count("jobs", jobs, "local worker processes; None: one per core")
        executor = executor or LocalExecutor(jobs, progress=False)
        if isinstance(self.entry, Scripted):
            if out is None:
                raise ParameterError(f"{self.name} writes its figures: give out=FOLDER")
            return self.entry.run(Path(out), {})
        for r in realizations:
            _known(r)
        options = options or RunOptions()
        _check_options(realizations, options)
        if seeds is not None:
            options = replace(options, seeds=seeds, dsp_seeds=seeds)
        return _ensembles(self.entry, list(realizations), plant or PlantParams(), options, rule or DesignRule(),
                          executor)


def _ensembles(e: Experiment, realizations: list[str], plant: PlantParams, options: RunOptions, rule: DesignRule,
               executor) -> ExperimentResult:
    """`run`'s ensembles of one experiment (`compare.run.comparison`'s rules: the hidden ideal ensemble of the
    analog control variate, the DSP's growth until its standard error is below `ensemble.DSP_STANDARD_ERROR`)."""
    n = options.seeds if plant.sensor.noise_rms > 0 else 1
    first = int(plant.sensor.noise_seed)
    wanted = realizations + (["ideal"] if "analog" in realizations and "ideal" not in realizations else [])
    groups: dict[str, list[Task]] = {}
    for r in wanted:
        base = Task(e, r, plant, DesignSpec(), options.realization_options(r))
        count = (min(options.analog_seeds, n) if r == "analog" else
                 (options.dsp_seeds or DSP_SEEDS) if r == "dsp" and n > 1 else n)
        groups[r] = [replace(ens.seeded(base, s), traces=(s == first)) for s in ens.seeds(plant, count)]
    tasks = [t for r in wanted for t in groups[r]]
    tasks = resolve(tasks, rule, options.realization_options("analog"), executor)
    it = iter(tasks)
    groups = {r: [next(it) for _ in groups[r]] for r in wanted}
    done = {r: [] for r in wanted}
    for task, row, result in run_tasks(tasks, executor):
        done[task.realization].append((row, result))
    if "dsp" in groups and options.dsp_seeds is None and n > 1:
        _grow(groups["dsp"], done["dsp"], executor)
    out = {}
    for r in realizations:
        rows = [row for row, _ in done[r]]
        noisy = plant.sensor.noise_rms > 0
        if r == "analog":
            ideal = [row for row, _ in done["ideal"]]
            agg = ens.control_variate(rows, ideal) if noisy else ens.aggregate(rows, "noise-free: one run")
        else:
            agg = ens.aggregate(rows, f"{r} on every seed ({len(rows)})" if noisy and len(rows) > 1
                                else "noise-free: one run")
        stats = agg.ensemble
        out[r] = EnsembleResult(e.name, r, stats.seeds, stats.method, Statistic.of(stats.error_pp_m),
                                Statistic.of(stats.error_pct), Statistic.of(stats.true_error_pp_m),
                                e.paper_figures(r)[0], done[r][0][1], agg)
    return ExperimentResult(e.name, out)


def _grow(tasks: list[Task], done: list, executor) -> None:
    """More DSP seeds until the standard error of the mean pp error is below 1 nm (`ensemble.seeds_needed`)."""
    for _ in range(8):
        need = ens.seeds_needed([row.error_pp_m for row, _ in done])
        if need <= len(tasks):
            return
        more = [replace(ens.seeded(tasks[0], s), traces=False) for s in range(tasks[0].seed + len(tasks),
                                                                                 tasks[0].seed + need)]
        tasks += more
        done += [(row, result) for _, row, result in run_tasks(more, executor)]


def experiments() -> list[str]:
    """The names of every experiment of both papers (what `experiment` takes; `piezo-smc run --experiments`)."""
    return list(REGISTRY)


def experiment(name: str | Callable) -> ExperimentRunner:
    """The registry's experiment `name` (``'yannier-fig8'``, ``'liu-fig13'``: `experiments()`), or a custom one on
    a reference (`Sine` ...: its start-up and run length by `compare.cases.references.run_length`)."""
    if callable(name):
        return ExperimentRunner(custom(name))
    if name not in REGISTRY:
        raise ParameterError(f"unknown experiment {name!r}; known: {', '.join(REGISTRY)}")
    return ExperimentRunner(REGISTRY[name])


def verify(*, plant: PlantParams | None = None, design: Design | DesignSpec | None = None,
           opamp: str | None = None, monte_carlo: int = 0, seed: int = 1, out: TextIO | None = None) -> bool:
    """The circuit's checks before building it (`circuits.verify.verify`, what ``piezo-smc verify`` prints
    first): the BOM, the realized-vs-designed values and an ngspice ``.ac`` of every block, printed to `out`
    (default stdout); with `monte_carlo` N, the parts' spread over N drawn boards (`seed`). True when every
    block is within its tolerance. Default design: the frozen board's."""
    from piezo_smc.circuits.verify import verify as verify_blocks
    plant, opamp = plant or PlantParams(), opamp or BOARD_OPAMP
    spec = (_designed("analog", plant, RunOptions(opamp=opamp), DesignRule()).spec if design is None else
            design.spec if isinstance(design, Design) else design)
    return verify_blocks(plant, spec, opamp=opamp, monte_carlo=monte_carlo, seed=seed, out=out)


#: The files `verify_board` writes into its folder (with `monte_carlo`: `MONTE_CARLO_FILES` too).
BOARD_FILES = ("bom.csv", "bom.md", "loop_gain.png", "schematics/")
MONTE_CARLO_FILES = ("montecarlo.csv", "montecarlo.png", "worst_draw.csv")


@dataclass(frozen=True)
class BoardVerdict:
    """What `verify_board` found: `failures` names each check at fault (empty: the board passes); `files`
    the files it wrote into its folder."""

    failures: tuple[str, ...]
    files: tuple[str, ...]

    @property
    def passed(self) -> bool:
        return not self.failures


def verify_board(folder: str | Path, *, plant: PlantParams | None = None, design: Design | None = None,
                 frozen: Design | None = None, opamp: str | None = None, design_opamp: str | None = None,
                 board=None, rule: DesignRule | None = None, monte_carlo: int = 0, seed: int = 1, executor=None,
                 out: TextIO | None = None) -> BoardVerdict:
    """The whole of ``piezo-smc verify``: the checks of a board before it is built, printed to `out` (default
    stdout) and written into `folder` (replaced whole, as `run`'s folder: only when every check ran; refused
    when it holds anything piezo-smc did not write). `BOARD_FILES`, with `monte_carlo` N also
    `MONTE_CARLO_FILES`.

    The checks: `verify`'s BOM, realized-vs-designed values and block ``.ac``; the loop gain broken at the
    HV-amplifier input (margins, M_s; ngspice ``.ac``); the board's closed-loop poles and M_s against the
    rule's bound; the per-part sensitivity table (a part looser than it allows fails); the op-amps' static
    error; with `monte_carlo` N, N boards of drawn parts (`seed`) and the worst-case corners on `executor`
    (default local processes), their yield and tracking corners.

    plant : default `plant()`;  design : the `Design` the board realizes (default the frozen board's,
        `design("analog")`);  frozen : the frozen board's `Design`, for the line saying which design is checked
        (default `design("analog")`);  opamp : the op-amp model in every section (default `RunOptions().opamp`;
        a vendor ``FILE.lib:SUBCKT:PINS``);  design_opamp : the op-amp spec `design` was made on (default
        `opamp`);  board : a `circuits.parts` board (default the shipped BOM, `circuits.parts.shipped_board`);
    rule : its ``max_sensitivity`` is the M_s bound (default `DesignRule()`).
    """
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.parts import shipped_board
    from piezo_smc.circuits.schematics import write_schematics
    from piezo_smc.circuits.verify import verify as verify_blocks
    from piezo_smc.compare.report import verification as words
    from piezo_smc.compare.run import verification as vf
    from piezo_smc.compare.run.output import atomic_dir, check_replaceable
    from piezo_smc.compare.run.preflight import check_buildable
    from piezo_smc.laws.smc_dob import design as gains_of
    plant, rule, opamp = plant or PlantParams(), rule or DesignRule(), opamp or RunOptions().opamp
    frozen = frozen or _designed("analog", plant, RunOptions(), rule)
    design = design or frozen
    spec, folder = design.spec, Path(folder)
    check_buildable(plant, spec)
    board = board or shipped_board(controller_blocks(plant, gains_of(plant, spec)))
    check_replaceable(folder)
    print(vf.design_text(plant, design, frozen, design_opamp or opamp), file=out)
    executor = executor or (LocalExecutor(None, progress=False) if monte_carlo else None)
    ms_bound = rule.max_sensitivity
    with atomic_dir(folder) as stage:
        failures = [] if verify_blocks(plant, spec, opamp=opamp, monte_carlo=monte_carlo, seed=seed, board=board,
                                       out=out) else ["a block at fault"]
        found, _ = vf.loop_gain_figure(stage, plant, spec, opamp, board.values)
        print(words.margins_text(found), file=out)
        text, loop_failures = vf.closed_loop_verdict(plant, spec, board, found, ms_bound)
        print(text, file=out)
        failures += loop_failures
        text, part_failures = vf.sensitivity_text(plant, spec, board, ms_bound)
        print(text, file=out)
        failures += part_failures
        print(words.static_text(vf.static_error(plant, spec, opamp, board.values)), file=out)
        vf.write_bom(stage, plant, spec, opamp, board)
        write_schematics(stage / "schematics", plant, spec)
        if monte_carlo:
            mc = vf.run_monte_carlo(plant, spec, opamp, monte_carlo, seed, board, executor)
            print(words.summary(mc, monte_carlo, seed, board, opamp, ms_bound), file=out)
            vf.write_monte_carlo(stage, mc)
            failures += words.monte_carlo_failures(mc)
    return BoardVerdict(tuple(failures), BOARD_FILES + (MONTE_CARLO_FILES if monte_carlo else ()))


def codegen(folder: str | Path, *, plant: PlantParams | None = None, base: DesignSpec | None = None,
            rule: DesignRule | None = None, options: RunOptions | None = None, precision: str = "double",
            law: str = "firmware") -> str:
    """The DSP law of the design `run` uses (`design("dsp", ...)` for `options`' sample rate, method and delay)
    as a C99 module with its replay check in `folder` (``make -C folder check``), what ``piezo-smc codegen``
    writes; returns what it prints. `precision`: ``'double'``, ``'float32'``, ``'q15'`` or ``'q31'``; `law`:
    ``'firmware'`` (anti-windup, a latched fault, bumpless start) or ``'paper'``. `folder` is replaced whole,
    as `run`'s folder (`compare.run.codegen.write_law`)."""
    from piezo_smc.compare.run.codegen import write_law
    options = options or RunOptions()
    return write_law(Path(folder), plant or PlantParams(), base or DesignSpec(), rule or DesignRule(),
                     precision=precision, method=options.method, sample_rate=options.sample_rate,
                     delay=options.delay, law=law)


def calibrate(realization: str = "analog", *, plant: PlantParams | None = None, base: DesignSpec | None = None,
              rule: DesignRule | None = None) -> float:
    """The sensor noise RMS [m] that makes `realization`'s ensemble mean pp error on yannier-fig8 the paper's
    50 nm, as ``piezo-smc calibrate`` finds it (`compare.run.calibration.calibrate`: a bisection; ``'analog'``
    the ideal ensemble plus the circuit's ngspice offset, ``'ideal'`` the ideal loop alone). Edits nothing:
    the value goes into a parameter file's ``[sensor]`` table as ``noise_rms``."""
    from piezo_smc.compare.run import preflight
    from piezo_smc.compare.run.calibration import calibrate as bisect
    plant = plant or PlantParams()
    base = base or DesignSpec()
    if realization == "analog":
        preflight.check_buildable(plant, base)
    return bisect(plant, base, realization=realization, rule=rule or DesignRule())


def run(out: str | Path = "results", *, experiments: Sequence[str | Experiment | Scripted | Callable] | None = None,
        realizations: Sequence[str] = REALIZATIONS, plant: PlantParams | None = None, base: DesignSpec | None = None,
        options: RunOptions | None = None, rule: DesignRule | None = None,
        systems: Mapping[str, Mapping[str, Any]] | None = None, budget: bool = True, fixed_gains: bool = False,
        board_values: Mapping[str, Any] | None = None, params_file: str | Path | None = None, executor=None,
        check: bool = True) -> str:
    """The whole of ``piezo-smc run`` into the folder `out`: summary.json, summary.md, report.html, figures/,
    traces/ (`compare.run.comparison.run_plan`); returns the table it prints. `out` is replaced whole, only when
    every run succeeded, and refused when it holds anything piezo-smc did not write (`compare.run.output`).

    experiments : names of `experiments()` (default all), the registry's entries, or references (`Sine` ...:
        one custom experiment each);  realizations : of the reference runs;  plant, base, rule : as `design`;
    options : `RunOptions` (its counts of seeds; the DSP's and the circuit's options where they differ from
        the defaults);  systems : a system's own options, e.g. ``{"liu": {"parameter_set": "robust"}}``;
    budget : the error-budget runs;  fixed_gains : every realization runs `base` as given (no design rule);
    board_values : the circuit's part values (a ``--parts`` board's ``.values``);  params_file : the parameter
        file the plant came from, for the provenance;  executor : default local processes, one per core.
    check : the checks ``piezo-smc run`` makes before it simulates (`compare.run.preflight.check_run`), made
        here the same: a `ValueError` naming the parameter and the fix when a reference leaves the stage's
        stroke or, with `fixed_gains`, the loop's linearized poles are unstable; False runs them anyway (the
        command line's ``--simulate-anyway``). An analog circuit no E-series part realizes, or a C law
        (``options.law``) without a C compiler, is refused either way.
    """
    from piezo_smc.compare.run.comparison import Plan, run_plan
    from piezo_smc.compare.run.output import atomic_dir, check_replaceable
    from piezo_smc.compare.run.preflight import RUN_ANYWAY, check_run
    options = options or RunOptions()
    chosen = [REGISTRY[e] if isinstance(e, str) and e in REGISTRY else e if isinstance(e, (Experiment, Scripted))
              else experiment(e).entry for e in (experiments if experiments is not None else list(REGISTRY))]
    for r in realizations:
        _known(r)
    _check_options(realizations, options, base, rate=False)       # check_run checks the rate, as the command's
    given = options.given()
    if board_values is not None:
        given.setdefault("analog", {})["values"] = dict(board_values)
    plan = Plan(chosen, list(realizations), plant or PlantParams(), base or DesignSpec(), given,
                system_options={k: dict(v) for k, v in (systems or {}).items()}, budget=budget,
                params_file=None if params_file is None else str(params_file), rule=rule or DesignRule(),
                seeds=options.seeds, analog_seeds=options.analog_seeds, dsp_seeds=options.dsp_seeds,
                fixed_gains=fixed_gains)
    out = Path(out)
    check_replaceable(out)
    check_run([e for e in chosen if isinstance(e, Experiment)], list(realizations), plan.plant, plan.spec,
              given.get("dsp", {}).get("sample_rate"), fixed_gains=fixed_gains, check=check,
              c_law=options.law != "python", anyway=RUN_ANYWAY)           # a rate of None: the default's
    with atomic_dir(out) as stage:
        return run_plan(plan, stage, executor or LocalExecutor(None, progress=False))


#: The checked-in SPICE decks of the default parameters (netlists/ beside the layers: the checkout's top-level
#: folder, or piezo_smc/netlists in an installed wheel).
NETLISTS_DIR = Path(__file__).resolve().parents[2] / "netlists"


def _netlist_inputs(plant: PlantParams | None, base: DesignSpec | None, rule: DesignRule | None):
    """(plant, the circuit's design spec, the analog experiments) of the decks, the circuit checked buildable."""
    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.run.preflight import check_buildable
    plant = plant or PlantParams()
    spec = design("analog", plant=plant, rule=rule, base=base).spec
    check_buildable(plant, spec)
    return plant, spec, [e for e in EXPERIMENTS.values() if e.paper_realization == "analog"]


def write_netlists(folder: str | Path = NETLISTS_DIR, *, plant: PlantParams | None = None,
                   base: DesignSpec | None = None, rule: DesignRule | None = None) -> list[Path]:
    """Write every block deck and closed-loop deck of the circuit's design into `folder` (default
    `NETLISTS_DIR`), each standalone for ``ngspice -b``, as ``piezo-smc netlists`` does; return their paths.
    Only files headed by piezo-smc's mark are replaced; a user's file by such a name is refused
    (`compare.run.output.replace_files`), other files are left alone."""
    from piezo_smc.circuits.netlist_files import MARK, decks
    from piezo_smc.compare.run.output import replace_files
    return replace_files(Path(folder), decks(*_netlist_inputs(plant, base, rule)), MARK)


def stale_netlists(folder: str | Path = NETLISTS_DIR, *, plant: PlantParams | None = None,
                   base: DesignSpec | None = None, rule: DesignRule | None = None) -> list[str]:
    """The names of the decks missing from `folder` or differing from what `write_netlists` would write
    (empty: current), as ``piezo-smc netlists --check`` finds them."""
    from piezo_smc.circuits.netlist_files import stale_netlists as stale
    return stale(Path(folder), *_netlist_inputs(plant, base, rule))


def read_params(path: str | Path | None = None) -> Params:
    """A TOML parameter file (the ``[stage]``, ``[amplifier]``, ``[sensor]``, ``[design]`` and ``[rule]`` tables:
    the entries `params` marks settable) read once and checked, as ``--params`` reads it: ``.plant``, ``.base``
    (the design rule's start and fixed figures), ``.rule``. None: the defaults. A `ValueError` naming the file
    and the entry when it cannot be used (`compare.api.parameters.read_params`)."""
    return read_parameter_file(path)


def params(path: str | Path | None = None) -> list[Parameter]:
    """Every parameter, as ``piezo-smc params`` lists it: the plant's, ``design.*``, ``rule.*``, the DSP
    platform's and the other systems' (Liu, disturbance), each a `Parameter` with its value (SI), unit, whether
    a parameter file can set it and its source; the values of the file `path` (read once) where it sets them."""
    return parameter_table(read_parameter_file(path), [row for system in SYSTEMS.values()
                                                       for row in system.parameters()])


def executor(jobs: int | None = None, *, scheduler: str | None = None, progress: bool = False,
             phase: str | None = None, vendor_model: bool = False):
    """Where the API's ensembles run (the `executor` of `run`, `sweep`, `verify_board`, `ExperimentRunner.run`):
    `jobs` local worker processes (None: one per core), or the Dask scheduler at `scheduler` (``tcp://HOST:PORT``;
    a `ValueError` when none answers there); a progress bar named `phase` when `progress` (on a terminal only);
    `vendor_model`: each worker limited to `compare.run.executors.WORKER_MEMORY_BYTES`, for ngspice on a
    user's model file."""
    from piezo_smc.compare.run.executors import WORKER_MEMORY_BYTES, DaskExecutor, Phase
    if scheduler:
        try:
            chosen = DaskExecutor(scheduler, progress=progress)
        except ConnectionError as exc:
            raise ParameterError(str(exc)) from None
    else:
        if jobs is not None:
            _count("jobs", jobs, "local worker processes; None: one per core")
        chosen = LocalExecutor(jobs, progress=progress, memory=WORKER_MEMORY_BYTES if vendor_model else None)
    return chosen if phase is None else Phase(chosen, phase)


def sweep(out: str | Path = "results-sweep", *, frequencies: Sequence[float] | None = None,
          sample_rates: Sequence[float] | None = None, realizations: Sequence[str] = ("analog", "dsp"),
          seeds: int | None = None, plant: PlantParams | None = None, base: DesignSpec | None = None,
          rule: DesignRule | None = None, executor=None) -> str:
    """The whole of ``piezo-smc sweep`` into the folder `out` (sweep.html, sweep.md, sweep.json, the figures;
    replaced whole, as `run`'s folder): a 10.8 um sine at each of `frequencies` [Hz] (default
    `compare.run.sweep.DEFAULT_FREQUENCIES`) on `realizations`, and the DSP at each of `sample_rates` [Hz]
    (default `DEFAULT_SAMPLE_RATES`) on a 1 Hz sine; every point a mean over `seeds` noise seeds (default
    `SWEEP_SEEDS`) and designed by the rule for its own loop. Returns the table it prints. The checks before it
    are the command's: a buildable circuit (a `ValueError`), the DSP's code-noise warning at each rate."""
    from piezo_smc.compare.run import preflight, sweep as sw
    from piezo_smc.compare.run.output import atomic_dir, check_replaceable
    plant, base, rule = plant or PlantParams(), base or DesignSpec(), rule or DesignRule()
    sample_rates = tuple(sw.DEFAULT_SAMPLE_RATES if sample_rates is None else sample_rates)
    for r in realizations:
        _known(r)
    plan = sw.plan(tuple(sw.DEFAULT_FREQUENCIES if frequencies is None else frequencies), sample_rates,
                   list(realizations), plant, base, {}, rule, seeds or sw.SWEEP_SEEDS)
    out = Path(out)
    check_replaceable(out)
    if "analog" in realizations:
        preflight.check_buildable(plant, base)
    if "dsp" in realizations:
        for fs in sorted({RunOptions().sample_rate, *sample_rates}):          # the frequency sweep's rate too
            preflight.warn_code_noise(plant, base, ["dsp"], fs)
    with atomic_dir(out) as stage:
        return sw.run_sweep(plan, executor or LocalExecutor(None, progress=False), stage)


def board_parts(parts: str | Path | None = None, *, plant: PlantParams | None = None,
                design: Design | DesignSpec | None = None, opamp: str | None = None,
                tolerance: str | None = None):
    """The circuit's parts for `design` (default the frozen board's): the shipped BOM (`circuits.parts`), or
    the ``bom.csv`` `parts` as `verify_board` writes it, edited (values, tolerances, distributions, matched
    groups; a `ValueError` naming the line and the field of a bad row). `tolerance` (``'R=1%,C=5%'``) puts
    every unmatched part of a kind at that tolerance. What `verify_board`, `write_board` and `run`'s
    `board_values` (its ``.values``) take. A circuit no E-series part realizes is a `ValueError`."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.bom import check_parts_file, read_bom
    from piezo_smc.circuits.parts import parse_tolerance, shipped_board
    from piezo_smc.compare.run.preflight import check_buildable
    from piezo_smc.laws.smc_dob import design as gains_of
    plant = plant or PlantParams()
    if parts is not None:
        check_parts_file(Path(parts))
    spec = _spec_of(design, plant)
    check_buildable(plant, spec)
    blocks = controller_blocks(plant, gains_of(plant, spec))
    board = shipped_board(blocks) if parts is None else read_bom(Path(parts), blocks, opamp or BOARD_OPAMP)
    return board.with_tolerance(parse_tolerance(tolerance)) if tolerance else board


def _spec_of(design: Design | DesignSpec | None, plant: PlantParams) -> DesignSpec:
    """The figures of `design`; None: the frozen board's (`design("analog")` for `plant`)."""
    if design is None:
        return _designed("analog", plant, RunOptions(), DesignRule()).spec
    return design.spec if isinstance(design, Design) else design


def write_board(folder: str | Path = "results-board", *, plant: PlantParams | None = None,
                design: Design | DesignSpec | None = None, board=None, noise_opamps: Sequence[str] = (),
                temperature: tuple[float, float] = (0.0, 50.0)) -> str:
    """The whole of ``piezo-smc board`` into `folder` (replaced whole, as `run`'s folder): the board a builder
    holds, ``board.net`` (a KiCad netlist), ``schematics/``, the closed loop's own noise at the stage by ngspice
    ``.noise`` (``noise.csv``, ``noise.png``: the board's op-amp and each of `noise_opamps`, a name or a vendor
    ``FILE.lib:SUBCKT``) beside the sensor's, and the static error over `temperature` (LOW, HIGH) [C]
    (``drift.csv``); ``board.md`` says it in words, which it returns (the files: `PCB_FILES`). `design`:
    default the frozen board's; `board`: its parts (`board_parts`; default the shipped BOM)."""
    from piezo_smc.circuits.opamps import OPAMPS
    from piezo_smc.circuits.vendor import VendorModelError, check_loads, vendor_opamp
    from piezo_smc.compare.run.board import write_board as write
    from piezo_smc.compare.run.output import atomic_dir, check_replaceable
    from piezo_smc.compare.run.preflight import check_buildable
    models = [BOARD_OPAMP]
    for name in noise_opamps:
        if ":" in name:
            try:
                oa = check_loads(vendor_opamp(name))
            except VendorModelError as exc:
                raise ParameterError(f"noise op-amp: {exc}") from None
            name = f"{oa.path}:{oa.subckt_model}:{','.join(oa.pins)}"
        elif name not in OPAMPS:
            raise ParameterError(f"noise op-amp {name!r}: unknown op-amp model; choose from {', '.join(OPAMPS)} "
                             "or give a vendor model FILE.lib:SUBCKT")
        if name not in models:
            models.append(name)
    plant = plant or PlantParams()
    spec = _spec_of(design, plant)
    check_buildable(plant, spec)
    board = board or board_parts(plant=plant, design=spec)
    folder = Path(folder)
    check_replaceable(folder)
    with atomic_dir(folder) as stage:
        return write(stage, plant, spec, board, tuple(models), temperature)


def design_text(design: Design, plant: PlantParams | None = None) -> str:
    """What ``piezo-smc design`` prints of `design` (a `design(...)`): the rule, the chosen figures and gains,
    every case with its margins, the binding constraint and where the design came from."""
    from piezo_smc.compare.run.design import design_text as text
    return text(design, plant or PlantParams())


def check_designs(folder: str | Path | None = None) -> list[tuple[str, bool, str]]:
    """(file, passed, why) for every frozen design in `folder` (default the shipped ``designs/``,
    `compare.run.design.FROZEN_DIR`), as ``piezo-smc design --check`` finds them: present and made for today's
    inputs, every case of the rule stable within its M_s bound, the figures within the check's margin of a
    fresh search's, the cases and parts it lists those its figures give."""
    from piezo_smc.compare.run.design import FROZEN_DIR, check_frozen
    return check_frozen(FROZEN_DIR if folder is None else Path(folder))


def write_designs(folder: str | Path | None = None, *, executor=None) -> list[Path]:
    """Search every frozen design afresh (the default plant and rule; minutes) and write its file into `folder`
    (default ``designs/``), as ``piezo-smc design --write`` does; return the paths. Only files headed by
    piezo-smc's mark are replaced, all together (`compare.run.design.write_frozen`)."""
    from piezo_smc.compare.run.design import FROZEN_DIR, write_frozen
    return write_frozen(FROZEN_DIR if folder is None else Path(folder), executor)
