"""The typed rows and variants (compare.cases.rows): names derived from a variant's fields, and summary.json
holding the keys the dict rows held (pinned from a run of the dict-era code, 5cba33f)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.rows import RunRow, Variant
from piezo_smc.compare.report import lawcheck
from piezo_smc.compare.run import budget as bud
from piezo_smc.compare.run import ensemble as ens
from piezo_smc.compare.run.comparison import Plan, _simulate
from piezo_smc.compare.run.executors import LocalExecutor
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

#: A run row's keys in summary.json (the dict rows' of 5cba33f, `compare.run.runner.row`).
RUN_KEYS = ["experiment", "realization", "reference_pp_m", "error_pp_m", "error_pct", "paper_error_pp_m",
            "paper_error_pct", "error_rms_m", "error_max_abs_m", "true_error_pp_m", "seed", "noise_onset_s",
            "startup_s", "duration_s", "wall_s", "solver", "settings"]
STAT_KEYS = ["mean", "std", "se", "min", "max"]
ENSEMBLE_KEYS = ["n", "seeds", "method", "spread", "error_pp_m", "error_pct", "true_error_pp_m"]
#: A control variate's ensemble and statistic keys, in the order of the dict rows (`ensemble.control_variate`).
CV_ENSEMBLE_KEYS = ["n", "seeds", "spread", "ngspice_seeds", "method", "error_pp_m", "error_pct", "true_error_pp_m"]
CV_STAT_KEYS = ["mean", "min", "max", "std", "se", "offset", "ngspice"]
BAND_KEYS = {"delay_samples", "error_pp_m", "error_pp_std_m", "error_pct", "spec", "no_design"}
GAP_KEYS = {"experiment", "circuit_m", "circuit_realization", "steps", "increments_m", "noise_free_m",
            "coefficients_s2"}


def test_a_variant_s_names_come_from_its_fields():
    assert Variant().name("dsp") == Variant().label("dsp") == "dsp"
    assert Variant(best=True).name("dsp") == "dsp-best"
    assert Variant(budget="ideal ADC").label("dsp") == "dsp [ideal ADC]" and Variant(budget="x").name("dsp") == "dsp"
    assert Variant(gap_step="16-bit ADC").label("dsp") == "dsp {gap: 16-bit ADC}"
    assert Variant(frequency_hz=5.0).name("analog") == "analog@5Hz"
    assert Variant(frequency_hz=1.0, sample_rate_hz=10e3).name("dsp") == "dsp@10000Sps"


@pytest.fixture(scope="module")
def simulated():
    """A short fig6 comparison (ideal and DSP, 2 seeds, with the budget and the gap's decomposition)."""
    plan = Plan([EXPERIMENTS["yannier-fig6"]], ["ideal", "dsp"], seeds=2, dsp_seeds=2)
    return _simulate(plan, LocalExecutor(progress=False))


def test_summary_json_keeps_the_dict_rows_keys(simulated):
    main, _, budget, *_, decomposition = simulated
    rows = {r.name: r.to_dict() for r in main}
    assert list(rows) == ["ideal", "dsp", "dsp-best"]
    for name, row in rows.items():
        extra = ["ensemble", "delay_band"] if name == "dsp" else ["ensemble"]
        assert list(row) == RUN_KEYS + extra, name
        assert list(row["ensemble"]) == ENSEMBLE_KEYS and row["ensemble"]["n"] == 2
        assert all(list(row["ensemble"][f]) == STAT_KEYS for f in ("error_pp_m", "error_pct", "true_error_pp_m"))
    assert set(rows["dsp"]["delay_band"]) == BAND_KEYS
    assert rows["dsp-best"]["paper_error_pp_m"] is None and rows["dsp"]["realization"] == "dsp"
    budget_rows = bud.budget_rows(budget)
    assert budget_rows[0].variant == "as built" and budget_rows[0].change_vs_built_m == 0.0
    for r in budget_rows:
        d = r.to_dict()
        keys = (["experiment", "realization", "error_pp_m", "error_pct", "no_design"] if r.run is None
                else RUN_KEYS + (["law_check"] if r.run.law_check else [])) + ["variant", "change_vs_built_m"]
        assert list(d) == keys and d["realization"] == "dsp", d["variant"]
    (c32,) = [r for r in budget_rows if r.variant.startswith("C float32")]
    check = c32.to_dict()["law_check"]                      # one run's check: where the first code differs
    assert list(check) == ["law", "closed_loop", "replay", "error_pp_m", "python_error_pp_m"]
    assert set(check["closed_loop"]) == {"samples", "differing", "max_difference", "first_index"}
    combined = lawcheck.combine([c32.run]).to_dict()         # combined over runs: how many, no index
    assert list(combined) == ["law", "runs", "closed_loop", "replay", "error_pp_m", "python_error_pp_m"]
    assert combined["runs"] == 1 and set(combined["replay"]) == {"samples", "differing", "max_difference"}
    (gap,) = decomposition
    assert set(gap.to_dict()) == GAP_KEYS
    assert all(s is None or set(s) == {"error_pp_m", "std_m", "n"} for s in gap.to_dict()["steps"].values())


def _synthetic(realization: str, seed: int, pp: float) -> RunRow:
    return RunRow(experiment="yannier-fig8", realization=realization, variant=Variant(), reference_pp_m=35.69e-6,
                  error_pp_m=pp, error_pct=100 * pp / 35.69e-6, paper_error_pp_m=50e-9, paper_error_pct=0.14,
                  error_rms_m=pp / 4, error_max_abs_m=pp / 2, true_error_pp_m=pp / 2, seed=seed, noise_onset_s=0.45,
                  startup_s=0.5, duration_s=1.5, wall_s=1.0, solver="", settings={})


def test_the_control_variate_keeps_its_offset_and_ngspice_values():
    ideal = [_synthetic("ideal", s, (48 + s) * 1e-9) for s in (1, 2, 3, 4)]
    analog = [_synthetic("analog", 1, 50.5e-9)]
    row = ens.control_variate(analog, ideal)
    d = row.to_dict()["ensemble"]
    assert list(d) == CV_ENSEMBLE_KEYS and d["ngspice_seeds"] == [1] and d["n"] == 4
    assert all(list(d[f]) == CV_STAT_KEYS for f in ("error_pp_m", "error_pct", "true_error_pp_m"))
    assert d["error_pp_m"]["offset"] == pytest.approx(1.5e-9, abs=1e-18)
    assert row.error_pp_m == pytest.approx(np.mean([49, 50, 51, 52]) * 1e-9 + 1.5e-9, abs=1e-18)
    assert row.ensemble.error_pp_m.ngspice == (50.5e-9,)


def test_a_sweep_row_reads_back_from_its_json():
    """sweep.json's rows come back as the rows written (the report's sweep section reads them)."""
    ideal = [_synthetic("dsp", s, (48 + s) * 1e-9) for s in (1, 2)]
    point = replace(ens.aggregate(ideal, "plain mean of 2 seeds"), variant=Variant(frequency_hz=1.0, sample_rate_hz=20e3))
    d = point.to_dict()
    assert d["realization"] == "dsp@20000Sps" and (d["frequency_hz"], d["sample_rate_hz"]) == (1.0, 20e3)
    assert RunRow.from_dict(d) == point


def test_a_budget_task_carries_its_variant_not_a_label():
    tasks = bud.budget_tasks(PlantParams(), DesignSpec(), ["dsp"], {}, ["yannier-fig6"])
    assert tasks[0].variant == Variant(budget="as built") and tasks[0].key == "yannier-fig6/dsp [as built]"
    assert all(t.variant.budget and not t.variant.gap_step for t in tasks)
