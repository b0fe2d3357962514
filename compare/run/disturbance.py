"""The disturbance experiments (`compare.cases.disturbance`) run, measured and predicted: every realization with
the observer on and off, under a load force on the stage.

Observer "off" in each realization: the ideal loop and the DSP run the law with its observer filter replaced by
0 (`laws.smc_dob.without_observer`: the estimate u_hat is 0, u = u_smc, the SMC's PI on phi kept); the circuit
has its observer disconnected, the output summer's u_hat input grounded (`circuits.closed_loop.OBSERVER_SUM`).

Predicted rejection |x/F_ext|(f) from each realization's loop model, linearized with h = a v::

    x / F_ext = -G_st / (1 - P L),    G_st = 1 / (m s^2 + c s + k),   P: u -> x_s (amplifier, T (1 - a), sensor)

with L the law's x_m -> u (`laws.smc_dob.law_polynomials`; observer off: `without_observer`) of the ideal
blocks, of the circuit's blocks (`circuits.loop_model.circuit_blocks`), or for the DSP the difference equations
at z = e^{jwT} behind the hold and the compute delay d, H = e^{-jwdT} (1 - e^{-jwT}) / (jwT): the sampled loop
at the force's frequency, its aliases at k/T +- f left out (the plant has fallen by (f / 10 kHz)^2 there).

The runs take the run's realizations, plant, base spec and rule (`compare.run.comparison`); the DSP is the
paper's platform, as its main rows (10 kHz, Euler law, the DS1102's compute delay, 12/16-bit converters), and
the circuit the TL07x board, whatever `--sample-rate` or `--opamp` a run sets for its reference experiments.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases import disturbance as dist
from piezo_smc.compare.cases.experiments import Outcome
from piezo_smc.plants.pea import PlantParams

#: The realizations every disturbance runs on, and the observer states.
REALIZATIONS = ("ideal", "analog", "dsp")
OBSERVER = {"on": True, "off": False}
#: ngspice max step of the (noise-free) disturbance transients [s]: `circuits.closed_loop.MAX_STEP`, the
#: tracking runs' noisy step, which keeps max |x - x_converged| < 1 nm.
ANALOG_MAX_STEP = 20e-6
#: Agreement floor of the simulated |x/F| with the predicted bracket [1]: the lock-in over a few periods
#: after a finite start-up (the slow modes' remainder, e^-2.6 = 7 % of the start, mostly fitted out by the
#: constant) and the DSP's 12-bit DAC steps within the response (10-52 nm of a few hundred nm).
FIT_FLOOR = 0.05


def designs(plant: PlantParams, spec=None, rule=None, realizations=REALIZATIONS,
            fixed_gains: bool = False) -> dict[str, object]:
    """Each realization's `DesignSpec` as a run designs it (`compare.run.design.design_for` from the base `spec`
    by `rule`, defaults: the frozen designs of the default plant; `fixed_gains`: `spec` as given, as
    ``run --gains fixed``)."""
    from piezo_smc.compare.run.design import design_for
    from piezo_smc.laws.design_rule import DesignRule
    from piezo_smc.laws.smc_dob import DesignSpec
    spec = spec or DesignSpec()
    if fixed_gains:
        return {r: spec for r in realizations}
    return {r: design_for(r, plant, spec, rule or DesignRule(), {}, {}).spec for r in realizations}


def _law_at(realization: str, gains, observer: bool, w: np.ndarray, dsp_T: float, method: str) -> np.ndarray:
    """The law's x_m -> u [V/m] at angular frequencies `w` [rad/s] (for the DSP: its z = e^{jwT})."""
    from piezo_smc.laws.smc_dob import block_polynomials, law_polynomials, without_observer
    if realization == "dsp":
        from piezo_smc.discrete.law import block_polynomials as discrete_blocks
        parts = discrete_blocks(gains, dsp_T, method)
        x = np.exp(1j * w * dsp_T)
    elif realization == "analog":
        from piezo_smc.circuits.loop_model import circuit_blocks
        parts, x = circuit_blocks(gains), 1j * w
    else:
        parts, x = block_polynomials(gains), 1j * w
    num, den = law_polynomials(gains, parts if observer else without_observer(parts))
    return np.polyval(num, x) / np.polyval(den, x)


def predicted(realization: str, plant: PlantParams, spec, frequencies, observer: bool = True,
              hysteresis_slope: float | None = None) -> np.ndarray:
    """x / F_ext [m/N] (complex) of `realization`'s linearized loop at `frequencies` [Hz] (module docstring);
    `hysteresis_slope` a (default the Bouc-Wen A: a small load from rest moves h along its initial slope)."""
    from piezo_smc.discrete.platform import DEFAULT_DELAY, PAPER_SAMPLE_RATE
    from piezo_smc.laws.design_rule import plant_polynomials
    from piezo_smc.laws.smc_dob import design
    a = plant.stage.bw_alpha if hysteresis_slope is None else hysteresis_slope
    w = 2 * np.pi * np.asarray(frequencies, float)
    s = 1j * w
    T = 1.0 / PAPER_SAMPLE_RATE
    gains = design(plant, spec)
    law = _law_at(realization, gains, observer, w, T, "euler")
    num, den = plant_polynomials(plant, a)
    loop = np.polyval(num, s) / np.polyval(den, s) * law
    if realization == "dsp":
        loop = loop * np.exp(-s * DEFAULT_DELAY * T) * (1 - np.exp(-s * T)) / (s * T)
    return stage_compliance(plant, frequencies) / (1.0 - loop)


def stage_compliance(plant: PlantParams, frequencies) -> np.ndarray:
    """x / F_ext [m/N] (complex) of the stage alone, without control (the flexure: -1 / (m s^2 + c s + k))."""
    st = plant.stage
    s = 2j * np.pi * np.asarray(frequencies, float)
    return -1.0 / (st.mass * s**2 + st.damping * s + st.stiffness)


def prediction_bracket(realization: str, plant: PlantParams, spec, frequency: float, observer: bool,
                       drive_v: float) -> tuple[float, float]:
    """(low, high) |x/F| [m/N] at `frequency` [Hz] over the hysteresis slopes the run's piezo swing `drive_v`
    [V] (amplitude; while tracking, the reference's swing included) spans: from rest h follows dh/dv = A - c h
    with |c| <= B + G and |h| <= A drive_v, so the small-signal slope a lies in [A (1 - (B + G) drive_v), A];
    widened by `FIT_FLOOR`."""
    st = plant.stage
    slopes = (st.bw_alpha * max(0.0, 1.0 - (st.bw_beta + st.bw_gamma) * drive_v), st.bw_alpha)
    values = [abs(predicted(realization, plant, spec, [frequency], observer, a)[0]) for a in slopes]
    return min(values) * (1 - FIT_FLOOR), max(values) * (1 + FIT_FLOOR)


def simulate(realization: str, run: dist.Disturbance, plant: PlantParams, spec, level: float | None,
             observer: bool):
    """One noise-free run of `run` on `realization` with the load at `level` [N] (None: unloaded)."""
    from piezo_smc.compare.run.runner import realization as simulate_function
    quiet = replace(plant, sensor=replace(plant.sensor, noise_rms=0.0))
    options = {"max_step": ANALOG_MAX_STEP} if realization == "analog" else {}
    load = None if level is None else run.load(level)
    return simulate_function(realization)(run.reference, run.duration, quiet, spec, load=load, observer=observer,
                                          **options)


def measure(realization: str, run: dist.Disturbance, plant: PlantParams, spec, level: float,
            observer: bool) -> dict:
    """The row of one (run, realization, observer): the deviation's figures (step: peak, recovery, residual;
    sine: the fundamental's |x/F|, its phase and the predicted bracket), SI."""
    start = time.process_time()
    loaded = simulate(realization, run, plant, spec, level, observer)
    x = loaded.position
    deviation = x - simulate(realization, run, plant, spec, None, observer).position if run.tracking else x
    t = loaded.time
    out = {"experiment": run.name, "realization": realization, "observer": "on" if observer else "off",
           "description": run.description, "load": run.kind, "load_level_n": level, "load_onset_s": run.onset,
           "tracking": run.tracking, "duration_s": run.duration, "noise": "noise-free (one run)",
           "solver": loaded.metadata.get("solver", ""), **({"stages": loaded.metadata["stages"]}
                                                          if "stages" in loaded.metadata else {})}
    u_max = float(np.abs(loaded.control[t >= run.onset]).max())
    out.update(drive_max_v=u_max, piezo_swing_v=plant.amplifier.gain * u_max)     # [V] controller, amplifier target
    if run.kind == "step":
        out.update(dist.step_metrics(t, deviation, run.onset))
    else:
        window = t >= run.fit_start - 1e-12
        amp = dist.fundamental(t[window], deviation[window], run.frequency)
        force = level * -1j * np.exp(-2j * np.pi * run.frequency * run.onset)     # F = Re(force e^{jwt})
        ratio = amp / force
        out.update({"frequency_hz": run.frequency, "fit_start_s": run.fit_start,
                    "peak_deviation_m": float(np.abs(deviation[window]).max()),
                    "fundamental_m": float(abs(amp)), "x_over_f_m_per_n": float(abs(ratio)),
                    "x_over_f_phase_deg": float(np.degrees(np.angle(ratio)))})
        pred = predicted(realization, plant, spec, [run.frequency], observer)[0]
        low, high = prediction_bracket(realization, plant, spec, run.frequency, observer,
                                       plant.amplifier.gain * float(np.abs(loaded.control[window]).max()))
        out.update({"predicted_x_over_f_m_per_n": float(abs(pred)), "predicted_low_m_per_n": low,
                    "predicted_high_m_per_n": high, "agrees": bool(low <= abs(ratio) <= high)})
    out["cpu_s"] = time.process_time() - start
    return out


def run_experiment(name: str, out_dir: Path, realizations=REALIZATIONS, plant: PlantParams | None = None,
                   spec=None, rule=None, fixed_gains: bool = False) -> Outcome:
    """The scripted experiment `name` (`compare.cases.disturbance.DISTURBANCES`): every run on each of
    `realizations` (in `REALIZATIONS`' order), observer on and off, on `plant` with the designs a run gives
    (`designs`); its rows, its figure and its report section (`compare.report.disturbance`)."""
    from piezo_smc.compare.report import disturbance as report
    plant = PlantParams() if plant is None else plant
    reals = [r for r in REALIZATIONS if r in realizations]
    specs = designs(plant, spec, rule, reals, fixed_gains)
    level = dist.force_level(plant)
    rows = [measure(r, run, plant, specs[r], level, on) for run in dist.DISTURBANCES[name]
            for r in reals for on in OBSERVER.values()]
    figures = []
    if name == "disturbance-sine":
        curves = {(r, state): predicted(r, plant, specs[r], report.CURVE_HZ, on)
                  for r in reals for state, on in OBSERVER.items()}
        figures.append(report.rejection_figure(rows, curves, stage_compliance(plant, report.CURVE_HZ),
                                               out_dir / "disturbance_rejection.png"))
    return Outcome(name, rows, figures, report.experiment_markdown(name, rows, level, plant))
