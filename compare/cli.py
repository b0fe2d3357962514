"""piezo-smc: the command line.

Exit codes: 0 done, 1 a simulation failed (or a worker died, or the results could
not be printed), 2 bad input (usage, parameters, references, experiment names, a
design that cannot be built or cannot work, output folder), 130 interrupted
(SIGINT, SIGTERM or SIGHUP: the runs stop, the old results stay as they were; a
second signal exits at once).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from piezo_smc.compare import experiments as ex
from piezo_smc.compare.console import EXIT_INTERRUPTED, StdoutLost, catch_interrupts, emit, one_line, say, silence_stdout
from piezo_smc.compare.references import ReferenceError, parse_reference
from piezo_smc.compare.output import OutputError
from piezo_smc.compare.report import package_version
from piezo_smc.plants.config import ParameterError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
#: a parameter file larger than this [bytes] is refused unread (a real one is a few hundred bytes)
MAX_PARAMS_BYTES = 1 << 20

DESCRIPTION = """\
Sliding-mode control with a disturbance observer for a piezo stage (Yannier &
Sabanovic): the same law as op-amp circuits in ngspice ("analog"), as 10 kHz DSP
code ("dsp") and as an ideal continuous loop ("ideal"). Units are SI throughout
(metres, seconds, volts): 20 um is 20e-6."""


NETLIST_DIR = Path(__file__).resolve().parents[1] / "netlists"


class UsageError(ValueError):
    """Bad command-line input (exit 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: what is wrong and where to read more."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"piezo-smc: error: {message} (see '{self.prog} --help')\n")


def _positive(kind, minimum: float = 0.0, strict: bool = True):
    """An argparse type: a finite `kind` (int or float) above `minimum` (or at it, if not `strict`)."""
    what = "a whole number" if kind is int else "a number"
    bound = f"> {minimum:g}" if strict else f">= {minimum:g}"

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not (math.isfinite(value) and (value > minimum if strict else value >= minimum)):
            raise argparse.ArgumentTypeError(f"must be {what} {bound}, got {text}")
        return value
    return parse


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
    if not values or any(not (v > 0 and v < float("inf")) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every value must be a positive number")
    return values


def _realizations(text: str) -> list[str]:
    from piezo_smc.compare.runner import REALIZATIONS
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in REALIZATIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown realization {bad[0] if bad else text!r}; choose from {','.join(REALIZATIONS)}")
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="piezo-smc", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"piezo-smc {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    run = sub.add_parser(
        "run", help="simulate experiments and write results/ (summary, report, figures, traces)",
        description="Simulate the papers' experiments (or your own --reference) on the chosen "
                    "realizations, with the error budget, and write DIR/summary.json, DIR/summary.md, "
                    "DIR/report.html, DIR/figures/*.png and DIR/traces/*.csv; print the table at the end. "
                    "The folder is replaced only when every run succeeded. Runs go in parallel, one "
                    "process per core, with a progress bar.")
    run.add_argument("--realizations", type=_realizations, default=None, metavar="LIST",
                     help="comma-separated: ideal,analog,dsp (default: all three)")
    run.add_argument("--experiments", nargs="+", metavar="NAME_OR_GLOB",
                     help=f"experiment names or globs (default: all): {', '.join(ex.EXPERIMENTS)}, "
                          "liu-fig11, liu-fig13, liu-fig14, liu-fig15")
    run.add_argument("--reference", metavar="KIND:key=value,...",
                     help="your own reference instead of the paper's, SI values, "
                          "e.g. sine:pp=20e-6,f=10 (kinds: sine, triangle, pulse, heartbeat)")
    run.add_argument("--params", type=Path, metavar="FILE.toml",
                     help="TOML with tables [stage], [amplifier], [sensor], [design] overriding the defaults")
    run.add_argument("--sample-rate", type=_positive(float), metavar="HZ",
                     help="DSP sample rate [Hz] (default 10000, the paper's)")
    run.add_argument("--jobs", type=_positive(int), metavar="N", help="worker processes (default: one per core)")
    run.add_argument("--out", type=Path, default=Path("results"), metavar="DIR", help="output folder (default: results)")
    run.add_argument("--opamp", metavar="NAME", help="op-amp model of the analog circuit: ideal, tl07x (default), op27, "
                                                   "or a vendor model FILE.lib:SUBCKT[:PINS] (see verify --pins)")
    run.add_argument("--max-step", type=_positive(float), metavar="SECONDS",
                     help="analog: ngspice transient max step [s] between 1e-07 and 0.001 (default 2e-05; noise-free runs "
                          "keep their error up to 1e-4 and run 4x faster, see docs/analog.md)")
    run.add_argument("--liu-set", metavar="NAME", help="named parameter set (interpretation of the paper) for the liu-* experiments; "
                          "default 'stated' (see docs/liu.md)")
    run.add_argument("--seeds", type=_positive(int), default=None, metavar="N",
                     help="noise seeds per noisy figure (default 8): every row is the mean over seeds 1..N, "
                          "with its spread")
    run.add_argument("--analog-seeds", type=_positive(int), default=None, metavar="K",
                     help="seeds the analog circuit runs in ngspice (default 1); the rest of its ensemble comes "
                          "from the ideal loop by control variate (K >= N: ngspice on every seed)")
    run.add_argument("--delay", type=_positive(float, 0, strict=False), metavar="SAMPLES",
                     help="DSP compute delay [samples] (default 0.22: the DS1102's latency, see "
                          "`piezo-smc params`); the report also shows the DSP over 0..1 sample")
    run.add_argument("--gains", choices=["rule", "fixed"], default="rule",
                     help="rule (default): each realization designed by the design rule for its own loop "
                          "(`piezo-smc design`); fixed: every realization runs the [design] table as given")
    run.add_argument("--no-budget", action="store_true", help="skip the error-budget runs")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--simulate-anyway", action="store_true",
                     help="simulate even when the design's poles say the loop is unstable or the reference "
                          "leaves the stage's reach (to see the divergence or the saturation)")
    run.set_defaults(func=cmd_run)

    params_help = "TOML with tables [stage], [amplifier], [sensor], [design] overriding the defaults"
    verify = sub.add_parser(
        "verify", help="check the circuit before building it: BOM, per-block .ac, loop gain, closed-loop Monte Carlo",
        description="Size every op-amp block from the law's gains (E-series parts), print the bill of "
                    "materials, run an ngspice .ac per block against its ideal transfer function, and the loop "
                    "gain broken at the HV-amplifier input (margins, M_s, Bode plot). With --monte-carlo N, "
                    "judge N circuits built from drawn parts (and a worst-case corner): stability, margins and "
                    "noise-free tracking error of yannier-fig8 and fig10. Writes DIR/bom.csv, bom.md, "
                    "loop_gain.png, schematics/ and (Monte Carlo) montecarlo.csv, montecarlo.png, "
                    "worst_draw.csv. Exit 1 if a block misses its tolerance or the yield its target.")
    verify.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    verify.add_argument("--opamp", default="tl07x", metavar="NAME|FILE.lib:SUBCKT",
                        help="op-amp model: ideal, tl07x (default), op27, or a vendor subcircuit by path "
                             "(pins IN+ IN- V+ V- OUT unless --pins; powered from +-15 V)")
    verify.add_argument("--pins", metavar="ORDER",
                        help="the vendor subcircuit's port order by role, e.g. out,in-,in+,v+,v- "
                             "(default in+,in-,v+,v-,out; in+,in-,out without supply pins)")
    verify.add_argument("--monte-carlo", type=_positive(int), default=None, metavar="N",
                        help="also judge N closed loops built from seeded drawn parts (100 take a few minutes)")
    verify.add_argument("--tolerance", default="R=1%,C=5%", metavar="R=1%,C=5%",
                        help="part tolerances of the draws, uniform within +- (default R=1%%,C=5%%)")
    verify.add_argument("--seed", type=_positive(int, 0, strict=False), default=1,
                        help="Monte Carlo seed, an integer >= 0 (default 1)")
    verify.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler for the draws, e.g. tcp://10.0.0.5:8786")
    verify.add_argument("--jobs", type=_positive(int), metavar="N", help="local worker processes (default: one per core)")
    verify.add_argument("--out", type=Path, default=Path("results-verify"), metavar="DIR",
                        help="output folder (default results-verify)")
    verify.add_argument("--quiet", action="store_true", help="no progress bar")
    verify.set_defaults(func=cmd_verify)

    nets = sub.add_parser(
        "netlists", help="regenerate the checked-in SPICE decks (or --check that they are current)",
        description="Write every block deck and closed-loop deck into DIR; each runs standalone with "
                    "`ngspice -b`. With --check, write nothing and exit 1 if any deck is missing or stale.")
    nets.add_argument("--check", action="store_true", help="only compare; exit 1 when stale")
    nets.add_argument("--dir", type=Path, default=None, metavar="DIR",
                      help="where the decks live (default: netlists/ of this checkout, for the default "
                           "parameters; with --params give a folder of your own)")
    nets.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    nets.set_defaults(func=cmd_netlists)

    sweep = sub.add_parser(
        "sweep", help="error vs reference frequency (analog, DSP) and vs DSP sample rate",
        description="A 10.8 um pp sine swept in frequency on both realizations, and the DSP swept in sample "
                    "rate at 1 Hz against the analog circuit's error: where does the DSP meet the circuit? "
                    "Points run on local processes, or on a Dask cluster with --scheduler.")
    sweep.add_argument("--frequencies", type=_floats, default=None, metavar="HZ,...",
                       help="reference frequencies [Hz] (default 1,5,20,50,100,200)")
    sweep.add_argument("--sample-rates", type=_floats, default=None, metavar="HZ,...",
                       help="DSP sample rates [Hz] (default 5000,10000,20000,50000,100000,200000)")
    sweep.add_argument("--realizations", type=_realizations, default=["analog", "dsp"], metavar="LIST",
                       help="comma-separated (default analog,dsp)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    sweep.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    sweep.add_argument("--jobs", type=_positive(int), metavar="N", help="local worker processes")
    sweep.add_argument("--out", type=Path, default=Path("results-sweep"), metavar="DIR",
                       help="output folder (default results-sweep)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=cmd_sweep)

    cal = sub.add_parser(
        "calibrate", help="recompute the one calibrated value (sensor noise) on yannier-fig8",
        description="Bisect sensor.noise_rms until the ensemble mean (seeds 1..8) of the analog circuit's pp "
                    "error on yannier-fig8 equals the paper's 50 nm: the ideal loop's ensemble plus the "
                    "circuit's ngspice offset, as `run` computes it. Prints the value; it does not edit any "
                    "file (the frozen value lives in plants/pea.py).")
    cal.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    cal.add_argument("--realization", default="analog", choices=["analog", "ideal"],
                     help="analog (default: the circuit the paper measured fig8 on) or ideal (the ideal "
                          "loop as a 10x faster stand-in, within ~1 nm of the circuit)")
    cal.set_defaults(func=cmd_calibrate)

    des = sub.add_parser(
        "design", help="the design rule's gains for a realization, with margins and the binding constraint",
        description="Apply the design rule (docs/design.md) to one realization's own loop model and print the "
                    "chosen figures and gains, the margins of every case (both hysteresis brackets, loop gain x "
                    "1/h, 1, h: stability, M_s, gain and phase margin, slowest mode) and which constraint "
                    "stops a further gain increase. The rule uses the plant and the rule's two constants "
                    "([rule] table) only, never an experiment's result.")
    des.add_argument("--realization", choices=["analog", "dsp"], default="analog",
                     help="analog (default: the circuit's loop, also the ideal loop's gains) or dsp")
    des.add_argument("--sample-rate", type=_positive(float), metavar="HZ", help="dsp: sample rate [Hz] (default 10000)")
    des.add_argument("--delay", type=_positive(float, 0, strict=False), metavar="SAMPLES",
                     help="dsp: compute delay [samples] (default 0.22, the DS1102's latency)")
    des.add_argument("--opamp", metavar="NAME", help="analog: op-amp model (default tl07x)")
    des.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help + ", [rule]")
    des.set_defaults(func=cmd_design)

    par = sub.add_parser("params", help="list every parameter with its value, unit and source",
                         description="Every plant and design parameter with value, unit and source or reason.")
    par.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    par.set_defaults(func=cmd_params)
    for command in sub.choices.values():          # unknown options are reported by their command
        command.set_defaults(command_parser=command)
    return parser


def _check_params_file(path: Path) -> None:
    """Refuse a parameter file that is not a regular file or is too large to be one (read nothing)."""
    try:
        info = path.stat()
    except FileNotFoundError:
        return                                  # read_toml says "not found"
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc.strerror}") from None
    import stat
    if not stat.S_ISREG(info.st_mode):
        raise ParameterError(f"{path}: not a regular file; give a TOML file")
    if info.st_size > MAX_PARAMS_BYTES:
        raise ParameterError(f"{path}: {info.st_size} bytes, over the {MAX_PARAMS_BYTES} a parameter file may have")


def _load_params(path: Path | None):
    from piezo_smc.laws.smc_dob import DesignSpec, load_design
    from piezo_smc.plants.pea import PlantParams, load_plant
    if path is None:
        return PlantParams(), DesignSpec()
    from piezo_smc.plants.config import read_toml
    _check_params_file(path)
    known = {"stage", "amplifier", "sensor", "design", "rule"}
    unknown = sorted(set(read_toml(path)) - known)
    if unknown:
        raise ParameterError(f"{path}: unknown table [{unknown[0]}]; known: {', '.join(sorted(known))}")
    try:
        return load_plant(path), load_design(path)
    except ParameterError as exc:
        message = str(exc)
        raise ParameterError(message if message.startswith(str(path)) else f"{path}: {message}") from None


def _load_rule(path: Path | None):
    """The design rule's constants: defaults, or the [rule] table of `path`."""
    from piezo_smc.laws.design_rule import design_rule
    if path is None:
        return design_rule()
    from piezo_smc.plants.config import read_toml
    try:
        return design_rule(read_toml(path).get("rule", {}))
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def _liu_names() -> list[str]:
    from piezo_smc.compare import liu
    return list(liu.EXPERIMENTS)


def _check_choices(args) -> None:
    """Names that only a deep layer would refuse, refused here with exit 2 before anything runs."""
    if getattr(args, "opamp", None) is not None:
        from piezo_smc.circuits.opamps import OPAMPS
        if ":" in args.opamp or getattr(args, "pins", None):
            from piezo_smc.circuits.vendor import VendorModelError, check_loads, vendor_opamp
            try:
                oa = check_loads(vendor_opamp(args.opamp, getattr(args, "pins", None)))
            except VendorModelError as exc:
                raise UsageError(f"--opamp: {exc}") from None
            args.opamp = f"{oa.path}:{oa.subckt_model}:{','.join(oa.pins)}"    # absolute, for the workers
        elif args.opamp not in OPAMPS:
            raise UsageError(f"--opamp {args.opamp!r}: unknown op-amp model; choose from {', '.join(OPAMPS)} "
                             "or give a vendor model FILE.lib:SUBCKT")
    if getattr(args, "max_step", None) is not None:
        from piezo_smc.circuits.closed_loop import MAX_STEP_RANGE
        lo, hi = MAX_STEP_RANGE
        if not lo <= args.max_step <= hi:
            raise UsageError(f"--max-step {args.max_step:g}: must be between {lo:g} and {hi:g} s")
    if getattr(args, "liu_set", None) is not None:
        from piezo_smc.compare.liu import PAPER_SETS
        if args.liu_set not in PAPER_SETS:
            raise UsageError(f"--liu-set {args.liu_set!r}: unknown parameter set; choose from {', '.join(PAPER_SETS)}")


def _options(args) -> dict[str, dict]:
    options: dict[str, dict] = {}
    if getattr(args, "sample_rate", None) is not None:
        options["dsp"] = {"sample_rate": args.sample_rate}
    if getattr(args, "opamp", None) is not None:
        options.setdefault("analog", {})["opamp"] = args.opamp
    if getattr(args, "max_step", None) is not None:
        options.setdefault("analog", {})["max_step"] = args.max_step
    if getattr(args, "delay", None) is not None:
        options.setdefault("dsp", {})["delay"] = args.delay
    return options


def _preflight(args, experiments, realizations: list[str], plant, spec) -> None:
    """Before any simulation: the circuit can be built, the loop can work, the references are in reach."""
    from piezo_smc.compare import preflight
    if "analog" in realizations:
        preflight.check_buildable(plant, spec)
    if not experiments:
        return
    preflight.warn_code_noise(plant, spec, realizations, args.sample_rate)
    if args.simulate_anyway:
        return
    if args.gains == "fixed":          # the rule's own designs are stable, or it says why not
        preflight.check_loop(plant, spec, realizations, args.sample_rate)
    preflight.check_reach(experiments, plant)


def _warn_unused_options(args, realizations: list[str], liu: bool) -> None:
    """A warning line for each option that none of the selected runs uses."""
    unused = [opt for opt, value, used in (
        ("--opamp", args.opamp, "analog" in realizations), ("--max-step", args.max_step, "analog" in realizations),
        ("--sample-rate", args.sample_rate, "dsp" in realizations), ("--liu-set", args.liu_set, liu))
        if value is not None and not used]
    for opt in unused:
        print(f"piezo-smc: warning: {opt} is ignored: no selected run uses it", file=sys.stderr)


def cmd_run(args) -> int:
    from piezo_smc.compare.comparison import Plan, run_plan
    from piezo_smc.compare.ensemble import ANALOG_SEEDS, SEEDS
    from piezo_smc.compare.executors import LocalExecutor
    from piezo_smc.compare.output import atomic_dir, check_replaceable

    started = time.perf_counter()
    _check_choices(args)
    plant, spec = _load_params(args.params)
    liu_known = _liu_names()
    if args.reference is not None and args.experiments:
        raise UsageError("--reference replaces the papers' experiments: give either --reference or --experiments")
    if args.reference is not None:
        experiments, liu = [ex.custom(parse_reference(args.reference))], []
    else:
        names = ex.select(args.experiments, list(ex.EXPERIMENTS) + liu_known)
        experiments = [ex.EXPERIMENTS[n] for n in names if n in ex.EXPERIMENTS]
        liu = [n for n in names if n in liu_known]
    realizations = args.realizations or ["ideal", "analog", "dsp"]
    _warn_unused_options(args, realizations if experiments else [], bool(liu))
    check_replaceable(args.out)
    _preflight(args, experiments, realizations, plant, spec)
    plan = Plan(experiments, realizations, plant, spec, _options(args),
                liu=liu, liu_set=args.liu_set, budget=not args.no_budget and args.reference is None,
                params_file=None if args.params is None else str(args.params), rule=_load_rule(args.params),
                seeds=args.seeds or SEEDS, analog_seeds=args.analog_seeds or ANALOG_SEEDS,
                fixed_gains=args.gains == "fixed")
    executor = LocalExecutor(args.jobs, progress=not args.quiet)
    with atomic_dir(args.out) as stage:
        table = run_plan(plan, stage, executor)
    emit(f"{table}report: {args.out / 'report.html'} (beside it: summary.md, summary.json, figures/, traces/)\n"
         f"elapsed: {time.perf_counter() - started:.1f} s\n", args.out)
    return EXIT_OK


def _circuit_design(args):
    """(plant, the circuit's spec by the design rule) of a command's --params (and --opamp when built in)."""
    from piezo_smc.circuits.opamps import OPAMPS
    from piezo_smc.compare.design import analog_design
    plant, spec = _load_params(args.params)
    opamp = getattr(args, "opamp", None)
    return plant, analog_design(plant, spec, _load_rule(args.params), opamp if opamp in OPAMPS else "tl07x").spec


def cmd_verify(args) -> int:
    from piezo_smc.circuits.montecarlo import parse_tolerance
    from piezo_smc.circuits.schematics import write_schematics
    from piezo_smc.circuits.verify import verify
    from piezo_smc.compare import verification as vf
    from piezo_smc.compare.preflight import check_buildable
    from piezo_smc.compare.output import atomic_dir, check_replaceable
    _check_choices(args)
    plant, spec = _circuit_design(args)
    check_buildable(plant, spec)
    tolerance = parse_tolerance(args.tolerance)
    check_replaceable(args.out)
    executor = _executor(args) if args.monte_carlo else None
    with atomic_dir(args.out) as stage:
        ok = verify(plant, spec, opamp=args.opamp, monte_carlo=args.monte_carlo or 0, seed=args.seed,
                    tolerance=tolerance)
        found, _ = vf.loop_gain_figure(stage, plant, spec, args.opamp)
        print(vf.margins_text(found))
        vf.write_bom(stage, plant, spec, args.opamp)
        write_schematics(stage / "schematics", plant, spec)
        if args.monte_carlo:
            mc = vf.run_monte_carlo(plant, spec, args.opamp, args.monte_carlo, args.seed, tolerance, executor)
            print(vf.summary(mc, args.monte_carlo, args.seed, tolerance, args.opamp))
            vf.write_monte_carlo(stage, mc)
            ok &= mc.yield_ >= vf.YIELD_TARGET
    print(f"written: {args.out}/bom.csv, bom.md, loop_gain.png, schematics/"
          + (", montecarlo.csv, montecarlo.png, worst_draw.csv" if args.monte_carlo else ""))
    print(f"verify: {'PASS' if ok else 'FAIL'}")
    return EXIT_OK if ok else EXIT_FAILED


def _executor(args):
    from piezo_smc.compare.executors import DaskExecutor, LocalExecutor
    if getattr(args, "scheduler", None):
        try:
            return DaskExecutor(args.scheduler, progress=not args.quiet)
        except ConnectionError as exc:
            raise UsageError(str(exc)) from None
    return LocalExecutor(args.jobs, progress=not args.quiet)


def cmd_netlists(args) -> int:
    from piezo_smc.circuits.netlist_files import stale_netlists, write_netlists
    from piezo_smc.compare.preflight import check_buildable
    plant, spec = _circuit_design(args)
    check_buildable(plant, spec)
    analog = [e for e in ex.EXPERIMENTS.values() if e.paper_realization == "analog"]
    if args.params is not None and args.dir is None:
        raise UsageError("--params needs --dir: the checked-in netlists/ hold the default parameters' decks")
    folder = NETLIST_DIR if args.dir is None else args.dir
    if args.check:
        if not folder.is_dir():
            raise UsageError(f"--dir {folder}: no such folder")
        stale = stale_netlists(folder, plant, spec, analog)
        if stale:
            again = " ".join(["piezo-smc netlists"] + ([] if args.dir is None else ["--dir", str(args.dir)])
                             + ([] if args.params is None else ["--params", str(args.params)]))
            print(f"piezo-smc: stale netlists in {folder}: {', '.join(stale)}; run '{again}'", file=sys.stderr)
            return EXIT_FAILED
        print(f"netlists in {folder} are current")
        return EXIT_OK
    try:
        paths = write_netlists(folder, plant, spec, analog)
    except OSError as exc:
        raise OutputError(f"cannot write netlists into {folder}: {exc.strerror or exc}") from None
    print(f"wrote {len(paths)} decks into {folder}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    from piezo_smc.compare import sweep as sw
    from piezo_smc.compare.executors import DaskExecutor, LocalExecutor
    from piezo_smc.compare.output import atomic_dir, check_replaceable
    plant, spec = _load_params(args.params)
    for option, values in (("--frequencies", args.frequencies), ("--sample-rates", args.sample_rates)):
        twice = sorted({v for v in values or [] if values.count(v) > 1})
        if twice:
            raise UsageError(f"{option}: {', '.join(f'{v:g}' for v in twice)} given twice; give each value once")
    plan = sw.plan(args.frequencies or sw.DEFAULT_FREQUENCIES, args.sample_rates or sw.DEFAULT_SAMPLE_RATES,
                   args.realizations, plant, spec, {}, _load_rule(args.params))
    check_replaceable(args.out)
    _preflight_sweep(args, plant, spec)
    if args.scheduler:
        try:
            executor = DaskExecutor(args.scheduler, progress=not args.quiet)
        except ConnectionError as exc:
            raise UsageError(str(exc)) from None
    else:
        executor = LocalExecutor(args.jobs, progress=not args.quiet)
    with atomic_dir(args.out) as stage:
        text = sw.run_sweep(plan, executor, stage)
    emit(text, args.out)
    return EXIT_OK


def _preflight_sweep(args, plant, spec) -> None:
    """The sweep's checks before simulating (the design rule gives each point stable gains or says why not)."""
    from piezo_smc.compare import preflight, sweep as sw
    if "analog" in args.realizations:
        preflight.check_buildable(plant, spec)
    if "dsp" in args.realizations:
        for fs in sorted({10e3, *(args.sample_rates or sw.DEFAULT_SAMPLE_RATES)}):   # 10 kHz: the frequency sweep's
            preflight.warn_code_noise(plant, spec, ["dsp"], fs)


def cmd_calibrate(args) -> int:
    from piezo_smc.compare import preflight
    from piezo_smc.compare.calibration import calibrate
    plant, spec = _load_params(args.params)
    if args.realization == "analog":
        preflight.check_buildable(plant, spec)
    value = calibrate(plant, spec, realization=args.realization, rule=_load_rule(args.params))
    print(f"sensor.noise_rms = {value:.4g} m ({value * 1e9:.3f} nm RMS) makes {args.realization} "
          f"yannier-fig8 match the paper's 50 nm pp (frozen value: {plant.sensor.noise_rms * 1e9:.3f} nm)")
    return EXIT_OK


def cmd_design(args) -> int:
    from piezo_smc.compare.design import analog_design, dsp_design
    from piezo_smc.compare.design import design_text
    from piezo_smc.discrete.platform import DEFAULT_DELAY
    _check_choices(args)
    plant, spec = _load_params(args.params)
    rule = _load_rule(args.params)
    if args.realization == "dsp":
        if args.opamp is not None:
            raise UsageError("--opamp is for --realization analog")
        d = dsp_design(plant, spec, rule, args.sample_rate or 10e3, "euler",
                       DEFAULT_DELAY if args.delay is None else args.delay)
    else:
        if args.sample_rate is not None or args.delay is not None:
            raise UsageError("--sample-rate and --delay are for --realization dsp")
        d = analog_design(plant, spec, rule, args.opamp or "tl07x")
    print(design_text(d, plant), end="")
    return EXIT_OK


def cmd_params(args) -> int:
    from piezo_smc.discrete.platform import DS1102Timing
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    from piezo_smc.plants.config import describe
    from piezo_smc.plants.pea import PlantParams

    def table(plant, spec, rule):
        return (describe(plant) + [("design." + n, v, u, src) for n, v, u, src in describe(spec)]
                + [("rule." + n, v, u, src) for n, v, u, src in describe(rule)]
                + [("dsp_platform." + n, v, u, src) for n, v, u, src in describe(DS1102Timing())])

    defaults = {name: value for name, value, _, _ in table(PlantParams(), DesignSpec(), DesignRule())}
    rows = table(*_load_params(args.params), _load_rule(args.params))
    from piezo_smc.compare.liu.sets import liu_parameters
    liu_rows = liu_parameters()
    width = max(len(r[0]) for r in rows + liu_rows)
    for name, value, unit, source in rows:
        if value != defaults[name]:
            source = f"from {args.params} (default {defaults[name]:g})"
        print(f"{name:<{width}}  {value:<12.6g} {unit:<6} {source}")
    for name, value, unit, source in liu_rows:
        print(f"{name:<{width}}  {str(value) if isinstance(value, bool) else format(value, '.6g'):<12} {unit:<6} {source}")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        getattr(args, "command_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    catch_interrupts()
    from piezo_smc.compare.runner import SimulationFailed
    try:
        code = args.func(args)
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutLost(f"cannot write to standard output ({exc.strerror or exc})") from None
        return code
    except (ParameterError, ReferenceError, ex.UnknownExperiment, OutputError, UsageError) as exc:
        say(f"piezo-smc: error: {one_line(str(exc))}")
        return EXIT_USAGE
    except StdoutLost as exc:
        silence_stdout()
        say(f"piezo-smc: error: {exc}")
        return EXIT_FAILED
    except (SimulationFailed, RuntimeError) as exc:      # NgspiceError and WorkerDied are RuntimeErrors
        say(f"piezo-smc: simulation failed: {one_line(str(exc))}")
        return EXIT_FAILED
    except BrokenPipeError:                                # e.g. `piezo-smc params | head`
        silence_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        say("piezo-smc: interrupted; the output folder was left as it was")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
