"""Designs at a search bound are flagged where they appear: the frozen designs' table (compare.report.tables
.designs_markdown) and the gap's coefficients (compare.run.budget.decomposition_rows)."""

import pytest

from piezo_smc.compare.cases.variants import NOISE_FREE, STEPS
from piezo_smc.compare.run.budget import decomposition_rows
from piezo_smc.compare.run.design import _get, at_search_bound, design_text, frozen_keys, frozen_markdown
from piezo_smc.laws.design_rule import BOUNDS
from piezo_smc.plants.pea import PlantParams

from test_report_layout import row


def test_the_designs_at_a_bound_are_flagged_in_the_frozen_table_and_the_others_are_not():
    """The 1-sample Euler design and the front's 1.5 kHz Tustin law have gain_scale at its lower bound."""
    keys = dict(frozen_keys())
    at_bound = ("dsp-10kHz-euler-delay1", "dsp-10kHz-tustin-wd1.5kHz-delay0.2")
    for stem in at_bound:
        d = _get(keys[stem])
        assert at_search_bound(d) == ["gain_scale"] and d.spec.gain_scale == BOUNDS["gain_scale"][0]
    assert at_search_bound(_get(keys["dsp-10kHz-euler-delay0.2"])) == []
    rows = [line for line in frozen_markdown().splitlines() if line.startswith("| ") and "toml" in line]
    flagged = [line for line in rows if "| **gain_scale** |" in line]
    assert sorted(line.split("`")[-2] for line in flagged) == sorted(f"{stem}.toml" for stem in at_bound)
    assert all("| none |" in line for line in rows if line not in flagged)
    note = "gain_scale at its lower bound: the rule's optimum lies beyond it"
    assert note in design_text(_get(keys["dsp-10kHz-euler-delay1"]), PlantParams())
    assert "at its lower bound" not in design_text(_get(keys["dsp-10kHz-euler-delay0.2"]), PlantParams())
    assert "search bound" not in design_text(_get(keys["dsp-10kHz-euler-delay0.2"]), PlantParams())


def test_the_design_text_names_any_other_figure_at_a_bound():
    """A bound other than k's lower one (C = D at 20 kHz, tau at the code's 2/T: docs/design.md, "A stiffer plant",
    k's bound at 1e-6) gets the general line, naming the figures."""
    import dataclasses
    d = _get(dict(frozen_keys())["dsp-10kHz-euler-delay0.2"])
    bounds = "; surface_hz = reaching_hz at its search bound; tau at its search bound"
    at = dataclasses.replace(d, binding=d.binding + bounds)
    text = design_text(at, PlantParams())
    assert "  surface_hz = reaching_hz, tau at the search bound: the bound, not the loop, stops this design" in text
    assert "k -> 0" not in text


def test_the_gaps_coefficients_name_a_loop_whose_design_is_at_a_bound():
    circuit = {"yannier-fig6": row("yannier-fig6", "analog", 5e-8)}
    steps = {("yannier-fig6", s): None for s in STEPS + (NOISE_FREE,)}            # no step designed: not needed here
    coefficients = {"circuit": 5e-8, "the law as Tustin code": 1.5e-6, "the law as built": 1.8e-4}
    [gap] = decomposition_rows(circuit, steps, coefficients,
                               {"circuit": ["tau"], "the law as Tustin code": [], "the law as built": ["gain_scale"]})
    assert list(gap.coefficients_s2) == ["circuit", "the law as Tustin code",
                                         "the law as built (design with gain_scale at its search bound)"]
    assert list(gap.coefficients_s2.values()) == list(coefficients.values())
    [plain] = decomposition_rows(circuit, steps, coefficients)
    assert plain.coefficients_s2 == coefficients


def test_the_reports_dsp_section_says_what_a_flag_means_and_flags_a_pick_at_a_bound():
    """The DSP-design-space section explains "at a search bound" once when a design of its front carries it, and
    flags the best code itself when that is the one at a bound; without a flagged design it says nothing of bounds."""
    from piezo_smc.compare.report.dsp_space import markdown
    point = lambda w_d, bound: {"method": "tustin", "differentiator_hz": w_d, "error_coefficient_s2": 1e-5,  # noqa: E731
                                "noise_position_rms_m": 5e-9, "noise_measured_rms_m": 5e-9, "at_bound": bound,
                                "binding": "gain_scale at its search bound" if bound else "M_s", "source": "searched"}
    data = lambda front, best: {"front": front, "circuit": point(None, False), "factor": 2.0,  # noqa: E731
                                "best": best, "met": True, "delay_samples": 0.2}
    explained = "A design flagged **at a search bound** has a searched figure at its search bound"
    text = markdown(data([point(1.5e3, True), point(20e3, False)], point(20e3, False)), [])
    assert text.count(explained) == 1 and "rule asking for k -> 0" in text
    assert "**The best 10 kHz code: tustin, w_d 20 kHz** (error" in text
    text = markdown(data([point(1.5e3, True)], point(1.5e3, True)), [])
    assert "**The best 10 kHz code: tustin, w_d 1.5 kHz** **(at a search bound)** (error" in text
    assert "search bound" not in markdown(data([point(20e3, False)], point(20e3, False)), [])


def _stiffer(resonance_hz):
    """The default plant with its stage resonance at `resonance_hz` [Hz] (a stiffer flexure at the same mass)."""
    import dataclasses
    p = PlantParams()
    return dataclasses.replace(p, stage=dataclasses.replace(p.stage, resonance_hz=resonance_hz))


def _euler_design(resonance_hz, monkeypatch, k_low=None):
    """The rule on the 10 kHz Euler loop (delay 0.2) of `_stiffer(resonance_hz)`, k's lower bound `k_low` where
    given (docs/design.md, "A stiffer plant", measures its rows with it)."""
    from piezo_smc.discrete.law import SampledLoop
    from piezo_smc.laws import design_rule
    if k_low is not None:
        monkeypatch.setitem(design_rule.BOUNDS, "gain_scale", (k_low, design_rule.BOUNDS["gain_scale"][1]))
    p = _stiffer(resonance_hz)
    return design_rule.choose(SampledLoop(p, 10e3, "euler", 0.2), p)


@pytest.mark.slow
def test_the_k_bound_does_not_shape_the_default_design_and_a_stiffer_stage_runs_k_to_any_bound(monkeypatch):
    """docs/design.md, "A stiffer plant": with k's lower bound 100x lower the default plant's 10 kHz Euler design is
    the frozen one to the last digit (the bound does not bind there); with the stage resonance at 1200 Hz the design
    sits at k = 0.1, flagged, and with the bound 10x lower it sits at the new bound, 2x stiffer: the rule has no
    optimum in k there (its supremum is the limit k -> 0 where the SMC's e'' path vanishes), so no placement of
    the bound makes that design interior."""
    k_low = BOUNDS["gain_scale"][0]
    frozen = _get(dict(frozen_keys())["dsp-10kHz-euler-delay0.2"])
    assert _euler_design(800.0, monkeypatch, k_low=1e-3).spec == frozen.spec
    monkeypatch.undo()
    stiff = _euler_design(1200.0, monkeypatch)
    assert stiff.spec.gain_scale == k_low and "gain_scale" in at_search_bound(stiff)
    assert "gain_scale at its lower bound: the rule's optimum lies beyond it" in design_text(stiff, _stiffer(1200.0))
    relaxed = _euler_design(1200.0, monkeypatch, k_low=k_low / 10)
    assert relaxed.spec.gain_scale == k_low / 10 and "gain_scale" in at_search_bound(relaxed)
    assert relaxed.error_coefficient < stiff.error_coefficient / 2


def test_at_a_search_bound_is_the_rules_two_percent_in_ln_and_knows_the_codes_own_filter_limit():
    """`laws.design_rule.bounds_hit`, the one definition `Design.binding` (and so `at_search_bound`) and the report
    use: a figure within 2 % of its bound in ln is at it (k 0.1002 and 0.102 on the 0.1 bound, not 0.1021 or 0.103);
    a DSP's 1/tau and g are capped at 2/T (`discrete.law.SampledLoop.filter_rate_max`: tau 50 us, g 3183 Hz at
    10 kHz), which a continuous loop's bounds do not have."""
    import dataclasses
    import math
    from piezo_smc.discrete.law import SampledLoop
    from piezo_smc.laws.design_rule import bounds_hit
    from piezo_smc.laws.smc_dob import DesignSpec
    base = _get(dict(frozen_keys())["dsp-10kHz-euler-delay0.2"]).spec
    assert bounds_hit(base) == []
    k_low = BOUNDS["gain_scale"][0]
    for k, hit in ((k_low, True), (1.002 * k_low, True), (1.02 * k_low, True), (1.021 * k_low, False),
                   (1.03 * k_low, False)):
        assert bounds_hit(dataclasses.replace(base, gain_scale=k)) == ([("gain_scale", "lower")] if hit else []), k
    top = SampledLoop(PlantParams(), 10e3).filter_rate_max
    assert top == 2e4
    fast = dataclasses.replace(base, tau=1.01 / top, observer_hz=0.99 * top / (2 * math.pi))
    assert bounds_hit(fast, top) == [("tau", "lower"), ("observer_hz", "upper")]
    assert bounds_hit(fast) == []
    assert bounds_hit(DesignSpec(surface_hz=20e3, reaching_hz=20e3, tau=0.99, observer_hz=1.0, gain_scale=10.0)) == [
        ("surface_hz = reaching_hz", "upper"), ("tau", "upper"), ("observer_hz", "lower"), ("gain_scale", "upper")]
