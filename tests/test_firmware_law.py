"""The firmware law (discrete/firmware.py) and its generated C (`codegen --law firmware`, the default):
bit-exact against each other in closed loop and on replay, the latched fault writing mid-scale, the
bumpless start, no division per sample. Real gcc, real compiles.

Tolerances: the C and the Python firmware law are the same float64 operations in the same order, so
0 differing DAC codes; the fault and start-up codes are exact by construction (mid-scale = 2048).
"""

import re
import subprocess

import numpy as np
import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.discrete import cbuild, firmware
from piezo_smc.discrete.codegen import LawTarget, describe_gains, law_sources
from piezo_smc.discrete.converters import ADC, DAC
from piezo_smc.discrete.law import METHODS
from piezo_smc.discrete.loop import simulate_dsp
from piezo_smc.laws.smc_dob import design
from piezo_smc.plants.pea import PlantParams
from test_codegen import FIG6, _spec

PLANT = PlantParams()
MID = DAC().n_codes // 2


def _laws(method="euler", firmware_law=True):
    """(compiled C law, Python coefficients) of the rule's 10 kHz design for `method`."""
    g = design(PLANT, _spec(method))
    target = LawTarget(g, 1e-4, method, "double", ADC(), DAC(), PLANT.sensor.sensitivity,
                       describe_gains(g, 1e-4, method), firmware_law)
    files = law_sources(target, "test")
    coef = firmware.packed(firmware.coefficients(g, 1e-4, method, ADC(), DAC(), PLANT.sensor.sensitivity))
    return cbuild.compiled(files["piezo_law.h"], files["piezo_law.c"]), coef, files


@pytest.mark.parametrize("method", METHODS)
def test_firmware_c_in_the_loop_gives_the_python_firmware_codes(method):
    r = simulate_dsp(FIG6.reference, FIG6.duration, PLANT, _spec(method), method=method, law="c", firmware=True)
    check = r.metadata["law_check"]
    assert check["closed_loop"]["samples"] == 15000 and r.metadata["firmware"] is True
    assert check["closed_loop"]["differing"] == 0 and check["replay"]["differing"] == 0


def test_codegen_firmware_is_the_default_and_its_check_passes(tmp_path):
    out = tmp_path / "law"
    assert main(["codegen", "--out", str(out), "--method", "tustin"]) == 0
    assert "PIEZO_LAW_FAULT_NOT_FINITE" in (out / "piezo_law.h").read_text()
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "15000 samples; against the Python law (float64) 0 DAC codes differ" in done.stdout


def test_codegen_paper_law_stays_bit_exact(tmp_path):
    out = tmp_path / "law"
    assert main(["codegen", "--out", str(out), "--law", "paper"]) == 0
    assert "PIEZO_LAW_FAULT" not in (out / "piezo_law.h").read_text()
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode == 0 and "(all must match) 0 differ: PASS" in done.stdout, done.stdout


def test_fixed_point_firmware_is_refused_in_one_line(tmp_path, capsys):
    assert main(["codegen", "--out", str(tmp_path / "law"), "--precision", "q15"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--law paper" in err[0]
    assert not (tmp_path / "law").exists()


@pytest.mark.parametrize("method", ["euler", "tustin"])
def test_a_nan_reference_writes_mid_scale_and_latches(method):
    """A NaN x_ref at sample 100: the firmware law writes mid-scale (0 V) from there on, in C and in
    Python alike, and keeps the fault after the reference is sane again; the paper's law writes code 0
    (the negative rail) for good. A fresh state (piezo_law_init) clears it."""
    c_fw, coef, _ = _laws(method)
    c_paper, _, _ = _laws(method, firmware_law=False)
    adc = np.full(400, MID * 16)                          # mid-scale ADC reading: x_m = 0
    x_ref = np.full(400, 1e-6)
    x_ref[100] = np.nan
    codes = c_fw.replay(adc, x_ref)
    assert np.array_equal(codes, firmware.replay(coef, adc, x_ref))
    assert np.all(codes[100:] == MID) and np.any(codes[:100] != MID)
    assert np.all(c_paper.replay(adc, x_ref)[100:] == 0)
    state = firmware.reset()
    for a, x in zip(adc[:101], x_ref[:101]):
        firmware.step(coef, state, a, x)
    assert state[firmware.STATE.index("fault")] == firmware.FAULT_NOT_FINITE
    assert np.array_equal(c_fw.replay(adc[101:], x_ref[101:]), firmware.replay(coef, adc[101:], x_ref[101:]))
    assert c_fw.replay(adc[101:], x_ref[101:])[0] != MID   # a fresh state runs again


@pytest.mark.parametrize("bad", [-1, ADC().n_codes])
def test_an_adc_code_out_of_range_is_a_latched_fault(bad):
    c_fw, coef, _ = _laws()
    adc = np.full(50, MID * 16)
    adc[10] = bad
    x_ref = np.full(50, 1e-6)
    codes = c_fw.replay(adc, x_ref)
    assert np.array_equal(codes, firmware.replay(coef, adc, x_ref))
    assert np.all(codes[10:] == MID) and np.all(codes[:10] != MID)
    state = firmware.reset()
    for a, x in zip(adc[:11], x_ref[:11]):
        firmware.step(coef, state, a, x)
    assert state[firmware.STATE.index("fault")] == firmware.FAULT_ADC_RANGE


def test_the_start_is_bumpless():
    """The stage already at 10 um and the reference there: the firmware law's first code is mid-scale
    (e = 0, every difference 0); the paper's, from zeroed previous samples, kicks: x_m/T^2 into the
    observer, whose forward-Euler output moves one sample later (measured: 36 DAC codes, 0.18 V)."""
    c_fw, coef, _ = _laws()
    c_paper, _, _ = _laws(firmware_law=False)
    x0 = 10e-6
    code = int(round((x0 * PLANT.sensor.sensitivity - ADC().v_min) / ADC().lsb))
    adc, x_ref = np.full(3, code), np.full(3, ADC().value(code) / PLANT.sensor.sensitivity)
    assert list(c_fw.replay(adc, x_ref)) == [MID] * 3 == list(firmware.replay(coef, adc, x_ref))
    assert np.max(np.abs(c_paper.replay(adc, x_ref).astype(int) - MID)) >= 20      # measured: 36 codes at sample 2


@pytest.mark.parametrize("method", METHODS)
def test_no_division_per_sample(method):
    """The TMS320C31 has no divider: the per-sample functions of the firmware C have no '/'."""
    text = re.sub(r"/\*.*?\*/", "", _laws(method)[2]["piezo_law.c"], flags=re.S)
    for name in ("static int32_t dac_code", "int32_t piezo_law_step"):
        body = text[text.index(name):]
        body = body[:body.index("\n}\n")]
        assert "/" not in body, name
