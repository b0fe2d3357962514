"""The DSP design space: the derivative bandwidth and the discretization method as design variables.

At the paper's platform (10 kHz, the default compute delay), the design rule (`laws.design_rule`) is
applied for each method and each `differentiator_hz` of its grid (`GRID`); each design's sensor-noise
position RMS is read in the frequency domain (`laws.frequency.noise_readout`): the stiffness/noise
front. A second rule, written down before the front was computed (docs/dsp.md), picks "the best
10 kHz code" from it (`pick`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from piezo_smc.compare.cases.rows import RunRow, Variant
from piezo_smc.compare.run.design import FRONT_POLES, _get, _make_key, _model, frozen_keys
from piezo_smc.compare.run.frequency import CIRCUIT_DESIGN
from piezo_smc.compare.run.runner import Task
from piezo_smc.discrete.frequency import position_plant
from piezo_smc.discrete.platform import DEFAULT_DELAY, PAPER_SAMPLE_RATE
from piezo_smc.laws.design_rule import BOUND_SUFFIX, DesignRule
from piezo_smc.laws.frequency import NoiseReadout, noise_readout
from piezo_smc.laws.smc_dob import DesignSpec, design
from piezo_smc.plants.pea import PlantParams

#: The second rule's factor: the best code's sensor-noise position RMS may be at most this many times the
#: circuit's (the 6 dB the design rule grants any disturbance, M_s <= 2; docs/dsp.md, written before the front).
NOISE_FACTOR = 2.0


#: The front's grid: per method, the derivative poles [Hz] designed (None: the method's derivative is a backward
#: difference (z - 1)/(T z), which has no pole to set: one point, the paper's Euler code). Every point is a
#: frozen design (`compare.run.design.FRONT_POLES`, and at the circuit's pole dsp-10kHz-tustin-delay0.2).
GRID = {"euler": (None,), "tustin": (*FRONT_POLES, DesignSpec().differentiator_hz)}


#: "The best 10 kHz code": the pick of `pick` from `front()` (2026-12-22, the default plant and rule;
#: tests/test_dsp_space.py checks that it still is), the design frozen as designs/dsp-10kHz-tustin-delay0.2.toml.
BEST_METHOD, BEST_DIFFERENTIATOR_HZ = "tustin", 20e3
#: The realization name of its rows in a run's summary (a DSP task of `Variant(best=True)`).
BEST_DSP = Variant(best=True).name("dsp")


def best_tasks(dsp: list[Task]) -> list[Task]:
    """The DSP's tasks (`compare.run.runner.Task`, realization 'dsp') as the best code's: its method and
    derivative pole, designed by the rule on its own loop, the row named `BEST_DSP`."""
    return [replace(t, spec=replace(t.spec, differentiator_hz=BEST_DIFFERENTIATOR_HZ),
                    options={**t.options, "method": BEST_METHOD}, variant=Variant(best=True)) for t in dsp]


@dataclass(frozen=True)
class Point:
    """One design of the front: its method and derivative pole [Hz] (None: a backward difference, no pole),
    the rule's error coefficient [s^2], the sensor-noise position RMS [m] (a = 0, nominal loop gain) and the
    same noise in the measured error (-S n, what a row's RMS holds) [m]."""

    method: str
    differentiator_hz: float | None
    error_coefficient: float
    noise_position_rms: float
    noise_measured_rms: float
    binding: str = ""               # what stops the design (`laws.design_rule.Design.binding`)
    source: str = ""                # where the design came from (frozen file, cache, search)

    @property
    def at_bound(self) -> bool:
        """True when a searched figure sits at its search bound (the bound, not the physics, stops it)."""
        return BOUND_SUFFIX in self.binding


def pick(front: list[Point], circuit_noise_rms: float, factor: float = NOISE_FACTOR) -> tuple[Point, bool]:
    """(the best 10 kHz code, whether it meets the noise cap): the least error coefficient among the points
    whose noise position RMS is at most `factor` x `circuit_noise_rms` [m] (the quieter on a tie); when none
    does, the quietest point and False."""
    cap = factor * circuit_noise_rms
    within = [p for p in front if p.noise_position_rms <= cap]
    if not within:
        return min(front, key=lambda p: p.noise_position_rms), False
    return min(within, key=lambda p: (p.error_coefficient, p.noise_position_rms)), True


def _noise(key: tuple, spec: DesignSpec) -> NoiseReadout:
    """The sensor noise through `spec` on `key`'s loop, a = 0, nominal gain, the default sensor noise."""
    model, plant = _model(key), key[1]
    sensor = PlantParams().sensor
    if key[0] == "dsp":
        return noise_readout(model, design(plant, spec), sensor, 0.0, position_plant(plant, model, 0.0))
    return noise_readout(model, design(plant, spec), sensor, 0.0)


def _point(method: str, differentiator_hz: float | None, key: tuple) -> Point:
    d = _get(key)
    n = _noise(key, d.spec)
    return Point(method, differentiator_hz, d.error_coefficient, n.position_rms, n.measured_rms, d.binding, d.source)


def _front_keys(rule: DesignRule, plant: PlantParams, delay: float) -> list[tuple[str, float | None, tuple]]:
    """(method, derivative pole [Hz] or None, design key) of every point of `GRID`."""
    return [(method, w_d, _make_key("dsp", plant, DesignSpec() if w_d is None else DesignSpec(differentiator_hz=w_d),
                                    rule, (float(PAPER_SAMPLE_RATE), method, float(delay))))
            for method, poles in GRID.items() for w_d in poles]


def front(rule: DesignRule = DesignRule(), plant: PlantParams = PlantParams(),
          delay: float = DEFAULT_DELAY) -> list[Point]:
    """Every design of `GRID` at the paper's sample rate and `delay` [samples], designed by `rule` (frozen for
    the defaults, else cached or searched: `compare.run.design`), with its noise position RMS. A point the rule
    finds no design for raises `ParameterError`."""
    return [_point(method, w_d, key) for method, w_d, key in _front_keys(rule, plant, delay)]


def section_data() -> dict:
    """What the report's section (`compare.report.dsp_space`) lays out: the front of the default plant and rule
    (the frozen designs': no search), the circuit's point, the rule's factor and its pick, as plain data."""
    points = front()
    circuit = _point("circuit", None, dict(frozen_keys())[CIRCUIT_DESIGN])
    best, met = pick(points, circuit.noise_position_rms)
    plain = lambda p: {"method": p.method, "differentiator_hz": p.differentiator_hz,    # noqa: E731
                       "error_coefficient_s2": p.error_coefficient, "noise_position_rms_m": p.noise_position_rms,
                       "noise_measured_rms_m": p.noise_measured_rms,
                       "binding": p.binding, "at_bound": p.at_bound, "source": p.source}
    return {"front": [plain(p) for p in points], "circuit": plain(circuit), "factor": NOISE_FACTOR,
            "best": plain(best), "met": met, "delay_samples": DEFAULT_DELAY}


def front_job(figures: Path) -> tuple[dict, Path]:
    """`section_data` and its figure (into `figures`): a run's side job (~3 CPU-s), on a worker beside the
    simulations, since neither depends on them."""
    from piezo_smc.compare.report.dsp_space import front_figure
    data = section_data()
    figures.mkdir(exist_ok=True)
    return data, front_figure(data, figures / "dsp_design_space.png")


def report_sections(drawn: tuple[dict, Path], rows: list[RunRow]) -> list[tuple[str, str, list]]:
    """The report's section (`compare.report.dsp_space.sections`) from `front_job`'s result and a run's `rows`."""
    from piezo_smc.compare.report.dsp_space import sections
    data, png = drawn
    return sections(data, rows, png)
