"""The PEA plant against its own parameter set: static gain, first resonance, hysteresis."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from piezo_smc.support.config import ParameterError
from piezo_smc.plants.pea import PlantParams, load_plant, noise_sequence, plant_params, simulate_open_loop


def test_static_gain_without_hysteresis(plant):
    """1 V held for 50 ms (40 periods of the slowest pole) settles at G_hv * T / k."""
    lin = plant.without_hysteresis()
    states = simulate_open_loop(lin, np.ones(500), 1e-4)
    expected = plant.amplifier.gain * plant.stage.gain
    assert states[-1, 0] == pytest.approx(expected, rel=1e-3)      # 0.1 %: residual ringing < 1e-4
    assert states[-1, 4] == pytest.approx(expected, rel=1e-3)      # the sensor reads the same


def test_first_resonance_rings_at_the_damped_frequency(plant):
    """A small step rings at f_n sqrt(1 - zeta^2); zero crossings give it within 1 %.

    The HV amplifier (3 kHz) and the sensor do not shift the mechanical mode
    noticeably at 800 Hz: 1 % covers their phase lag at the crossings.
    """
    lin = plant.without_hysteresis()
    dt = 1e-6
    x = simulate_open_loop(lin, np.full(20000, 0.1), dt)[:, 0]
    ring = x - 0.1 * plant.amplifier.gain * plant.stage.gain
    t = np.arange(len(x)) * dt
    crossings = t[1:][np.diff(np.sign(ring)) != 0]
    crossings = crossings[crossings > 1e-3][:10]
    f_measured = 0.5 / np.mean(np.diff(crossings))
    s = plant.stage
    assert f_measured == pytest.approx(s.resonance_hz * math.sqrt(1 - s.damping_ratio**2), rel=0.01)


def _quasi_static_loop(stage, v_max, n=4000):
    """Bouc-Wen solved in v alone (dh/dv), no dynamics: x(v) on the up and down branches."""
    def dh(direction):
        return lambda v, h: [stage.bw_alpha - stage.bw_beta * direction * h[0] - stage.bw_gamma * abs(h[0])]
    v_up = np.linspace(0, v_max, n)
    h = 0.0
    branches = []
    for cycle in range(2):
        up = solve_ivp(dh(+1), (0, v_max), [h], t_eval=v_up, rtol=1e-10, atol=1e-12).y[0]
        down = solve_ivp(dh(-1), (v_max, 0), [up[-1]], t_eval=v_up[::-1], rtol=1e-10, atol=1e-12).y[0]
        h = down[-1]
        branches = (stage.gain * (v_up - up), stage.gain * (v_up[::-1] - down)[::-1])
    return v_up, branches


def test_hysteresis_width_of_a_quasi_static_triangle(plant):
    """0.1 Hz triangle over the full 0-100 V stroke: the dynamic plant's loop width equals
    the quasi-static Bouc-Wen loop within 0.2 % of stroke (0.1 Hz is 8000x below
    resonance), and lies in the 10-15 % band that the paper and Flores (~11 %) give."""
    dt = 1e-4
    t = np.arange(0, 20, dt)
    u = 10.0 * (1 - np.abs(((t * 0.1) % 1) * 2 - 1))        # 0..10 V -> 0..100 V piezo
    s = simulate_open_loop(plant, u, dt, step=1e-5)
    second = t >= 10
    v, x = s[second, 3], s[second, 0]
    rising = np.gradient(v) > 0
    grid = np.linspace(2, 98, 300)
    x_up = np.interp(grid, v[rising], x[rising])
    order = np.argsort(v[~rising])
    x_down = np.interp(grid, v[~rising][order], x[~rising][order])
    stroke = np.ptp(x)
    width = np.max(x_down - x_up) / stroke

    vq, (xq_up, xq_down) = _quasi_static_loop(plant.stage, 100.0)
    width_q = np.max(np.interp(grid, vq, xq_down) - np.interp(grid, vq, xq_up)) / np.ptp(xq_up)
    assert width == pytest.approx(width_q, abs=0.002)
    assert 0.10 <= width <= 0.15


def test_noise_sequence_is_seeded_and_scaled(plant):
    a = noise_sequence(plant.sensor, 1.0)
    b = noise_sequence(plant.sensor, 1.0)
    assert np.array_equal(a, b)
    # the low-pass's own RMS: over 1 s (50 000 samples, ~6 000 independent) within 3 %
    assert np.std(a[:, 0]) == pytest.approx(plant.sensor.noise_rms, rel=0.03)
    # a longer run and a later onset see the same noise samples where both have them (the spline
    # between them differs only within a few samples of an end: its influence decays 3.7x a sample)
    longer = noise_sequence(plant.sensor, 2.0)
    late = noise_sequence(dataclasses.replace(plant.sensor, noise_onset=0.5), 1.0)
    assert np.array_equal(longer[:len(a), 0], a[:, 0])
    np.testing.assert_allclose(longer[:len(a) - 40], a[:-40], rtol=0, atol=1e-12 * plant.sensor.noise_rms)
    assert np.all(late[:25000, 0] == 0) and np.array_equal(late[25000:, 0], a[25000:, 0])


def test_noise_sequence_is_made_once_per_process_and_read_only(plant):
    """Runs that share a seed share one table; every parameter of the noise makes its own (a cache key
    without one of them would hand a run another run's noise)."""
    sensor = dataclasses.replace(plant.sensor, noise_onset=0.0)
    a = noise_sequence(sensor, 0.2)
    assert noise_sequence(sensor, 0.2) is a and not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 1.0
    assert noise_sequence(dataclasses.replace(sensor, sensitivity=1e3), 0.2) is a   # volts are not the noise
    for field, value in (("noise_rms", 2 * sensor.noise_rms), ("bandwidth_hz", 5e3), ("noise_seed", 2),
                         ("noise_onset", 0.1)):
        other = noise_sequence(dataclasses.replace(sensor, **{field: value}), 0.2)
        assert other.shape == a.shape and not np.array_equal(other, a), field
    assert np.abs(noise_sequence(sensor, 0.2, smooth=False)[:, 2]).max() == 0 < np.abs(a[:, 2]).max()
    assert len(noise_sequence(sensor, 0.3)) > len(a)


def test_noise_table_is_the_c2_spline_through_the_samples(plant):
    """n(t) passes through the samples, and its first and second derivatives are continuous at them."""
    from piezo_smc.plants.pea import NOISE_RATE, noise_values
    table = noise_sequence(plant.sensor, 0.01)
    k = np.arange(1, len(table) - 1)
    c = table
    np.testing.assert_allclose(noise_values(table, NOISE_RATE, k / NOISE_RATE), c[k, 0], atol=1e-18)
    np.testing.assert_allclose(c[k - 1].sum(axis=1), c[k, 0], rtol=0, atol=1e-15 * plant.sensor.noise_rms * 1e6)
    np.testing.assert_allclose(c[k - 1, 1] + 2 * c[k - 1, 2] + 3 * c[k - 1, 3], c[k, 1], atol=1e-20)
    np.testing.assert_allclose(2 * c[k - 1, 2] + 6 * c[k - 1, 3], 2 * c[k, 2], atol=1e-20)


@pytest.mark.parametrize("mapping, field", [
    ({"stage": {"stiffness": -1.0}}, "stage.stiffness: must be between 1000 and 1e+10"),
    ({"amplifier": {"gain": 0}}, "amplifier.gain: must be between 0.1 and 1000"),
    ({"sensor": {"bandwidth_hz": float("nan")}}, "sensor.bandwidth_hz: must be finite"),
    ({"stage": {"mass": 0.01}}, "stage.mass: unknown parameter"),
    ({"stage": {"gain": "big"}}, "stage.gain: must be a number"),
    ({"amplifier": {"rail_low": 200.0}}, "amplifier.rail_low: must be below rail_high"),
    ({"stage": 3}, "stage: must be a table"),
])
def test_bad_parameters_name_the_field(mapping, field):
    with pytest.raises(ParameterError) as info:
        plant_params(mapping)
    assert str(info.value).startswith(field)
    assert "\n" not in str(info.value)


def test_toml_overrides_defaults(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[stage]\nresonance_hz = 1200\n[sensor]\nnoise_rms = 0\n")
    p = load_plant(path)
    assert p.stage.resonance_hz == 1200.0 and p.sensor.noise_rms == 0.0
    assert p.amplifier == PlantParams().amplifier


def test_malformed_toml_is_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[stage\nstiffness = 1\n")
    with pytest.raises(ParameterError, match="malformed TOML"):
        load_plant(path)


def test_stroke_at_the_rails():
    """Without hysteresis the reach is dp x rails (static gain; within 1 %: the ramp's corners
    ring the 800 Hz, zeta 0.05 resonance by ~0.3 um); the hysteresis loop takes some of it."""
    from piezo_smc.plants.pea import stroke
    p = PlantParams()
    lo_static, hi_static = (p.stage.gain * v for v in (p.amplifier.rail_low, p.amplifier.rail_high))
    lo, hi = stroke(p.without_hysteresis())
    assert lo == pytest.approx(lo_static, rel=1e-2) and hi == pytest.approx(hi_static, rel=1e-2)
    lo, hi = stroke(p)
    assert lo_static < lo < hi < hi_static
    assert 0.6 < (hi - lo) / (hi_static - lo_static) < 0.9          # 0.73 with the default Bouc-Wen


def test_noise_table_matches_scipys_natural_cubic_spline(plant):
    """The tridiagonal solve is scipy's natural CubicSpline to rounding (it replaced it for speed)."""
    from scipy.interpolate import CubicSpline
    samples = noise_sequence(plant.sensor, 0.05)[:, 0]
    ref = CubicSpline(np.arange(len(samples), dtype=float), samples, bc_type="natural").c[::-1].T
    from piezo_smc.plants.pea import noise_table
    np.testing.assert_allclose(noise_table(samples), ref, rtol=0, atol=1e-12 * plant.sensor.noise_rms)
    assert noise_table(samples)[0, 2] == 0 and noise_table(samples)[-1].dot([0, 0, 2, 6]) == pytest.approx(0, abs=1e-20)


def test_noise_table_after_zeros_is_the_spline_from_zero(plant):
    """Solved only from `SPLINE_LEAD` samples before the first non-zero one, the table is the natural
    spline through every sample (scipy's CubicSpline from t = 0) to far below the noise's rounding."""
    from scipy.interpolate import CubicSpline
    from piezo_smc.plants.pea import SPLINE_LEAD, noise_table
    samples = noise_sequence(dataclasses.replace(plant.sensor, noise_onset=0.01), 0.02)[:, 0]
    first = int(np.flatnonzero(samples)[0])
    assert first > 3 * SPLINE_LEAD                       # the shortcut is taken
    ref = CubicSpline(np.arange(len(samples), dtype=float), samples, bc_type="natural").c[::-1].T
    table = noise_table(samples)
    np.testing.assert_allclose(table, ref, rtol=0, atol=1e-12 * plant.sensor.noise_rms)
    assert np.all(table[:first - SPLINE_LEAD] == 0)
    assert np.max(np.abs(ref[:first - SPLINE_LEAD])) < 1e-20 * plant.sensor.noise_rms
