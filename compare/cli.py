"""piezo-smc: the command line.

Exit codes: 0 done, 1 a simulation failed, 2 bad input (usage, parameters,
references, experiment names, output folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from compare import experiments as ex
from compare.references import ReferenceError, parse_reference
from compare.report import OutputError, package_version
from plants.config import ParameterError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

DESCRIPTION = """\
Sliding-mode control with a disturbance observer for a piezo stage (Yannier &
Sabanovic): the same law as op-amp circuits in ngspice ("analog"), as 10 kHz DSP
code ("dsp") and as an ideal continuous loop ("ideal"). Units are SI throughout
(metres, seconds, volts): 20 um is 20e-6."""


class UsageError(ValueError):
    """Bad command-line input (exit 2)."""


def _positive(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value
    return parse


def _realizations(text: str) -> list[str]:
    from compare.runner import REALIZATIONS
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in REALIZATIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown realization {bad[0] if bad else text!r}; choose from {','.join(REALIZATIONS)}")
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="piezo-smc", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"piezo-smc {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    run = sub.add_parser(
        "run", help="simulate experiments and write results/ (traces, summary.json, summary.md)",
        description="Simulate the paper's experiments (or your own --reference) on the chosen "
                    "realizations and write DIR/summary.json, DIR/summary.md and per-run CSV traces. "
                    "The folder is replaced only when every run succeeded.")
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
    run.add_argument("--opamp", metavar="NAME", help="op-amp model of the analog circuit (see `piezo-smc verify --help`)")
    run.add_argument("--liu-set", metavar="NAME", help="parameter set / interpretation for the liu-* experiments")
    run.add_argument("--no-budget", action="store_true", help="skip the error-budget runs")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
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
    return load_plant(path), load_design(path)


def _liu_names() -> list[str]:
    from compare import liu
    return list(liu.EXPERIMENTS)


def _options(args) -> dict[str, dict]:
    options: dict[str, dict] = {}
    if getattr(args, "sample_rate", None) is not None:
        options["dsp"] = {"sample_rate": args.sample_rate}
    if getattr(args, "opamp", None) is not None:
        options["analog"] = {"opamp": args.opamp}
    return options


def cmd_run(args) -> int:
    from compare.comparison import Plan, run_plan
    from compare.executors import LocalExecutor
    from compare.report import atomic_dir, check_writable

    plant, spec = _load_params(args.params)
    liu_known = _liu_names()
    if args.reference:
        experiments, liu = [ex.custom(parse_reference(args.reference))], []
    else:
        names = ex.select(args.experiments, list(ex.EXPERIMENTS) + liu_known)
        experiments = [ex.EXPERIMENTS[n] for n in names if n in ex.EXPERIMENTS]
        liu = [n for n in names if n in liu_known]
    plan = Plan(experiments, args.realizations or ["ideal", "analog", "dsp"], plant, spec, _options(args),
                liu=liu, liu_set=args.liu_set, budget=not args.no_budget and not args.reference)
    check_writable(args.out)
    executor = LocalExecutor(args.jobs, progress=not args.quiet)
    with atomic_dir(args.out) as stage:
        table = run_plan(plan, stage, executor)
    print(table, end="")
    print(f"written: {args.out}/summary.md, summary.json, report.html, figures/, traces/")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from compare.runner import SimulationFailed
    try:
        return args.func(args)
    except (ParameterError, ReferenceError, ex.UnknownExperiment, OutputError, UsageError) as exc:
        print(f"piezo-smc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationFailed as exc:
        print(f"piezo-smc: simulation failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("piezo-smc: interrupted; results/ left as it was", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
