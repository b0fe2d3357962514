"""The design rule: one rule, each realization's own loop, binding constraints that hold."""

import json
import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from piezo_smc.circuits.loop_model import analog_loop
from piezo_smc.compare.run.design import analog_design, dsp_design
from piezo_smc.discrete.platform import DEFAULT_DELAY, DS1102Timing
from piezo_smc.laws.design_rule import ContinuousLoop, DesignRule, assess, case_margins, cases, design_rule
from piezo_smc.laws.smc_dob import DesignSpec, design, loop_poles, polyadd
from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams

PLANT, SPEC, RULE = PlantParams(), DesignSpec(), DesignRule()
ANALOG = analog_design(PLANT, SPEC, RULE)
DSP = dsp_design(PLANT, SPEC, RULE)


def _bolder(spec: DesignSpec, factor: float) -> DesignSpec:
    """Every searched figure `factor` x more aggressive (C, D, g, 1/tau, k): more stiffness."""
    return replace(spec, surface_hz=spec.surface_hz * factor, reaching_hz=spec.reaching_hz * factor,
                   tau=spec.tau / factor, observer_hz=spec.observer_hz * factor, gain_scale=spec.gain_scale * factor)


@pytest.mark.parametrize("d, model", [(ANALOG, analog_loop(PLANT)), (DSP, None)])
def test_binding_constraint_holds_and_binds(d, model):
    """Every case stable with M_s <= 2 (to 0.5 %), one case at the bound, and 2 % bolder breaks it."""
    assert len(d.margins) == 6
    assert all(c.stable and c.sensitivity_peak <= RULE.max_sensitivity * 1.005 for c in d.margins)
    assert max(c.sensitivity_peak for c in d.margins) >= RULE.max_sensitivity * 0.98
    assert "M_s = 2.00" in d.binding
    if model is not None:
        worse = assess(model, PLANT, _bolder(d.spec, 1.02), RULE)
        assert max(c.sensitivity_peak for c in worse) > RULE.max_sensitivity


@pytest.mark.slow
def test_dsp_design_is_the_sampled_loops_own():
    """Same rule, each loop: at 10 kHz with the DS1102 delay the DSP's error coefficient is >100x the circuit's,
    and it grows with the compute delay (0 < 0.22 < 0.5 < 1 sample)."""
    assert DSP.error_coefficient > 100 * ANALOG.error_coefficient
    e = [dsp_design(PLANT, SPEC, RULE, delay=x).error_coefficient for x in (0.0, DEFAULT_DELAY, 0.5, 1.0)]
    assert e == sorted(e)
    # the circuit's design is unstable as 10 kHz code
    from piezo_smc.discrete.law import is_stable
    assert not is_stable(PLANT, ANALOG.spec, 10e3, "euler", DEFAULT_DELAY)


def test_continuous_loop_poles_equal_state_space_interconnect():
    """The rule's polynomial path of the ideal law equals `laws.smc_dob.loop_poles` (python-control)."""
    model = ContinuousLoop(PLANT)
    g = design(PLANT, ANALOG.spec)
    for a in (0.0, PLANT.stage.bw_alpha):
        Nl, Dl, extra = model.law(g)
        Np, Dp = model.plant(a, 1.0)
        ours = np.concatenate([np.roots(polyadd(np.convolve(Dp, Dl), -np.convolve(Np, Nl))), extra])
        ref = loop_poles(PLANT, g, a)
        for p in ref:
            assert np.min(np.abs(ours - p)) < 1e-6 * max(1.0, abs(p))


def test_circuit_model_is_the_law_plus_its_poles():
    """The circuit's loop lags the law's: its M_s is higher on the same gains (by < 20 %: its poles matter)."""
    law, circuit = ContinuousLoop(PLANT), analog_loop(PLANT)
    g = design(PLANT, ANALOG.spec)
    for a, k in cases(PLANT, RULE):
        m_law = case_margins(law, g, a, k).sensitivity_peak
        m_circuit = case_margins(circuit, g, a, k).sensitivity_peak
        assert m_law < m_circuit < 1.2 * m_law


@pytest.mark.slow
def test_rule_reads_no_experiment():
    """The rule gets the plant and its two constants only: designing imports no experiment or reference."""
    code = ("import sys; from piezo_smc.compare.run.design import analog_design, dsp_design; "
            "from piezo_smc.laws.design_rule import DesignRule; from piezo_smc.laws.smc_dob import DesignSpec; "
            "from piezo_smc.plants.pea import PlantParams; p = PlantParams(); "
            "analog_design(p, DesignSpec(), DesignRule()); dsp_design(p, DesignSpec(), DesignRule()); "
            "bad = [m for m in ('piezo_smc.compare.cases.experiments', 'piezo_smc.compare.cases.references', 'piezo_smc.compare.run.comparison') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    env = {**os.environ, "PIEZO_SMC_CACHE": "off"}          # the search itself, not a cached design
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
def test_a_cached_design_is_the_searched_one_and_its_key_is_complete(tmp_path, monkeypatch):
    """A design that is not frozen (another plant) is searched once and cached as JSON; the key holds the
    plant, the rule and the code; a damaged entry is searched again and rewritten."""
    import piezo_smc.compare.run.design as dz
    plant = replace(PLANT, stage=replace(PLANT.stage, resonance_hz=PLANT.stage.resonance_hz * 1.01))
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    key = dz._key("dsp", plant, SPEC, RULE, {})
    searched = dz._get(key)
    assert searched.source == "searched"
    [entry] = list((tmp_path / "designs").glob("*.json"))
    assert entry.suffix == ".json" and json.loads(entry.read_text())["schema"] == dz.SCHEMA
    monkeypatch.setattr(dz, "_DESIGNS", {})
    assert dz._loaded(key) == searched and dz._get(key) == searched
    assert dz._loaded(dz._key("dsp", plant, SPEC, DesignRule(max_sensitivity=2.1), {})) is None
    assert dz._loaded(dz._key("dsp", PLANT, SPEC, RULE, {})) is None
    monkeypatch.setattr(dz, "code_digest", lambda: "another version of the code")
    assert dz._loaded(key) is None
    monkeypatch.undo()
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(tmp_path))
    monkeypatch.setattr(dz, "_DESIGNS", {})
    entry.write_bytes(b"not json")
    assert dz._get(key) == searched and dz._loaded(key) == searched
    monkeypatch.setenv("PIEZO_SMC_CACHE", "off")
    assert dz.cache_dir() is None


@pytest.mark.slow
def test_rule_constants_move_the_design_monotonically():
    """A looser M_s bound or less headroom buys stiffness; the rule is not tuned to one value."""
    loose = analog_design(PLANT, SPEC, DesignRule(max_sensitivity=2.5))
    tight = analog_design(PLANT, SPEC, DesignRule(gain_headroom=1.5))
    assert loose.error_coefficient < ANALOG.error_coefficient < tight.error_coefficient


def test_bad_rule_constants():
    with pytest.raises(ParameterError, match="rule.max_sensitivity"):
        DesignRule(max_sensitivity=1.0)
    with pytest.raises(ParameterError, match="rule.gain_headroom"):
        design_rule({"gain_headroom": 0.5})


def test_ds1102_delay_is_its_latency_over_the_period():
    t = DS1102Timing()
    assert DEFAULT_DELAY == pytest.approx(t.latency_s * 1e4, abs=0.05)     # to the 10 us plant sub-step
    assert 0 < DEFAULT_DELAY < 1 and math.isclose(t.instruction_s, 50e-9)
