"""ADC/DAC properties (hypothesis): monotone, |error| <= LSB/2 in range, saturation, exact end codes."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from piezo_smc.discrete.converters import ADC, DAC, Converter
from piezo_smc.support.config import ParameterError

bits = st.integers(min_value=1, max_value=16)
ranges = st.tuples(st.floats(-50, 50), st.floats(0.01, 100)).map(lambda t: (t[0], t[0] + t[1]))


@settings(max_examples=200, deadline=None)
@given(bits, ranges, st.lists(st.floats(-200, 200), min_size=2, max_size=50))
def test_monotone(b, rng, vs):
    c = Converter(b, *rng)
    v = np.sort(np.asarray(vs))
    assert np.all(np.diff(c.code(v)) >= 0)
    assert np.all(np.diff(c(v)) >= 0)


@settings(max_examples=200, deadline=None)
@given(bits, ranges, st.floats(0, 1))
def test_error_within_half_lsb_inside_coding_range(b, rng, frac):
    c = Converter(b, *rng)
    v = c.v_min + frac * (c.top - c.v_min)          # coding range [v_min, v_max - lsb]
    assert abs(c(v)[0] - v) <= c.lsb / 2 * (1 + 1e-9)
    t = Converter(b, *rng, rounding="truncate")
    assert -1e-9 * t.lsb <= v - t(v)[0] < t.lsb * (1 + 1e-9)


@settings(max_examples=200, deadline=None)
@given(bits, ranges, st.floats(1e-6, 1e3))
def test_saturation_outside(b, rng, over):
    c = Converter(b, *rng)
    assert c.code(c.v_max + over)[0] == c.n_codes - 1 and c(c.v_max + over)[0] == c.top
    assert c.code(c.v_min - over)[0] == 0 and c(c.v_min - over)[0] == c.v_min


@given(bits, ranges)
def test_exact_codes_at_range_ends(b, rng):
    c = Converter(b, *rng)
    assert c.code(c.v_min)[0] == 0 and c(c.v_min)[0] == c.v_min
    assert c.code(c.top)[0] == c.n_codes - 1
    assert c.code(c.v_max)[0] == c.n_codes - 1      # +full-scale saturates on the top code


def test_defaults_are_the_ds1102():
    a, d = ADC(), DAC()
    assert (a.bits, a.v_min, a.v_max) == (16, -10.0, 10.0)
    assert (d.bits, d.v_min, d.v_max) == (12, -10.0, 10.0)
    assert d.lsb == pytest.approx(20 / 4096) and d(0.0)[0] == 0.0    # mid-scale is exactly 0 V


@pytest.mark.parametrize("kwargs, name", [
    (dict(bits=0), "adc.bits"), (dict(bits=2.5), "adc.bits"), (dict(v_min=1.0, v_max=1.0), "adc.range"),
    (dict(v_min=5.0, v_max=-5.0), "adc.range"), (dict(rounding="up"), "adc.rounding"),
])
def test_bad_settings_raise_parameter_error(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        ADC(**kwargs)
    with pytest.raises(ParameterError, match=name.replace("adc", "dac")):
        DAC(**kwargs)
