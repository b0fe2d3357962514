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
from piezo_smc.discrete.codegen import CFLAGS, PRECISIONS, LawTarget, describe_gains, law_sources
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


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("method", METHODS)
def test_the_firmware_law_compiles_without_warnings_and_calls_nothing(tmp_path, method, precision):
    """As the paper's law (test_codegen): -Wall -Wextra -pedantic -Werror, no undefined symbol."""
    g = design(PLANT, _spec(method))
    target = LawTarget(g, 1e-4, method, precision, ADC(), DAC(), PLANT.sensor.sensitivity,
                       describe_gains(g, 1e-4, method), True)
    for name, text in law_sources(target, "test").items():
        (tmp_path / name).write_text(text)
    obj = tmp_path / "piezo_law.o"
    done = subprocess.run(["gcc", *CFLAGS.split(), "-Werror", "-c", "piezo_law.c", "-o", str(obj)], cwd=tmp_path,
                          capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, done.stderr
    assert subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split() == []


@pytest.mark.parametrize("precision", ["q15", "q31"])
def test_fixed_point_firmware_checks_its_own_codes_and_latches_a_fault(tmp_path, precision):
    """`codegen --precision q15|q31` writes the firmware law too (no Python twin: the check compares the law's
    own codes, as for the paper's fixed-point law); an ADC code out of range latches mid-scale."""
    out = tmp_path / precision
    assert main(["codegen", "--out", str(out), "--precision", precision]) == 0
    done = subprocess.run(["make", "-C", str(out), "check"], capture_output=True, text=True)
    assert done.returncode == 0 and "this law's own recorded codes 0 differ: PASS" in done.stdout, done.stdout
    header, source = ((out / n).read_text() for n in ("piezo_law.h", "piezo_law.c"))
    law = cbuild.compiled(header, source)
    adc = np.full(40, MID * 16)
    adc[10] = ADC().n_codes
    codes = law.replay(adc, np.full(40, 1e-6))
    assert np.all(codes[10:] == MID) and np.any(codes[:10] != MID)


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
