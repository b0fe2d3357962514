"""The result rows of a run and the identity of a variant, typed (SI units; None where there is no figure).

`compare.run` makes them (`runner.row`, `ensemble.aggregate`/`control_variate`, `budget.budget_rows`,
`budget.decomposition_rows`), `compare.report` and the API read their attributes, and summary.json holds
their `to_dict()`: the same JSON the rows were written as when they were dicts.

A `Variant` is what a task changes from its realization as built, as fields: the error budget's variant,
the gap decomposition's step, the best 10 kHz code, a sweep's frequency or sample rate. Its names
(`Variant.name`, `Variant.label`) are derived from the fields here and nowhere else; nothing parses one back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

#: The suffix of the best 10 kHz code's rows (`Variant.best`): the DSP's become "dsp-best".
BEST_SUFFIX = "-best"


@dataclass(frozen=True)
class Variant:
    """What a task varies from its realization as built (the default: nothing, a main row).

    budget : the error budget's variant (`compare.cases.variants`, e.g. "ideal ADC"), "" for none
    gap_step : the gap decomposition's step (`variants.STEPS`, `variants.NOISE_FREE`), "" for none
    best : the best 10 kHz code's run (`compare.run.dsp_space.best_tasks`)
    frequency_hz : a frequency sweep's point: the sine's frequency [Hz]
    sample_rate_hz : a sample-rate sweep's point: the DSP's sample rate [Hz]
    """

    budget: str = ""
    gap_step: str = ""
    best: bool = False
    frequency_hz: float | None = None
    sample_rate_hz: float | None = None

    @property
    def is_sweep_point(self) -> bool:
        """Whether the task is a point of a sweep (`compare.run.sweep`)."""
        return self.frequency_hz is not None

    @property
    def suffix(self) -> str:
        """What `name` adds to the realization: "-best", "@5Hz", "@10000Sps" or ""."""
        text = BEST_SUFFIX if self.best else ""
        if self.sample_rate_hz is not None:
            return f"{text}@{self.sample_rate_hz:g}Sps"
        return f"{text}@{self.frequency_hz:g}Hz" if self.frequency_hz is not None else text

    def name(self, realization: str) -> str:
        """The row's realization as summary.json and the tables show it: "dsp", "dsp-best", "analog@5Hz",
        "dsp@10000Sps" (the budget's and the gap's variants apart: `label`)."""
        return realization + self.suffix

    def label(self, realization: str) -> str:
        """The task's name in the progress and in messages: `name`, then " [budget variant]" or
        " {gap: step}"."""
        text = self.name(realization)
        if self.budget:
            text += f" [{self.budget}]"
        return text + (f" {{gap: {self.gap_step}}}" if self.gap_step else "")


@dataclass(frozen=True)
class Stat:
    """One figure over an ensemble's seeds, in the figure's unit ([m] for a pp error, [%] for a percentage):
    mean, sample standard deviation (std), standard error of the mean se = std / sqrt(n), min, max; all None
    when a run had no finite value."""

    mean: float | None
    std: float | None
    se: float | None
    min: float | None
    max: float | None

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "std": self.std, "se": self.se, "min": self.min, "max": self.max}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Stat":
        """The inverse of `to_dict` (a control variate's `ControlVariateStat`)."""
        if "offset" in d:
            return ControlVariateStat(d["mean"], d["std"], d["se"], d["min"], d["max"], d["offset"],
                                      tuple(d["ngspice"]))
        return Stat(d["mean"], d["std"], d["se"], d["min"], d["max"])


@dataclass(frozen=True)
class ControlVariateStat(Stat):
    """A `Stat` of the analog circuit's control variate (`compare.run.ensemble.control_variate`): the ideal
    loop's ensemble shifted by `offset` (the mean of analog - ideal over the ngspice seeds, None when not
    finite), and the ngspice runs' own values."""

    offset: float | None = None
    ngspice: tuple[float | None, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "min": self.min, "max": self.max, "std": self.std, "se": self.se,
                "offset": self.offset, "ngspice": list(self.ngspice)}


#: The averaged figures whose statistics a row's `Ensemble` keeps.
ENSEMBLE_FIGURES = ("error_pp_m", "error_pct", "true_error_pp_m")


@dataclass(frozen=True)
class Ensemble:
    """How a row's figures were averaged: n seeds (`seeds`), the `method` in words, what the spread means
    (`spread`), and the statistics of the pp error [m], the error [%] and the true pp error [m];
    `ngspice_seeds`: the seeds ngspice ran (a control variate), None otherwise."""

    n: int
    seeds: tuple[int, ...]
    method: str
    spread: str
    error_pp_m: Stat
    error_pct: Stat
    true_error_pp_m: Stat
    ngspice_seeds: tuple[int, ...] | None = None

    def stat(self, name: str) -> Stat:
        """The statistic of the figure `name`, one of `ENSEMBLE_FIGURES`."""
        if name not in ENSEMBLE_FIGURES:
            raise ValueError(f"an ensemble keeps statistics of {', '.join(ENSEMBLE_FIGURES)}, not {name!r}")
        return getattr(self, name)

    def to_dict(self) -> dict[str, Any]:
        """The ensemble as summary.json holds it (a control variate's keys in the order its dict rows had)."""
        head: dict[str, Any] = {"n": self.n, "seeds": list(self.seeds)}
        if self.ngspice_seeds is None:
            head |= {"method": self.method, "spread": self.spread}
        else:
            head |= {"spread": self.spread, "ngspice_seeds": list(self.ngspice_seeds), "method": self.method}
        return head | {"error_pp_m": self.error_pp_m.to_dict(), "error_pct": self.error_pct.to_dict(),
                       "true_error_pp_m": self.true_error_pp_m.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Ensemble":
        """The inverse of `to_dict`."""
        seeds = d.get("ngspice_seeds")
        return Ensemble(d["n"], tuple(d["seeds"]), d["method"], d["spread"], Stat.from_dict(d["error_pp_m"]),
                        Stat.from_dict(d["error_pct"]), Stat.from_dict(d["true_error_pp_m"]),
                        None if seeds is None else tuple(seeds))


@dataclass(frozen=True)
class DelayBand:
    """A DSP row's ensembles over the compute delays of `discrete.platform.DELAY_BAND` [samples]: at each, the
    mean pp error [m], its sigma [m], the mean error [%] and the design's figures (None where the delay has no
    design); `no_design`: the delay (as "%g") -> why the rule found none."""

    delay_samples: tuple[float, ...]
    error_pp_m: tuple[float | None, ...]
    error_pp_std_m: tuple[float | None, ...]
    error_pct: tuple[float | None, ...]
    spec: tuple[dict | None, ...]
    no_design: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"delay_samples": list(self.delay_samples), "error_pp_m": list(self.error_pp_m),
                "error_pp_std_m": list(self.error_pp_std_m), "error_pct": list(self.error_pct),
                "spec": list(self.spec), "no_design": dict(self.no_design)}


@dataclass(frozen=True)
class CodeDifferences:
    """How a C law's DAC codes differ from the Python law's (`discrete.codegen.dac_code_stats`): over `samples`
    samples, `differing` codes, the largest |difference| [codes], and the first differing sample (None: none;
    a check combined over runs keeps no index)."""

    samples: int
    differing: int
    max_difference: int
    first_index: int | None = None


@dataclass(frozen=True)
class LawCheck:
    """A generated C law run beside the Python law on the same noise (`compare.report.lawcheck`): the C `law`,
    the differing codes in closed loop and on a replay of the Python run's ADC codes, and the pp error of each
    law over the window [m]; `runs`: the runs a combined check sums (None: one run's)."""

    law: str
    closed_loop: CodeDifferences
    replay: CodeDifferences
    error_pp_m: float
    python_error_pp_m: float
    runs: int | None = None

    def to_dict(self) -> dict[str, Any]:
        def codes(c: CodeDifferences) -> dict[str, Any]:
            out = {"samples": c.samples, "differing": c.differing, "max_difference": c.max_difference}
            return out if self.runs is not None else out | {"first_index": c.first_index}
        head: dict[str, Any] = {"law": self.law} | ({} if self.runs is None else {"runs": self.runs})
        return head | {"closed_loop": codes(self.closed_loop), "replay": codes(self.replay),
                       "error_pp_m": self.error_pp_m, "python_error_pp_m": self.python_error_pp_m}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "LawCheck":
        """The inverse of `to_dict`."""
        return LawCheck(d["law"], CodeDifferences(**d["closed_loop"]), CodeDifferences(**d["replay"]),
                        d["error_pp_m"], d["python_error_pp_m"], d.get("runs"))


#: A row's figures that an ensemble averages (`compare.run.ensemble`).
AVERAGED = ("error_pp_m", "error_pct", "true_error_pp_m", "error_rms_m", "error_max_abs_m")


@dataclass(frozen=True)
class RunRow:
    """One run's summary row, or an ensemble's (then the figures are the means and `ensemble` says over what).

    experiment : its name; realization : "ideal", "analog" or "dsp"; variant : what the run varies (`Variant`);
    reference_pp_m : the reference's pp over the window [m]; error_pp_m, error_pct : the measured error's pp
    [m] and its share of the reference's pp [%]; paper_error_pp_m, paper_error_pct : the paper's figure for this
    realization (None without one); error_rms_m, error_max_abs_m : RMS and largest |error| [m];
    true_error_pp_m : the pp of reference - true position [m]; seed : the noise seed; noise_onset_s : when the
    noise starts [s]; startup_s, duration_s : the start-up window and the run's length [s]; wall_s : the
    wall time (an ensemble's: the sum over its runs) [s]; solver : the realization's solver; settings : the
    realization's own metadata (its keys differ per realization, `laws.result.TrackingResult.metadata`);
    law_check : a C law's run beside the Python law (`compare.report.lawcheck`), None without one;
    ensemble : the noise ensemble the figures are the means of, None for one run; delay_band : the DSP's
    ensembles over the compute delay, None elsewhere.
    """

    experiment: str
    realization: str
    variant: Variant
    reference_pp_m: float | None
    error_pp_m: float | None
    error_pct: float | None
    paper_error_pp_m: float | None
    paper_error_pct: float | None
    error_rms_m: float | None
    error_max_abs_m: float | None
    true_error_pp_m: float | None
    seed: int
    noise_onset_s: float
    startup_s: float
    duration_s: float
    wall_s: float
    solver: str
    settings: dict[str, Any]
    law_check: LawCheck | None = None
    ensemble: Ensemble | None = None
    delay_band: DelayBand | None = None

    @property
    def name(self) -> str:
        """The realization as the tables and summary.json show it (`Variant.name`: "dsp", "dsp-best")."""
        return self.variant.name(self.realization)

    @property
    def tracking_lost(self) -> bool:
        """True when the pp error exceeds the reference's own pp (or either is missing): the stage did not
        track (loop unstable or saturated), so the figure is not a tracking error."""
        err, ref = self.error_pp_m, self.reference_pp_m
        return err is None or ref is None or err > ref

    def stat(self, name: str) -> Stat | None:
        """The ensemble statistic of the figure `name` when the row is the mean of more than one run, the
        ensemble keeps that figure's (`ENSEMBLE_FIGURES`) and it has a finite mean, else None."""
        if self.ensemble is None or self.ensemble.n <= 1 or name not in ENSEMBLE_FIGURES:
            return None
        s = self.ensemble.stat(name)
        return s if s.mean is not None else None

    def to_dict(self) -> dict[str, Any]:
        """The row as summary.json holds it (the keys of the dict rows it replaces)."""
        out = {"experiment": self.experiment, "realization": self.name, "reference_pp_m": self.reference_pp_m,
               "error_pp_m": self.error_pp_m, "error_pct": self.error_pct, "paper_error_pp_m": self.paper_error_pp_m,
               "paper_error_pct": self.paper_error_pct, "error_rms_m": self.error_rms_m,
               "error_max_abs_m": self.error_max_abs_m, "true_error_pp_m": self.true_error_pp_m, "seed": self.seed,
               "noise_onset_s": self.noise_onset_s, "startup_s": self.startup_s, "duration_s": self.duration_s,
               "wall_s": self.wall_s, "solver": self.solver, "settings": self.settings}
        if self.law_check is not None:
            out["law_check"] = self.law_check.to_dict()
        if self.ensemble is not None:
            out["ensemble"] = self.ensemble.to_dict()
        if self.delay_band is not None:
            out["delay_band"] = self.delay_band.to_dict()
        if self.variant.is_sweep_point:
            out |= {"frequency_hz": self.variant.frequency_hz, "sample_rate_hz": self.variant.sample_rate_hz}
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "RunRow":
        """A sweep's row from its sweep.json entry (the inverse of `to_dict` for a sweep point: the variant is
        its frequency and sample rate, and the realization the name without the suffix they give)."""
        variant = Variant(frequency_hz=d.get("frequency_hz"), sample_rate_hz=d.get("sample_rate_hz"))
        ensemble, band = d.get("ensemble"), d.get("delay_band")
        return RunRow(
            experiment=d["experiment"], realization=d["realization"].removesuffix(variant.suffix), variant=variant,
            **{k: d[k] for k in ("reference_pp_m", "error_pp_m", "error_pct", "paper_error_pp_m", "paper_error_pct",
                                 "error_rms_m", "error_max_abs_m", "true_error_pp_m", "seed", "noise_onset_s",
                                 "startup_s", "duration_s", "wall_s", "solver", "settings")},
            law_check=None if d.get("law_check") is None else LawCheck.from_dict(d["law_check"]), ensemble=None if ensemble is None else Ensemble.from_dict(ensemble),
            delay_band=None if band is None else DelayBand(**{k: v if k == "no_design" else tuple(v)
                                                            for k, v in band.items()}))


@dataclass(frozen=True)
class BudgetRow:
    """One row of the error budget: `run` (seed 1) of the budget's `variant` on `experiment`, None when the
    rule found no design for it (`no_design` says why); change_vs_built_m : its pp error minus the as-built
    variant's [m], None without either."""

    experiment: str
    realization: str
    variant: str
    run: RunRow | None
    change_vs_built_m: float | None = None
    no_design: str | None = None

    @property
    def tracking_lost(self) -> bool:
        """True without a run, or when its run lost tracking (`RunRow.tracking_lost`)."""
        return self.run is None or self.run.tracking_lost

    def to_dict(self) -> dict[str, Any]:
        if self.run is None:
            return {"experiment": self.experiment, "realization": self.realization, "error_pp_m": None,
                    "error_pct": None, "no_design": self.no_design, "variant": self.variant,
                    "change_vs_built_m": self.change_vs_built_m}
        return self.run.to_dict() | {"realization": self.realization, "variant": self.variant,
                                     "change_vs_built_m": self.change_vs_built_m}


@dataclass(frozen=True)
class GapStep:
    """One step of the gap's decomposition over its seeds: mean pp error, its sigma [m] and the seed count."""

    error_pp_m: float | None
    std_m: float | None
    n: int

    def to_dict(self) -> dict[str, Any]:
        return {"error_pp_m": self.error_pp_m, "std_m": self.std_m, "n": self.n}


@dataclass(frozen=True)
class GapRow:
    """The DSP/analog gap of one experiment taken apart (`compare.run.budget.decomposition_rows`).

    circuit_m : the circuit's mean pp error [m] (the main row of `circuit_realization`); steps : each step's
    (`variants.STEPS`) ensemble, None where it has no design; increments_m : each step minus the one before
    [m]; noise_free_m : the as-built DSP without sensor noise [m]; coefficients_s2 : the rule's error
    coefficient [s^2] of each loop, by name (None: no design).
    """

    experiment: str
    circuit_m: float | None
    circuit_realization: str
    steps: dict[str, GapStep | None]
    increments_m: dict[str, float | None]
    noise_free_m: float | None
    coefficients_s2: dict[str, float | None]

    def to_dict(self) -> dict[str, Any]:
        return {"experiment": self.experiment, "circuit_m": self.circuit_m,
                "circuit_realization": self.circuit_realization,
                "steps": {s: None if v is None else v.to_dict() for s, v in self.steps.items()},
                "increments_m": dict(self.increments_m), "noise_free_m": self.noise_free_m,
                "coefficients_s2": dict(self.coefficients_s2)}
