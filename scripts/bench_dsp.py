"""Benchmark and experiment table of the DSP realization.

    .venv/bin/python scripts/bench_dsp.py            # speed: x real time of the 10 kHz loop
    .venv/bin/python scripts/bench_dsp.py --table    # + the six yannier experiments, same/retuned gains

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
from discrete.law import max_pole_radius, retune  # noqa: E402
from discrete.loop import simulate_dsp  # noqa: E402
from laws.smc_dob import DesignSpec  # noqa: E402
from plants.pea import PlantParams  # noqa: E402


def speed(repeats: int = 5, **options) -> float:
    e = EXPERIMENTS["yannier-fig6"]
    simulate_dsp(e.reference, 0.01, gains="retuned", **options)            # compile / load cache
    walls = [simulate_dsp(e.reference, e.duration, gains="retuned", **options).metadata["wall_s"]
             for _ in range(repeats)]
    return e.duration / min(walls)


def table() -> None:
    plant, spec = PlantParams(), DesignSpec()
    r = retune(plant, spec, 10e3)
    print(f"max |z| at 10 kHz, delay 1: same gains {max_pole_radius(plant, spec, 10e3):.4f}, "
          f"retuned (x{r.gain_scale:.4f}) {max_pole_radius(plant, r, 10e3):.4f}")
    print("experiment      gains    error pp [nm]  error [%]  paper [nm / %]")
    for name, e in EXPERIMENTS.items():
        for mode in ("same", "retuned"):
            res = simulate_dsp(e.reference, e.duration, plant, spec, gains=mode)
            m = tracking_metrics(res.time, res.reference, res.error, e.startup)
            paper = f"{e.paper_error_pp * 1e9:.0f} / {e.paper_error_pct}" if e.paper_realization == "dsp" else \
                f"(analog {e.paper_error_pp * 1e9:.0f} / {e.paper_error_pct})"
            pp = m.error_pp * 1e9
            print(f"{name:15s} {mode:8s} {pp:13.1f}  {m.error_pct:9.3f}  {paper}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="also run the six yannier experiments")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"10 kHz DSP loop, plant exact-linear 10 us: {speed():.0f}x real time "
          f"(best of 5, load average {load:.2f})")
    print(f"10 kHz DSP loop, plant RK4 2 us (reference integrator): {speed(2, integrator='rk4'):.1f}x real time")
    if args.table:
        table()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
