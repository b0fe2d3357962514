"""Every number printed in Liu et al. (2005) that the suite compares with or builds on.

Y.-T. Liu, R.-F. Fung, C.-C. Wang, *Precision Engineering* 29 (2005) 411-422
(`seeds/liu-2005-piezo-vcm-positioning.txt`).  One place, cited by figure, table or
equation; code reads these names and never repeats the values.  SI units (the paper's
um, mm and g converted here, once).  Plant values of Tables 1-2 are the defaults of
`plants.vcm.VCMPlantParams`, declared there with their units and sources.
"""

from __future__ import annotations

#: Standard gravity of Table 2's Fn = 0.881 kg x 9.8 = 8.634 N [m/s^2].
G_PAPER = 9.8

# --------------------------------------------------------------------------- Section 5.1, Fig. 11-12
#: Chirp of the identification: amplitude [V], start and end frequency [Hz], duration [s].
CHIRP_AMPLITUDE_V = 0.05
CHIRP_F0_HZ = 0.9
CHIRP_F1_HZ = 3.8
CHIRP_DURATION_S = 40.0
#: "a linearly increasing rate 0.0725 (2.9/40) Hz/s" [Hz/s].
CHIRP_RATE_HZ_PER_S = 0.0725
#: Window of Fig. 12(b) in which the Pearson coefficients were computed [s].
FIG12_WINDOW_S = (18.0, 20.0)
#: Pearson r of velocity, displacement, current in Fig. 12(b) [-].
PEARSON_R = {"velocity": 0.975, "displacement": 0.940, "current": 0.928}
#: Measuring window of the capacitive gap sensor, +-250 um (Section 4) [m].
SENSOR_SPAN_M = 500e-6
#: Section 5.1 on Table 2: the parameters of the simulations were "adjusted", none of the adjusted values is printed.
ADJUSTED_SENTENCE = ("\"cv, R1, L1, Kv, and Km are adjusted to agree with the experimental results\" (Section 5.1; "
                     "Table 2 lists none of them)")
#: Sensor resolution, "10 nm" (Section 4, Fig. 14(c)) [m].
SENSOR_LSB_M = 10e-9
#: DAC/ADC word length (Section 4) [bit].
CONVERTER_BITS = 16

# --------------------------------------------------------------------------- Section 5.2, Fig. 13
#: Closed-loop poles stated in Section 5.2 [rad/s].
STATED_POLES = (-10.0, -14.0 + 12.0j, -14.0 - 12.0j)
#: Poles that the printed gains actually place (the suite's reading) [rad/s].
PRINTED_GAINS_POLES = (-20.0, -60.0 + 15.0j, -60.0 - 15.0j)
#: c1 [1/s^2], c2 [1/s], KI [1/s] printed after Eq. 29.
PRINTED_GAINS = (6225.0, 140.0, 12.29)
#: a2 [1/s^2], a3 [1/s], b [m/(s^3 V)] printed after Eq. 29.
PRINTED_COEFFS = (1.1006e4, 2875.0, 8.3185e5)
#: phi1..phi4 printed in Section 5.2 (units not printed; SI reading [V/m, V s/m, V s^2/m, V]).
PRINTED_PHI = (-0.01, -0.001, -0.00001, -0.000001)
#: delta0 (SI reading [m/s^2]) and delta1 [1/s^2] of Eq. 25, Section 5.2.
PRINTED_DELTA = (500.0, 1850.0)
#: Reference steps of Fig. 13 and Fig. 15: (t [s], r [m]).
REFERENCE_STEPS = ((0.0, 450e-6), (2.0, 200e-6))
#: "reached the target position of 440 um at 0.5 s" (Fig. 13): level [m], time [s].
FIG13_LEVEL_M = 440e-6
FIG13_T_LEVEL_S = 0.5
#: External disturbance of Fig. 13: force [N] and its step time [s].
DISTURBANCE_N = 10.0
DISTURBANCE_T_S = 0.5
#: "return to the target position ... at 1.47 s" (Fig. 13) [s].
FIG13_T_RECOVER_S = 1.47

# --------------------------------------------------------------------------- Section 5.3, Fig. 14, Eq. 30-36
#: Held VCM voltage of Fig. 14 and of the fine stage of Fig. 15 [V].
IFC_HOLD_V = 2.0
#: "constant thrust force of 2.2 N given by the VCM" (Fig. 15 text) [N].
IFC_HOLD_THRUST_N = 2.2
#: Preload of the Fig. 14 text, "a preload Fn = 12 N" [N].
PRELOAD_N = 12.0
#: Pulse increment per period and pulse period of Fig. 14 [V], [s].
STAIRCASE_INCREMENT_V = 0.13
STAIRCASE_PERIOD_S = 0.1
#: Number of pulses of Fig. 14(a): 0.13 .. 11.96 V ("amplitudes of 0-12 V") [-].
STAIRCASE_PULSES = 92
#: Fig. 14(b): step of "1.84 um" at 7-8 V [m] in the amplitude band [V].
STEP_7_8V_M = 1.84e-6
STEP_BAND_V = (7.0, 8.0)
#: Fig. 14(c): "displacement 10 nm" at 0.13-0.52 V [m], band [V].
STEP_SMALL_M = 10e-9
SMALL_BAND_V = (0.13, 0.52)
#: Fig. 14(a): "maximum recorded displacement of 200 um" [m].
STAIRCASE_TOTAL_M = 200e-6

# --------------------------------------------------------------------------- Section 5.4, Fig. 15, Eq. 14-15
#: Rough/fine switching error of Eq. 15, "within 10 um" [m].
SWITCH_EPS_M = 10e-6
#: Final accuracy, "449.99-450.01 um", "within 10 nm" [m].
FINAL_TOL_M = 10e-9
#: Forward move of Fig. 15 [s]: hammer contact, rough stage to 10 um, fine stage, total.
FIG15_FORWARD_S = {"contact": 0.081, "rough": 0.453, "fine": 0.800, "total": 1.253}
