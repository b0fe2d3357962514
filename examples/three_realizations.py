"""One reference, the three realizations, the frozen designs: the public API only.

Runs a 10 um pp, 5 Hz sine on the ideal continuous loop, on the op-amp circuit in ngspice and on the
10 kHz DSP loop, each with the design `piezo-smc run` uses (designs/*.toml), and prints the tracking
error over the evaluation window (from the end of the start-up on) and a few of the circuit's internal
nodes. About 3 CPU-seconds, most of them ngspice's.

    python examples/three_realizations.py
"""

import numpy as np

import piezo_smc as ps

REFERENCE = ps.Sine(pp=10e-6, f=5)
#: The evaluation window starts after one period (the start-up of a user reference, at least 0.1 s) [s].
WINDOW = 0.2


def run() -> dict[str, ps.TrackingResult]:
    """The three realizations' results on `REFERENCE` (default plant, frozen designs)."""
    plant = ps.plant()
    return {realization: ps.simulate(realization, REFERENCE, plant=plant) for realization in ps.REALIZATIONS}


def main() -> None:
    results = run()
    print(f"{'realization':<12} {'design':<40} {'pp error [nm]':>13} {'error [%]':>9} {'true pp [nm]':>12}")
    for name, result in results.items():
        m, true = result.metrics(WINDOW), result.metrics(WINDOW, true_error=True)
        figures = f"C = D {result.info.design['surface_hz']:.4g} Hz, g {result.info.design['observer_hz']:.4g} Hz"
        print(f"{name:<12} {figures:<40} {m.error_pp * 1e9:13.1f} {m.error_pct:9.2f} {true.error_pp * 1e9:12.1f}")
    analog = results["analog"]
    print(f"analog solver: {analog.info.solver}")
    for node in ("phi", "u_smc", "u_hat"):
        print(f"  {node:<6} [{analog.unit(node)}]: pp {np.ptp(analog[node]):.4g}")


if __name__ == "__main__":
    main()
