"""Fit the DSP's compute delay to the paper's DSP pair (Fig. 6: 110 nm at 4.5 um, Fig. 7: 200 nm at 10.8 um).

    .venv/bin/python scripts/fit_delay.py

For every delay of a grid the design rule designs the 10 kHz Euler law for that delay (as for the
report's band), and the DSP runs yannier-fig6 and yannier-fig7 on 64 noise seeds. The fit is the delay
whose two means sit closest to the paper's in log ratio (least squares over the two); its bands are the
delays where both lie within 10 % and within 20 % of the paper's figures (the paper's are single
draws of an extreme-value statistic, ~6 % sigma in the simulation, printed to two digits). It is a fit, labelled as such; the suite's default delay stays the
DS1102's stated 0.2 sample (docs/dsp.md). Prints a Markdown table and the fit.
"""

from __future__ import annotations

import math

import numpy as np

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.executors import LocalExecutor

PAIR = ("yannier-fig6", "yannier-fig7")
DELAYS = tuple(round(0.1 * k, 1) for k in range(2, 13))        # 0.2 .. 1.2 samples
SEEDS = 64
BANDS = (0.10, 0.20)                                             # both within 10 % / 20 % of the paper's


def main() -> int:
    paper = {n: EXPERIMENTS[n].paper_figures("dsp")[0] for n in PAIR}
    rows = []
    for d in DELAYS:
        plan = Plan([EXPERIMENTS[n] for n in PAIR], ["dsp"], options={"dsp": {"delay": d}}, budget=False,
                    seeds=8, dsp_seeds=SEEDS)
        main_rows = _simulate(plan, LocalExecutor(progress=False))[0]
        sim = {r.experiment: r for r in main_rows if r.name == "dsp"}
        ratios = [sim[n].error_pp_m / paper[n] for n in PAIR]
        rows.append((d, [sim[n].error_pp_m for n in PAIR], [sim[n].ensemble.error_pp_m.se for n in PAIR], ratios))
        print(f"delay {d:.1f}: " + ", ".join(f"{n} {sim[n].error_pp_m * 1e9:.1f} nm" for n in PAIR), flush=True)
    cost = np.array([sum(math.log(r) ** 2 for r in ratios) for *_, ratios in rows])
    fine = np.linspace(DELAYS[0], DELAYS[-1], 1001)
    curves = [np.interp(fine, DELAYS, [math.log(ratios[i]) for *_, ratios in rows]) for i in range(len(PAIR))]
    fine_cost = sum(c ** 2 for c in curves)
    best = float(fine[np.argmin(fine_cost)])
    bands = []
    for band in BANDS:
        inside = fine[np.all([np.abs(c) <= math.log1p(band) for c in curves], axis=0)]
        bands.append(f"within {band:.0%}: " + (f"{inside.min():.2f}..{inside.max():.2f} samples" if inside.size
                                               else "no delay"))
    print()
    print("| delay [samples] | " + " | ".join(f"{n} [nm] (SE)" for n in PAIR) + " | " +
          " | ".join(f"{n} sim/paper" for n in PAIR) + " | sum of ln^2 |")
    print("|---:|" + "---:|" * (2 * len(PAIR) + 1))
    for (d, sims, ses, ratios), c in zip(rows, cost):
        print(f"| {d:.1f} | " + " | ".join(f"{s * 1e9:.1f} ({e * 1e9:.2f})" for s, e in zip(sims, ses)) + " | "
              + " | ".join(f"{r:.2f}" for r in ratios) + f" | {c:.3f} |")
    print(f"\nfit (least squares in log ratio, interpolated): delay {best:.2f} samples "
          f"({best * 100:.0f} us at 10 kHz); both within the paper's: " + "; ".join(bands))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
