"""Designs at a search bound are flagged where they appear: the frozen designs' table (compare.report.tables
.designs_markdown) and the gap's coefficients (compare.run.budget.decomposition_rows)."""

from piezo_smc.compare.cases.variants import NOISE_FREE, STEPS
from piezo_smc.compare.run.budget import decomposition_rows
from piezo_smc.compare.run.design import _get, at_search_bound, frozen_keys, frozen_markdown
from piezo_smc.laws.design_rule import BOUNDS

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
