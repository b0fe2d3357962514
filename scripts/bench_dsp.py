"""Speed of the DSP realization: x real time of the 10 kHz loop (the rule's design, DS1102 delay).

    .venv/bin/python scripts/bench_dsp.py [--repeats 5]

Best of N runs of the kernel (the numba loop; compilation excluded, it is cached), one run of
the paper's Fig. 6 case at 10 kHz with the default plant sub-steps (10 us exact-linear steps),
and the same per call with the law's discretization included. The figure is simulated time /
wall time. `scripts/benchmark.py` sets it against python-control's `input_output_response`.
"""

from __future__ import annotations

import argparse
import time

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.design import dsp_design
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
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
