"""Parameter files: what a TOML file may set, read once and checked (`piezo_smc.read_params`, ``--params``),
and the table of every parameter (`piezo_smc.params`, ``piezo-smc params``)."""

from __future__ import annotations

import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piezo_smc.discrete.platform import DS1102Timing
from piezo_smc.laws.design_rule import DesignRule, design_rule
from piezo_smc.laws.smc_dob import DesignSpec, design_spec
from piezo_smc.plants.pea import PlantParams, plant_params
from piezo_smc.support.config import ParameterError, describe, read_toml

#: a parameter file larger than this [bytes] is refused unread (a real one is a few hundred bytes)
MAX_PARAMS_BYTES = 1 << 20
#: The tables a parameter file may have; every entry of theirs is settable but `RUNNER_SET`.
TOML_TABLES = ("stage", "amplifier", "sensor", "design", "rule")
#: Entries of those tables that the runner sets for each experiment, refused in a file.
RUNNER_SET = ("sensor.noise_onset",)
PLANT_TABLES = ("stage", "amplifier", "sensor")


def settable(name: str) -> bool:
    """Whether a parameter file can set the entry `name` (``table.key``, as `piezo_smc.params` lists it)."""
    return name.split(".", 1)[0] in TOML_TABLES and name not in RUNNER_SET


def check_params_file(path: Path) -> None:
    """Refuse a parameter file that is not a regular file or is too large to be one (read nothing)."""
    try:
        info = path.stat()
    except FileNotFoundError:
        return                                  # read_toml says "not found"
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise ParameterError(f"{path}: not a regular file; give a TOML file")
    if info.st_size > MAX_PARAMS_BYTES:
        raise ParameterError(f"{path}: {info.st_size} bytes, over the {MAX_PARAMS_BYTES} a parameter file may have")


@dataclass(frozen=True)
class Params:
    """A parameter file's contents, checked: the plant, the design rule's start and fixed figures (`base`,
    the ``[design]`` table), the rule's constants (``[rule]``), the tables the file has, and its path
    (None: the defaults)."""

    plant: PlantParams
    base: DesignSpec
    rule: DesignRule
    tables: tuple[str, ...] = ()
    path: Path | None = None


def read_params(path: str | Path | None = None) -> Params:
    """The TOML parameter file `path` read once (None: the defaults): a `ParameterError` (a `ValueError`) naming
    the file and the entry when it is not a regular file of at most `MAX_PARAMS_BYTES`, has a table other than
    `TOML_TABLES`, sets a `RUNNER_SET` entry, or a value is unusable."""
    if path is None:
        return Params(PlantParams(), DesignSpec(), DesignRule())
    path = Path(path)
    check_params_file(path)
    tables = read_toml(path)
    unknown = sorted(set(tables) - set(TOML_TABLES))
    if unknown:
        raise ParameterError(f"{path}: unknown table [{unknown[0]}]; known: {', '.join(sorted(TOML_TABLES))}")
    sensor = tables.get("sensor")
    if isinstance(sensor, dict) and any(f"sensor.{key}" in RUNNER_SET for key in sensor):
        raise ParameterError(f"{path}: sensor.noise_onset is set by the runner for each experiment (its evaluation "
                             "start minus NOISE_SETTLE); it cannot be given")
    try:
        return Params(plant_params({k: v for k, v in tables.items() if k in PLANT_TABLES}),
                      design_spec(tables.get("design", {})), design_rule(tables.get("rule", {})), tuple(tables), path)
    except ParameterError as exc:
        message = str(exc)
        raise ParameterError(message if message.startswith(str(path)) else f"{path}: {message}") from None


@dataclass(frozen=True)
class Parameter:
    """One entry of `piezo_smc.params`: `value` in `unit` (SI), whether a parameter file can set it, and where
    it comes from (the code's documented source, or the file that changed it and the default)."""

    name: str
    value: Any
    unit: str
    settable: bool
    source: str


def parameter_table(given: Params, systems: list[tuple[str, Any, str, str]]) -> list[Parameter]:
    """Every parameter of `given` (plant, ``design.*``, ``rule.*``, ``dsp_platform.*``), then the other systems'
    rows `systems` ((name, value, unit, source), fixed by the code)."""
    def table(p: Params):
        return (describe(p.plant) + [("design." + n, v, u, s) for n, v, u, s in describe(p.base)]
                + [("rule." + n, v, u, s) for n, v, u, s in describe(p.rule)]
                + [("dsp_platform." + n, v, u, s) for n, v, u, s in describe(DS1102Timing())])

    defaults = {name: value for name, value, _, _ in table(read_params(None))}
    rows = [Parameter(name, value, unit, settable(name),
                      source if value == defaults[name] else f"from {given.path} (default {defaults[name]:g})")
            for name, value, unit, source in table(given)]
    return rows + [Parameter(name, value, unit, settable(name), source) for name, value, unit, source in systems]
