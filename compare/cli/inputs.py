"""What `piezo-smc` reads before it runs: exit codes, the parameter file, the names only a deep
layer would refuse (refused here, exit 2), the options each realization and system gets, and the
options given where nothing uses them (refused, exit 2)."""

from __future__ import annotations

import difflib
import sys
from pathlib import Path

from piezo_smc.compare.api.public import read_params
from piezo_smc.compare.run.registry import ON_THE_STAGE, SYSTEM_OPTIONS

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ValueError):
    """Bad command-line input (exit 2)."""


#: Where an option's action records that the user gave it: the `dest`s in ``args.given_options``
#: (`compare.cli.parser`'s actions).
GIVEN = "given_options"


def record_given(namespace, dest: str) -> None:
    """Note on `namespace` that the option `dest` was given on the command line."""
    found = getattr(namespace, GIVEN, None)
    if found is None:
        found = set()
        setattr(namespace, GIVEN, found)
    found.add(dest)


def given(namespace, dest: str) -> bool:
    """Whether the user gave the option `dest` (its default was not merely kept)."""
    return dest in (getattr(namespace, GIVEN, None) or ())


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


def refuse_unused_options(args, *, runs: bool, realizations: list[str], systems: set[str],
                          fixed_gains: bool, noisy: bool = True) -> None:
    """Refuse (`UsageError`, exit 2) the first option the user gave (`given`) that nothing selected uses: `runs`
    whether the run has reference runs (a Yannier experiment or --reference; --no-budget is accepted with a
    --reference, which has no budget: what it asks for holds), `realizations` theirs, `systems` those of the selected
    experiments, `fixed_gains` --gains fixed, `noisy` whether the sensor has noise (without, every ensemble is one
    run and the seed counts change nothing). Every option is checked against what reads it in `compare.run`."""
    stage = runs or bool(systems & ON_THE_STAGE)           # anything on the Yannier stage (plant, design, realizations)
    no_run = "no selected experiment is a reference run (a yannier-* experiment or --reference)"
    pick_run = "select a yannier-* experiment or give --reference"

    def on(real: str) -> tuple[bool, str, str]:
        if not runs:
            return False, no_run, pick_run
        return real in realizations, f"no selected run is on the {real} realization", f"add {real} to --realizations"

    checks = {"realizations": (stage, "no selected experiment runs on the Yannier stage's realizations "
                                      "(the liu-* experiments run their own models)", pick_run),
              "params": (stage, "no selected experiment runs on the Yannier stage the file describes", pick_run),
              "gains": (stage, "no selected experiment runs a design of the Yannier stage", pick_run),
              "seeds": (runs, no_run, pick_run), "simulate_anyway": (runs, no_run, pick_run),
              "no_budget": (runs, no_run, pick_run),          # with --reference too: a reference run has none
              "sample_rate": on("dsp"), "delay": on("dsp"), "dsp_law": on("dsp"), "dsp_seeds": on("dsp"),
              "max_step": on("analog"), "analog_seeds": on("analog")}
    ideal_gains = runs and "ideal" in realizations and not fixed_gains      # the ideal loop gets the circuit's design
    checks["opamp"] = (True, "", "") if ideal_gains else on("analog")
    if runs and not noisy:
        for dest in ("seeds", "dsp_seeds", "analog_seeds"):
            checks[dest] = (False, "the sensor is noise-free (sensor.noise_rms = 0), so every ensemble is one run",
                            "give the sensor noise")
    for system, option in SYSTEM_OPTIONS:
        checks[option.dest] = (system.name in systems, f"no selected experiment is {system.title}'s",
                               f"select one of its experiments ({system.name}-*)")
    for dest, (used, why, fix) in checks.items():
        if given(args, dest) and not used:
            flag = next((o.flag for _, o in SYSTEM_OPTIONS if o.dest == dest), f"--{dest.replace('_', '-')}")
            raise UsageError(f"{flag} changes nothing here: {why}; remove it or {fix}")


def refuse_without(args, dests: tuple[str, ...], needed: bool, why: str) -> None:
    """Refuse (`UsageError`) the first of the options `dests` the user gave when `needed` is false: `why` says
    what it needs."""
    for dest in dests:
        if given(args, dest) and not needed:
            raise UsageError(f"--{dest.replace('_', '-')} changes nothing here: {why}")
