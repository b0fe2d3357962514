"""The DSP's sampled loop (`discrete.law.SampledLoop`) in the frequency domain: what `laws.frequency` needs
beyond L, and the reference response a simulated sine is checked against.

Both are sample-instant transfers (ZOH plant, compute delay, the law's difference equations): the
stage position x (not the sensor's x_s) per control u, and per reference x_d in closed loop.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.signal

from piezo_smc.discrete.law import SampledLoop, discrete_law, sampled_plant
from piezo_smc.laws.frequency import evaluation_points, loop_gain
from piezo_smc.laws.smc_dob import SmcDobGains
from piezo_smc.plants.pea import PlantParams


def stage_plant(plant: PlantParams, hysteresis_slope: float = 0.0) -> control.StateSpace:
    """Amplifier + stage, linear, u [V] -> x [m]: `laws.smc_dob.linear_plant` without the sensor."""
    st, amp = plant.stage, plant.amplifier
    w_a = 2 * math.pi * amp.bandwidth_hz
    num = [amp.gain * w_a * st.transformation_ratio * (1.0 - hysteresis_slope)]
    den = np.convolve([1.0, w_a], [st.mass, st.damping, st.stiffness])
    return control.ss(control.tf(num, den))


def position_plant(plant: PlantParams, loop: SampledLoop, hysteresis_slope: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of u -> x at the sample instants, ZOH and the loop's compute delay (`sampled_plant`)."""
    P = sampled_plant(stage_plant(plant, hysteresis_slope), loop.dt, loop.delay)
    num, den = scipy.signal.ss2tf(np.asarray(P.A), np.asarray(P.B), np.asarray(P.C), np.asarray(P.D))
    return np.trim_zeros(np.asarray(num[0], float), "f"), np.asarray(den, float)


def reference_response(plant: PlantParams, gains: SmcDobGains, loop: SampledLoop, hysteresis_slope: float,
                       f: np.ndarray) -> np.ndarray:
    """x / x_d at `f` [Hz] (complex [1]) in closed loop at the sample instants: P_x L_xd / (1 + L), with
    L_xd the law's x_d -> u (`discrete_law`) and L the loop gain (`laws.frequency.loop_gain`)."""
    law = discrete_law(gains, loop.dt, loop.method)
    L_xd = control.ss(law.A, law.B[:, 0:1], law.C, law.D[:, 0:1], loop.dt)
    z = evaluation_points(loop, f)
    num, den = position_plant(plant, loop, hysteresis_slope)
    P_x = np.polyval(num, z) / np.polyval(den, z)
    u_xd = np.array([complex(np.squeeze(L_xd(zk))) for zk in z])
    return P_x * u_xd / (1.0 + loop_gain(loop, gains, hysteresis_slope, 1.0, f))
