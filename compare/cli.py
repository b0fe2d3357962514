"""piezo-smc: the command line.

Exit codes: 0 done, 1 a simulation failed, 2 bad input (usage, parameters,
references, experiment names, output folder).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from compare import experiments as ex
from compare.references import ReferenceError, parse_reference
from compare.output import OutputError
from compare.report import package_version
from plants.config import ParameterError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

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
    from compare.runner import REALIZATIONS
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
    run.add_argument("--opamp", metavar="NAME", help="op-amp model of the analog circuit: ideal, tl07x (default), op27")
    run.add_argument("--max-step", type=_positive(float), metavar="SECONDS",
                     help="analog: ngspice transient max step [s] between 1e-07 and 0.001 (default 2e-05; noise-free runs "
                          "keep their error up to 1e-4 and run 4x faster, see docs/analog.md)")
    run.add_argument("--liu-set", metavar="NAME", help="named parameter set (interpretation of the paper) for the liu-* experiments; "
                          "default 'stated' (see docs/liu.md)")
    run.add_argument("--no-budget", action="store_true", help="skip the error-budget runs")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)

    params_help = "TOML with tables [stage], [amplifier], [sensor], [design] overriding the defaults"
    verify = sub.add_parser(
        "verify", help="bill of materials + ngspice .ac of every circuit block against its ideal transfer function",
        description="Size every op-amp block from the law's gains (E-series parts), print the bill of "
                    "materials, run an ngspice .ac per block and compare magnitude and phase with the block's "
                    "ideal transfer function over the control band. Exit 1 if any block misses its tolerance.")
    verify.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    verify.add_argument("--opamp", default="tl07x", metavar="NAME", help="op-amp model (default tl07x)")
    verify.add_argument("--monte-carlo", type=_positive(int), default=None, metavar="N",
                        help="also N seeded Monte Carlo draws over component tolerances (1 %% R, 5 %% C)")
    verify.add_argument("--seed", type=_positive(int, 0, strict=False), default=1,
                        help="Monte Carlo seed, an integer >= 0 (default 1)")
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
        description="Bisect sensor.noise_rms until the analog circuit's pp error on yannier-fig8 equals the "
                    "paper's 50 nm. Prints the value; it does not edit any file (the frozen value lives in "
                    "plants/pea.py).")
    cal.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    cal.add_argument("--realization", default="analog", choices=["analog", "ideal"],
                     help="analog (default: the circuit the paper measured fig8 on) or ideal (the ideal "
                          "loop as a 10x faster stand-in, within ~1 nm of the circuit)")
    cal.set_defaults(func=cmd_calibrate)

    par = sub.add_parser("params", help="list every parameter with its value, unit and source",
                         description="Every plant and design parameter with value, unit and source or reason.")
    par.add_argument("--params", type=Path, metavar="FILE.toml", help=params_help)
    par.set_defaults(func=cmd_params)
    for command in sub.choices.values():          # unknown options are reported by their command
        command.set_defaults(command_parser=command)
    return parser


def _load_params(path: Path | None):
    from laws.smc_dob import DesignSpec, load_design
    from plants.pea import PlantParams, load_plant
    if path is None:
        return PlantParams(), DesignSpec()
    from plants.config import read_toml
    known = {"stage", "amplifier", "sensor", "design"}
    unknown = sorted(set(read_toml(path)) - known)
    if unknown:
        raise ParameterError(f"{path}: unknown table [{unknown[0]}]; known: {', '.join(sorted(known))}")
    try:
        return load_plant(path), load_design(path)
    except ParameterError as exc:
        message = str(exc)
        raise ParameterError(message if message.startswith(str(path)) else f"{path}: {message}") from None


def _liu_names() -> list[str]:
    from compare import liu
    return list(liu.EXPERIMENTS)


def _check_choices(args) -> None:
    """Names that only a deep layer would refuse, refused here with exit 2 before anything runs."""
    if getattr(args, "opamp", None) is not None:
        from circuits.opamps import OPAMPS
        if args.opamp not in OPAMPS:
            raise UsageError(f"--opamp {args.opamp!r}: unknown op-amp model; choose from {', '.join(OPAMPS)}")
    if getattr(args, "max_step", None) is not None:
        from circuits.closed_loop import MAX_STEP_RANGE
        lo, hi = MAX_STEP_RANGE
        if not lo <= args.max_step <= hi:
            raise UsageError(f"--max-step {args.max_step:g}: must be between {lo:g} and {hi:g} s")
    if getattr(args, "liu_set", None) is not None:
        from compare.liu import PAPER_SETS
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
    return options


def _warn_beyond_stroke(experiments, plant) -> None:
    """A warning line when a reference leaves the positions the stage reaches at the amplifier rails."""
    import numpy as np
    from plants.pea import stroke
    lo, hi = stroke(plant)
    for e in experiments:
        x = e.reference(np.linspace(0, e.duration, 20001))
        if x.min() < lo or x.max() > hi:
            print(f"piezo-smc: warning: {e.name} spans {x.min() * 1e6:.1f}..{x.max() * 1e6:.1f} um, beyond the "
                  f"{lo * 1e6:.1f}..{hi * 1e6:.1f} um the stage reaches at the amplifier rails (hysteresis "
                  "included): expect saturation", file=sys.stderr)


def _warn_unused_options(args, realizations: list[str], liu: bool) -> None:
    """A warning line for each option that none of the selected runs uses."""
    unused = [opt for opt, value, used in (
        ("--opamp", args.opamp, "analog" in realizations), ("--max-step", args.max_step, "analog" in realizations),
        ("--sample-rate", args.sample_rate, "dsp" in realizations), ("--liu-set", args.liu_set, liu))
        if value is not None and not used]
    for opt in unused:
        print(f"piezo-smc: warning: {opt} is ignored: no selected run uses it", file=sys.stderr)


def cmd_run(args) -> int:
    from compare.comparison import Plan, run_plan
    from compare.executors import LocalExecutor
    from compare.output import atomic_dir, check_writable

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
    _warn_beyond_stroke(experiments, plant)
    plan = Plan(experiments, realizations, plant, spec, _options(args),
                liu=liu, liu_set=args.liu_set, budget=not args.no_budget and args.reference is None,
                params_file=None if args.params is None else str(args.params))
    check_writable(args.out)
    executor = LocalExecutor(args.jobs, progress=not args.quiet)
    with atomic_dir(args.out) as stage:
        table = run_plan(plan, stage, executor)
    print(table, end="")
    print(f"written: {args.out}/summary.md, summary.json, report.html, figures/, traces/")
    return EXIT_OK


def cmd_verify(args) -> int:
    from circuits.verify import verify
    _check_choices(args)
    plant, spec = _load_params(args.params)
    return EXIT_OK if verify(plant, spec, opamp=args.opamp, monte_carlo=args.monte_carlo or 0,
                             seed=args.seed) else EXIT_FAILED


def cmd_netlists(args) -> int:
    from circuits.netlist_files import stale_netlists, write_netlists
    plant, spec = _load_params(args.params)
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
    from compare import sweep as sw
    from compare.executors import DaskExecutor, LocalExecutor
    from compare.output import atomic_dir, check_writable
    plant, spec = _load_params(args.params)
    plan = sw.plan(args.frequencies or sw.DEFAULT_FREQUENCIES, args.sample_rates or sw.DEFAULT_SAMPLE_RATES,
                   args.realizations, plant, spec, {})
    check_writable(args.out)
    if args.scheduler:
        try:
            executor = DaskExecutor(args.scheduler, progress=not args.quiet)
        except ConnectionError as exc:
            raise UsageError(str(exc)) from None
    else:
        executor = LocalExecutor(args.jobs, progress=not args.quiet)
    with atomic_dir(args.out) as stage:
        text = sw.run_sweep(plan, executor, stage)
    print(text, end="")
    return EXIT_OK


def cmd_calibrate(args) -> int:
    from compare.calibration import calibrate
    plant, spec = _load_params(args.params)
    value = calibrate(plant, spec, realization=args.realization)
    print(f"sensor.noise_rms = {value:.4g} m ({value * 1e9:.3f} nm RMS) makes {args.realization} "
          f"yannier-fig8 match the paper's 50 nm pp (frozen value: {plant.sensor.noise_rms * 1e9:.3f} nm)")
    return EXIT_OK


def cmd_params(args) -> int:
    from laws.smc_dob import DesignSpec
    from plants.config import describe
    from plants.pea import PlantParams

    def table(plant, spec):
        return describe(plant) + [("design." + n, v, u, src) for n, v, u, src in describe(spec)]

    defaults = {name: value for name, value, _, _ in table(PlantParams(), DesignSpec())}
    rows = table(*_load_params(args.params))
    width = max(len(r[0]) for r in rows)
    for name, value, unit, source in rows:
        if value != defaults[name]:
            source = f"from {args.params} (default {defaults[name]:g})"
        print(f"{name:<{width}}  {value:<12.6g} {unit:<6} {source}")
    return EXIT_OK


def _terminated(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        getattr(args, "command_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    signal.signal(signal.SIGTERM, _terminated)            # clean up the staging folder on `kill`
    from compare.runner import SimulationFailed
    try:
        return args.func(args)
    except (ParameterError, ReferenceError, ex.UnknownExperiment, OutputError, UsageError) as exc:
        print(f"piezo-smc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (SimulationFailed, RuntimeError) as exc:      # NgspiceError is a RuntimeError
        print(f"piezo-smc: simulation failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:                                # e.g. `piezo-smc params | head`
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        print("piezo-smc: interrupted; the output folder was left as it was", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
