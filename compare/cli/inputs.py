"""What `piezo-smc` reads before it runs: exit codes, the parameter file, the names only a deep
layer would refuse (refused here, exit 2), and the options each realization and system gets."""

from __future__ import annotations

import difflib
import sys
from pathlib import Path

from piezo_smc.compare.api.public import read_params
from piezo_smc.compare.run.registry import SYSTEM_OPTIONS

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ValueError):
    """Bad command-line input (exit 2)."""


def did_you_mean(name: str, known) -> str:
    """The words " (did you mean X?)" for the `known` names that contain `name` or are close to it (difflib);
    "" when none is."""
    known = list(known)
    close = [k for k in known if name.lower() in k.lower()] or difflib.get_close_matches(name, known, n=3, cutoff=0.5)
    return f" (did you mean {' or '.join(close[:3])}?)" if close else ""


def load_params(path: Path | None):
    """(plant, design spec): defaults, or overridden by the tables of the TOML file `path` (`piezo_smc.read_params`)."""
    given = read_params(path)
    return given.plant, given.base


def load_rule(path: Path | None):
    """The design rule's constants: defaults, or the [rule] table of `path` (`piezo_smc.read_params`)."""
    return read_params(path).rule


def check_choices(args) -> None:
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
            for note in oa.notes:
                print(f"piezo-smc: warning: --opamp: {note}", file=sys.stderr)
        elif args.opamp not in OPAMPS:
            raise UsageError(f"--opamp {args.opamp!r}: unknown op-amp model{did_you_mean(args.opamp, OPAMPS)}; "
                             f"choose from {', '.join(OPAMPS)} "
                             "or give a vendor model FILE.lib:SUBCKT")
    if getattr(args, "max_step", None) is not None:
        from piezo_smc.circuits.closed_loop import MAX_STEP_RANGE
        lo, hi = MAX_STEP_RANGE
        if not lo <= args.max_step <= hi:
            raise UsageError(f"--max-step {args.max_step:g}: must be between {lo:g} and {hi:g} s")
    for _, option in SYSTEM_OPTIONS:
        value = getattr(args, option.dest, None)
        if value is not None and value not in (choices := option.choices()):
            raise UsageError(f"{option.flag} {value!r}: unknown {option.noun}{did_you_mean(value, choices)}; "
                             f"choose from {', '.join(choices)}")


def realization_options(args) -> dict[str, dict]:
    """The options of each realization given on the command line (`compare.run.comparison.Plan.options`)."""
    options: dict[str, dict] = {}
    if getattr(args, "sample_rate", None) is not None:
        options["dsp"] = {"sample_rate": args.sample_rate}
    if getattr(args, "opamp", None) is not None:
        options.setdefault("analog", {})["opamp"] = args.opamp
    if getattr(args, "max_step", None) is not None:
        options.setdefault("analog", {})["max_step"] = args.max_step
    if getattr(args, "delay", None) is not None:
        options.setdefault("dsp", {})["delay"] = args.delay
    if getattr(args, "dsp_law", None) is not None:
        options.setdefault("dsp", {})["law"] = args.dsp_law
    return options


def system_options(args) -> dict[str, dict]:
    """The options of each system given on the command line (`compare.run.comparison.Plan.system_options`),
    e.g. ``{"liu": {"parameter_set": "robust"}}`` for ``--liu-set robust``."""
    chosen: dict[str, dict] = {}
    for system, option in SYSTEM_OPTIONS:
        value = getattr(args, option.dest, None)
        if value is not None:
            chosen.setdefault(system.name, {})[option.keyword] = value
    return chosen


def warn_unused_options(args, realizations: list[str], systems: set[str]) -> None:
    """A warning line for each option that none of the selected runs uses (`realizations` of the reference
    runs, the `systems` of the selected experiments)."""
    given = [("--opamp", args.opamp, "analog" in realizations), ("--max-step", args.max_step, "analog" in realizations),
             ("--sample-rate", args.sample_rate, "dsp" in realizations),
             ("--dsp-law", args.dsp_law, "dsp" in realizations)]
    given += [(option.flag, getattr(args, option.dest), system.name in systems) for system, option in SYSTEM_OPTIONS]
    for opt, value, used in given:
        if value is not None and not used:
            print(f"piezo-smc: warning: {opt} is ignored: no selected run uses it", file=sys.stderr)
