"""CI checks on the comparison's findings that the frozen predictions (test_predictions.py) do not cover.

- the DSP is worse than the analog circuit at equal amplitude, because of its design: on the
  same seeds, the DSP's ensemble mean is above the ideal loop's (the circuit's design, which
  the circuit follows to ~1 nm) on every sine, and the circuit's design is unstable as 10 kHz code;
- the same seed gives the same numbers, run to run;
- calibration: the ideal stand-in lands near the frozen value; the DSP and unreachable targets
  are refused.
"""

import dataclasses

import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.ensemble import seeded
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.compare.run.runner import Task, run_task


@pytest.mark.slow
def test_dsp_worse_than_the_circuits_design_on_every_sine():
    plan = Plan([EXPERIMENTS[n] for n in ("yannier-fig6", "yannier-fig7", "yannier-fig8")], ["ideal", "dsp"],
                budget=False, seeds=4)
    rows = _simulate(plan, LocalExecutor(progress=False))[0]
    by = {(r.experiment, r.name): r for r in rows}
    for name in ("yannier-fig6", "yannier-fig7", "yannier-fig8"):
        ideal, dsp = by[name, "ideal"].ensemble.error_pp_m, by[name, "dsp"].ensemble.error_pp_m
        assert dsp.min > ideal.max, name           # not an overlap of spreads: a clear gap


def test_same_seed_same_numbers():
    task = seeded(Task(dataclasses.replace(EXPERIMENTS["yannier-fig6"], duration=0.6, startup=0.5), "dsp"), 3)
    a, _ = run_task(task)
    b, _ = run_task(task)
    assert a.error_pp_m == b.error_pp_m and a.seed == 3


@pytest.mark.slow
def test_calibration_on_the_ideal_stand_in_lands_near_the_frozen_value():
    """The ideal loop sits ~0.4-1 nm below the circuit, so its noise lands a few % above the frozen value."""
    from piezo_smc.compare.run.calibration import calibrate
    from piezo_smc.plants.pea import PlantParams
    value = calibrate(realization="ideal", tolerance=0.5e-9, seeds=4, report=lambda line: None)
    frozen = PlantParams().sensor.noise_rms
    assert frozen * 0.97 <= value < 1.10 * frozen


def test_calibration_refuses_the_dsp_and_unreachable_targets():
    from piezo_smc.compare.run.calibration import CalibrationFailed, calibrate
    from piezo_smc.support.config import ParameterError
    with pytest.raises(ParameterError, match="calibrate on one of analog, ideal"):
        calibrate(realization="dsp")
    with pytest.raises(CalibrationFailed, match="cannot reach it by noise alone"):
        calibrate(realization="ideal", bracket=(0.0, 1e-9), seeds=2, report=lambda line: None)


def test_a_design_at_a_search_bound_is_flagged_where_its_row_shows():
    """The 1-sample-delay DSP design has k (gain_scale) at its search bound 0.1: the band's cell says so, computed
    from `laws.design_rule.BOUNDS`; the default design (k 0.2438) is not flagged."""
    from piezo_smc.compare.cases.rows import BudgetRow, DelayBand
    from piezo_smc.compare.report.findings import markdown_table, search_bounds_hit
    from piezo_smc.compare.report.sections import budget_markdown
    from piezo_smc.compare.run.design import FROZEN_DIR, read_frozen
    from piezo_smc.laws.design_rule import BOUNDS
    spec = {d: read_frozen(FROZEN_DIR / f"dsp-10kHz-euler-delay{d:g}.toml")["spec"] for d in (0, 0.2, 0.5, 1)}
    assert search_bounds_hit(spec[1]) == [f"gain_scale {BOUNDS['gain_scale'][0]:g} at its lower bound"]
    assert [search_bounds_hit(spec[d]) for d in (0, 0.2, 0.5)] == [[], [], []]
    from test_report_layout import row as run_row
    band = DelayBand((0.0, 0.2, 0.5, 1.0), (79e-9, 86e-9, 101e-9, 146e-9), (None,) * 4, (None,) * 4,
                     tuple(spec[d] for d in (0, 0.2, 0.5, 1)))
    row = dataclasses.replace(run_row("yannier-fig6", "dsp", 86e-9, 4.5e-6, delay_band=band),
                              settings={"spec": spec[0.2]})
    text = markdown_table([row])
    assert "79.0..146.0 nm over 0..1 sample; at 1 sample the design at a search bound: gain_scale 0.1" in text
    assert text.count("search bound") == 1
    budget = budget_markdown([BudgetRow("yannier-fig6", "dsp", "delay 1 (re-designed)",
                                        dataclasses.replace(row, settings={"spec": spec[1]}), 60e-9)])
    assert "delay 1 (re-designed) (design at a search bound: gain_scale 0.1 at its lower bound)" in budget


def test_a_main_row_whose_design_is_at_a_bound_is_flagged_in_the_headline_by_the_rules_own_test():
    """A stiffer plant's DSP row (its design at k's lower bound) is flagged in the main table, with a footnote
    naming the design; the test is the rule's (`laws.design_rule.bounds_hit`: 2 % in ln), so k 0.1002 and 0.102 on
    the 0.1 bound are flagged and 0.103 is not, and a DSP's tau at its code's 2/T limit (50 us at 10 kHz) is flagged
    while the same tau on a continuous loop is not."""
    from piezo_smc.compare.report.findings import bounds_footnote, headline_table, search_bounds_hit
    from piezo_smc.compare.run.design import FROZEN_DIR, read_frozen
    from test_report_layout import row as run_row
    spec = read_frozen(FROZEN_DIR / "dsp-10kHz-euler-delay0.2.toml")["spec"]
    assert search_bounds_hit(spec | {"gain_scale": 0.1002}, 10e3) == ["gain_scale 0.1002 at its lower bound"]
    assert search_bounds_hit(spec | {"gain_scale": 0.102}) == ["gain_scale 0.102 at its lower bound"]
    assert search_bounds_hit(spec | {"gain_scale": 0.103}, 10e3) == []
    assert search_bounds_hit(spec | {"tau": 50.5e-6}, 10e3) == ["tau 5.05e-05 at its lower bound"]
    assert search_bounds_hit(spec | {"tau": 50.5e-6}) == []
    settings = {"spec": spec | {"gain_scale": 0.1}, "sample_rate_hz": 10e3}
    rows = [run_row("yannier-fig6", "analog", 9e-9, 4.5e-6),
            dataclasses.replace(run_row("yannier-fig6", "dsp", 86e-9, 4.5e-6), settings=settings),
            dataclasses.replace(run_row("yannier-fig8", "dsp", 150e-9, 35.69e-6), settings=settings)]
    text = headline_table(rows)
    flagged = [line for line in text.splitlines() if "(**at a search bound**)" in line]
    assert [line.split(" | ")[0] for line in flagged] == ["| yannier-fig6", "| yannier-fig8"]
    assert "**at a search bound**: the design has a searched figure at a bound" in text
    assert text.endswith("dsp (yannier-fig6, yannier-fig8): gain_scale 0.1 at its lower bound.\n")
    assert bounds_footnote(rows, flag="(bound)").startswith("(bound): the design has a searched figure")
    assert "search bound" not in headline_table([rows[0], dataclasses.replace(rows[1], settings={"spec": spec})])
    from piezo_smc.compare.report.findings import agreement_markdown
    paper = dataclasses.replace(rows[1], paper_error_pp_m=110e-9, paper_error_pct=2.5)
    assert "| yannier-fig6 | dsp (**at a search bound**) | 110.0 |" in agreement_markdown([paper])


def test_the_terminal_table_flags_a_row_whose_design_is_at_a_bound():
    """The table `run` prints marks the stiffer plant's DSP cell "(bound)" and ends with the footnote; a row
    whose design binds nothing gets neither."""
    from piezo_smc.compare.report.build import terminal_summary
    from piezo_smc.compare.run.design import FROZEN_DIR, read_frozen
    from test_report_layout import row as run_row
    spec = read_frozen(FROZEN_DIR / "dsp-10kHz-euler-delay0.2.toml")["spec"]
    dsp = run_row("yannier-fig6", "dsp", 86e-9, 4.5e-6)
    bound = dataclasses.replace(dsp, settings={"spec": spec | {"gain_scale": 0.1}, "sample_rate_hz": 10e3})
    text = terminal_summary([run_row("yannier-fig6", "analog", 9e-9, 4.5e-6), bound])
    [line] = [ln for ln in text.splitlines() if ln.startswith("yannier-fig6")]
    assert "86.0 (bound)" in line
    assert "(bound): the design has a searched figure at a bound" in text and "gain_scale 0.1 at its lower bound" in text
    plain = terminal_summary([dataclasses.replace(dsp, settings={"spec": spec, "sample_rate_hz": 10e3})])
    assert "bound" not in plain
