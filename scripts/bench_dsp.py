"""Speed of the DSP realization: x real time of the 10 kHz loop (the rule's design, DS1102 delay); and the
CPU seconds of a default run's ideal and DSP ensembles, with a digest of every run to compare two versions.

    .venv/bin/python scripts/bench_dsp.py [--repeats 5]
    .venv/bin/python scripts/bench_dsp.py --ensembles OUT.json [--only N] [--seeds-from SUMMARY.json] [--traces]
    .venv/bin/python scripts/bench_dsp.py --compare BEFORE.json AFTER.json

Best of N runs of the kernel (the numba loop; compilation excluded, it is cached), one run of
the paper's Fig. 6 case at 10 kHz with the default plant sub-steps (10 us exact-linear steps),
and the same per call with the law's discretization included. The figure is simulated time /
wall time. `scripts/benchmark.py` sets it against python-control's `input_output_response`.

`--ensembles`: every ideal and DSP run of the default plan (`piezo-smc run`'s ensembles: 8 ideal seeds, 64
DSP seeds or, with `--seeds-from SUMMARY.json`, a run's grown counts, the delay band, the best 10 kHz code,
the heartbeat variants, the decomposition's steps; distinct runs once) as the run's work items
(`compare.run.comparison._batched`) in their order, in this one process; the CPU seconds
(`time.process_time`) of each realization's items and, per run, its row (timing fields aside); with `--traces`
each run alone with its traces, and their SHA-256. Run it once to compile (numba caches per source file) and
once to measure; on another version's source: ``PYTHONPATH=that/tree`` (a `git archive` of it). `--compare`: how
many runs differ (to the bit; the traces where both have them) and the CPU seconds of both.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from dataclasses import replace

import numpy as np

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.design import dsp_design
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

#: Row fields that time the run (left out of the digest).
TIMING = ("wall_s", "real_time_factor")


def _untimed(value):
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _default_tasks(seeds_from: str | None) -> list:
    """The default run's ideal and DSP runs (traces off), distinct, designs resolved: the plan's ensembles and the
    decomposition's, the main DSP ensembles grown to the seed counts of `seeds_from`'s main rows (a summary.json)."""
    from piezo_smc.compare.run import comparison as cmp
    from piezo_smc.compare.run import ensemble as ens
    from piezo_smc.compare.run.design import Infeasible
    from piezo_smc.compare.run.executors import LocalExecutor
    plan = cmp.Plan(list(EXPERIMENTS.values()), ["ideal", "dsp"])
    groups = cmp._groups(plan)
    if seeds_from:
        grown = {r["experiment"]: r["ensemble"]["n"] for r in json.load(open(seeds_from))["rows"]
                 if r.get("realization") == "dsp" and not r.get("variant") and r.get("ensemble")}
        for key in cmp._growing(groups):
            groups[key] = groups[key] + cmp._more_seeds(groups[key], grown.get(key[0], len(groups[key])))
    tasks = [t for k in groups for t in groups[k]] + cmp._decomposition_tasks(plan)
    unique = {}
    for t in cmp._resolve(plan, tasks, LocalExecutor(1, progress=False), lambda t: True):
        if not isinstance(t, Infeasible):
            unique.setdefault(cmp._ident(t), replace(t, traces=False))
    return list(unique.values())


def ensembles(out: str, only: int | None, seeds_from: str | None, traces: bool) -> None:
    from piezo_smc.compare.run import comparison as cmp
    from piezo_smc.compare.run.runner import run_task
    items = cmp._batched(_default_tasks(seeds_from))          # the run's work items, in its order
    if only:
        items = items[:only]
    runs, cpu = [], {}
    for item in items:
        tasks = list(item.tasks) if isinstance(item, cmp.Batch) else [item]
        start = time.process_time()
        if traces:
            done = [run_task(replace(t, traces=True)) for t in tasks]
        else:
            done = cmp._work(item)
            done = done if isinstance(item, cmp.Batch) else [done]
        real = tasks[0].realization
        cpu[real] = cpu.get(real, 0.0) + time.process_time() - start
        for t, (row, result) in zip(tasks, done):
            run = {"key": t.key, "seed": t.seed, "options": repr(sorted(t.options.items())),
                   "ident": hashlib.sha256(repr(cmp._ident(t)).encode()).hexdigest(), "row": _untimed(row.to_dict())}
            if result is not None:
                digest = hashlib.sha256()
                for a in (result.time, result.reference, result.position, result.measured, result.control,
                          *(result.signals[k] for k in sorted(result.signals))):
                    digest.update(np.ascontiguousarray(a).tobytes())
                run["traces"] = digest.hexdigest()
            runs.append(run)
    runs.sort(key=lambda r: (r["key"], r["options"], r["seed"], r["ident"]))     # the key alone is not unique
    print(f"{len(runs)} runs in {len(items)} items; CPU [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in cpu.items())
          + f"; in all {sum(cpu.values()):.2f}")
    with open(out, "w") as f:
        json.dump({"cpu_s": cpu, "runs": runs}, f)


def compare(before: str, after: str) -> int:
    a, b = (json.load(open(p)) for p in (before, after))
    if len(a["runs"]) != len(b["runs"]):
        print(f"different runs: {len(a['runs'])} against {len(b['runs'])}")
        return 1
    def same(x, y):                   # a run without traces: its row only
        return x["row"] == y["row"] and x.get("traces", y.get("traces")) == y.get("traces", x.get("traces"))
    differ = [x["key"] for x, y in zip(a["runs"], b["runs"]) if not same(x, y)]
    print(f"{len(a['runs'])} runs compared, {len(differ)} differ{': ' + ', '.join(differ[:5]) if differ else ''}")
    for k in a["cpu_s"]:
        print(f"{k}: {a['cpu_s'][k]:.2f} -> {b['cpu_s'][k]:.2f} CPU-s")
    return 1 if differ else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ensembles", metavar="OUT.json", help="the default plan's ideal and DSP runs: CPU-s, digests")
    ap.add_argument("--only", type=int, help="with --ensembles: the first N work items only")
    ap.add_argument("--seeds-from", metavar="SUMMARY.json",
                    help="with --ensembles: grow the main DSP ensembles to this run's seed counts")
    ap.add_argument("--traces", action="store_true",
                    help="with --ensembles: each run alone with its traces (their digests), not the run's batches")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE.json", "AFTER.json"))
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if args.ensembles:
        ensembles(args.ensembles, args.only, args.seeds_from, args.traces)
        return 0
    e = EXPERIMENTS["yannier-fig6"]
    spec = dsp_design(PlantParams(), DesignSpec(), DesignRule()).spec
    simulate_dsp(e.reference, 0.01, spec=spec)                              # compile / load the cache
    kernel, calls = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        r = simulate_dsp(e.reference, e.duration, spec=spec)
        calls.append(time.perf_counter() - start)
        kernel.append(r.metadata["wall_s"])
    print(f"dsp: {e.duration:g} s of {e.name} at 10 kHz: kernel {e.duration / min(kernel):.0f}x real time, "
          f"{e.duration / min(calls):.0f}x per call (law discretization included)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
