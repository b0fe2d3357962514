"""The design rule (`laws.design_rule`) applied to each realization's own loop model.

The ideal loop and the circuit share the circuit's design (the ideal loop is the
circuit's law without the circuit); the DSP gets its own at its sample rate and
compute delay. A task whose options say ``"gains": "fixed"`` keeps the spec it was
given (the `[design]` table of a parameters file, or another realization's design).

Where a design comes from, first hit wins:

1. **Frozen** (`FROZEN`, `designs/*.toml`): the designs of the default plant and rule are
   committed, reviewed data (the parts of the circuit included), so every machine builds and
   simulates the same board. Each is checked when read as the search's answers are (`_frozen`:
   figures in range, every case of the rule held): a file that breaks the rule is refused naming it
   and the cases. `piezo-smc design --write` regenerates them; `design --check`
   (run by `make test`) fails when one no longer satisfies the rule or sits more than
   `CHECK_MARGIN` above the search's error coefficient.
2. **Cached** (`cache_dir`): any other design is searched once and kept as a JSON entry named
   by the SHA-256 of its inputs and of the source of the layers below `compare`, with a schema
   and an HMAC-SHA256 of its content under a per-user secret (`SECRET_FILE`, 0600 in the cache):
   an entry edited by anyone who cannot read the secret fails it and is searched again (one line
   on stderr), as is one whose design breaks the rule. Entries are data: read bounded, never
   through a link, the spec is read, the margins are recomputed. The cache is used only under the
   build cache's rule (`support.native.cache_folder`: the folders this user's, no one else may
   write them); ``PIEZO_SMC_CACHE=off`` turns it off.
3. **Searched** (~2-5 s a design), in parallel on the executor for a run (`prepare`).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
import sys
import tempfile
import tomllib
from dataclasses import asdict, fields, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from piezo_smc.circuits.blocks import CircuitSpec
from piezo_smc.circuits.loop_model import analog_loop
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.compare.run.output import check_files, replace_files
from piezo_smc.discrete.law import SampledLoop
from piezo_smc.discrete.platform import DEFAULT_DELAY, DELAY_BAND, HOLD_AND_DELAY, PAPER_SAMPLE_RATE
from piezo_smc.laws.design_rule import BOUND_SUFFIX, BOUNDS, TIE_FRACTION, ContinuousLoop, Design, DesignRule, choose, evaluate, holds
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.support import native
from piezo_smc.support.cache_entries import read_private
from piezo_smc.support.config import ParameterError, from_mapping
from piezo_smc.plants.pea import PlantParams

#: Option values that ask for the task's spec as given.
FIXED = "fixed"
#: Where the frozen designs live (committed with the code).
FROZEN_DIR = Path(__file__).resolve().parents[2] / "designs"
#: The DSP design space's Tustin laws off the circuit's derivative pole (`compare.run.dsp_space.GRID`) [Hz]:
#: frozen like the rest, so that the front reads the same on every machine.
FRONT_POLES = (1.5e3, 3e3, 6e3, 10e3)
#: The designs the default runs use, frozen: (file stem, realization, loop options[, the derivative pole of
#: the base spec [Hz] where it is not the default's]). The DSP's are the paper's 10 kHz Euler law at every
#: delay of the report's band, the 100 kHz budget row, the Tustin law and the design space's front.
FROZEN = ((f"analog-{BOARD_OPAMP}", "analog", (BOARD_OPAMP, CircuitSpec())),
          *((f"dsp-10kHz-euler-delay{d:g}", "dsp", (10e3, "euler", d)) for d in DELAY_BAND),
          ("dsp-100kHz-euler-delay0.2", "dsp", (100e3, "euler", DEFAULT_DELAY)),
          ("dsp-10kHz-tustin-delay0.2", "dsp", (10e3, "tustin", DEFAULT_DELAY)),
          ("continuous-delay70us", "continuous", (HOLD_AND_DELAY,)),
          *((f"dsp-10kHz-tustin-wd{pole / 1e3:g}kHz-delay0.2", "dsp", (10e3, "tustin", DEFAULT_DELAY), pole)
            for pole in FRONT_POLES))
#: `design --check`: a frozen design may sit at most this fraction above the search's best error
#: coefficient (the tie-break gives up 0.5 %, the rounding to four digits a little more).
CHECK_MARGIN = 0.01
#: Version of the frozen files' and the cache entries' layout.
SCHEMA = 1


_DESIGNS: dict[tuple, Design] = {}


class Infeasible(str):
    """The message of a key for which the rule finds no design (kept, so the search is not repeated)."""


def _compute_or_why(key: tuple) -> Design | Infeasible:
    """`_compute`, with the rule's "no gains hold M_s" as a value (a band point may have no design)."""
    try:
        return _compute(key)
    except ParameterError as exc:
        return Infeasible(str(exc))


def _normalized(plant: PlantParams, base: DesignSpec) -> tuple[PlantParams, DesignSpec]:
    """The inputs a design depends on: the sensor's noise and the searched figures of `base` do not."""
    sensor = replace(plant.sensor, noise_seed=1, noise_onset=0.0, noise_rms=0.0)
    return replace(plant, sensor=sensor), DesignSpec(differentiator_hz=base.differentiator_hz)


def _make_key(kind: str, plant: PlantParams, base: DesignSpec, rule: DesignRule, args: tuple) -> tuple:
    if kind == "analog" and ":" in args[0]:                 # a vendor model: its file's content is an input
        from piezo_smc.circuits.vendor import vendor_opamp
        args = (*args, hashlib.sha256(vendor_opamp(args[0]).path.read_bytes()).hexdigest())
    return (kind, *_normalized(plant, base), rule, args)


def _model(key: tuple):
    """The loop model a design `key` is made on."""
    kind, plant, _, _, args = key
    if kind == "dsp":
        return SampledLoop(plant, *args)
    if kind == "continuous":
        return ContinuousLoop(plant, delay=args[0])
    opamp, circuit = args[:2]
    return analog_loop(plant, circuit, opamp)


def _compute(key: tuple) -> Design:
    """The searched design of a key (a picklable job for the executor)."""
    _, plant, base, rule, _ = key
    return choose(_model(key), plant, base, rule)


def _digest(key: tuple) -> str:
    """SHA-256 of a key's inputs (Python's float repr is exact: the same on every machine)."""
    return hashlib.sha256(repr(key).encode()).hexdigest()


def _get(key: tuple) -> Design:
    """The design of `key`; `ParameterError` when the rule finds none."""
    if key not in _DESIGNS:
        _DESIGNS[key] = _frozen(key) or _searched(key)
    found = _DESIGNS[key]
    if isinstance(found, Infeasible):
        raise ParameterError(str(found))
    return found


def _searched(key: tuple) -> Design | Infeasible:
    """The design of `key` from the cache, else searched now (and cached; an infeasible key is not)."""
    return _loaded(key) or _stored(key, _compute_or_why(key))


# --- frozen designs ---------------------------------------------------------------------------------

def frozen_keys() -> list[tuple[str, tuple]]:
    """(file stem, key) of every frozen design: the default plant, spec and rule."""
    plant, rule = PlantParams(), DesignRule()
    return [(stem, _make_key(kind, plant, DesignSpec(differentiator_hz=pole[0]) if pole else DesignSpec(), rule, args))
            for stem, kind, args, *pole in FROZEN]


@lru_cache(maxsize=4)
def _frozen_index(folder: Path | None = None) -> dict[str, Path]:
    """inputs digest -> frozen file, for the files of `folder` (default `FROZEN_DIR`) that exist."""
    folder = FROZEN_DIR if folder is None else folder
    index = {}
    for stem, key in frozen_keys():
        path = folder / f"{stem}.toml"
        if path.is_file():
            index[_digest(key)] = path
    return index


def _frozen(key: tuple, folder: Path | None = None) -> Design | None:
    """The frozen design of `key`, or None when `key` is not one of `FROZEN` or its file says other inputs.

    The file is checked as the search's answers are: its figures within their ranges, its `[rule]` the
    key's, every case of the rule held on the recomputed margins (`holds`); else `ParameterError`
    naming the file (and the cases it breaks). The check is the margins' evaluation the design needs
    anyway (`evaluate`, no search)."""
    path = _frozen_index(folder).get(_digest(key))
    if path is None:
        return None
    data = read_frozen(path)
    if data["inputs"]["sha256"] != _digest(key):
        return None
    d = _from_file(key, data, path)
    broken = _broken_cases(d)
    if broken:
        raise ParameterError(f"{path}: breaks the design rule ({'; '.join(broken)}); restore the committed file "
                             "(git checkout) or regenerate it with `piezo-smc design --write`")
    return d


def _from_file(key: tuple, data: dict[str, Any], path: Path) -> Design:
    """The `Design` of a frozen file's figures (`read_frozen` data) on `key`'s loop, margins recomputed;
    `ParameterError` naming the file when a figure is out of its range or its [rule] is not the key's."""
    _, plant, base, rule, _ = key
    try:
        spec = from_mapping(DesignSpec, data["spec"], "spec.")
        written = from_mapping(DesignRule, data["rule"], "rule.")
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}; regenerate it with `piezo-smc design --write`") from None
    if written != rule:
        raise ParameterError(f"{path}: its [rule] {asdict(written)} is not the rule it was made for {asdict(rule)}; "
                             "regenerate it with `piezo-smc design --write`")
    s = data["search"]
    return evaluate(_model(key), plant, spec, rule, 0, s["searched_coefficient"], s["target_coefficient"],
                    source=f"frozen ({path.parent.name}/{path.name})")


def _broken_cases(d: Design) -> list[str]:
    """The cases of the rule `d` breaks: 'label: unstable' or 'label: M_s x > bound' (empty when it holds)."""
    return [f"{c.label}: {'unstable' if not c.stable else f'M_s {c.sensitivity_peak:.4f} > {d.rule.max_sensitivity:g}'}"
            for c in d.margins if not (c.stable and c.sensitivity_peak <= d.rule.max_sensitivity)]


#: Tables and keys a frozen file must have (more are refused: a typo is not ignored).
_FROZEN_LAYOUT = {"schema": int, "inputs": dict, "rule": dict, "spec": dict, "search": dict, "case": list,
                  "part": list}


def read_frozen(path: Path) -> dict[str, Any]:
    """A frozen design file, checked for its layout; `ParameterError` (one line) when it is not one."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{path}: not a readable design file ({exc})") from None
    for name, kind in _FROZEN_LAYOUT.items():
        if name == "part" and name not in data:
            continue
        if not isinstance(data.get(name), kind):
            raise ParameterError(f"{path}: `{name}` missing or not a {kind.__name__}; regenerate with "
                                 "`piezo-smc design --write`")
    unknown = sorted(set(data) - set(_FROZEN_LAYOUT))
    if unknown or data["schema"] != SCHEMA:
        raise ParameterError(f"{path}: unknown layout (schema {data['schema']!r}, keys {unknown}); "
                             "regenerate with `piezo-smc design --write`")
    for name in ("searched_coefficient", "target_coefficient"):
        value = data["search"].get(name)
        if not isinstance(value, float) or not 0 < value < math.inf:
            raise ParameterError(f"{path}: search.{name} missing or not a positive finite number (got {value!r})")
    if not isinstance(data["inputs"].get("sha256"), str):
        raise ParameterError(f"{path}: inputs.sha256 missing")
    return data


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "inf" if v == math.inf else "nan" if math.isnan(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(str(v))


def _table(name: str, values: dict[str, Any], array: bool = False) -> list[str]:
    return [f"[[{name}]]" if array else f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in values.items()] + [""]


def frozen_text(stem: str, key: tuple, d: Design) -> str:
    """The TOML of a frozen design: its inputs, rule, figures, search result, cases (and the circuit's parts)."""
    kind, plant, base, rule, args = key
    lines = [f"# Frozen design `{stem}`: the design rule (docs/design.md) on the {d.model} loop, for the",
             "# default plant and rule. Reviewed data: run, verify, netlists and design read it.",
             "# `piezo-smc design --write` regenerates it; `piezo-smc design --check` (make test) fails when it no",
             f"# longer satisfies the rule or sits more than {CHECK_MARGIN:.0%} above the search's error coefficient.",
             f"schema = {SCHEMA}", ""]
    options = (f"op-amp {args[0]}, {args[1]!r}" if kind == "analog" else
               f"the ideal law behind a {args[0] * 1e6:.4g} us delay" if kind == "continuous" else
               f"sample rate {args[0]:g} Hz, {args[1]} law, compute delay {args[2]:g} samples"
               + _pole_words(base))
    lines += _table("inputs", {"realization": kind, "loop": d.model, "options": options, "sha256": _digest(key)})
    lines += _table("rule", asdict(rule))
    lines += _table("spec", asdict(d.spec))
    lines += _table("search", {"searched_coefficient": float(f"{d.searched_coefficient:.4g}"),
                               "target_coefficient": d.target_coefficient,
                               "error_coefficient": float(f"{d.error_coefficient:.4g}"),
                               "evaluations": d.evaluations, "binding": d.binding})
    for c in d.margins:
        lines += _table("case", {f.name: float(f"{getattr(c, f.name):.4g}") if isinstance(getattr(c, f.name), float)
                                 else getattr(c, f.name) for f in fields(c)}, array=True)
    for part in (circuit_parts(plant, d.spec, args[1]) if kind == "analog" else []):
        lines += _table("part", part, array=True)
    return "\n".join(lines)


def _pole_words(base: DesignSpec) -> str:
    """", derivative pole 1500 Hz" where `base`'s is not the default spec's, else nothing."""
    pole = base.differentiator_hz
    return "" if pole == DesignSpec().differentiator_hz else f", derivative pole {pole:g} Hz"


def circuit_parts(plant: PlantParams, spec: DesignSpec, circuit: CircuitSpec = CircuitSpec()) -> list[dict]:
    """Every sized part of the controller: designator, block, part reference, kind, value [ohm or F]."""
    from piezo_smc.circuits.blocks import controller_blocks
    from piezo_smc.circuits.bom import designators
    from piezo_smc.laws.smc_dob import design
    blocks = controller_blocks(plant, design(plant, spec), circuit)
    refs = designators(blocks)
    return [{"designator": refs[(b.name, p.ref)], "block": b.name, "ref": p.ref, "kind": p.kind, "value": p.value}
            for b in blocks for p in b.parts]


#: The words every frozen file begins with (`frozen_text`): `design --write` replaces only a file that does.
FROZEN_MARK = "# Frozen design `"


def write_frozen(folder: Path = FROZEN_DIR, executor=None) -> list[Path]:
    """Search every `FROZEN` design afresh (no cache) and write its file into `folder`.

    Written by `compare.run.output.replace_files`: the checkout's designs/ holds committed files, so a
    file there is replaced only when it begins with `FROZEN_MARK` (a user's own file by such a name,
    or a link, is refused before anything is written), and all files are put in place together."""
    check_files(folder, [f"{stem}.toml" for stem, *_ in FROZEN], FROZEN_MARK)     # before the searches
    keys = frozen_keys()
    found = list(executor.map(_compute, [k for _, k in keys], label=lambda k: f"design {k[0]}")
                 if executor is not None else map(_compute, [k for _, k in keys]))
    paths = replace_files(folder, {f"{stem}.toml": frozen_text(stem, key, d) for (stem, key), d in zip(keys, found)},
                          FROZEN_MARK)
    _frozen_index.cache_clear()
    _DESIGNS.clear()
    return paths


def check_frozen(folder: Path = FROZEN_DIR) -> list[tuple[str, bool, str]]:
    """(file, passed, why) for every `FROZEN` design in `folder`: present and for today's inputs; every
    case stable within the M_s bound; its coefficient within `CHECK_MARGIN` of a search's; the cases and
    (circuit) parts it lists equal to what its figures give."""
    out = []
    for stem, key in frozen_keys():
        name = f"{folder.name}/{stem}.toml"
        path = folder / f"{stem}.toml"
        try:
            data = read_frozen(path) if path.is_file() else None
            if data is None:
                out.append((name, False, "missing: regenerate with `piezo-smc design --write`"))
                continue
            if data["inputs"]["sha256"] != _digest(key):
                out.append((name, False, "made for other inputs (the default plant, rule or loop changed): "
                                         "regenerate with `piezo-smc design --write`"))
                continue
            out.append((name, *_verdict(key, _from_file(key, data, path), data)))
        except ParameterError as exc:
            out.append((name, False, str(exc).split(": ", 1)[-1]))
    return out


def _verdict(key: tuple, d: Design, data: dict[str, Any]) -> tuple[bool, str]:
    bad = _broken_cases(d)
    if bad:
        return False, "breaks the rule: " + "; ".join(bad)
    listed = [c.get("sensitivity_peak") for c in data["case"]]
    if len(listed) != len(d.margins) or any(not isinstance(m, float) or not math.isclose(m, c.sensitivity_peak, rel_tol=1e-3)
                                            for m, c in zip(listed, d.margins)):
        return False, "its [[case]] tables are not what its figures give: regenerate with `piezo-smc design --write`"
    if key[0] == "analog":
        parts = [(p["designator"], p["value"]) for p in circuit_parts(key[1], d.spec, key[4][1])]
        listed = [(p.get("designator"), p.get("value")) for p in data["part"]]
        if parts != listed:
            return False, "its [[part]] list is not what sizing its figures gives"
    searched = _searched(key)
    bound = searched.searched_coefficient * (1.0 + CHECK_MARGIN)
    if d.error_coefficient > bound:
        return False, (f"error coefficient {d.error_coefficient:.4g} s^2 is more than {CHECK_MARGIN:.0%} above "
                       f"the search's {searched.searched_coefficient:.4g} s^2")
    worst = max(c.sensitivity_peak for c in d.margins)
    return True, (f"holds the rule (worst M_s {worst:.4f}); coefficient {d.error_coefficient:.4g} s^2, "
                  f"{d.error_coefficient / searched.searched_coefficient - 1:+.2%} against the search's "
                  f"{searched.searched_coefficient:.4g}")


def at_search_bound(d: Design) -> list[str]:
    """The searched figures of `d` at a bound of the rule's search (`laws.design_rule.BOUNDS`, or the sampled
    filters' own limit), as `Design.binding` names them, e.g. ["gain_scale"]: there the bound, not the loop, stops it."""
    return [part.removesuffix(BOUND_SUFFIX) for part in d.binding.split("; ") if part.endswith(BOUND_SUFFIX)]


#: The markers around the generated table of the frozen designs in docs/design.md.
TABLE_MARKERS = ("<!-- frozen designs: generated by piezo_smc.compare.run.design.frozen_markdown -->",
                 "<!-- end of frozen designs -->")


def frozen_markdown(folder: Path = FROZEN_DIR) -> str:
    """The frozen designs as a Markdown table (docs/design.md carries it; a test compares),
    laid out by `compare.report.tables.designs_markdown`."""
    from piezo_smc.compare.report.tables import designs_markdown
    rows = []
    for stem, key in frozen_keys():
        d = _frozen(key, folder)
        label = ("analog circuit (TL07x)" if key[0] == "analog" else
                 f"continuous law behind {key[4][0] * 1e6:.4g} us (hold + delay)" if key[0] == "continuous" else
                 f"DSP {key[4][0] / 1e3:g} kHz, {key[4][1]}, delay {key[4][2]:g}{_pole_words(key[2])}")
        rows.append((label, d.spec, d.error_coefficient, d.searched_coefficient,
                     max(c.sensitivity_peak for c in d.margins), f"{stem}.toml", at_search_bound(d)))
    return designs_markdown(rows)


# --- the cache of searched designs -----------------------------------------------------------------

#: The layers whose code a design depends on (their source is part of the cache key).
_SOURCES = ("support", "plants", "laws", "circuits", "discrete")


def cache_dir() -> Path | None:
    """Where designs are kept: `support.native.cache_folder`('designs') under $PIEZO_SMC_CACHE, else
    $XDG_CACHE_HOME/piezo-smc (~/.cache); None when 'off', or when the folder or the root is not this
    user's alone (the build cache's rule: the designs are then searched, nothing is read or written)."""
    return native.cache_folder("designs")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 of the source of every module a design is computed by (the layers `_SOURCES` and this module)."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for path in sorted(p for d in _SOURCES for p in (root / d).rglob("*.py")) + [Path(__file__).resolve()]:
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def _entry_name(key: tuple) -> str:
    return hashlib.sha256((code_digest() + repr(key)).encode()).hexdigest()


def _cache_file(key: tuple) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / (_entry_name(key)[:32] + ".json")


#: The cache's secret (`_secret`): entries are signed with it (HMAC-SHA256), so that an entry edited by
#: anyone without it is not taken for the search's answer. Its size [bytes] and the largest entry read [bytes].
SECRET_FILE, SECRET_BYTES, ENTRY_MAX_BYTES = "entries.key", 32, 1 << 16


def _secret(folder: Path, make: bool) -> bytes | None:
    """The per-user secret in `folder`: `SECRET_BYTES` random bytes in a file of this user only it may read
    (0600). With `make`, a missing one (or one that is not so: a link, readable by others) is made anew,
    written whole to a 0600 temporary file and put in place by one link or rename (every entry signed
    with an earlier one is then searched again)."""
    path = folder / SECRET_FILE
    data = read_private(path, SECRET_BYTES, unread=True)
    if data is not None and len(data) == SECRET_BYTES:
        return data
    if not make:
        return None
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{SECRET_FILE}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(os.urandom(SECRET_BYTES))
        if os.path.lexists(path):
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)          # another process made one meanwhile: that one is the key
            except FileExistsError:
                pass
    finally:
        Path(tmp).unlink(missing_ok=True)
    data = read_private(path, SECRET_BYTES, unread=True)
    return data if data is not None and len(data) == SECRET_BYTES else None


def _signature(entry: dict[str, Any], secret: bytes) -> str:
    """HMAC-SHA256 of an entry's content (all but its "hmac") under the cache's secret."""
    content = json.dumps({k: v for k, v in entry.items() if k != "hmac"}, sort_keys=True).encode()
    return hmac.new(secret, content, hashlib.sha256).hexdigest()


def _loaded(key: tuple) -> Design | None:
    """The cached design of `key`, or None (no cache, no entry, or an entry that fails its checks: read as
    data, bounded, never through a link; signed with this user's secret; its design holds the rule)."""
    path = _cache_file(key)
    if path is None or not os.path.lexists(path):
        return None
    try:
        raw = read_private(path, ENTRY_MAX_BYTES)
        if raw is None:
            raise ValueError(f"not a regular file of this user's alone of at most {ENTRY_MAX_BYTES} bytes")
        entry = json.loads(raw.decode("utf-8"))
        secret = _secret(path.parent, make=False)
        if not (isinstance(entry, dict) and entry.get("schema") == SCHEMA and entry.get("key") == _entry_name(key)
                and secret is not None and isinstance(entry.get("hmac"), str)
                and hmac.compare_digest(entry["hmac"], _signature(entry, secret))):
            raise ValueError("schema, key or signature does not match")
        s = entry["search"]
        if not all(isinstance(s.get(k), (int, float)) for k in ("searched_coefficient", "target_coefficient",
                                                                  "evaluations")):
            raise ValueError("search result incomplete")
        _, plant, _, rule, _ = key
        spec = from_mapping(DesignSpec, entry["spec"], "spec.")
        d = evaluate(_model(key), plant, spec, rule, int(s["evaluations"]), float(s["searched_coefficient"]),
                     float(s["target_coefficient"]))
        if not holds(d):
            raise ValueError("the design breaks the rule")
        return d
    except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:   # ParameterError is a ValueError
        print(f"piezo-smc: design cache entry {path} ignored ({exc}); searching again", file=sys.stderr)
        return None


def _stored(key: tuple, d: Design | Infeasible) -> Design | Infeasible:
    """`d`, written to the cache atomically and signed (a failure to write is ignored: the cache is an
    optimization)."""
    path = _cache_file(key)
    if path is None or isinstance(d, Infeasible):
        return d
    entry = {"schema": SCHEMA, "key": _entry_name(key), "spec": asdict(d.spec),
             "search": {"searched_coefficient": d.searched_coefficient, "target_coefficient": d.target_coefficient,
                        "evaluations": d.evaluations}}
    try:
        native.make_cache_folder(path.parent)
        secret = _secret(path.parent, make=True)
        if secret is not None:
            entry["hmac"] = _signature(entry, secret)
            _atomic_write(path, json.dumps(entry, indent=1).encode())
    except OSError:
        pass
    return d


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def analog_design(plant: PlantParams, base: DesignSpec, rule: DesignRule, opamp: str = BOARD_OPAMP,
                  circuit: CircuitSpec = CircuitSpec()) -> Design:
    """The rule on the circuit's loop (law + differentiator feedback pole + op-amp GBW + plant)."""
    return _get(_make_key("analog", plant, base, rule, (opamp, circuit)))


def dsp_design(plant: PlantParams, base: DesignSpec, rule: DesignRule, sample_rate: float = 10e3,
               method: str = "euler", delay: float = DEFAULT_DELAY) -> Design:
    """The rule on the sampled loop (Euler law, ZOH plant, compute `delay` [samples])."""
    return _get(_make_key("dsp", plant, base, rule, (float(sample_rate), method, float(delay))))


def _key(realization: str, plant: PlantParams, base: DesignSpec, rule: DesignRule, options: dict[str, Any],
         analog_options: dict[str, Any] | None = None) -> tuple:
    if realization == "dsp":
        return _make_key("dsp", plant, base, rule, (float(options.get("sample_rate", PAPER_SAMPLE_RATE)),
                                                    options.get("method", "euler"),
                                                    float(options.get("delay", DEFAULT_DELAY))))
    if realization == "ideal" and options.get("loop_delay", 0.0) > 0:
        return _make_key("continuous", plant, base, rule, (float(options["loop_delay"]),))
    opts = options if realization == "analog" else (analog_options or {})
    return _make_key("analog", plant, base, rule, (opts.get("opamp", BOARD_OPAMP), opts.get("circuit", CircuitSpec())))


def design_for(realization: str, plant: PlantParams, base: DesignSpec, rule: DesignRule,
               options: dict[str, Any], analog_options: dict[str, Any] | None = None) -> Design:
    """The design a run of `realization` with `options` uses (`analog_options`: the circuit's, for 'ideal')."""
    return _get(_key(realization, plant, base, rule, options, analog_options))


def prepare(tasks, rule: DesignRule, analog_options: dict[str, Any], executor) -> None:
    """Compute every design `tasks` need that is not yet known, on `executor` (in parallel)."""
    prepare_keys([_key(t.realization, t.plant, t.spec, rule, t.options, analog_options) for t in tasks
                  if t.options.get("gains") != FIXED], executor)


def prepare_keys(wanted: list[tuple], executor) -> None:
    """Compute the designs of the keys `wanted` (`_make_key`) that are not yet known, on `executor` (in parallel)."""
    keys = []
    for k in wanted:
        if k not in _DESIGNS and k not in keys:
            known = _frozen(k) or _loaded(k)
            if known is not None:
                _DESIGNS[k] = known
            else:
                keys.append(k)
    if keys:
        for k, d in zip(keys, executor.map(_compute_or_why, keys, label=lambda k: f"design {k[0]}")):
            _DESIGNS[k] = _stored(k, d)


def designed(task, rule: DesignRule, analog_options: dict[str, Any] | None = None):
    """`task` with the spec the rule gives its realization (unchanged when its gains are fixed)."""
    options = dict(task.options)
    if options.pop("gains", None) == FIXED:
        return replace(task, options=options)
    d = design_for(task.realization, task.plant, task.spec, rule, options, analog_options)
    return replace(task, spec=d.spec, options=options)


def design_text(d: Design, plant: PlantParams) -> str:
    """What `piezo-smc design` prints: the rule, the chosen figures and gains, every case, the binding constraint."""
    from piezo_smc.laws.design_rule import error_coefficient
    from piezo_smc.laws.smc_dob import design
    s, g = d.spec, design(plant, d.spec)
    lines = [f"design rule on the {d.model} loop (docs/design.md):",
             f"  maximise k g C D / tau subject to M_s <= {d.rule.max_sensitivity:g} and stability, for hysteresis "
             f"a in {{0, {plant.stage.bw_alpha:g}}} x loop gain x{1 / d.rule.gain_headroom:.3g}..x{d.rule.gain_headroom:g}",
             "",
             "chosen figures (piezo-smc params names):",
             f"  design.surface_hz = design.reaching_hz = {s.surface_hz:.4g} Hz    C = D = {g.C:.5g} 1/s",
             f"  design.tau        = {s.tau * 1e3:.4g} ms",
             f"  design.observer_hz = {s.observer_hz:.4g} Hz                g = {g.g:.5g} 1/s",
             f"  design.gain_scale = {s.gain_scale:.4g}                      K = {g.K:.4g} V s^2/m "
             f"(observer m/T_N {g.K_obs:.4g}, nominal)",
             f"  design.differentiator_hz = {s.differentiator_hz:.4g} Hz (not searched)",
             f"  error coefficient w_n^2 tau / (k g C D) = {d.error_coefficient:.3g} s^2 at a = 0, "
             f"{error_coefficient(plant, s, plant.stage.bw_alpha):.3g} s^2 at a = {plant.stage.bw_alpha:g} "
             "(pp error ~ this x pp of x_d'')",
             "",
             f"  {'case':<32} {'stable':>6} {'M_s':>5} {'at [Hz]':>8} {'GM':>6} {'PM [deg]':>8} "
             f"{'f_c [Hz]':>8} {'slowest [1/s]':>13}"]
    for c in d.margins:
        gm = "inf" if c.gain_margin == float("inf") else f"{c.gain_margin:.2f}"
        lines.append(f"  {c.label:<32} {'yes' if c.stable else 'NO':>6} {c.sensitivity_peak:>5.2f} {c.peak_hz:>8.4g} "
                     f"{gm:>6} {c.phase_margin_deg:>8.1f} {c.crossover_hz:>8.4g} {c.decay:>13.4g}")
    lines += ["", f"binding: {d.binding}", *_bound_note(d),
              f"tie-break: the search's best coefficient {d.searched_coefficient:.4g} s^2, target "
              f"{d.target_coefficient:.4g} s^2 (+{TIE_FRACTION:.2%}, rounded up), then the largest distance to the "
              "M_s bound, figures rounded to 4 digits",
              f"source: {d.source}" + ("" if d.source.startswith("frozen") else
                                       f" ({d.evaluations} loop evaluations; not a frozen design: the parameters "
                                       "differ from the defaults of designs/)")]
    return "\n".join(lines) + "\n"


def _bound_note(d: Design) -> list[str]:
    """What a design at a search bound means, for `design_text` (nothing when none binds)."""
    at = at_search_bound(d)
    if not at:
        return []
    if at == ["gain_scale"] and d.spec.gain_scale <= BOUNDS["gain_scale"][0]:
        return ["  gain_scale at its lower bound: the rule's optimum lies beyond it, towards k -> 0 where the SMC's e'' "
                "path vanishes (a PI with the observer); the bound is the law's structure (docs/design.md, "
                "\"A stiffer plant\")"]
    return [f"  {', '.join(at)} at the search bound: the bound, not the loop, stops this design (docs/design.md)"]


def resolve(tasks, rule: DesignRule, analog_options: dict[str, Any], executor, fixed: bool = False,
            optional=lambda task: False):
    """`tasks` with the specs of the design rule (their own specs as given when `fixed`). A task the rule
    finds no design for is an `Infeasible` (its message) in the list when `optional(task)`, else the
    `ParameterError` is raised."""
    if fixed:
        return [replace(t, options={k: v for k, v in t.options.items() if k != "gains"}) for t in tasks]
    prepare(tasks, rule, analog_options, executor)
    out = []
    for t in tasks:
        try:
            out.append(designed(t, rule, analog_options))
        except ParameterError as exc:
            if not optional(t):
                raise
            out.append(Infeasible(str(exc)))
    return out
