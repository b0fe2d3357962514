"""The firmware law: the paper's DSP law with the safeguards of a controller in service, in Python.

It is the reference the generated firmware C (`discrete.codegen`, ``LawTarget(firmware=True)``, the
default of `piezo-smc codegen`) is checked on, DAC code for DAC code, and it runs in the loop of
`discrete.loop.simulate_dsp` (``firmware=True``). Per sample (ADC code and reference in, DAC code
out), in the block form of the generated C and in the same order of operations:

- **ADC range**: a code outside 0 .. n_codes - 1 (a broken read) is a fault (`FAULT_ADC_RANGE`);
- **bumpless start**: at the first sample after a reset the differences' previous inputs are that
  first reading (e, x_m), so e', e'', x_m', x_m'' start at 0 (the paper's law starts from zeroed
  previous samples: x_m/T^2 into the observer when the loop closes);
- **NaN / infinity**: a u that is not a finite number (a NaN reference, a corrupted state) is a fault
  (`FAULT_NOT_FINITE`); the paper's law writes code 0, the negative rail, from then on;
- a **fault** writes the DAC's mid-scale code (0 V) and latches: every later sample writes it too
  (the state is left as it was) until the state is reset (`piezo_law_init()` in C, `reset` here);
  the fault's code stays in the state (`fault`) for the host to read;
- **anti-windup**: the tau filter (the PI's integrator, u_smc = u_tilde + K phi) and the observer are
  fed the value the DAC writes, u_w = u saturated to the DAC's range [v_min, v_min + (n-1) lsb]: the
  tau filter u_w - u_hat, the observer u_w - K_obs x_m''. At a rail the integrator and the observer
  follow what the stage gets instead of integrating the unreachable u. u_w is the written voltage
  but for the DAC's rounding (under lsb/2), which is left out on purpose: fed back, the filters sum
  it (yannier-fig6, noise seed 1, error pp after 0.3 s: 280 nm with the rounded value fed to both,
  73 nm with it fed to the observer only, 65 nm, the paper's law's, with the saturated value).
  Inside the range the law is the paper's. Under 'backward'/'tustin' (direct terms in the
  filters) the filter states are updated as if the filters' input had been the written value;
- **reciprocals precomputed**: no division per sample (the TMS320C31 has no divider): the ADC's
  value is multiplied by 1/sensitivity, u by 1/lsb of the DAC.

`coefficients` gives every number of the law by name (the C generator writes the same values as
literals); the law's state is a float64 array indexed by `STATE`.
"""

from __future__ import annotations

import numba
import numpy as np

from piezo_smc.discrete.converters import Converter
from piezo_smc.discrete.law import block_polynomials, check_method
from piezo_smc.laws.smc_dob import SmcDobGains

#: Numbers of the law, in the order of the array `coefficients` returns.
COEFFICIENTS = ("euler", "pole", "DC", "D_PLUS_C", "K_SMC", "K_OBS", "DIFF_N0", "DIFF_D1", "T_OVER_TAU", "G_T",
                "TAU_N0", "TAU_N1", "TAU_D1", "TAU_LOOP", "OBS_N0", "OBS_N1", "OBS_D1", "OBS_LOOP",
                "ADC_V_MIN", "ADC_LSB", "INV_SENSOR_GAIN", "ADC_CODES", "DAC_V_MIN", "DAC_LSB", "INV_DAC_LSB",
                "DAC_CODES", "DAC_HALF", "DAC_TOP")
#: The law's state: `started` (0 until the first sample), `fault` (0 or a FAULT_ code), the differences'
#: previous inputs and outputs, the tau filter's and the observer filter's state [V].
STATE = ("started", "fault", "e_prev", "e_d_prev", "e_dd_prev", "x_m_prev", "x_d_prev", "x_dd_prev",
         "tau_state", "obs_state")
#: Fault codes (the state's `fault`; C: PIEZO_LAW_FAULT_*).
FAULT_ADC_RANGE, FAULT_NOT_FINITE = 1, 2

(_EULER, _POLE, _DC, _DPC, _K, _KOBS, _N0, _D1, _TT, _GT, _TN0, _TN1, _TD1, _TLOOP, _ON0, _ON1, _OD1, _OLOOP,
 _AVMIN, _ALSB, _INVS, _ACODES, _DVMIN, _DLSB, _INVD, _DCODES, _DHALF, _DTOP) = range(len(COEFFICIENTS))
(_STARTED, _FAULT, _EP, _EDP, _EDDP, _XP, _XDP, _XDDP, _TAU, _OBS) = range(len(STATE))


def first_order_terms(num, den) -> tuple[float, float, float]:
    """(n0, n1, d1) of num/den in z (den monic, first order) as (n0 + n1 z^-1) / (1 + d1 z^-1)."""
    num = np.atleast_1d(np.asarray(num, float))
    den = np.asarray(den, float)
    n = np.concatenate([np.zeros(2 - len(num)), num])
    return float(n[0]), float(n[1]), float(den[1])


def coefficients(gains: SmcDobGains, T: float, method: str, adc: Converter, dac: Converter,
                 sensitivity: float) -> dict[str, float]:
    """Every number of the firmware law by name (`COEFFICIENTS`): gains [SI], difference-equation
    terms for period `T` [s] and `method`, converters [V], `sensitivity` [V/m] and its reciprocal."""
    b = block_polynomials(gains, T, check_method(method))
    dn0, _, dd1 = first_order_terms(*b["differentiator"])
    tau, obs = first_order_terms(*b["tau_filter"]), first_order_terms(*b["observer_filter"])
    return {"euler": float(method == "euler"), "pole": float(dd1 != 0.0), "DC": gains.D * gains.C,
            "D_PLUS_C": gains.D + gains.C, "K_SMC": gains.K, "K_OBS": gains.K_obs, "DIFF_N0": dn0, "DIFF_D1": dd1,
            "T_OVER_TAU": T / gains.tau, "G_T": T * gains.g,
            "TAU_N0": tau[0], "TAU_N1": tau[1], "TAU_D1": tau[2], "TAU_LOOP": 1.0 / (1.0 - tau[0]),
            "OBS_N0": obs[0], "OBS_N1": obs[1], "OBS_D1": obs[2], "OBS_LOOP": 1.0 / (1.0 - obs[0]),
            "ADC_V_MIN": adc.v_min, "ADC_LSB": adc.lsb, "INV_SENSOR_GAIN": 1.0 / sensitivity,
            "ADC_CODES": float(adc.n_codes), "DAC_V_MIN": dac.v_min, "DAC_LSB": dac.lsb, "INV_DAC_LSB": 1.0 / dac.lsb,
            "DAC_CODES": float(dac.n_codes), "DAC_HALF": 0.5 if dac.rounding == "nearest" else 0.0, "DAC_TOP": dac.top}


def packed(values: dict[str, float]) -> np.ndarray:
    """`coefficients` as the array `step` takes."""
    return np.array([values[name] for name in COEFFICIENTS], dtype=float)


def reset() -> np.ndarray:
    """A fresh state (the loop at rest, no fault): what `piezo_law_init()` sets."""
    return np.zeros(len(STATE))


@numba.njit(cache=True)
def _differences(c, pole, value, previous, d_previous, dd_previous):
    """The first and second difference of `value` [its unit / s, / s^2]: backward, or through the
    derivative pole where `pole` (its previous outputs `d_previous`, `dd_previous`)."""
    d = c[_N0] * (value - previous)
    if pole:
        d = d - c[_D1] * d_previous
    dd = c[_N0] * (d - d_previous)
    if pole:
        dd = dd - c[_D1] * dd_previous
    return d, dd


@numba.njit(cache=True)
def step(c, s, adc_code, x_ref):
    """One sample: DAC code of ADC code `adc_code` and reference `x_ref` [m]; law `c` (`packed`), state
    `s` (`STATE`, advanced in place). The generated firmware C's piezo_law_step, operation for operation."""
    mid = int(c[_DCODES]) // 2
    if s[_FAULT] != 0.0:
        return mid
    if adc_code < 0 or adc_code > c[_ACODES] - 1.0:
        s[_FAULT] = FAULT_ADC_RANGE
        return mid
    x_m = (c[_AVMIN] + adc_code * c[_ALSB]) * c[_INVS]
    e = x_ref - x_m
    if s[_STARTED] == 0.0:
        s[_EP] = e
        s[_XP] = x_m
        s[_STARTED] = 1.0
    pole = c[_POLE] != 0.0
    e_d, e_dd = _differences(c, pole, e, s[_EP], s[_EDP], s[_EDDP])
    x_d, x_dd = _differences(c, pole, x_m, s[_XP], s[_XDP], s[_XDDP])
    phi = c[_DC] * e + c[_DPC] * e_d + e_dd
    euler = c[_EULER] != 0.0
    if euler:
        u_tilde = s[_TAU]
        u_hat = s[_OBS]
        u = u_tilde + c[_K] * phi + u_hat
    else:
        u_smc = (s[_TAU] + c[_K] * phi) * c[_TLOOP]
        u_hat = (c[_ON0] * (u_smc - c[_KOBS] * x_dd) + s[_OBS]) * c[_OLOOP]
        u = u_smc + u_hat
    if not (u - u == 0.0):                             # NaN or infinite
        s[_FAULT] = FAULT_NOT_FINITE
        return mid
    y = (u - c[_DVMIN]) * c[_INVD] + c[_DHALF]
    if not (y >= 1.0):
        code = 0
    elif y >= c[_DCODES] - 1.0:
        code = int(c[_DCODES]) - 1
    else:
        code = int(y)                                  # y >= 1: truncation is floor
    u_w = c[_DVMIN] if u < c[_DVMIN] else (c[_DTOP] if u > c[_DTOP] else u)   # the value written [V]
    smc_w = u_w - u_hat
    dob_w = u_w - c[_KOBS] * x_dd
    if euler:
        s[_TAU] = u_tilde + c[_TT] * (smc_w - u_tilde)
        s[_OBS] = u_hat + c[_GT] * (dob_w - u_hat)
    else:
        tilde_w = c[_TN0] * smc_w + s[_TAU]
        hat_w = c[_ON0] * dob_w + s[_OBS]
        s[_TAU] = c[_TN1] * smc_w - c[_TD1] * tilde_w
        s[_OBS] = c[_ON1] * dob_w - c[_OD1] * hat_w
    s[_EP] = e
    s[_EDP] = e_d
    s[_XP] = x_m
    s[_XDP] = x_d
    if pole:
        s[_EDDP] = e_dd
        s[_XDDP] = x_dd
    return code


@numba.njit(cache=True)
def _replay(c, adc, x_ref, out):
    s = np.zeros(len(STATE))
    for k in range(adc.size):
        out[k] = step(c, s, adc[k], x_ref[k])


def replay(c: np.ndarray, adc, x_ref) -> np.ndarray:
    """DAC codes of law `c` (`packed`) from a fresh state on ADC codes `adc` and references `x_ref` [m]."""
    adc = np.ascontiguousarray(adc, dtype=np.int64)
    x_ref = np.ascontiguousarray(x_ref, dtype=float)
    out = np.empty(adc.size, dtype=np.int32)
    _replay(c, adc, x_ref, out)
    return out
