"""Benchmark and experiment table of the DSP realization.

    .venv/bin/python scripts/bench_dsp.py            # speed: x real time of the 10 kHz loop
    .venv/bin/python scripts/bench_dsp.py --table    # + the six yannier experiments, same/uniform/retuned gains
    .venv/bin/python scripts/bench_dsp.py --scan     # + full scan of the retune rule's coarse grid (~1-2 min)

Speed: best of 5 runs of the kernel (the numba loop; compilation excluded, it is
cached), 2 s of the paper's Fig. 6 case at 10 kHz with the default plant
sub-steps (10 us exact-linear steps). The figure is simulated time / wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from compare.experiments import EXPERIMENTS  # noqa: E402
from compare.metrics import tracking_metrics  # noqa: E402
from discrete.law import max_pole_radius, retune, retune_uniform, slowest_mode  # noqa: E402
from discrete.loop import simulate_dsp  # noqa: E402
from laws.smc_dob import DesignSpec  # noqa: E402
from plants.pea import PlantParams  # noqa: E402


def speed(repeats: int = 5, **options) -> float:
    e = EXPERIMENTS["yannier-fig6"]
    simulate_dsp(e.reference, 0.01, gains="retuned", **options)            # compile / load cache
    walls = [simulate_dsp(e.reference, e.duration, gains="retuned", **options).metadata["wall_s"]
             for _ in range(repeats)]
    return e.duration / min(walls)


MODES = ("same", "uniform", "retuned")


def table() -> None:
    plant, spec = PlantParams(), DesignSpec()
    specs = {"same": spec, "uniform": retune_uniform(plant, spec, 10e3), "retuned": retune(plant, spec, 10e3)}
    print("10 kHz, euler, delay 1: max |z| (gain x1 and x2, a = 0 and A) | slowest decay [1/s] at [Hz]")
    for mode, s in specs.items():
        d, f = slowest_mode(plant, s, 10e3)
        print(f"  {mode:8s} {max_pole_radius(plant, s, 10e3):.4f} (x2: {max_pole_radius(plant, s, 10e3, gain_margin=2):.4f})"
              f" | {d:8.1f} at {f:5.1f} Hz | K x{s.gain_scale:.4f} C {s.surface_hz:.1f} Hz D {s.reaching_hz:.1f} Hz"
              f" g {s.observer_hz:.1f} Hz tau {s.tau * 1e3:.3f} ms")
    print("experiment      gains    error pp [nm]  error [%]  paper [nm / %]")
    for name, e in EXPERIMENTS.items():
        for mode in MODES:
            res = simulate_dsp(e.reference, e.duration, plant, spec, gains=mode)
            m = tracking_metrics(res.time, res.reference, res.error, e.startup)
            paper = f"{e.paper_error_pp * 1e9:.0f} / {e.paper_error_pct}" if e.paper_realization == "dsp" else \
                f"(analog {e.paper_error_pp * 1e9:.0f} / {e.paper_error_pct})"
            pp = m.error_pp * 1e9
            print(f"{name:15s} {mode:8s} {pp:13.1f}  {m.error_pct:9.3f}  {paper}")


def scan(step: int = 2) -> None:
    """Every `step`-th lattice point of the `retune` family (all four axes), K = the largest with the margins.

    Confirms (or refutes) that the lattice ascent of `retune` found the grid's best
    slowest decay, and prints the ten best points.
    """
    import itertools
    from discrete.law import RETUNE_STEPS, largest_k, lattice_spec, margins_met, retune_search, slowest_decay
    plant, spec, rate = PlantParams(), DesignSpec(), 10e3
    found = retune_search(plant, spec, rate)
    rows = []
    axis = range(0, RETUNE_STEPS + 1, step)
    start = time.perf_counter()
    for index in itertools.product(axis, axis, axis, axis):
        k = largest_k(lambda k: margins_met(plant, lattice_spec(spec, index, k), rate, gain_margin=2.0,
                                            delay_margin=0.5))
        if k is not None:
            rows.append((slowest_decay(plant, lattice_spec(spec, index, k), rate), index, k))
    rows.sort(reverse=True)
    print(f"scan of {len(axis) ** 4} points (indices {list(axis)} per axis, sqrt(2) steps), "
          f"{len(rows)} with a stable K >= 1e-3, {time.perf_counter() - start:.0f} s")
    print("  slowest decay [1/s]  index (surface, reaching, observer, tau)  K factor")
    for d, index, k in rows[:10]:
        print(f"  {d:8.2f}  {index}  {k:.4f}")
    print(f"retune (lattice ascent, {len(found.visited)} points): {found.decay:.2f} 1/s at {found.index}, "
          f"K x{found.k:.4f}; best of the scan {rows[0][0]:.2f} -> "
          f"{'ascent is the best' if found.decay >= rows[0][0] - 1e-9 else 'SCAN FOUND BETTER'}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="also run the six yannier experiments")
    ap.add_argument("--scan", action="store_true", help="also scan the retune rule's coarse grid")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"10 kHz DSP loop, plant exact-linear 10 us: {speed():.0f}x real time "
          f"(best of 5, load average {load:.2f})")
    print(f"10 kHz DSP loop, plant RK4 2 us (reference integrator): {speed(2, integrator='rk4'):.1f}x real time")
    if args.table:
        table()
    if args.scan:
        scan()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
