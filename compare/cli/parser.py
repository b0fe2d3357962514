"""The `piezo-smc` argument parser: the subcommands, their options and the argparse value types."""

from __future__ import annotations

import argparse
import fnmatch
import math
import re
from pathlib import Path

from piezo_smc.compare.run.registry import REGISTRY, SYSTEM_OPTIONS
from piezo_smc.compare.cli import commands
from piezo_smc.compare.cli.commands import DEFAULTS
from piezo_smc.compare.cli.inputs import EXIT_USAGE, did_you_mean, given, record_given
from piezo_smc.compare.report.build import package_version
from piezo_smc.compare.run.console import one_line, shorten
from piezo_smc.compare.run.ensemble import DSP_SEEDS
from piezo_smc.compare.run.sweep import SWEEP_SEEDS
from piezo_smc.discrete.law import MAX_DELAY

DESCRIPTION = """\
Sliding-mode control with a disturbance observer for a piezo stage (Yannier &
Sabanovic): the same law as op-amp circuits in ngspice ("analog"), as 10 kHz DSP
code ("dsp") and as an ideal continuous loop ("ideal"); beside it, the piezo +
voice-coil dual-stage positioner of Liu et al. (2005), the liu-* experiments.
Units are SI throughout (metres, seconds, volts): 20 um is 20e-6."""

#: The last lines of ``piezo-smc --help``: where to read on.
EPILOG = """`piezo-smc COMMAND --help` gives a command's options; docs/cli.md (the
documentation site, `make docs`) every command, what it writes and its exit
codes. Every command calls the Python API (`import piezo_smc as ps`,
docs/guide.md), so a script can do what the command line does."""


class _StoreOnce(argparse._StoreAction):
    """argparse's ``store``, refusing an option given twice (the last would silently win)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if given(namespace, self.dest):
            raise argparse.ArgumentError(self, "given twice: give it once (the second would replace the first)")
        record_given(namespace, self.dest)
        super().__call__(parser, namespace, values, option_string)


class _StoreTrue(argparse._StoreTrueAction):
    """argparse's ``store_true``, noting that the flag was given."""

    def __call__(self, parser, namespace, values, option_string=None):
        record_given(namespace, self.dest)
        super().__call__(parser, namespace, values, option_string)


#: A value that begins with a minus and a digit ("-1e4", "-.5", "-10..50"): taken as an option's value, never as an
#: option (no option of piezo-smc begins so). argparse's own pattern takes only plain numbers, so
#: ``--sample-rate -1e4`` read as a missing value instead of reaching the range check.
_NEGATIVE_NUMBER = re.compile(r"^-\.?\d")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: what is wrong and where to read more; an option given twice refused,
    the options the user gave recorded (`given`), negative numbers taken as values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", "store", _StoreOnce)
        self.register("action", None, _StoreOnce)
        self.register("action", "store_true", _StoreTrue)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):
        self.exit(EXIT_USAGE, f"piezo-smc: error: {one_line(message)} (see '{self.prog} --help')\n")


#: The help of every command's --params: the tables a parameter file may have (`compare.cli.inputs.load_params`).
PARAMS_HELP = ("TOML with tables [stage], [amplifier], [sensor], [design], [rule] overriding the defaults "
               "(`piezo-smc params` lists every entry and which a file can set)")


#: The help of every command's --quiet (`compare.run.executors`: what the progress output is).
QUIET_HELP = ("no progress output: neither the bar (on a terminal) nor the phases' lines (in a log), nor the "
              "line before numba compiles or a C build")


#: Upper bounds of the command line's counts, checked before anything is allocated.
MAX_SEEDS = 1000             # noise seeds per figure (each one more run of every noisy figure)
MAX_JOBS = 256               # worker processes
MAX_MONTE_CARLO = 100_000    # Monte Carlo circuits (each one ngspice closed loop)
MAX_SEED = 2**63 - 1         # a Monte Carlo seed numpy takes
MAX_POINTS = 200             # values of a sweep's --frequencies or --sample-rates


def _opamps() -> str:
    """The built-in op-amp models, the default marked: "ideal, tl07x (default), op27"."""
    from piezo_smc.circuits.opamps import OPAMPS
    return ", ".join(f"{n} (default)" if n == DEFAULTS.opamp else n for n in OPAMPS)


def _positive(kind, minimum: float = 0.0, strict: bool = True, maximum: float | None = None):
    """An argparse type: a finite `kind` (int or float) above `minimum` (or at it, if not `strict`)
    and at most `maximum`."""
    what = "a whole number" if kind is int else "a number"
    bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
    if maximum is not None:
        bound += f" and <= {maximum:g}"

    def parse(text):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"{shorten(repr(text))} is not {what}") from None
        if not (math.isfinite(value) and (value > minimum if strict else value >= minimum)
                and (maximum is None or value <= maximum)):
            raise argparse.ArgumentTypeError(f"must be {what} {bound}, got {shorten(text)}")
        return value
    return parse


def _tokens(text: str) -> list[str]:
    """The values of one list argument: separated by commas, spaces or both."""
    return text.replace(",", " ").split()


class _List(argparse.Action):
    """A list option that takes its values separated by commas, by spaces (several arguments) or both:
    ``--realizations ideal,dsp`` = ``--realizations ideal dsp`` = ``--realizations ideal --realizations dsp``;
    each argument is parsed by the option's type into a list and the lists are joined (those of a repeated
    option too) (`unique`: each value once, in the order given; at most
    `most` values: a sweep's points)."""

    def __init__(self, *args, unique: bool = True, most: int | None = None, **kwargs):
        super().__init__(*args, nargs="+", **kwargs)
        self.unique, self.most = unique, most

    def __call__(self, parser, namespace, values, option_string=None):
        joined = [v for part in values for v in part]
        if given(namespace, self.dest):              # given again: the values join the earlier ones
            joined = getattr(namespace, self.dest) + joined
        record_given(namespace, self.dest)
        if self.most is not None and len(joined) > self.most:
            raise argparse.ArgumentError(self, f"{len(joined)} values; a sweep takes at most {self.most}")
        setattr(namespace, self.dest, list(dict.fromkeys(joined)) if self.unique else joined)


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in _tokens(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{shorten(repr(text))} is not a list of numbers") from None
    if not values or any(not (v > 0 and v < float("inf")) for v in values):
        raise argparse.ArgumentTypeError(f"{shorten(repr(text))}: every value must be a positive number")
    return values


def _realizations(text: str) -> list[str]:
    from piezo_smc.compare.api.public import REALIZATIONS
    names = _tokens(text)
    bad = [n for n in names if n not in REALIZATIONS]
    if bad or not names:
        name = bad[0] if bad else text
        raise argparse.ArgumentTypeError(f"unknown realization {shorten(repr(name))}"
                                         f"{did_you_mean(name, REALIZATIONS)}; choose from {', '.join(REALIZATIONS)}")
    return names


def _experiments(text: str) -> list[str]:
    """Experiment names or globs (any case), each matching at least one experiment."""
    known = list(REGISTRY)
    patterns = _tokens(text)
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(k.lower(), pattern.lower()) for k in known):
            raise argparse.ArgumentTypeError(
                f"unknown experiment {shorten(repr(pattern))}{did_you_mean(pattern, known)}; known: "
                f"{', '.join(known)} (globs like 'yannier-*' work)")
    if not patterns:
        raise argparse.ArgumentTypeError(f"{shorten(repr(text))}: give an experiment name")
    return patterns


def _celsius_range(text: str) -> tuple[float, float]:
    """An argparse type: ``LOW..HIGH`` [degC], LOW < HIGH, within -55..125 (the parts' rated range)."""
    try:
        low, high = (float(x) for x in text.split(".."))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{shorten(repr(text))} is not LOW..HIGH in degC, e.g. 0..50") from None
    if not (-55 <= low < high <= 125):
        raise argparse.ArgumentTypeError(f"must be LOW..HIGH with -55 <= LOW < HIGH <= 125 degC, got {shorten(text)}")
    return low, high


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="piezo-smc", description=DESCRIPTION, epilog=EPILOG,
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
                    "process per core, with progress shown (a bar on a terminal, whole lines in a log).")
    run.add_argument("--realizations", type=_realizations, action=_List, default=None, metavar="NAME",
                     help="separated by commas or spaces: ideal,analog,dsp (default: all three)")
    run.add_argument("--experiments", type=_experiments, action=_List, metavar="NAME_OR_GLOB",
                     help=f"experiment names or globs, separated by commas or spaces (default: all): "
                          f"{', '.join(REGISTRY)}")
    run.add_argument("--reference", metavar="KIND:key=value,...",
                     help="your own reference instead of the paper's, SI values, "
                          "e.g. sine:pp=20e-6,f=10 (kinds: sine, triangle, pulse, heartbeat)")
    run.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    run.add_argument("--sample-rate", type=_positive(float), metavar="HZ",
                     help=f"DSP sample rate [Hz] (default {DEFAULTS.sample_rate:g}, the paper's)")
    run.add_argument("--jobs", type=_positive(int, maximum=MAX_JOBS), metavar="N",
                     help="worker processes (default: one per core)")
    run.add_argument("--out", type=Path, default=Path("results"), metavar="DIR", help="output folder (default: results)")
    run.add_argument("--opamp", metavar="NAME", help=f"op-amp model of the analog circuit: {_opamps()}, "
                                                   "or a vendor model FILE.lib:SUBCKT[:PINS] (see verify --pins)")
    run.add_argument("--max-step", type=_positive(float), metavar="SECONDS",
                     help=f"analog: ngspice transient max step [s] between 1e-07 and 0.001 (default {DEFAULTS.max_step:g}; noise-free runs "
                          "keep their error up to 1e-4 and run 4x faster, see docs/analog.md)")
    for _, option in SYSTEM_OPTIONS:
        run.add_argument(option.flag, metavar="NAME", help=option.help)
    run.add_argument("--seeds", type=_positive(int, maximum=MAX_SEEDS), default=None, metavar="N",
                     help=f"noise seeds per noisy figure (default {DEFAULTS.seeds}): every row is the mean over seeds s..s+N-1, "
                          "with its spread (s: [sensor] noise_seed, default 1)")
    run.add_argument("--dsp-seeds", type=_positive(int, maximum=MAX_SEEDS), default=None, metavar="M",
                     help=f"seeds of the DSP's main rows (default: {DSP_SEEDS}, then more in batches of {DSP_SEEDS} until the "
                          "standard error of every DSP mean is below 1 nm, at most 1024; --seeds N alone runs "
                          "the DSP on N seeds too); the DSP's delay band runs on --seeds")
    run.add_argument("--analog-seeds", type=_positive(int, maximum=MAX_SEEDS), default=None, metavar="K",
                     help=f"seeds the analog circuit runs in ngspice (default {DEFAULTS.analog_seeds}); the rest of its ensemble comes "
                          "from the ideal loop by control variate (K >= N: ngspice on every seed)")
    run.add_argument("--delay", type=_positive(float, 0, strict=False, maximum=MAX_DELAY), metavar="SAMPLES",
                     help=f"DSP compute delay [samples] (default {DEFAULTS.delay:g}: the DS1102's 22 us latency on the loop's "
                          "0.1-sample sub-step, see `piezo-smc params`); the report also shows the DSP over 0..1 "
                          "sample")
    run.add_argument("--gains", choices=["rule", "fixed"], default="rule",
                     help="rule (default): each realization designed by the design rule for its own loop "
                          "(`piezo-smc design`); fixed: every realization runs the [design] table as given")
    run.add_argument("--dsp-law", choices=["python", "c", "c-float32", "c-q15", "c-q31"], default=None,
                     help=f"what computes the DSP's DAC codes: {DEFAULTS.law} (default, the law's state space), c (the "
                          "generated C law in double, built with the system compiler through cffi at first use), "
                          "c-float32 (single precision, the C31's), c-q15 / c-q31 (fixed point); a C law also runs "
                          "the Python law beside it and the report counts the DAC codes that differ")
    run.add_argument("--no-budget", action="store_true", help="skip the error-budget runs")
    run.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    run.add_argument("--parts", type=Path, metavar="FILE.csv",
                     help="analog: simulate your board, a bom.csv as verify writes it with your values "
                          "(see verify --parts)")
    run.add_argument("--simulate-anyway", action="store_true",
                     help="simulate even when the design's poles say the loop is unstable or the reference "
                          "leaves the stage's reach (to see the divergence or the saturation)")
    run.set_defaults(func=commands.cmd_run)

    verify = sub.add_parser(
        "verify", help="check the circuit before building it: BOM, per-block .ac, loop gain, closed-loop Monte Carlo",
        description="Size every op-amp block from the law's gains (E-series parts), print the bill of "
                    "materials, run an ngspice .ac per block against its ideal transfer function, and the loop "
                    "gain broken at the HV-amplifier input (margins, M_s, Bode plot). With --monte-carlo N, "
                    "judge N circuits built from drawn parts and three worst-case corners (the M_s corner and "
                    "two tracking corners): stability, margins and "
                    "noise-free tracking error of yannier-fig8 and fig10. Writes DIR/bom.csv, bom.md, "
                    "loop_gain.png, schematics/ and (Monte Carlo) montecarlo.csv, montecarlo.png, "
                    "worst_draw.csv. Exit 1 if a block misses its tolerance, the board's loop is unstable or past the "
                    "rule's M_s bound, a part is looser than the sensitivity table allows, or (Monte Carlo) a "
                    "tracking corner or the yield's 95 % lower bound misses its target.")
    verify.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    verify.add_argument("--opamp", default=DEFAULTS.opamp, metavar="NAME|FILE.lib:SUBCKT",
                        help=f"op-amp model: {_opamps()}, or a vendor subcircuit by path "
                             "(pins IN+ IN- V+ V- OUT unless --pins; powered from +-15 V)")
    verify.add_argument("--pins", metavar="ORDER",
                        help="the vendor subcircuit's port order by role, e.g. out,in-,in+,v+,v- "
                             "(default in+,in-,v+,v-,out; in+,in-,out without supply pins)")
    verify.add_argument("--redesign", action="store_true",
                        help="with a vendor --opamp: design the board by the rule on that model's loop (its GBW "
                             "measured as the open-loop unity-gain crossover) instead of checking the frozen "
                             "TL07x board with it (the default)")
    verify.add_argument("--gbw", type=_positive(float), metavar="HZ",
                        help="with --redesign: the GBW [Hz] the rule's loop model takes (e.g. the datasheet's) "
                             "instead of the measured crossover")
    verify.add_argument("--monte-carlo", type=_positive(int, maximum=MAX_MONTE_CARLO), default=None, metavar="N",
                        help="also judge N closed loops built from seeded drawn parts (100 take a few minutes)")
    verify.add_argument("--parts", type=Path, metavar="FILE.csv",
                        help="your board: a bom.csv as verify writes it, edited (value, tolerance, distribution "
                             "uniform or 'gauss K sigma', matched group and its match tolerance, per part); "
                             "default: the shipped BOM")
    verify.add_argument("--tolerance", default=None, metavar="R=1%,C=5%",
                        help="put every unmatched R (or C) of the board at this tolerance (default: the BOM's own: "
                             "R 1 %%, C 5 %%, the subtractor one 0.01 %% matched network)")
    verify.add_argument("--seed", type=_positive(int, 0, strict=False, maximum=MAX_SEED), default=1,
                        help="Monte Carlo seed, an integer >= 0 (default 1)")
    verify.add_argument("--scheduler", metavar="ADDRESS", help="with --monte-carlo: Dask scheduler for the draws, e.g. tcp://10.0.0.5:8786")
    verify.add_argument("--jobs", type=_positive(int, maximum=MAX_JOBS), metavar="N",
                        help="with --monte-carlo: local worker processes (default: one per core)")
    verify.add_argument("--out", type=Path, default=Path("results-verify"), metavar="DIR",
                        help="output folder (default results-verify)")
    verify.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    verify.set_defaults(func=commands.cmd_verify)

    nets = sub.add_parser(
        "netlists", help="regenerate the checked-in SPICE decks (or --check that they are current)",
        description="Write every block deck and closed-loop deck into DIR; each runs standalone with "
                    "`ngspice -b`. With --check, write nothing and exit 1 if any deck is missing or stale.")
    nets.add_argument("--check", action="store_true", help="only compare; exit 1 when stale")
    nets.add_argument("--dir", type=Path, default=None, metavar="DIR",
                      help="where the decks live (default: the suite's netlists/, for the default "
                           "parameters; with --params give a folder of your own); only files headed by "
                           "'* generated by `piezo-smc netlists`' are replaced, other files are left alone")
    nets.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    nets.set_defaults(func=commands.cmd_netlists)

    board = sub.add_parser(
        "board", help="the board for a PCB tool: KiCad netlist, schematics, the circuit's own noise and drift",
        description="Write DIR/board.net (a KiCad netlist of the shipped board or --parts: 4 TL074 on their "
                    "datasheet pins, supply and decoupling, connectors for x_d, x_m, u and the supply, test "
                    "points), schematics/, the closed loop's position noise by ngspice .noise beside the "
                    "sensor's (noise.csv, noise.png) and the static error over temperature from the parts' "
                    "TCRs (drift.csv); board.md says it in words.")
    board.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    board.add_argument("--parts", type=Path, metavar="FILE.csv",
                       help="your board: a bom.csv as verify writes it, edited (default: the shipped BOM)")
    board.add_argument("--noise-opamp", action="append", default=None, metavar="NAME|FILE.lib:SUBCKT",
                       help=f"an op-amp model for the noise analysis beside {DEFAULTS.opamp} (repeatable), e.g. a vendor "
                            "model whose devices carry noise")
    board.add_argument("--temperature", type=_celsius_range, default=(0.0, 50.0), metavar="LOW..HIGH",
                       help="range of the static-error drift in degC (default 0..50)")
    board.add_argument("--out", type=Path, default=Path("results-board"), metavar="DIR",
                       help="output folder (default results-board)")
    board.set_defaults(func=commands.cmd_board, opamp=None)

    sweep = sub.add_parser(
        "sweep", help="error vs reference frequency (analog, DSP) and vs DSP sample rate",
        description="A 10.8 um pp sine swept in frequency on both realizations, and the DSP swept in sample "
                    "rate at 1 Hz against the analog circuit's error: where does the DSP meet the circuit? "
                    "Points run on local processes, or on a Dask cluster with --scheduler.")
    sweep.add_argument("--frequencies", type=_floats, action=_List, unique=False, most=MAX_POINTS, default=None,
                       metavar="HZ",
                       help="reference frequencies [Hz] (default 1,5,20,50,100,200)")
    sweep.add_argument("--sample-rates", type=_floats, action=_List, unique=False, most=MAX_POINTS, default=None,
                       metavar="HZ",
                       help="DSP sample rates [Hz] (default 5000,10000,20000,50000,100000,200000), each at 1 Hz "
                            "(with dsp in --realizations); "
                            "their analog line is the 1 Hz point of --frequencies (give 1 there to draw it), and the "
                            "frequency sweep's DSP runs at 10 kHz whatever the rates")
    sweep.add_argument("--realizations", type=_realizations, action=_List, default=["analog", "dsp"], metavar="NAME",
                       help="separated by commas or spaces (default analog,dsp)")
    sweep.add_argument("--seeds", type=_positive(int, maximum=MAX_SEEDS), default=None, metavar="N",
                       help=f"noise seeds per point (default {SWEEP_SEEDS}): each point is their mean, ± one sigma")
    sweep.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://10.0.0.5:8786")
    sweep.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    sweep.add_argument("--jobs", type=_positive(int, maximum=MAX_JOBS), metavar="N", help="local worker processes")
    sweep.add_argument("--out", type=Path, default=Path("results-sweep"), metavar="DIR",
                       help="output folder (default results-sweep)")
    sweep.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    sweep.set_defaults(func=commands.cmd_sweep)

    cal = sub.add_parser(
        "calibrate", help="recompute the one calibrated value (sensor noise) on yannier-fig8",
        description="Bisect sensor.noise_rms until the ensemble mean (seeds 1..8) of the analog circuit's pp "
                    "error on yannier-fig8 equals the paper's 50 nm: the ideal loop's ensemble plus the "
                    "circuit's ngspice offset, as `run` computes it. Prints the value and the line for a --params "
                    "file; it edits no file (the default, which every run uses unless a file sets it, is in "
                    "plants/pea.py).")
    cal.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    cal.add_argument("--realization", default="analog", choices=["analog", "ideal"],
                     help="analog (default: the circuit the paper measured fig8 on) or ideal (the ideal "
                          "loop as a 10x faster stand-in, within ~1 nm of the circuit)")
    cal.set_defaults(func=commands.cmd_calibrate)

    des = sub.add_parser(
        "design", help="the design rule's gains for a realization, with margins and the binding constraint",
        description="Apply the design rule (docs/design.md) to one realization's own loop model and print the "
                    "chosen figures and gains, the margins of every case (both hysteresis brackets, loop gain x "
                    "1/h, 1, h: stability, M_s, gain and phase margin, slowest mode) and which constraint "
                    "stops a further gain increase. The rule uses the plant and the rule's two constants "
                    "([rule] table) only, never an experiment's result. The designs of the default plant and "
                    "rule are frozen, reviewed files (designs/*.toml) that every command reads; other "
                    "parameters are searched (and cached), and the output says which it was. --write "
                    "re-searches and rewrites the frozen files; --check verifies them (exit 1 when one breaks "
                    "the rule, sits more than 1 % above the search's error coefficient, or lists other cases "
                    "or parts than its figures give).")
    des.add_argument("--realization", choices=["analog", "dsp"], default="analog",
                     help="analog (default: the circuit's loop, also the ideal loop's gains) or dsp")
    des.add_argument("--sample-rate", type=_positive(float), metavar="HZ", help=f"dsp: sample rate [Hz] (default {DEFAULTS.sample_rate:g})")
    des.add_argument("--delay", type=_positive(float, 0, strict=False, maximum=MAX_DELAY), metavar="SAMPLES",
                     help=f"dsp: compute delay [samples] (default {DEFAULTS.delay:g}, the DS1102's latency)")
    des.add_argument("--opamp", metavar="NAME", help=f"analog: op-amp model (default {DEFAULTS.opamp})")
    des.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    frozen = des.add_mutually_exclusive_group()
    frozen.add_argument("--write", action="store_true",
                        help="search every frozen design afresh and rewrite its file (review the diff)")
    frozen.add_argument("--check", action="store_true",
                        help="check every frozen design against the rule and a fresh search; exit 1 on a failure")
    des.add_argument("--dir", type=Path, metavar="DIR",
                     help="with --write/--check: the folder of the frozen designs (default: the suite's designs/)")
    des.set_defaults(func=commands.cmd_design)

    gen = sub.add_parser(
        "codegen", help="write the DSP law as a C99 module with a replay check (make -C DIR check)",
        description="Write the DSP law of the design `run` uses (the design rule's, for --sample-rate, --delay "
                    "and --method) as C99 into DIR: piezo_law.h/.c (one piezo_law_step() per sample, ADC code "
                    "and reference in, DAC code out, the state in a struct, no allocation, no libm), check.c and "
                    "a Makefile (`make -C DIR check` replays recorded.txt: the ADC codes of yannier-fig6, noise "
                    "seed 1, with the Python law's DAC codes), and a README on calling it from an interrupt.")
    gen.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="folder to write, replaced whole as run's --out (an existing one may hold only what "
                          "codegen wrote, as its manifest lists; not a link, not '.', yours alone)")
    gen.add_argument("--precision", choices=["double", "float32", "q15", "q31"], default="double",
                     help="arithmetic of the law: double (default), float32 (the DS1102's TMS320C31), q15 or q31 "
                          "(16/32-bit fixed point with saturation)")
    gen.add_argument("--method", choices=["euler", "backward", "tustin"], default=DEFAULTS.method,
                     help=f"discretization (default {DEFAULTS.method}, the paper's; docs/dsp.md)")
    gen.add_argument("--law", choices=["firmware", "paper"], default="firmware",
                     help="firmware (default: anti-windup on the written value, a latched fault writing mid-scale, "
                          "bumpless start, ADC range check) or paper (the paper's law, which "
                          "run simulates)")
    gen.add_argument("--sample-rate", type=_positive(float), metavar="HZ", help=f"sample rate [Hz] (default {DEFAULTS.sample_rate:g})")
    gen.add_argument("--delay", type=_positive(float, 0, strict=False, maximum=MAX_DELAY), metavar="SAMPLES",
                     help=f"compute delay [samples] the design is made for (default {DEFAULTS.delay:g}, the DS1102's latency)")
    gen.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    gen.set_defaults(func=commands.cmd_codegen)

    par = sub.add_parser("params", help="list every parameter with its value, unit and source",
                         description="Every parameter with its value, unit, whether a --params file can set it (toml) or "
                                     "the code fixes it (fixed: the DSP platform's timing, the other systems' "
                                     "tables, the runner's noise onset), and its source or reason.")
    par.add_argument("--params", type=Path, metavar="FILE.toml", help=PARAMS_HELP)
    par.set_defaults(func=commands.cmd_params)
    for command in sub.choices.values():          # unknown options are reported by their command
        command.set_defaults(command_parser=command)
    return parser
