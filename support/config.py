"""Validated parameter dataclasses and their TOML loading.

Every parameter of the suite lives in one frozen dataclass field with its
default, unit and source. A field's constraint is declared in its metadata::

    mass: float = param(0.05, "kg", "> 0", "chosen: flexure stage ...")
    stiffness: float = param(3e5, "N/m", "1e3..1e10", "...")      # a closed range: lo..hi

A bounded range is checked before anything is built from the value (a stiffness of 1e308
passes "> 0" and breaks the linear algebra later).

`from_mapping` builds a dataclass from a (TOML) mapping, refusing unknown keys,
wrong types, NaN and values outside the constraint with a `ParameterError`
whose message names the field, e.g. ``stage.mass: must be > 0, got -1.0``.
The parameter dataclasses (the plant's tables, `DesignSpec`, `DesignRule`) call
`validate` when made, so one made in a script meets the same checks.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
import re
import tomllib
from pathlib import Path
from typing import Any, Mapping, TypeVar

T = TypeVar("T")

_CHECKS = {
    "> 0": (lambda v: v > 0, "must be > 0"),
    ">= 0": (lambda v: v >= 0, "must be >= 0"),
    "0..1": (lambda v: 0 <= v <= 1, "must be between 0 and 1"),
    "integer >= 0": (lambda v: v >= 0 and float(v).is_integer(), "must be a whole number >= 0"),
    "any": (lambda v: True, ""),
}
_RANGE = re.compile(r"^(integer )?([-+0-9.e]+)\.\.([-+0-9.e]+)$")


@lru_cache(maxsize=None)
def _check(check: str) -> tuple:
    """(test, message) of a constraint: one of `_CHECKS`, or a closed range ``lo..hi`` /
    ``integer lo..hi``."""
    if check in _CHECKS:
        return _CHECKS[check]
    whole, lo, hi = _RANGE.match(check).groups()
    lo, hi = float(lo), float(hi)
    if whole:
        return (lambda v: lo <= v <= hi and float(v).is_integer(), f"must be a whole number in {lo:g}..{hi:g}")
    return (lambda v: lo <= v <= hi, f"must be between {lo:g} and {hi:g}")


class ParameterError(ValueError):
    """A parameter value or file is unusable; the message names the field."""


def param(default: Any, unit: str, check: str = "> 0", source: str = "") -> Any:
    """A dataclass field with a unit, a constraint ('> 0', '>= 0', '0..1', 'integer >= 0', 'any', or a
    closed range 'lo..hi' / 'integer lo..hi') and a source."""
    if check not in _CHECKS and not _RANGE.match(check):
        raise ValueError(f"unknown check {check!r}")
    return dataclasses.field(default=default, metadata={"unit": unit, "check": check, "source": source})


def validate(obj: Any, prefix: str = "") -> None:
    """Check every numeric field of a dataclass (recursively) against its constraint."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            validate(value, name + ".")
            continue
        check = f.metadata.get("check")
        if check is not None:
            _refuse(name, value, check)


def _refuse(name: str, value: Any, check: str) -> None:
    """A `ParameterError` naming `name` unless `value` is a finite number that meets `check`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{name}: must be finite, got {value!r}")
    ok, message = _check(check)
    if not ok(value):
        raise ParameterError(f"{name}: {message}, got {value!r}")


def from_mapping(cls: type[T], mapping: Mapping[str, Any], prefix: str = "") -> T:
    """Build dataclass `cls` from defaults overridden by `mapping`; validate the result."""
    if not isinstance(mapping, Mapping):
        raise ParameterError(f"{prefix.rstrip('.') or 'parameters'}: must be a table, got {mapping!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ParameterError(
            f"{prefix}{unknown[0]}: unknown parameter; known here: {', '.join(sorted(fields))}"
        )
    values = {}
    defaults = cls()
    for name, value in mapping.items():
        default = getattr(defaults, name)
        if dataclasses.is_dataclass(default):
            value = from_mapping(type(default), value, f"{prefix}{name}.")
        elif isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[name] = value
        check = fields[name].metadata.get("check")
        if check is not None:                    # here, before a dataclass that checks itself names it its way
            _refuse(prefix + name, value, check)
    obj = dataclasses.replace(defaults, **values)
    validate(obj, prefix)
    return obj


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; any I/O or syntax problem becomes a one-line `ParameterError`."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"{path}: parameter file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{path}: malformed TOML: nested too deep") from None
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc.strerror}") from None


def describe(obj: Any, prefix: str = "") -> list[tuple[str, Any, str, str]]:
    """(name, value, unit, source) for every field, recursively: for reports and --help."""
    rows = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            rows += describe(value, f"{prefix}{f.name}.")
        else:
            rows.append((prefix + f.name, value, f.metadata.get("unit", ""), f.metadata.get("source", "")))
    return rows
