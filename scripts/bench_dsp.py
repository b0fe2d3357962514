"""Speed of the DSP realization: x real time of the 10 kHz loop (the rule's design, DS1102 delay); and the
CPU seconds of a default run's ideal and DSP ensembles, with a digest of every run to compare two versions.

    .venv/bin/python scripts/bench_dsp.py [--repeats 5]
    .venv/bin/python scripts/bench_dsp.py --ensembles OUT.json [--only N]
    .venv/bin/python scripts/bench_dsp.py --compare BEFORE.json AFTER.json

Best of N runs of the kernel (the numba loop; compilation excluded, it is cached), one run of
the paper's Fig. 6 case at 10 kHz with the default plant sub-steps (10 us exact-linear steps),
and the same per call with the law's discretization included. The figure is simulated time /
wall time. `scripts/benchmark.py` sets it against python-control's `input_output_response`.

`--ensembles`: every ideal and DSP run of the default plan (`piezo-smc run`'s ensembles: 8 ideal seeds, 64
DSP seeds, the delay band, the best 10 kHz code, the heartbeat variants; distinct runs once) in the order of
the run's batches (`compare.run.comparison._batched`: by realization, then seed), in this one process with
traces kept; the CPU seconds (`time.process_time`) of
each realization's runs and, per run, its row (timing fields aside) and the SHA-256 of its traces. Run it
once to compile (numba caches per source file) and once to measure. `--compare`: how many runs differ (to
the bit) and the CPU seconds of both.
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


def ensembles(out: str, only: int | None) -> None:
    from piezo_smc.compare.run import comparison as cmp
    from piezo_smc.compare.run.design import Infeasible
    from piezo_smc.compare.run.executors import LocalExecutor
    from piezo_smc.compare.run.runner import run_task
    plan = cmp.Plan(list(EXPERIMENTS.values()), ["ideal", "dsp"])
    groups = cmp._groups(plan)
    tasks = [t for k in groups for t in groups[k]]
    unique = {}
    for t in cmp._resolve(plan, tasks, LocalExecutor(1, progress=False), lambda t: True):
        if not isinstance(t, Infeasible):
            unique.setdefault(cmp._ident(t), t)
    items = cmp._batched([replace(t, traces=False) for t in unique.values()])   # the run's order of them
    tasks = [t for item in items for t in (item.tasks if isinstance(item, cmp.Batch) else [item])][:only]
    runs, cpu = [], {}
    for t in tasks:
        t = replace(t, traces=True)
        start = time.process_time()
        row, result = run_task(t)
        cpu[t.realization] = cpu.get(t.realization, 0.0) + time.process_time() - start
        digest = hashlib.sha256()
        for a in (result.time, result.reference, result.position, result.measured, result.control,
                  *(result.signals[k] for k in sorted(result.signals))):
            digest.update(np.ascontiguousarray(a).tobytes())
        runs.append({"key": t.key, "seed": t.seed, "options": repr(sorted(t.options.items())),
                     "row": _untimed(row.to_dict()), "traces": digest.hexdigest()})
    print(f"{len(tasks)} runs; CPU [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in cpu.items()))
    with open(out, "w") as f:
        json.dump({"cpu_s": cpu, "runs": runs}, f)


def compare(before: str, after: str) -> int:
    a, b = (json.load(open(p)) for p in (before, after))
    if len(a["runs"]) != len(b["runs"]):
        print(f"different runs: {len(a['runs'])} against {len(b['runs'])}")
        return 1
    differ = [x["key"] for x, y in zip(a["runs"], b["runs"]) if x != y]
    print(f"{len(a['runs'])} runs compared, {len(differ)} differ{': ' + ', '.join(differ[:5]) if differ else ''}")
    for k in a["cpu_s"]:
        print(f"{k}: {a['cpu_s'][k]:.2f} -> {b['cpu_s'][k]:.2f} CPU-s")
    return 1 if differ else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ensembles", metavar="OUT.json", help="the default plan's ideal and DSP runs: CPU-s, digests")
    ap.add_argument("--only", type=int, help="with --ensembles: the first N runs only")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE.json", "AFTER.json"))
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if args.ensembles:
        ensembles(args.ensembles, args.only)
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
