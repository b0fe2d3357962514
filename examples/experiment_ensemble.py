"""An experiment of the paper as `piezo-smc run` makes it: ensembles over noise seeds, mean and standard error.

Runs yannier-fig6 (4.5 um pp, 1 Hz sine, the paper's DSP figure 110 nm) on the ideal loop and the
10 kHz DSP on 4 noise seeds each, with the frozen designs, and prints each ensemble's mean pp error,
its spread (1 sigma over the seeds) and the standard error of the mean. `run` itself uses 8 seeds for
the ideal loop and 64 and more for the DSP (until the standard error is below 1 nm).

    python examples/experiment_ensemble.py
"""

import piezo_smc as ps


def main() -> None:
    fig6 = ps.experiment("yannier-fig6").run(realizations=("ideal", "dsp"), seeds=4)
    for name, ensemble in fig6.realizations.items():
        pp = ensemble.error_pp
        paper = "-" if ensemble.paper_error_pp is None else f"{ensemble.paper_error_pp * 1e9:.0f} nm"
        print(f"{name:<6} {pp.mean * 1e9:7.1f} nm  +- {pp.std * 1e9:.1f} (1 sigma)  SE {pp.se * 1e9:.2f} nm  "
              f"seeds {ensemble.seeds[0]}..{ensemble.seeds[-1]}  paper {paper}")


if __name__ == "__main__":
    main()
