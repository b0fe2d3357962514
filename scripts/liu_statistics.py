"""The Liu dual controller's long statistics, outside the default run (which runs the forward move on
`compare.liu.fig15_seeds.SEEDS` seeds and three settling targets).

    .venv/bin/python scripts/liu_statistics.py [--seeds 16] [--set stated] [--targets 25,50,100,150,200,300,400]

Both moves of Fig. 15 over ``--seeds`` noise seeds (position noise LSB/sqrt(12)), then the settling table
over the forward targets [um] (noise-free).  Prints the two markdown tables and the CPU seconds they took.
"""

from __future__ import annotations

import argparse
import sys
import time

from piezo_smc.compare.liu.fig15 import DT_FIG15, T_END
from piezo_smc.compare.liu.fig15_seeds import seed_rows, seeds_markdown
from piezo_smc.compare.liu.fig15_settling import settling_markdown, settling_rows
from piezo_smc.compare.liu.sets import PAPER_SETS, get_set
from piezo_smc.discrete.vcm_dsp import SampledConfig


def _targets(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) / 1e6 for v in text.split(","))    # / 1e6: the same floats as the literals 25e-6 ...
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a comma-separated list of targets in um") from None
    if not values or any(not -25e-6 <= v <= 475e-6 or v == 0.0 for v in values):
        raise argparse.ArgumentTypeError("targets must be non-zero and inside the sensor window -25..475 um")
    return values


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16, help="noise seeds 1..N (N >= 2)")
    ap.add_argument("--set", default=PAPER_SETS[0], choices=PAPER_SETS, help="Liu parameter set")
    ap.add_argument("--targets", type=_targets, default=_targets("25,50,100,150,200,300,400"),
                    help="forward targets [um], comma-separated")
    a = ap.parse_args(argv)
    if a.seeds < 2:
        ap.error("--seeds must be at least 2 (a standard error needs two runs)")
    s, cfg = get_set(a.set), SampledConfig(dt_plant=DT_FIG15)
    t0 = time.process_time()
    seeds = seed_rows(s, cfg, T_END, range(1, a.seeds + 1))
    t1 = time.process_time()
    settling = settling_rows(s, cfg, a.targets)
    t2 = time.process_time()
    print(seeds_markdown(seeds), "", f"({t1 - t0:.1f} CPU-s)", "", settling_markdown(settling, []), "",
          f"({t2 - t1:.1f} CPU-s)", sep="\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
