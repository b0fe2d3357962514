"""The load-force rejection at rest at more frequencies than the default run's (`disturbance-sine`).

    .venv/bin/python scripts/disturbance_sweep.py [FREQUENCY_HZ ...]      # default: 3 .. 2000 Hz, 12 points

Each frequency is the default run's sine force at rest (`compare.cases.disturbance.sine_at_rest`: 1 % of the
blocked force, noise-free) on every realization (the circuit in ngspice), observer on and off; prints a
Markdown table of the simulated abs(x/F) against each loop model's prediction at the Bouc-Wen initial slope,
with the bracket of `compare.run.disturbance.prediction_bracket`, and the CPU-seconds (2026-12-22: 7.9 CPU-s
for the default 12, every point within its bracket, within 3.5 % of the a = A line; the circuit at 2 kHz the
farthest). The default list starts at 3 Hz: there the observer-on response of the ideal loop and the circuit
is 0.03 nm and the DSP's 12 nm (a quarter of a DAC code), falling as f^2 below, where the fit would measure
the solvers' and the converters' resolution rather than the loop.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from piezo_smc.compare.cases import disturbance as dist
from piezo_smc.compare.run import disturbance as run
from piezo_smc.plants.pea import PlantParams

FREQUENCIES = tuple(float(f) for f in np.round(np.logspace(np.log10(3.0), np.log10(2000.0), 12), 1))


def main(argv: list[str]) -> int:
    try:
        frequencies = [float(a) for a in argv] or list(FREQUENCIES)
    except ValueError:
        print(f"disturbance_sweep: frequencies must be numbers [Hz], got {' '.join(argv)}", file=sys.stderr)
        return 2
    if not all(0 < f <= 5e3 for f in frequencies):
        print("disturbance_sweep: frequencies must lie in (0, 5000] Hz (the DSP samples at 10 kHz)", file=sys.stderr)
        return 2
    plant = PlantParams()
    specs = run.designs(plant)
    level = dist.force_level(plant)
    start = time.process_time()
    print("| f [Hz] | realization | observer | simulated [um/N] | predicted [um/N] | bracket [um/N] | within |")
    print("|---:|:---|:---|---:|---:|---:|:---|")
    for f in frequencies:
        for r in run.REALIZATIONS:
            for state, on in run.OBSERVER.items():
                row = run.measure(r, dist.sine_at_rest(f), plant, specs[r], level, on)
                print(f"| {f:g} | {r} | {state} | {row['x_over_f_m_per_n'] * 1e6:.4g} | "
                      f"{row['predicted_x_over_f_m_per_n'] * 1e6:.4g} | {row['predicted_low_m_per_n'] * 1e6:.4g}.."
                      f"{row['predicted_high_m_per_n'] * 1e6:.4g} | {'yes' if row['agrees'] else 'no'} |")
    print(f"\n{len(frequencies)} frequencies, {time.process_time() - start:.1f} CPU-s in this process "
          "(ngspice runs in it)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
