"""The `piezo-smc` commands: one ``cmd_<name>(args) -> exit code`` per subcommand (`compare.cli.parser`
builds their arguments, `compare.cli.main.main` runs them and turns errors into one line and an exit code)."""

from __future__ import annotations

import sys
import time
from dataclasses import replace

from piezo_smc.compare.api.public import (NETLISTS_DIR, PCB_FILES, REALIZATIONS, PlantParams, RunOptions,
                                          board_parts, calibrate, check_designs, codegen, design, design_text,
                                          executor, experiment, params, read_params, run, stale_netlists, sweep,
                                          verify_board, write_board, write_designs, write_netlists)
from piezo_smc.compare.api.public import experiments as experiment_names
from piezo_smc.compare.cases.experiments import Experiment, select
from piezo_smc.compare.cases.references import parse_reference
from piezo_smc.compare.cli.inputs import (EXIT_FAILED, EXIT_OK, UsageError, check_choices, load_params, load_rule,
                                          realization_options, refuse_unused_options, refuse_without,
                                          system_options)
from piezo_smc.compare.run.console import emit
from piezo_smc.compare.run.preflight import check_rate

#: The run options every command starts from (the sample rate, the op-amp ...: one source, `RunOptions`).
DEFAULTS = RunOptions()


def cmd_run(args) -> int:
    started = time.perf_counter()
    check_choices(args)
    plant, spec = load_params(args.params)
    if args.reference is not None and args.experiments:
        raise UsageError("--reference replaces the papers' experiments: give either --reference or --experiments")
    if args.reference is not None:
        experiments = [experiment(parse_reference(args.reference)).entry]
    else:
        experiments = [experiment(n).entry for n in select(args.experiments, experiment_names())]
    if args.gains == "fixed" and args.params is not None:
        if "rule" in read_params(args.params).tables:
            raise UsageError(f"--gains fixed runs the [design] table as given, so the [rule] table of {args.params} "
                             "would be ignored: remove it or use --gains rule")
    runs = [e for e in experiments if isinstance(e, Experiment)]        # the reference runs
    realizations = args.realizations or list(REALIZATIONS)
    refuse_unused_options(args, runs=bool(runs), realizations=realizations, systems={e.system for e in experiments},
                          fixed_gains=args.gains == "fixed", noisy=plant.sensor.noise_rms > 0)
    values = None
    if args.parts is not None:
        if "analog" not in realizations or not runs:
            raise UsageError("--parts is the analog circuit's board: select the analog realization and an experiment")
        values = _board(args, *_circuit_design(args)).values
    given = {k: v for by_realization in realization_options(args).values() for k, v in by_realization.items()}
    options = replace(DEFAULTS, **given, seeds=args.seeds or DEFAULTS.seeds,
                      analog_seeds=args.analog_seeds or DEFAULTS.analog_seeds, dsp_seeds=args.dsp_seeds or args.seeds)
    table = run(args.out, experiments=experiments, realizations=realizations, plant=plant, base=spec, options=options,
                rule=load_rule(args.params), systems=system_options(args),
                budget=not args.no_budget and args.reference is None, fixed_gains=args.gains == "fixed",
                board_values=values, params_file=args.params, executor=_executor(args, None),
                check=not args.simulate_anyway)
    emit(f"{table}report: {args.out / 'report.html'} (beside it: summary.md, summary.json, figures/, traces/)\n"
         f"elapsed: {time.perf_counter() - started:.1f} s\n", args.out)
    return EXIT_OK


def _circuit_design(args):
    """(plant, the circuit's spec by the design rule) of a command's --params and --opamp (a vendor model's
    loop with its measured GBW, as `run` and `design` design it)."""
    plant, base = load_params(args.params)
    options = replace(DEFAULTS, opamp=getattr(args, "opamp", None) or DEFAULTS.opamp)
    return plant, design("analog", plant=plant, options=options, rule=load_rule(args.params), base=base).spec


def _board(args, plant, spec):
    """The board of ``--parts FILE`` (or the shipped BOM) for the circuit's design, with ``--tolerance``."""
    return board_parts(args.parts, plant=plant, design=spec, opamp=args.opamp or DEFAULTS.opamp,
                       tolerance=getattr(args, "tolerance", None))


def _verify_design(args):
    """(plant, the design verify checks, the frozen TL07x design): a vendor model checks the frozen board
    (each op-amp section its model) unless ``--redesign`` asks for the rule on its own loop."""
    plant, base = load_params(args.params)
    rule = load_rule(args.params)
    frozen = design("analog", plant=plant, rule=rule, base=base)
    if args.redesign and ":" not in args.opamp:
        raise UsageError(f"--redesign: the built-in {args.opamp} has its own design already; --redesign asks for "
                         "the rule on a vendor model's loop (--opamp FILE.lib:SUBCKT)")
    if args.gbw is not None and not args.redesign:
        raise UsageError("--gbw is the GBW of a redesign's loop model: give it with --redesign")
    if ":" in args.opamp and not args.redesign:
        return plant, frozen, frozen
    return plant, design("analog", plant=plant, options=replace(DEFAULTS, opamp=_design_opamp(args)), rule=rule,
                         base=base), frozen


def _design_opamp(args) -> str:
    """The op-amp spec the rule designs on: ``--opamp``, with ``--gbw`` in it (`circuits.vendor.GBW_TAG`)."""
    from piezo_smc.circuits.vendor import GBW_TAG
    return args.opamp if args.gbw is None else f"{args.opamp}{GBW_TAG}{args.gbw!r}"


def cmd_verify(args) -> int:
    check_choices(args)
    refuse_without(args, ("seed", "scheduler", "jobs", "quiet"), args.monte_carlo is not None,
                   "it is the Monte Carlo's (the draws' seed, where and how they run, their progress); give "
                   "--monte-carlo N or remove it")
    plant, chosen, frozen = _verify_design(args)
    board = _board(args, plant, chosen.spec)
    if chosen is not frozen:
        board = replace(board, source=f"{board.source}, redesigned for {args.opamp.split(':')[1]}: not the frozen board")
    verdict = verify_board(args.out, plant=plant, design=chosen, frozen=frozen, opamp=args.opamp,
                           design_opamp=_design_opamp(args), board=board, rule=load_rule(args.params),
                           monte_carlo=args.monte_carlo or 0, seed=args.seed,
                           executor=_executor(args, "Monte Carlo circuits") if args.monte_carlo else None)
    first, *rest = verdict.files
    print(f"written: {args.out}/{first}, {', '.join(rest)}")
    print(f"verify: {'FAIL (' + '; '.join(verdict.failures) + ')' if verdict.failures else 'PASS'}")
    return EXIT_FAILED if verdict.failures else EXIT_OK


def cmd_board(args) -> int:
    plant, spec = _circuit_design(args)
    text = write_board(args.out, plant=plant, design=spec, board=_board(args, plant, spec),
                       noise_opamps=args.noise_opamp or (), temperature=args.temperature)
    print(text)
    print(f"written: {', '.join(f'{args.out}/{f}' for f in PCB_FILES)}")
    return EXIT_OK


def _executor(args, phase: str):
    """A Dask executor on ``--scheduler``, else local processes (memory-limited on a user's op-amp model); its
    progress named `phase`."""
    try:
        return executor(args.jobs, scheduler=getattr(args, "scheduler", None), progress=not args.quiet, phase=phase,
                        vendor_model=":" in (getattr(args, "opamp", None) or ""))
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def cmd_netlists(args) -> int:
    if args.params is not None and args.dir is None:
        raise UsageError("--params needs --dir: the checked-in netlists/ hold the default parameters' decks")
    folder = NETLISTS_DIR if args.dir is None else args.dir
    plant, base = load_params(args.params)
    circuit = {"plant": plant, "base": base, "rule": load_rule(args.params)}
    if args.check:
        if not folder.is_dir():
            raise UsageError(f"--dir {folder}: no such folder")
        stale = stale_netlists(folder, **circuit)
        if stale:
            again = " ".join(["piezo-smc netlists"] + ([] if args.dir is None else ["--dir", str(args.dir)])
                             + ([] if args.params is None else ["--params", str(args.params)]))
            print(f"piezo-smc: stale netlists in {folder}: {', '.join(stale)}; run '{again}'", file=sys.stderr)
            return EXIT_FAILED
        print(f"netlists in {folder} are current")
        return EXIT_OK
    paths = write_netlists(folder, **circuit)
    print(f"wrote {len(paths)} decks into {folder}")
    return EXIT_OK


def cmd_sweep(args) -> int:
    refuse_without(args, ("sample_rates",), "dsp" in args.realizations,
                   "the sample-rate sweep is the DSP's; add dsp to --realizations or remove it")
    plant, spec = load_params(args.params)
    for option, values in (("--frequencies", args.frequencies), ("--sample-rates", args.sample_rates)):
        twice = sorted({v for v in values or [] if values.count(v) > 1})
        if twice:
            raise UsageError(f"{option}: {', '.join(f'{v:g}' for v in twice)} given twice; give each value once")
    text = sweep(args.out, frequencies=args.frequencies, sample_rates=args.sample_rates,
                 realizations=args.realizations, seeds=args.seeds, plant=plant, base=spec,
                 rule=load_rule(args.params), executor=_executor(args, "sweep"))
    emit(f"{text.rstrip()}\npage: {args.out / 'sweep.html'} (beside it: sweep.md, sweep.json and the figures)\n",
         args.out)
    return EXIT_OK


def cmd_calibrate(args) -> int:
    plant, spec = load_params(args.params)
    value = calibrate(args.realization, plant=plant, base=spec, rule=load_rule(args.params))
    used = "the default, in plants/pea.py" if plant.sensor.noise_rms == PlantParams().sensor.noise_rms \
        else f"from {args.params}"
    print(f"sensor.noise_rms = {value:.4g} m ({value * 1e9:.3f} nm RMS) makes {args.realization} "
          f"yannier-fig8 match the paper's 50 nm pp (the value in use: {plant.sensor.noise_rms * 1e9:.3f} nm, {used})")
    print(f"the line for the [sensor] table of a --params file:\nnoise_rms = {value:.4g}")
    return EXIT_OK


def cmd_design(args) -> int:
    check_choices(args)
    if args.write or args.check:
        return _frozen_designs(args)
    if args.dir is not None:
        raise UsageError("--dir is for --write or --check")
    plant, spec = load_params(args.params)
    rule = load_rule(args.params)
    if args.realization == "dsp":
        if args.opamp is not None:
            raise UsageError("--opamp is for --realization analog")
        check_rate(spec, args.sample_rate)                  # the rates `run` takes (exit 2 outside them)
        options = replace(DEFAULTS, sample_rate=args.sample_rate or DEFAULTS.sample_rate,
                          delay=DEFAULTS.delay if args.delay is None else args.delay)
        d = design("dsp", plant=plant, options=options, rule=rule, base=spec)
    else:
        if args.sample_rate is not None or args.delay is not None:
            raise UsageError("--sample-rate and --delay are for --realization dsp")
        d = design("analog", plant=plant, options=replace(DEFAULTS, opamp=args.opamp or DEFAULTS.opamp), rule=rule,
                   base=spec)
    print(design_text(d, plant), end="")
    return EXIT_OK


def _frozen_designs(args) -> int:
    """`design --write` / `design --check` on the frozen designs (default plant and rule only)."""
    given = [f"--{n.replace('_', '-')}" for n in ("realization", "sample_rate", "delay", "opamp", "params")
             if getattr(args, n) not in (None, "analog")]
    if given:
        raise UsageError(f"{given[0]} does not apply to --write/--check: the frozen designs are the default "
                         "plant's and rule's (designs/*.toml)")
    if args.write:
        for path in write_designs(args.dir):
            print(f"wrote {path}")
        return EXIT_OK
    results = check_designs(args.dir)
    for name, ok, why in results:
        print(f"{'PASS' if ok else 'FAIL'} {name}: {why}")
    return EXIT_OK if all(ok for _, ok, _ in results) else EXIT_FAILED


def cmd_codegen(args) -> int:
    plant, spec = load_params(args.params)
    check_rate(spec, args.sample_rate)                      # the rates `run` takes (exit 2 outside them)
    options = replace(DEFAULTS, sample_rate=args.sample_rate or DEFAULTS.sample_rate, method=args.method,
                      delay=DEFAULTS.delay if args.delay is None else args.delay)
    text = codegen(args.out, plant=plant, base=spec, rule=load_rule(args.params), options=options,
                   precision=args.precision, law=args.law)
    print(text, end="")
    return EXIT_OK


#: `params`' column saying whether a --params file can set an entry ("toml") or not ("fixed": the code's)
WHERE_SET = {True: "toml", False: "fixed"}


def cmd_params(args) -> int:
    rows = params(args.params)
    width = max(len(r.name) for r in rows)
    for r in rows:
        value = str(r.value) if isinstance(r.value, bool) else format(r.value, ".6g")
        print(f"{r.name:<{width}}  {value:<12} {r.unit:<6} {WHERE_SET[r.settable]:<5} {r.source}")
    return EXIT_OK
