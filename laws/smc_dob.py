"""The SMC + disturbance-observer law of Yannier & Sabanovic (Eq. 16-20), as mathematics.

Sliding function and control (Eq. 17, 20)::

    sigma   = C e + e'                     e = x_d - x
    phi     = D C e + (D + C) e' + e''
    u_smc   = u_tilde + K phi,             u_tilde = u_smc / (tau s + 1)
    u_hat   = g/(s+g) (u - K s^2 x)        observer input u taken after the summation
    u       = u_smc + u_hat                (to the HV amplifier)

``u_tilde`` filters the SMC part only (taking it from the total control made the
loop unstable). ``K = (GB)^-1 = m_N / (T_N G_hv)`` in [V/(m/s^2)]: the nominal
plant from controller volts to acceleration, which is also the observer's
``m/T_N`` scaling. Eq. 20 with the positive ``u_tilde`` feedback is exactly
``u_smc = K (1 + 1/(tau s)) phi``, a PI on ``phi``.

Every derivative is a *practical* differentiator ``s / (1 + s/w_d)``: the pole
of the op-amp differentiator's input R in series with its C belongs to the law,
so the ideal loop and the circuit share it. (The circuit adds a feedback-C pole
at 10 w_d for op-amp stability; its AC check includes it, see
`circuits.blocks`; at the 2 kHz edge of the control band it is a 0.6 deg lag.)

`controller` wires the blocks into one state-space system with inputs
``(xd, xm)`` and output ``u``. The DSP realization passes discrete blocks to the
same wiring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import control
import numpy as np

from piezo_smc.support.config import from_mapping, param, read_toml, validate
from piezo_smc.plants.pea import PlantParams


@dataclass(frozen=True)
class DesignSpec:
    """Closed-loop figures chosen by the designer; `design` turns them into gains."""

    surface_hz: float = param(
        300.0, "Hz", "0.01..1e6", "chosen: sliding surface sigma = C e + e' with C = 2 pi f (error time constant 0.53 ms)")
    reaching_hz: float = param(300.0, "Hz", "0.01..1e6", "chosen: reaching rate D = 2 pi f")
    tau: float = param(0.5e-3, "s", "1e-7..10", "chosen: tau-filter time constant (PI integral time on phi)")
    observer_hz: float = param(
        2000.0, "Hz", "0.01..1e6",
        "chosen: disturbance-observer bandwidth g = 2 pi f; with the three above, the slowest linearized "
        "closed-loop pole sits at -700 1/s and the noise-free 35.69 um sine error below 1 nm")
    differentiator_hz: float = param(
        20.0e3, "Hz", "1..1e10", "chosen: pole of each practical differentiator, 2x the sensor bandwidth")
    gain_scale: float = param(
        1.0, "1", "1e-3..1e3", "factor on K = m_N/(T_N G_hv): 1 is the analog design; the DSP retune lowers it")

    def __post_init__(self) -> None:
        validate(self, "design.")             # the parameter file's checks, for a spec made in a script too


@dataclass(frozen=True)
class SmcDobGains:
    """The law's numbers, SI. C, D, g, w_d in [1/s]; K, K_obs in [V s^2/m]; tau in [s].

    K is the SMC gain (``gain_scale`` x the nominal m_N/(T_N G_hv)); K_obs is the
    observer's m/T_N scaling, always the nominal plant's (Eq. 16).
    """

    C: float
    D: float
    K: float
    tau: float
    g: float
    w_d: float
    K_obs: float


def design_spec(mapping: Mapping[str, Any] | None = None) -> DesignSpec:
    """Default design figures overridden by a mapping (the ``[design]`` table of a TOML file)."""
    return from_mapping(DesignSpec, mapping or {}, "design.")


def load_design(path) -> DesignSpec:
    """The ``[design]`` table of a TOML parameter file."""
    return design_spec(read_toml(path).get("design", {}))


def design(plant: PlantParams, spec: DesignSpec = DesignSpec()) -> SmcDobGains:
    """Gains from the nominal plant and the chosen figures: K = gain_scale m_N / (T_N G_hv),
    K_obs = m_N / (T_N G_hv)."""
    two_pi = 2 * math.pi
    K_nominal = plant.stage.mass / (plant.stage.transformation_ratio * plant.amplifier.gain)
    return SmcDobGains(C=two_pi * spec.surface_hz, D=two_pi * spec.reaching_hz, K=spec.gain_scale * K_nominal,
                       tau=spec.tau, g=two_pi * spec.observer_hz, w_d=two_pi * spec.differentiator_hz,
                       K_obs=K_nominal)


def blocks(gains: SmcDobGains) -> dict[str, control.TransferFunction]:
    """The law's dynamic blocks as continuous transfer functions (what a circuit must realize)."""
    return {
        "differentiator": control.tf([1.0, 0.0], [1.0 / gains.w_d, 1.0]),
        "tau_filter": control.tf([1.0], [gains.tau, 1.0]),
        "observer_filter": control.tf([gains.g], [1.0, gains.g]),
    }


def without_observer(parts: Mapping[str, Any]) -> dict[str, Any]:
    """`parts` (the law's dynamic blocks, transfer functions or (num, den) pairs, continuous or discrete) with
    the disturbance observer taken out: its filter g/(s+g) replaced by 0, so the estimate u_hat is 0 and
    u = u_smc (the SMC law alone, its PI on phi kept). What every realization's "observer off" is."""
    out = dict(parts)
    f = out["observer_filter"]
    out["observer_filter"] = (control.tf([0.0], [1.0], f.dt) if isinstance(f, control.TransferFunction)
                              else (np.zeros(1), np.ones(1)))
    return out


def controller(gains: SmcDobGains, parts: Mapping[str, control.TransferFunction] | None = None
               ) -> control.StateSpace:
    """The whole law as one system: inputs ``xd, xm`` [m], output ``u`` [V].

    `parts` replaces the blocks of `blocks(gains)` (all continuous, or all
    discrete with one sample time); the wiring and the static gains stay.
    """
    b = dict(blocks(gains)) if parts is None else dict(parts)
    G = gains

    def block(name, inp, out):
        return control.ss(b[name], inputs=inp, outputs=out, name=out)

    subsystems = [
        block("differentiator", "e", "e_d"), block("differentiator", "e_d", "e_dd"),
        block("differentiator", "xm", "x_d"), block("differentiator", "x_d", "x_dd"),
        block("tau_filter", "u_smc", "u_tilde"),
        block("observer_filter", "dob_in", "u_hat"),
    ]
    dt = subsystems[0].dt
    summers = [
        _summer(["xd", "xm"], "e", [1.0, -1.0], dt),
        _summer(["e", "e_d", "e_dd"], "phi", [G.D * G.C, G.D + G.C, 1.0], dt),
        _summer(["u_tilde", "phi"], "u_smc", [1.0, G.K], dt),
        _summer(["u", "x_dd"], "dob_in", [1.0, -G.K_obs], dt),
        _summer(["u_smc", "u_hat"], "u", [1.0, 1.0], dt),
    ]
    return control.interconnect(subsystems + summers, inplist=["xd", "xm"], outlist=["u"],
                                name="smc_dob")


def _summer(inputs, output, weights, dt):
    """A weighted summer: output = sum(w_i * input_i)."""
    return control.ss([], [], [], [list(weights)], inputs=inputs, outputs=[output],
                      name=output + "_summer", dt=dt)


def loop_poles(plant: PlantParams, gains: SmcDobGains, hysteresis_slope: float = 0.0,
               law: control.StateSpace | None = None) -> np.ndarray:
    """Closed-loop poles of the loop linearized with h = a v (a = `hysteresis_slope`).

    a = 0 is the plant without hysteresis, a = A the Bouc-Wen initial slope:
    together they bracket the small-signal gain T (1 - a). `law` defaults to the
    continuous controller; a discrete law gives the discrete poles (z-plane).
    """
    law = controller(gains) if law is None else law
    lin = linear_plant(plant, hysteresis_slope)
    if law.dt not in (0, None):
        lin = control.sample_system(lin, law.dt, method="zoh")
    return np.asarray(control.poles(_close(law, lin)))


def _close(law: control.StateSpace, lin: control.StateSpace) -> control.StateSpace:
    law = control.ss(law, inputs=["xd", "xm"], outputs=["u"], name="law")
    lin = control.ss(lin, inputs=["u"], outputs=["xm"], name="plant")
    return control.interconnect([law, lin], inplist=["xd"], outlist=["xm"])


def linear_plant(plant: PlantParams, hysteresis_slope: float = 0.0) -> control.StateSpace:
    """Amplifier + stage + sensor, linear (no rails or slew), u [V] -> x_s [m]."""
    s = control.tf("s")
    st, amp, sen = plant.stage, plant.amplifier, plant.sensor
    w_a = 2 * math.pi * amp.bandwidth_hz
    w_s = 2 * math.pi * sen.bandwidth_hz
    g = (amp.gain * w_a / (s + w_a)
         * st.transformation_ratio * (1 - hysteresis_slope) / (st.mass * s**2 + st.damping * s + st.stiffness)
         * w_s / (s + w_s))
    return control.ss(g)


def tf_polynomials(tf: control.TransferFunction) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) coefficient arrays, highest power first, of a SISO transfer function."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(tf.num[0][0], dtype=float)), "f")
    return (num if num.size else np.zeros(1)), np.atleast_1d(np.asarray(tf.den[0][0], dtype=float))


def block_polynomials(gains: SmcDobGains) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """`blocks(gains)` as (num, den) coefficient pairs in s (no python-control objects: fast)."""
    return {"differentiator": (np.array([1.0, 0.0]), np.array([1.0 / gains.w_d, 1.0])),
            "tau_filter": (np.array([1.0]), np.array([gains.tau, 1.0])),
            "observer_filter": (np.array([gains.g]), np.array([1.0, gains.g]))}


def _pair(block) -> tuple[np.ndarray, np.ndarray]:
    return tf_polynomials(block) if isinstance(block, control.TransferFunction) else block


def polyadd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum of two coefficient arrays (highest power first) of any lengths."""
    if len(a) < len(b):
        a, b = b, a
    out = np.array(a, dtype=float)
    out[len(a) - len(b):] += b
    return out


def law_polynomials(gains: SmcDobGains, parts: Mapping[str, control.TransferFunction] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of the law's x_m -> u transfer [V/m] (x_d = 0), `controller`'s wiring, in s or z.

    `parts` are the dynamic blocks, transfer functions or (num, den) pairs (default
    `block_polynomials(gains)`; the DSP passes its difference equations, the circuit its
    realized blocks). With Dz = dn/dd (differentiator),
    F_tau = tn/td, F_g = gn/gd::

        phi   = -(C D + (C+D) Dz + Dz^2) x_m        u_smc = K phi / (1 - F_tau)
        u     = (u_smc - F_g K_obs Dz^2 x_m) / (1 - F_g)
        u/x_m = -[K Phi_n td gd + K_obs gn dn^2 (td - tn)] / [dd^2 (td - tn)(gd - gn)]

    where Phi_n = C D dd^2 + (C+D) dn dd + dn^2.
    """
    b = block_polynomials(gains) if parts is None else parts
    dn, dd = _pair(b["differentiator"])
    tn, td = _pair(b["tau_filter"])
    gn, gd = _pair(b["observer_filter"])
    pm, pa = np.convolve, polyadd
    G = gains
    phi_n = pa(pa(G.C * G.D * pm(dd, dd), (G.C + G.D) * pm(dn, dd)), pm(dn, dn))
    num = pa(G.K * pm(pm(phi_n, td), gd), G.K_obs * pm(pm(gn, pm(dn, dn)), pa(td, -tn)))
    den = pm(pm(pm(dd, dd), pa(td, -tn)), pa(gd, -gn))
    return -num, den
