"""`piezo_smc.run` makes the checks `piezo-smc run` makes before it simulates (`compare.run.preflight.check_run`):
a script gets the same refusal as the command line, a `ValueError` naming the parameter and the fix, before
anything is written; ``check=False`` skips the reach and pole checks (not the circuit's buildability)."""

import json

import pytest

import piezo_smc as ps
from piezo_smc.plants.pea import stroke

#: A sine wider than the stage reaches at the amplifier rails (its stroke, hysteresis included).
LOW, HIGH = stroke(ps.PlantParams())
WIDE = ps.Sine(pp=1.5 * (HIGH - LOW), f=5)
#: Gains the rule would never give: the continuous loops' linearized poles are unstable with them
#: (tests/test_reliability_inputs.py refuses the same figure on the command line).
UNSTABLE = ps.DesignSpec(gain_scale=50)


def test_a_reference_beyond_the_stroke_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "r"
    with pytest.raises(ValueError, match=r"custom spans .* wider than .* amplifier rails .*lower its pp to at most "
                                         r".*run\(\.\.\., check=False\)"):
        ps.run(out, experiments=[WIDE], realizations=["ideal"], budget=False)
    assert not out.exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize("realizations, says", [(["ideal"], r"the ideal loop is unstable .*Re s = \+"),
                                                (["dsp"], r"the DSP loop is unstable at the default 10000 Hz")])
def test_fixed_gains_that_cannot_work_are_refused_naming_the_figure(tmp_path, realizations, says):
    with pytest.raises(ValueError, match=says + r".*design\.gain_scale = 50.*check=False"):
        ps.run(tmp_path / "r", experiments=["yannier-fig6"], realizations=realizations, base=UNSTABLE,
               fixed_gains=True, budget=False)
    assert not (tmp_path / "r").exists()


def test_a_circuit_that_cannot_be_built_is_refused_even_with_check_false(tmp_path):
    with pytest.raises(ValueError, match=r"analog circuit cannot be built.*design\.differentiator_hz = 1e\+09"):
        ps.run(tmp_path / "r", experiments=["yannier-fig6"], realizations=["analog"],
               base=ps.DesignSpec(differentiator_hz=1e9), check=False)


def test_check_false_runs_the_reference_the_check_refuses(tmp_path):
    """The way out the message names works: the wide sine runs and the stage, held by the rails, misses it. The
    pp error is at least the reference's span less the position's (ptp(r - x) >= ptp(r) - ptp(x)), and a 5 Hz
    cycle carries the stage a few um past the slow stroke's ends (tests/test_api.py: ~1.07 x), so at least
    1.5 - 1.25 stroke."""
    out = tmp_path / "r"
    ps.run(out, experiments=[WIDE], realizations=["ideal"], budget=False, options=ps.RunOptions(seeds=1),
           check=False)
    (row,) = [r for r in json.loads((out / "summary.json").read_text())["rows"] if r["realization"] == "ideal"]
    assert row["error_pp_m"] >= WIDE.pp - 1.25 * (HIGH - LOW)
