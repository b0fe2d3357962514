"""The DSP/analog gap taken apart (compare.run.budget.decomposition_*, compare.report.sections): the delayed continuous loop, each
step designed by the rule, paired ensembles, a band point without a design reported and not fatal."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.references import Sine
from piezo_smc.compare.cases.rows import GapRow, GapStep
from piezo_smc.compare.cases.variants import STEPS
from piezo_smc.compare.report.sections import decomposition_markdown
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.design import analog_design, design_for, read_frozen, FROZEN_DIR
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.discrete.platform import HOLD_AND_DELAY, hold_and_delay
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.ideal import IDEAL_STEP, simulate_ideal
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

ROOT = Path(__file__).resolve().parents[1]
QUIET = PlantParams(sensor=PlantParams().sensor.__class__(noise_rms=0.0))


def test_hold_and_delay_is_half_a_sample_plus_the_compute_delay():
    assert HOLD_AND_DELAY == pytest.approx(70e-6, abs=1e-12)
    assert hold_and_delay(20e3, 0.2) == pytest.approx(35e-6, abs=1e-12)
    assert math.isclose(hold_and_delay(7e3, 0.3) / IDEAL_STEP, round(hold_and_delay(7e3, 0.3) / IDEAL_STEP))


def test_a_one_step_delay_changes_the_noise_free_sine_by_under_a_nanometre():
    ref = Sine(pp=35.69e-6, f=1.0)
    spec = analog_design(PlantParams(), DesignSpec(), DesignRule()).spec
    a = simulate_ideal(ref, 1.5, QUIET, spec)
    b = simulate_ideal(ref, 1.5, QUIET, spec, loop_delay=IDEAL_STEP)
    assert np.max(np.abs(a.position - b.position)) < 1e-9
    with pytest.raises(ValueError, match="loop_delay"):
        simulate_ideal(ref, 0.1, QUIET, spec, loop_delay=7e-6)


def test_the_circuits_gains_lose_the_loop_behind_the_dsps_delay_and_the_rules_own_keep_it():
    """Physics the rule predicts: the circuit's design has no room for 70 us of delay (its crossover is
    2.4 kHz: 60 deg of lag there); the delayed loop's own design tracks the sine."""
    ref = Sine(pp=35.69e-6, f=1.0)
    circuit = analog_design(PlantParams(), DesignSpec(), DesignRule()).spec
    own = design_for("ideal", PlantParams(), DesignSpec(), DesignRule(), {"loop_delay": HOLD_AND_DELAY}).spec
    assert own == DesignSpec(**read_frozen(FROZEN_DIR / "continuous-delay70us.toml")["spec"])
    lost = simulate_ideal(ref, 0.3, QUIET, circuit, loop_delay=HOLD_AND_DELAY)
    kept = simulate_ideal(ref, 1.5, QUIET, own, loop_delay=HOLD_AND_DELAY)
    finite = np.isfinite(lost.error)
    assert not finite.all() or np.ptp(lost.error) > 35.69e-6          # diverged: error beyond the reference
    tail = kept.time > 0.5
    assert np.ptp(kept.error[tail]) < 0.05 * 35.69e-6


def test_the_chain_ends_at_the_dsp_as_built_and_its_increments_add_up():
    plan = Plan([EXPERIMENTS["yannier-fig6"]], ["ideal", "dsp"], seeds=2, dsp_seeds=2)
    main, *_, decomposition = _simulate(plan, LocalExecutor(progress=False))
    [row] = decomposition
    dsp = next(r for r in main if r.name == "dsp")
    ideal = next(r for r in main if r.name == "ideal")
    assert row.steps[STEPS[-1]].error_pp_m == dsp.error_pp_m       # the same seeds, paired
    assert row.circuit_m == ideal.error_pp_m
    total = sum(row.increments_m.values())
    assert total == pytest.approx(dsp.error_pp_m - ideal.error_pp_m, abs=1e-15)
    assert row.steps[STEPS[0]].n == 2
    c = row.coefficients_s2
    frozen = {f: read_frozen(FROZEN_DIR / f"{f}.toml")["search"]["error_coefficient"]
              for f in ("analog-tl07x", "continuous-delay70us", "dsp-10kHz-tustin-delay0.2", "dsp-10kHz-euler-delay0.2")}
    assert [f"{v:.4g}" for v in c.values()] == [f"{v:.4g}" for v in frozen.values()]
    text = decomposition_markdown(decomposition)
    assert "## Why the DSP is worse, taken apart" in text and "yannier-fig6 " in text


@pytest.mark.slow
def test_a_band_point_without_a_design_is_named_in_its_row_and_the_run_goes_on(tmp_path):
    """A stiffer stage (resonance 1600 Hz): no DSP design holds M_s <= 2 at one sample of delay; the run
    exits 0 and the row says so (it used to abort with exit 2)."""
    params = tmp_path / "stiff.toml"
    params.write_text("[stage]\nresonance_hz = 1600\n")
    out = subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--params", str(params),
                          "--realizations", "ideal,dsp", "--experiments", "yannier-fig8", "--seeds", "2",
                          "--out", str(tmp_path / "res"), "--quiet"], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "res" / "summary.json").read_text())
    band = next(r for r in summary["rows"] if r["realization"] == "dsp")["delay_band"]
    assert band["error_pp_m"][-1] is None and "compute delay 1 samples" in band["no_design"]["1"]
    assert "no design at 1 sample" in (tmp_path / "res" / "summary.md").read_text()


def _fig8_row():
    """A decomposition row with the increments of yannier-fig8 (run of 2026-12-22, 8 seeds) [m]."""
    chain = dict(zip(STEPS, (59.2e-9, 159.8e-9, 98.4e-9, 99.1e-9, 154.7e-9)))
    values = [50.2e-9, *chain.values()]
    return GapRow(experiment="yannier-fig8", circuit_m=50.2e-9, circuit_realization="analog",
                  steps={s: GapStep(v, 1e-9, 8) for s, v in chain.items()},
                  increments_m={s: b - a for s, a, b in zip(STEPS, values, values[1:])}, noise_free_m=132.7e-9,
                  coefficients_s2={"circuit": 5.245e-8, "continuous law behind the hold + delay": 1.672e-6,
                                   "the law as Tustin code": 1.543e-6, "the law as built": 1.887e-5})


def test_the_headline_takes_the_direct_path_and_labels_the_detours():
    """fig8's largest chain step is the Tustin detour (+101 nm), a loop the DSP does not run; the headline
    names the largest step of the direct path (circuit -> the paper's law -> ADC -> DAC), the DAC's."""
    from piezo_smc.compare.cases.variants import DETOURS, DIRECT
    from piezo_smc.compare.report.sections import direct_increments, headline
    row = _fig8_row()
    direct = direct_increments(row)
    assert list(direct) == list(DIRECT)
    assert sum(direct.values()) == pytest.approx(row.steps[STEPS[-1]].error_pp_m - row.circuit_m, abs=1e-15)
    assert direct[DIRECT[0]] == pytest.approx(48.2e-9, abs=1e-12)
    text = headline([row])
    assert "yannier-fig8: 12-bit DAC, +56 nm (whole gap +104 nm)" in text
    assert not any(f"yannier-fig8: {d}" in text for d in DETOURS)
    table = decomposition_markdown([row])
    assert all(f"{d} (detour)" in table for d in DETOURS)
