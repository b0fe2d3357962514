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
                     help="comma-separated: ideal,analog,dsp (default: all available)")
    run.add_argument("--experiments", nargs="+", metavar="NAME_OR_GLOB",
                     help=f"experiment names or globs (default: all): {', '.join(ex.EXPERIMENTS)}")
    run.add_argument("--reference", metavar="KIND:key=value,...",
                     help="your own reference instead of the paper's, SI values, "
                          "e.g. sine:pp=20e-6,f=10 (kinds: sine, triangle, pulse, heartbeat)")
    run.add_argument("--params", type=Path, metavar="FILE.toml",
                     help="TOML with tables [stage], [amplifier], [sensor], [design] overriding the defaults")
    run.add_argument("--sample-rate", type=_positive(float), metavar="HZ",
                     help="DSP sample rate [Hz] (default 10000, the paper's)")
    run.add_argument("--jobs", type=_positive(int), metavar="N", help="worker processes (default: one per core)")
    run.add_argument("--out", type=Path, default=Path("results"), metavar="DIR", help="output folder (default: results)")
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


def cmd_run(args) -> int:
    from compare.report import atomic_dir, check_writable, markdown_table, write_json
    from compare.runner import Task, default_jobs, run_tasks

    plant, spec = _load_params(args.params)
    if args.reference:
        experiments = [ex.custom(parse_reference(args.reference))]
    else:
        experiments = [ex.EXPERIMENTS[n] for n in ex.select(args.experiments, list(ex.EXPERIMENTS))]
    realizations = args.realizations or ["ideal"]
    options = {}
    if args.sample_rate is not None:
        options["dsp"] = {"sample_rate": args.sample_rate}
    check_writable(args.out)

    tasks = [Task(e, r, plant, spec, options.get(r, {})) for e in experiments for r in realizations]
    outcome = run_tasks(tasks, jobs=args.jobs or default_jobs(), progress=not args.quiet)
    rows = [r for _, r, _ in outcome]
    with atomic_dir(args.out) as stage:
        traces = stage / "traces"
        traces.mkdir()
        for task, _, result in outcome:
            result.to_csv(traces / f"{task.experiment.name}_{task.realization}.csv")
        write_json(stage / "summary.json", rows, ngspice=None)
        table = markdown_table(rows)
        (stage / "summary.md").write_text("# piezo-smc summary\n\npp tracking error after the start-up window; "
                                          "paper figures as printed.\n\n" + table)
    print(table, end="")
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
