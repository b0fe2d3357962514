"""Noise ensembles: every noisy figure is the mean over seeds, with its spread.

A pp error with sensor noise in it is an extreme-value statistic of one draw, so each
(experiment, realization) runs on seeds s..s+N-1 (`seeds`: s is `sensor.noise_seed`, 1 by default;
N is `Plan.seeds`, default `SEEDS`) and its row
holds the ensemble mean, with the spread as +-1 sigma (sample standard deviation) and
min..max. The analog circuit costs ~10 s of ngspice per noisy run, so its ensemble is a
control variate: ngspice on the first `Plan.analog_seeds` seeds, plus the ideal loop's
ensemble (same gains, same noise; the circuit follows it to about a nanometre)::

    analog mean = ideal mean over the N seeds + mean over the ngspice seeds of (analog - ideal)

and the spread of the ideal ensemble shifted by the same offset. `scripts/validate_ensemble.py`
compares it with a full N-seed ngspice ensemble on yannier-fig8 (residual in docs/design.md).
The noise is switched on `NOISE_SETTLE` before each evaluation window (`plants.pea`
`noise_onset`): the loop forgets its noise history within a few ms, so the window's pp is
unchanged (< 0.001 nm over 8 seeds on fig8, fig9, fig11) and the noise-free start-up is cheap.
"""

from __future__ import annotations

import math
from dataclasses import replace
import numpy as np

from piezo_smc.compare.cases.rows import AVERAGED, ENSEMBLE_FIGURES, ControlVariateStat, Ensemble, RunRow, Stat

#: Default ensemble size (seeds noise_seed .. noise_seed + SEEDS - 1).
SEEDS = 8
#: Default number of seeds the analog circuit runs in ngspice (the rest by control variate).
ANALOG_SEEDS = 1
#: The DSP's main rows (~6 ms of CPU a run in a batch, `compare.run.runner.run_batch`) start on this many seeds
#: and grow in batches of it until the standard error of the mean, sigma / sqrt(n), is below
#: `DSP_STANDARD_ERROR` [m] (at most `DSP_MAX_SEEDS`): a mean that another machine, with the same frozen design,
#: reproduces to well under 1 nm.
DSP_SEEDS = 64
DSP_STANDARD_ERROR = 1e-9
DSP_MAX_SEEDS = 1024
#: Noise starts this long before an experiment's evaluation window [s].
NOISE_SETTLE = 0.05
#: What the spread means, as the report prints it.
SPREAD = "+-1 sigma (sample standard deviation over the seeds) and min..max"


def seeds(plant, n: int) -> range:
    """The `n` noise seeds of an ensemble: from the plant's `sensor.noise_seed` on."""
    first = int(plant.sensor.noise_seed)
    return range(first, first + n)


def seeded(task, seed: int):
    """`task` on noise seed `seed`, its noise switched on `NOISE_SETTLE` before the window."""
    sensor = task.plant.sensor
    onset = max(0.0, task.experiment.startup - NOISE_SETTLE) if sensor.noise_rms > 0 else 0.0
    return replace(task, plant=replace(task.plant, sensor=replace(sensor, noise_seed=seed, noise_onset=onset)))


def is_noisy(task) -> bool:
    return task.plant.sensor.noise_rms > 0


def seeds_needed(values: list[float | None], target: float = DSP_STANDARD_ERROR, batch: int = DSP_SEEDS,
                 most: int = DSP_MAX_SEEDS) -> int:
    """How many seeds make sigma / sqrt(n) < `target` on the evidence of `values` (whole batches, at most `most`)."""
    s = _stats(values)
    if s.std is None or s.se < target:
        return len(values)
    n = math.ceil((s.std / target) ** 2) + 1
    return min(most, max(len(values) + batch, -(-n // batch) * batch))


#: The DSP's seeds are submitted at once from the first batch's spread s: (s / target)^2 + 1 times this, in whole
#: batches, and at least `seeds_needed` of it; the rounds of `seeds_needed` are then replayed on the results
#: and a shortfall runs after (`compare.run.comparison._grow_dsp_ensembles`), the seeds past the count unused.
#: 1.0 (the first round's count): 1.25 (the sample variance of 64 draws scatters by sqrt(2/63) = 18 %) left no
#: round after it on the default run but ran 128 seeds no row used (~3.5 CPU-s), more than the one short
#: round it saves (64 seeds, 0.6 s wall; measured 2026-12-22 with `scripts/benchmark.py --only-run`).
GROWTH_SAFETY = 1.0


def seeds_predicted(values: list[float | None], target: float = DSP_STANDARD_ERROR, batch: int = DSP_SEEDS,
                    most: int = DSP_MAX_SEEDS) -> int:
    """The seeds to run at once on the evidence of the first batch's `values`: ((s / `target`)^2 + 1) times
    `GROWTH_SAFETY` in whole batches, at least `seeds_needed` and at most `most`; `len(values)` when they suffice."""
    need = seeds_needed(values, target=target, batch=batch, most=most)
    if need == len(values):
        return need
    raw = (_stats(values).std / target) ** 2 + 1
    return min(most, max(need, math.ceil(raw * GROWTH_SAFETY / batch) * batch))


def _stats(values: list[float | None]) -> Stat:
    v = np.array([np.nan if x is None else x for x in values], dtype=float)
    if not np.all(np.isfinite(v)):
        return Stat(None, None, None, None, None)
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return Stat(float(v.mean()), std, std / math.sqrt(len(v)), float(v.min()), float(v.max()))


def aggregate(rows: list[RunRow], method: str) -> RunRow:
    """One row from the rows of an ensemble: the first row's settings, the means, and its `Ensemble`."""
    stats = {f: _stats([getattr(r, f) for r in rows]) for f in AVERAGED}
    return replace(rows[0], **{f: stats[f].mean for f in AVERAGED}, wall_s=float(sum(r.wall_s for r in rows)),
                   ensemble=Ensemble(len(rows), tuple(r.seed for r in rows), method, SPREAD,
                                     *(stats[f] for f in ENSEMBLE_FIGURES)))


def control_variate(analog: list[RunRow], ideal: list[RunRow]) -> RunRow:
    """The analog row from ngspice runs on some seeds and the ideal loop's ensemble (see module doc)."""
    by_seed = {r.seed: r for r in ideal}
    if len(analog) >= len(ideal):
        return aggregate(analog, f"ngspice on every seed ({len(analog)})")
    paired = [(a, by_seed[a.seed]) for a in analog]
    base = aggregate(ideal, "")
    means, kept = {}, {}
    for f in AVERAGED:
        diffs = [getattr(a, f) - getattr(i, f) for a, i in paired
                 if getattr(a, f) is not None and getattr(i, f) is not None]
        offset = float(np.mean(diffs)) if len(diffs) == len(paired) else math.nan
        mean = getattr(base, f)
        means[f] = None if mean is None or not math.isfinite(offset) else mean + offset
        if f in ENSEMBLE_FIGURES:
            s = base.ensemble.stat(f)
            shift = {k: (None if getattr(s, k) is None or not math.isfinite(offset) else getattr(s, k) + offset)
                     for k in ("mean", "min", "max")}
            kept[f] = ControlVariateStat(**shift, std=s.std, se=s.se,
                                         offset=offset if math.isfinite(offset) else None,
                                         ngspice=tuple(getattr(a, f) for a in analog))
    method = (f"control variate: ngspice on seed(s) {', '.join(str(a.seed) for a in analog)} "
              f"+ the ideal loop on seeds {ideal[0].seed}..{ideal[-1].seed}")
    return replace(analog[0], **means, wall_s=float(sum(a.wall_s for a in analog)),
                   ensemble=Ensemble(len(ideal), tuple(r.seed for r in ideal), method, SPREAD,
                                     *(kept[f] for f in ENSEMBLE_FIGURES), ngspice_seeds=tuple(a.seed for a in analog)))
