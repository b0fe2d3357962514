"""References have the requested pp and period; metrics are exact on known signals."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from piezo_smc.compare.cases.experiments import EXPERIMENTS, UnknownExperiment, select
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.cases.references import Heartbeat, Pulse, ReferenceError, Sine, Triangle, parse_reference

pp_values = st.floats(1e-7, 1e-4)
freqs = st.floats(0.1, 200.0)


def _grid(period, cycles=2, n=20000):
    return np.linspace(0, cycles * period, cycles * n + 1)


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(pp=pp_values, f=freqs, kind=st.sampled_from([Sine, Triangle, Heartbeat]))
def test_periodic_references_have_pp_and_period(pp, f, kind):
    ref = kind(pp, f) if kind is not Heartbeat else kind(pp, f, ramp=0.1 / f)
    t = _grid(1 / f)
    x = ref(t)
    last = t >= 1 / f                                       # after the heartbeat's ramp
    assert np.ptp(x[last]) == pytest.approx(pp, rel=1e-4)  # sampled peak within 1e-4 of pp
    assert ref(t[last] + 1 / f) == pytest.approx(x[last], rel=0, abs=1e-6 * pp)  # float rounding of t*f on the sharp R wave


@given(pp=pp_values, period=st.floats(0.01, 2.0))
def test_pulse_is_one_period_of_raised_cosine(pp, period):
    ref = Pulse(pp, period, start=0.5)
    t = np.linspace(0, 0.5 + 2 * period, 40001)
    x = ref(t)
    assert np.ptp(x) == pytest.approx(pp, rel=1e-4)
    assert np.all(x[t < 0.5] == 0) and np.all(x[t > 0.5 + period] == 0)
    assert ref(np.array([0.5 + period / 2]))[0] == pytest.approx(pp)


def test_references_start_at_rest():
    for ref in (Sine(1e-5), Triangle(1e-5), Pulse(1e-5), Heartbeat(1e-5)):
        assert ref(np.array([0.0]))[0] == 0.0


def test_user_reference_timing():
    """Start-up >= one period and 0.1 s (the retuned DSP's slowest mode, 45 1/s, x5), then one period."""
    from piezo_smc.compare.cases.experiments import custom
    e = custom(parse_reference("sine:pp=1e-6,f=50"))
    assert e.startup == pytest.approx(0.1) and e.duration == pytest.approx(0.12)
    p = custom(parse_reference("pulse:pp=1e-6,start=2,period=0.5"))
    assert p.startup == 1.0 and p.duration == pytest.approx(2.75)


def test_parse_reference_roundtrip():
    assert parse_reference("sine:pp=20e-6,f=10") == Sine(20e-6, 10.0)
    assert parse_reference("triangle: pp=1e-6 , f=2, offset=1e-6") == Triangle(1e-6, 2.0, 1e-6)


@pytest.mark.parametrize("text", ["sine", "square:pp=1e-6", "sine:pp=abc", "sine:f=10", "sine:pp=1e-6,q=2",
                                  "sine:pp=-1e-6", "sine:pp=1e-6,f=0", "sine:pp=20", "sine:pp=nan", "",
                                  "sine:pp=1e-6,,f=10", "sine:pp=1e-6,pp=2e-6", "sine:pp=1e-6,offset=1",
                                  "sine:pp=1e-6,f=1e5", "sine:pp=1e-6,f=1e-4", "pulse:pp=1e-6,start=50",
                                  "pulse:pp=1e-6,start=-1"])
def test_parse_reference_rejects_malformed(text):
    with pytest.raises(ReferenceError) as info:
        parse_reference(text)
    assert "\n" not in str(info.value)


@given(a=st.floats(1e-9, 1e-5), pp=pp_values, f=freqs)
def test_metrics_exact_on_a_sine_error(a, pp, f):
    """e = a sin over whole periods: pp = 2a, rms = a/sqrt(2), max|e| = a (to sampling)."""
    t = np.linspace(0, 2 / f, 8001)
    ref = Sine(pp, f)(t)
    err = a * np.sin(2 * np.pi * f * t)
    m = tracking_metrics(t, ref, err, startup=0.0)
    assert m.error_pp == pytest.approx(2 * a, rel=1e-6)
    assert m.error_rms == pytest.approx(a / np.sqrt(2), rel=1e-3)
    assert m.error_max_abs == pytest.approx(a, rel=1e-6)
    assert m.reference_pp == pytest.approx(pp, rel=1e-6)
    assert m.error_pct == pytest.approx(100 * 2 * a / pp, rel=1e-5)


def test_metrics_ignore_the_startup_window():
    t = np.linspace(0, 2, 2001)
    err = np.where(t < 1, 1.0, 1e-3)
    m = tracking_metrics(t, t, err, startup=1.0)
    assert m.error_pp == 0.0 and m.error_max_abs == pytest.approx(1e-3)
    with pytest.raises(ValueError):
        tracking_metrics(t, t, err, startup=3.0)


def test_paper_percentages_are_pp_over_pp():
    """The printed % equal pp error / pp reference to the paper's rounding (2 digits)."""
    for e in EXPERIMENTS.values():
        ratio = 100 * e.paper_error_pp / np.ptp(e.reference(np.linspace(0, e.duration, 200001)))
        assert ratio == pytest.approx(e.paper_error_pct, abs=0.06)


def test_select_names_and_globs():
    known = list(EXPERIMENTS)
    assert select(["yannier-fig1*"], known) == ["yannier-fig10", "yannier-fig11"]
    assert select(None, known) == known
    with pytest.raises(UnknownExperiment):
        select(["yannier-fig99"], known)
