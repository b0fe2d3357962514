"""Ensembles as batches: a batch of seeds of one loop (`compare.run.runner.run_batch`, the loop set up once and
each run's metrics in the compiled pass, `laws.ideal.ideal_summaries`, `discrete.loop.dsp_summaries`) gives the
rows of today's per-seed runs with their traces (`run_task`), every field to the bit (timing aside)."""

from __future__ import annotations

from dataclasses import astuple, dataclass, replace

import numpy as np
import pytest

import piezo_smc as ps
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run import ensemble as ens
from piezo_smc.compare.run.runner import Batch, SimulationFailed, Task, run_batch, run_task
from piezo_smc.laws.result import summary, tracking_metrics
from piezo_smc.plants.pea import PlantParams

from test_run_batches import _untimed         # a row without its timing fields

SEEDS = range(1, 7)                  # more than `discrete.loop.LOCKSTEP`: two lockstep groups
#: A plant whose amplifier slews at 1.5 kV/s: the DSP loop's periods where it could slew take RK4 sub-steps.
SLEWING = replace(PlantParams(), amplifier=replace(PlantParams().amplifier, slew_rate=1.5e3))


def _ensemble(experiment: str, realization: str, spec, options: dict, plant: PlantParams = PlantParams()):
    """The noisy ensemble of `experiment` cut to 0.15 s (its window from 0.1 s) on `SEEDS`, as the run seeds it."""
    e = replace(EXPERIMENTS[experiment], duration=0.15, startup=0.1)
    base = Task(e, realization, plant, spec, options, traces=False)
    return [ens.seeded(base, s) for s in SEEDS]


def _loops():
    dsp, analog = ps.design("dsp").spec, ps.design("analog").spec
    return {
        "ideal": _ensemble("yannier-fig6", "ideal", analog, {}),
        "ideal behind the hold and delay": _ensemble("yannier-fig11", "ideal", analog, {"loop_delay": 5e-5}),
        "dsp as built (16-bit ADC, 12-bit DAC)": _ensemble("yannier-fig8", "dsp", dsp, {}),
        "dsp, half a sample of compute delay": _ensemble("yannier-fig7", "dsp", dsp, {"delay": 0.5}),
        "dsp, no compute delay": _ensemble("yannier-fig6", "dsp", dsp, {"delay": 0.0}),
        "dsp, Tustin, ideal converters": _ensemble("yannier-fig9", "dsp", dsp,
                                                   {"method": "tustin", "adc": None, "dac": None}),
        "dsp, 7 kHz (interpolated grid)": _ensemble("yannier-fig10", "dsp", dsp, {"sample_rate": 7e3}),
        "dsp, a slewing amplifier (RK4 periods among exact ones)": _ensemble("yannier-fig8", "dsp", dsp, {}, SLEWING),
    }


@pytest.mark.parametrize("loop", list(_loops()))
def test_batched_and_per_seed_ensembles_give_identical_rows(loop):
    """Each loop's seeds in one batch and one traced run a seed: every row field the same to the bit."""
    tasks = _loops()[loop]
    batched = run_batch(Batch(tuple(tasks)))
    single = [run_task(replace(t, traces=True)) for t in tasks]
    assert all(result is None for _, result in batched)
    assert [_untimed(r) for r, _ in batched] == [_untimed(r) for r, _ in single]
    assert len({r.error_pp_m for r, _ in batched}) == len(tasks)          # the seeds differ: a real ensemble


def test_the_ideal_loops_of_two_experiments_share_a_call():
    """The ideal ensembles of two experiments (another reference, the same dynamics: one `same_call`) in one
    batch, seed by seed as `_batched` orders them: every row as their traced runs'."""
    from piezo_smc.compare.run.runner import same_call
    analog = ps.design("analog").spec
    tasks = [t for pair in zip(_ensemble("yannier-fig6", "ideal", analog, {}),
                               _ensemble("yannier-fig11", "ideal", analog, {})) for t in pair]
    assert len({same_call(t) for t in tasks}) == 1
    batched = run_batch(Batch(tuple(tasks)))
    single = [run_task(replace(t, traces=True)) for t in tasks]
    assert [_untimed(r) for r, _ in batched] == [_untimed(r) for r, _ in single]
    assert len({r.reference_pp_m for r, _ in batched}) == 2


def test_a_batch_of_several_loops_keeps_its_order_and_its_traced_run():
    """A batch mixing two loops, a traced run among them and a run alone (`run_task` without traces): its rows in
    the batch's order, the traced run's traces kept, the numbers as one run each."""
    loops = _loops()
    tasks = loops["dsp as built (16-bit ADC, 12-bit DAC)"][:2] + loops["ideal"][:2]
    tasks[1] = replace(tasks[1], traces=True)
    batched = run_batch(Batch(tuple(tasks)))
    single = [run_task(replace(t, traces=True)) for t in tasks]
    assert [result is not None for _, result in batched] == [False, True, False, False]
    assert [_untimed(r) for r, _ in batched] == [_untimed(r) for r, _ in single]
    alone = run_task(tasks[2])
    assert alone[1] is None and _untimed(alone[0]) == _untimed(single[2][0])


def test_the_compiled_summary_is_numpys_metrics():
    """`laws.result.summary` against `tracking_metrics` (numpy's reductions) on random traces of many lengths and
    windows: the same floats to the bit, the pairwise RMS included; a NaN in the reference propagates as numpy's."""
    rng = np.random.default_rng(7)
    for n in (3, 9, 130, 1000, 4097, 150001):
        t = np.arange(n) * 1e-5
        ref, xm, x = (rng.standard_normal(n) * 1e-6 for _ in range(3))
        u = rng.standard_normal(n)
        for start in (0.0, t[n // 3], t[-1]):
            s = summary(t, ref, xm, x, u, start, {}, np.empty(n))
            m = tracking_metrics(t, ref, ref - xm, start)
            true = tracking_metrics(t, ref, ref - x, start)
            np.testing.assert_array_equal(astuple(s.metrics), astuple(m))         # exact; NaN (a flat window) too
            assert s.true_error_pp == true.error_pp and s.diverged_at is None
    ref[5] = np.nan
    s = summary(t, ref, xm, x, u, 0.0, {}, np.empty(n))
    assert np.isnan(s.metrics.error_pp) and np.isnan(s.metrics.reference_pp)
    assert np.isnan(tracking_metrics(t, ref, ref - xm, 0.0).error_pp)


@dataclass(frozen=True)
class _Overflowing:
    """A reference [m] that jumps to infinity at `at` [s] (hashable, as the experiments' are)."""

    at: float = 0.12

    def __call__(self, t):
        return np.where(np.asarray(t) < self.at, 0.0, np.inf)


@pytest.mark.parametrize("realization", ["ideal", "dsp"])
def test_a_diverged_seed_fails_its_batch_as_its_run_does(realization):
    """A non-finite sample: the batch's `SimulationFailed` names the task and the time, as `run_task`'s."""
    t = np.arange(100) * 1e-5
    x = np.zeros(100)
    x[40] = np.inf
    assert summary(t, x, x, x, x, 0.0, {}, np.empty(100)).diverged_at == t[40]
    loop = "ideal" if realization == "ideal" else "dsp, Tustin, ideal converters"
    tasks = [replace(tk, experiment=replace(tk.experiment, reference=_Overflowing())) for tk in _loops()[loop][:2]]
    with pytest.raises(SimulationFailed, match="diverged") as single:
        run_task(replace(tasks[0], traces=True))
    with pytest.raises(SimulationFailed) as batched:
        run_batch(Batch(tuple(tasks)))
    assert str(batched.value) == str(single.value)
