"""The DSP design space (compare.run.dsp_space, compare.report.dsp_space): the second rule picks from the front as
written in docs/dsp.md, the best 10 kHz code is frozen and holds the design rule, its row is in a run's summary."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from piezo_smc.compare.cases.rows import Stat, Variant
from piezo_smc.compare.report.dsp_space import markdown
from piezo_smc.compare.run import dsp_space as ds
from piezo_smc.compare.run.design import _get, _make_key, check_frozen, frozen_keys
from piezo_smc.discrete.platform import DEFAULT_DELAY
from piezo_smc.laws.design_rule import DesignRule, holds
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

from test_report_layout import ensemble_of, row

ROOT = Path(__file__).resolve().parents[1]


def _p(method, w_d, coefficient, noise):
    return ds.Point(method, w_d, coefficient, noise, noise, "M_s = 2.00 at 1 kHz")


def test_the_rule_takes_the_stiffest_point_within_the_noise_cap():
    front = [_p("euler", None, 2e-5, 2e-9), _p("tustin", 6e3, 5e-6, 3e-9), _p("tustin", 20e3, 1.5e-6, 9e-9),
             _p("tustin", 10e3, 5e-6, 2.5e-9)]
    best, met = ds.pick(front, 4e-9)                       # cap 8 nm: the 20 kHz point (9 nm) is out
    assert met and best.differentiator_hz == 10e3          # 5e-6 twice: the quieter
    best, met = ds.pick(front, 4.5e-9)                     # cap 9 nm: 9 nm is within ("does not exceed")
    assert met and best.differentiator_hz == 20e3
    best, met = ds.pick(front, 0.5e-9)                     # none within: the quietest, and said so
    assert not met and best.method == "euler"


def test_the_rules_factor_is_the_design_rules_6_dB():
    """docs/dsp.md states F = 2 as the M_s bound of the design rule; the two must not drift apart."""
    assert ds.NOISE_FACTOR == DesignRule().max_sensitivity
    assert f"F = {ds.NOISE_FACTOR:g} times the circuit's" in (ROOT / "docs" / "dsp.md").read_text()


def test_the_best_code_is_frozen_and_holds_the_rule():
    key = _make_key("dsp", PlantParams(), DesignSpec(differentiator_hz=ds.BEST_DIFFERENTIATOR_HZ), DesignRule(),
                    (10e3, ds.BEST_METHOD, DEFAULT_DELAY))
    stem = next(s for s, k in frozen_keys() if k == key)
    d = _get(key)
    assert d.source.startswith("frozen") and holds(d) and "search bound" not in d.binding
    [(_, passed, why)] = [c for c in check_frozen() if c[0].endswith(f"/{stem}.toml")]
    assert passed, why


@pytest.mark.slow
def test_the_frozen_best_code_is_still_the_rules_pick_from_the_front():
    """The whole front (four Tustin designs searched, ~20 CPU-s uncached): the rule of docs/dsp.md picks the
    design frozen as the best code, and every point's read-out is finite and positive."""
    data = ds.section_data()
    assert (data["best"]["method"], data["best"]["differentiator_hz"]) == (ds.BEST_METHOD, ds.BEST_DIFFERENTIATOR_HZ)
    assert data["met"]
    assert len(data["front"]) == sum(len(v) for v in ds.GRID.values())
    assert all(0 < p["noise_position_rms_m"] < math.inf and 0 < p["error_coefficient_s2"] for p in data["front"])
    text = markdown(data, [])
    assert text.count("(at a search bound)") == sum(p["at_bound"] for p in data["front"])


def test_the_section_flags_a_design_at_a_search_bound_and_names_the_pick():
    plain = lambda p, bound=False: {"method": p.method, "differentiator_hz": p.differentiator_hz,   # noqa: E731
                                    "error_coefficient_s2": p.error_coefficient,
                                    "noise_position_rms_m": p.noise_position_rms,
                                    "noise_measured_rms_m": p.noise_measured_rms, "binding": p.binding,
                                    "at_bound": bound, "source": "searched"}
    front = [_p("tustin", 1.5e3, 1.4e-4, 1.3e-9), _p("tustin", 20e3, 1.5e-6, 4.6e-9)]
    data = {"front": [plain(front[0], True), plain(front[1])], "circuit": plain(_p("circuit", None, 5e-8, 4e-9)),
            "factor": 2.0, "best": plain(front[1]), "met": True, "delay_samples": 0.2}
    rows = [row("yannier-fig8", r, v, variant=Variant(best=best)) for r, v, best in
            (("analog", 50e-9, False), ("dsp", 150e-9, False), ("dsp", 160e-9, True))]
    text = markdown(data, rows)
    assert text.count("(at a search bound)") == 1 and "tustin, w_d 1.5 kHz **(at a search bound)**" in text
    assert "**The best 10 kHz code: tustin, w_d 20 kHz**" in text
    assert "| yannier-fig8 | 50.0 | 150.0 | 160.0 |" in text
    assert "**Where \"best\" is worse:** yannier-fig8 +10.0 nm. That is the best code's noise price" in text
    assert "puts 4.60 nm RMS of sensor noise into the measured error" in text


def test_the_section_says_where_the_best_code_is_worse_and_only_there():
    """fig8 as in docs/dsp.md (159.2 ± 12.9 nm, SE 1.61, against 150.5, SE 0.83): +8.7 nm, 4.8 SE of the
    difference; fig10 (the best code far below) is not named; with no such experiment nothing is said."""
    point = lambda method, w_d, noise: {"method": method, "differentiator_hz": w_d,   # noqa: E731
                                        "error_coefficient_s2": 1e-6, "noise_position_rms_m": noise,
                                        "noise_measured_rms_m": noise, "binding": "", "at_bound": False,
                                        "source": "frozen"}
    data = {"front": [point("euler", None, 5.36e-9), point("tustin", 20e3, 6.49e-9)],
            "circuit": point("circuit", None, 5.99e-9), "factor": 2.0, "best": point("tustin", 20e3, 6.49e-9),
            "met": True, "delay_samples": 0.2}
    ens = lambda mean, se: ensemble_of(64, Stat(mean, se * 8, se, mean, mean))   # noqa: E731
    rows = [row(e, "dsp", m, variant=Variant(best=best), ensemble=ens(m, se)) for e, best, m, se in
            (("yannier-fig8", False, 150.5e-9, 0.83e-9), ("yannier-fig8", True, 159.2e-9, 1.61e-9),
             ("yannier-fig10", False, 1028e-9, 0.96e-9), ("yannier-fig10", True, 277e-9, 3.12e-9))]
    text = markdown(data, rows)
    assert "**Where \"best\" is worse:** yannier-fig8 +8.7 nm (4.8 SE)." in text and "yannier-fig10 +" not in text
    assert "puts 6.49 nm RMS of sensor noise into the measured error against the paper's Euler code's 5.36 nm" in text
    assert "Where \"best\" is worse" not in markdown(data, rows[2:])


@pytest.mark.slow
def test_a_run_has_the_best_codes_row_beside_the_papers(tmp_path):
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--experiments", "yannier-fig6",
                    "--realizations", "dsp", "--seeds", "2", "--dsp-seeds", "2", "--out", str(out), "--quiet"],
                   check=True, capture_output=True, text=True)
    rows = {r["realization"]: r for r in json.loads((out / "summary.json").read_text())["rows"]}
    best, paper = rows[ds.BEST_DSP], rows["dsp"]
    assert best["ensemble"]["n"] == paper["ensemble"]["n"] == 2
    assert best["settings"]["method"] == ds.BEST_METHOD and paper["settings"]["method"] == "euler"
    assert best["settings"]["spec"]["differentiator_hz"] == ds.BEST_DIFFERENTIATOR_HZ
    assert best["settings"]["spec"] != paper["settings"]["spec"]          # its own design, not the Euler code's
    assert paper["paper_error_pp_m"] is not None and best["paper_error_pp_m"] is None   # the paper ran the Euler code


def test_the_front_figure_s_fixed_layout_is_tight_layout_s():
    """On the run's front (the frozen designs' read-outs, rounded; the 1.5 kHz design at a search bound, its
    annotation the longest): `FRONT_LAYOUT` holds the text as tight_layout would."""
    from test_report_figures import _fits_tight_layout
    from piezo_smc.compare.report.dsp_space import _front
    from piezo_smc.compare.report.figures import _pyplot

    def plain(method, w_d, coefficient, noise):
        return {"method": method, "differentiator_hz": w_d, "error_coefficient_s2": coefficient,
                "noise_position_rms_m": noise, "noise_measured_rms_m": noise, "binding": "M_s",
                "at_bound": w_d == 1.5e3, "source": "frozen"}
    front = [plain("euler", None, 1.89e-5, 2.31e-9)] + [plain("tustin", w_d, c, n) for w_d, c, n in
                                                         ((1.5e3, 1.44e-4, 1.30e-9), (3e3, 1.82e-5, 2.24e-9),
                                                          (6e3, 5.11e-6, 2.94e-9), (10e3, 2.70e-6, 3.55e-9),
                                                          (20e3, 1.54e-6, 4.62e-9))]
    data = {"front": front, "circuit": plain("circuit", None, 5.25e-8, 3.96e-9), "factor": 2.0, "best": front[-1],
            "met": True, "delay_samples": DEFAULT_DELAY}
    fig = _front(data)
    problems = _fits_tight_layout(fig)
    _pyplot().close(fig)
    assert not problems, problems
