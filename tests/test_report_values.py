"""Values in the report: ensembles as mean ± sigma, the delay band, the honest ratios, and
verdicts computed from the rows and the stated tolerance."""

from __future__ import annotations

from dataclasses import replace

import pytest

from piezo_smc.compare.cases.rows import DelayBand, Ensemble, Stat

from piezo_smc.compare.report.findings import (AGREEMENT_FACTOR, agreement, dsp_over_analog, markdown_table, paper_headline,
                                               ratio_markdown)
from piezo_smc.compare.report.tables import delay_band, pct, spread

from test_report_layout import row, yannier_rows


def ensemble(mean_m: float, std_m: float, ref_pp: float, n: int = 8) -> Ensemble:
    stats = Stat(mean_m, std_m, None, mean_m - 2 * std_m, mean_m + 2 * std_m)
    scale = 100 / ref_pp
    pct_stats = Stat(mean_m * scale, std_m * scale, None, (mean_m - 2 * std_m) * scale, (mean_m + 2 * std_m) * scale)
    return Ensemble(n, tuple(range(1, n + 1)), "ideal-loop control variate", "+-1 sigma", stats, pct_stats, stats)


def test_ensemble_cells_read_mean_plus_minus_sigma():
    r = row("yannier-fig8", "analog", 50e-9, 35.69e-6, ensemble=ensemble(50e-9, 1.5e-9, 35.69e-6))
    assert spread(r, "error_pp_m", 1e9, 1) == "50.0 ± 1.5"
    assert spread(r, "error_pp_m", 1e9, 1, extremes=True) == "50.0 ± 1.5 (47.0..53.0)"
    assert spread(row("yannier-fig8", "analog", 50e-9), "error_pp_m", 1e9, 1) == "50.0"     # no ensemble: plain
    table = markdown_table([r])
    assert "| 50.0 ± 1.5 | 0.140 ± 0.004 |" in table


def test_delay_band_over_zero_to_one_sample():
    r = row("yannier-fig6", "dsp", 104e-9, delay_band=DelayBand((0, 0.25, 0.5, 1.0), (70.6e-9, 80e-9, 90e-9, 104.1e-9),
                                                                (None,) * 4, (1.57, 1.8, 2.0, 2.31), (None,) * 4))
    assert delay_band(r) == "70.6..104.1 nm over 0..1 sample"
    assert "70.6..104.1 nm over 0..1 sample" in markdown_table([r])
    assert "delay band" not in markdown_table([row("yannier-fig6", "dsp", 104e-9)])     # absent: no column


def test_percentages_keep_three_digits_without_a_bare_point():
    assert [pct(v) for v in (201.0, 0.5, 2.5, 1.0e4)] == ["201", "0.500", "2.50", "1.00e+04"]


def test_the_paper_s_headline_ratio_rounded_and_unrounded():
    rounded, unrounded = paper_headline()
    assert rounded == pytest.approx(2.5 / 0.14) and f"{rounded:.1f}" == "17.9"
    assert unrounded == pytest.approx((110 / 4.5) / (50 / 35.69), rel=1e-12) and f"{unrounded:.2f}" == "17.45"


def test_ratios_equal_amplitude_first_and_the_cross_ratio_marked_calibrated():
    text = ratio_markdown(yannier_rows())
    lines = [line for line in text.splitlines() if line.startswith("| DSP")]
    assert lines[0].startswith("| DSP % / analog % at equal reference, yannier-fig6")
    assert "17.9" in lines[-1] and "17.45 unrounded" in lines[-1] and "(denominator calibrated)" in lines[-1]
    # 104 nm at 4.5 um over 50 nm at 35.69 um
    assert f"{(104 / 4.5) / (50 / 35.69):.1f} (denominator calibrated)" in lines[-1]


def test_ratio_spread_propagates_both_ensembles():
    rows = [r if (r.experiment, r.realization) not in {("yannier-fig6", "dsp"), ("yannier-fig6", "analog")} else
            replace(r, ensemble=ensemble(r.error_pp_m, 0.1 * r.error_pp_m, r.reference_pp_m)) for r in yannier_rows()]
    ratio, sigma = dsp_over_analog(rows, "yannier-fig6")
    assert ratio == pytest.approx(104 / 60) and sigma == pytest.approx(ratio * 0.1 * 2 ** 0.5)
    assert "one sigma" in ratio_markdown(rows)


@pytest.mark.parametrize("ratio, within", [(1.0, True), (AGREEMENT_FACTOR, True), (1.52, False),
                                           (1 / AGREEMENT_FACTOR, True), (0.6, False), (3.4, False)])
def test_within_the_stated_tolerance(ratio, within):
    r = row("yannier-fig10", "analog", ratio * 54e-9, 35.6e-6)
    (found,) = agreement([r])
    assert found.within is within and found.role == "prediction"


def test_the_calibrated_row_is_not_counted_as_a_prediction():
    r = row("yannier-fig8", "analog", 50e-9, 35.69e-6)
    assert agreement([r])[0].role == "calibration"
    assert agreement([r], calibrated=False)[0].role == "prediction"      # a --params run: all predictions


def test_a_one_run_ensemble_prints_plain():
    """A noise-free run is an "ensemble" of one: no "± 0.0"."""
    r = row("yannier-fig8", "analog", 50e-9, 35.69e-6, ensemble=ensemble(50e-9, 0.0, 35.69e-6, n=1))
    assert spread(r, "error_pp_m", 1e9, 1) == "50.0" and "±" not in markdown_table([r])


def test_a_small_sigma_gets_the_digits_to_show():
    """fig11's DSP: 21.87 % ± 0.043 reads "21.87 ± 0.04", not "21.9 ± 0.0"; 0.140 ± 0.004 keeps its digits."""
    from piezo_smc.compare.report.findings import pct_spread
    r = row("yannier-fig11", "dsp", 4745.2e-9, 21.7e-6, ensemble=ensemble(4745.2e-9, 9.4e-9, 21.7e-6))
    assert pct_spread(r) == "21.87 ± 0.04"
    r = row("yannier-fig8", "analog", 50e-9, 35.69e-6, ensemble=ensemble(50e-9, 1.5e-9, 35.69e-6))
    assert pct_spread(r) == "0.140 ± 0.004"
