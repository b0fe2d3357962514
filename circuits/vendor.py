"""A vendor's op-amp model by path (``--opamp FILE.lib:SUBCKT[:PINS]``), and a Boyle-style model
file generated from datasheet figures to test that path.

Pin order: a vendor subcircuit's ports are named by role in `PINS` order unless the spec
says otherwise. The default is the order of TI's and ADI's PSpice models (``1 IN+ 2 IN- 3 V+
4 V- 5 OUT``, e.g. TI's tl071.lib). Another order is given by role, in the subcircuit's port
order: ``FILE.lib:OPA1:out,in-,in+,v+,v-`` (or ``--pins out,in-,in+,v+,v-``); a 3-port model
without supply pins takes ``in+,in-,out``. The wrapper ``oa_vendor_<subckt> inp inn out``
includes the file and powers the part from +-`SUPPLY`.

Model files are data: `model_cards` parses the file and passes on only `CARDS` and element
lines (continuation lines joined); ``.include``/``.lib`` of a file in the model's own folder are
inlined (``.lib FILE SECTION`` only that section). ``.control`` (it runs commands, ``shell``
among them), any other dot card, an include outside the folder, an include cycle and files over
`MAX_MODEL_BYTES` are refused with one line. The deck gets the cards inline, never the path.
`check_loads` runs ngspice on the model in a child process with `CHECK_TIMEOUT_S` and
`CHECK_MEMORY_BYTES`, so that a model on which ngspice crashes or runs away is one line; it also
measures the model's GBW (its open-loop gain's unity crossover, `gbw_of`), which the design rule's
loop model uses for a redesign (`circuits.loop_model`, ``verify --redesign``, ``run``, ``design``); by default
``verify`` checks the frozen TL07x board with the vendor model in each op-amp section.

Vendor files as they come: a line of control bytes only (the DOS end-of-file 0x1A after ``.ends`` of TI's
"Parts 4.01" files) is dropped with a note (`VendorOpAmp.notes`, printed as a warning), one inside a card
refused. Down to the element, a model is data: XSPICE ``A`` elements, ``.model`` types outside
`MODEL_TYPES` (code models) and any card naming a file (`FILE_WORD`) are refused before ngspice runs.

PSpice syntax: a file using PSpice-only constructs (`PSPICE_MARKERS`: ``VALUE=``, ``TABLE``,
``LAPLACE``, ``.FUNC``, ``if()``, ``VSWITCH``...) is run with ngspice's PSpice compatibility mode
`PSPICE_MODE` (``psa``: ngspice 39's ``ps`` translates only included files, not the inlined cards),
announced by a ``* ngbehavior=psa`` line that `circuits.ngspice.run` obeys.

`boyle_model` writes the classic Boyle et al. (IEEE JSSC 1974) macromodel with a JFET input
pair, the structure of TI's PSpice TL071 model, from A0, GBW, SR, rails and Rout:
C2 (Miller) = `BOYLE_C2`; ISS = SR C2 (slew); GA = 1/RD = 2 pi GBW C2 and the JFETs'
gm = GA (BETA = GA^2 / (2 ISS)), so the input stage has unit gain and GBW = GA / (2 pi C2);
RO1 = RO2 = Rout/2 (open-loop DC output resistance Rout); GB = A0 / (GA RO2) gives A0;
the output clamps (DC, DE with VC, VE fed back into FB) stop at the datasheet's swing.
No second pole, output current limit or common-mode gain: like the built-in macromodel.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import stat
import subprocess
import sys
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
from pathlib import Path

from piezo_smc.circuits.opamps import BOARD_OPAMP, OPAMPS, OPAMP_MODELS, OpAmp

PINS = ("in+", "in-", "v+", "v-", "out")
#: Supply of a vendor model's power pins [V] (+-15 V, the datasheet conditions of tl07x/op27).
SUPPLY = 15.0
#: ngspice 39's PSpice mode for a file with `PSPICE_MARKERS`: "psa" (PSpice syntax in every card; "ps" translates
#: only included files, and the deck gets the cards inline: VSWITCH and if() then failed to load).
PSPICE_MODE = "psa"
PSPICE_MARKERS = re.compile(r"(\bvalue\s*=|\btable\b|\blaplace\b|^\s*\.func\b|\bif\s*\(|\blimit\s*\(|\b[vi]switch\b)",
                            re.IGNORECASE | re.MULTILINE)
#: Miller capacitor of the generated Boyle model [F] (the value of TI's TL071 model).
BOYLE_C2 = 15e-12
#: Saturation current of the generated model's clamp diodes [A] (TI's TL071 model).
DIODE_IS = 800e-18
#: Gain of the clamp-current feedback into FB [A/A] (TI's TL071 model).
CLAMP_GAIN = 5e6
THERMAL_VOLTAGE = 0.025865     # [V] at 27 C


#: The dot cards a model file may hold (besides ``.include``/``.lib``, inlined, and ``.end``, dropped).
CARDS = (".subckt", ".ends", ".model", ".param", ".func")
#: The ``.model`` types a model file may use: SPICE's primitive devices (ngspice manual ch. 7-11, and PSpice's
#: VSWITCH/ISWITCH, which ngspice's PSpice mode reads as SW/CSW). Anything else is an XSPICE code model
#: (``filesource``, ``d_source``...: C code that may read files), refused.
MODEL_TYPES = frozenset({"r", "res", "c", "cap", "l", "ind", "sw", "csw", "vswitch", "iswitch", "urc", "ltra",
                         "d", "npn", "pnp", "njf", "pjf", "nmos", "pmos", "nmf", "pmf", "nhfet", "phfet",
                         "vdmos"})
#: A word that names a file (``file=``, ``input_file=``...): refused in any card, so ngspice never opens a path
#: the model names.
FILE_WORD = re.compile(r"\b(?:\w+_)?file\b", re.IGNORECASE)
#: Control bytes (C0 but tab, LF, CR; DEL), e.g. the DOS end-of-file 0x1A after ``.ends`` of TI's "Parts 4.01"
#: files: dropped with a note on a line of their own, refused inside a card.
CONTROL_BYTES = re.compile(r"[\x00-\x08\x0b-\x0c\x0e-\x1f\x7f]")
#: A model file, or all the files it includes together, larger than this [bytes] is refused.
MAX_MODEL_BYTES = 4 << 20
#: Includes nested deeper than this [files] are refused.
MAX_INCLUDE_DEPTH = 8
#: Wall time [s] and address space [bytes] of the child process that first runs ngspice on a model.
CHECK_TIMEOUT_S = 60.0
CHECK_MEMORY_BYTES = 4 << 30


class VendorModelError(ValueError):
    """A vendor op-amp spec that cannot work (one line: what is wrong, how to fix it)."""


@dataclass(frozen=True)
class VendorOpAmp:
    """A vendor's subcircuit wrapped as ``oa_vendor_<subckt> inp inn out``.

    path : the model file;  subckt : its subcircuit name;  pins : roles in the port order;
    compat : 'ps' when the file needs ngspice's PSpice compatibility mode, else '';
    offset : input offset added in series with IN+ [V] (Monte Carlo).
    """

    path: Path
    subckt_model: str
    pins: tuple[str, ...]
    compat: str
    offset: float = 0.0
    suffix: str = ""
    cards: str = field(default="", repr=False, compare=False)     # `model_cards` of `path`
    gbw: float = field(default=math.inf, compare=False)            # [Hz] measured by `check_loads`
    aids: bool = field(default=False, compare=False)               # its operating point needs `ngspice.OP_AIDS`
    notes: tuple[str, ...] = field(default=(), compare=False)      # what `model_cards` dropped (control bytes)

    @property
    def name(self) -> str:
        return f"{self.path}:{self.subckt_model}"

    @property
    def subckt_name(self) -> str:
        return f"oa_vendor_{re.sub(r'[^a-z0-9_]', '_', self.subckt_model.lower())}{self.suffix}"

    def variant(self, suffix: str, gbw: float, offset: float) -> "VendorOpAmp":
        """The same model with an input offset [V]; a vendor model's GBW is its own (`gbw` unused)."""
        return VendorOpAmp(self.path, self.subckt_model, self.pins, self.compat, offset, f"_{suffix}", self.cards,
                           aids=self.aids)

    def subckt(self) -> str:
        nodes = {"in+": "inp_os" if self.offset else "inp", "in-": "inn", "out": "out", "v+": "vcc", "v-": "vee"}
        source = str(self.path).encode("unicode_escape").decode()          # one comment line, whatever the name
        lines = ([f"* ngbehavior={self.compat}"] if self.compat else []) + (
            ["* piezo-smc: op aids"] if self.aids else []) + (
            [f"* cards of the model file {source} (circuits/vendor.py model_cards)", self.cards]
            if not self.suffix else ["* (model file included once, above)"]) + [
            f".subckt {self.subckt_name} inp inn out",
            f"* vendor model {self.subckt_model}; ports {' '.join(self.pins)}",
        ]
        if "v+" in self.pins:
            lines += [f"Vcc vcc 0 dc {SUPPLY:g}", f"Vee vee 0 dc {-SUPPLY:g}"]
        if self.offset:
            lines.append(f"Vos inp_os inp dc {self.offset:.6g}")
        lines += [f"X1 {' '.join(nodes[p] for p in self.pins)} {self.subckt_model}", ".ends"]
        return "\n".join(lines)


def _logical_lines(text: str, notes: list[str] | None = None, where: str = "") -> list[tuple[int, str]]:
    """(first line number, text) of every card: continuation lines joined, comments dropped; a line of
    control bytes only is dropped with a note in `notes` (`where`: the file), one inside a card refused."""
    out: list[tuple[int, str]] = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if notes is not None and CONTROL_BYTES.search(line):
            shown = " ".join(f"0x{ord(c):02x}" for c in dict.fromkeys(CONTROL_BYTES.findall(line)))
            if CONTROL_BYTES.sub("", line).strip():
                raise VendorModelError(f"{where}:{number}: control byte {shown} inside a card; remove it")
            notes.append(f"{where}:{number}: control byte {shown} dropped (a DOS end-of-file mark is one)")
            continue
        if line.startswith("+") and out:
            out[-1] = (out[-1][0], out[-1][1] + " " + line[1:])
        elif line and not line.startswith("*"):
            out.append((number, line))
    return out


def _read_model(path: Path, used: int) -> str:
    """The text of model file `path` (`used` bytes read before it): a regular file (a FIFO or a device is
    refused at once, opened without blocking), all files together at most `MAX_MODEL_BYTES`."""
    try:
        with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC), "rb") as f:
            info = os.fstat(f.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise VendorModelError(f"op-amp model file {path}: not a regular file")
            if used + info.st_size > MAX_MODEL_BYTES:
                raise VendorModelError(f"op-amp model file {path}: {used + info.st_size} bytes with its includes, "
                                       f"over the {MAX_MODEL_BYTES} a model may have")
            data = f.read(MAX_MODEL_BYTES + 1 - used)
        if used + len(data) > MAX_MODEL_BYTES:                # it grew while being read
            raise VendorModelError(f"op-amp model file {path}: over the {MAX_MODEL_BYTES} bytes a model may have")
        return data.decode(errors="replace")
    except OSError as exc:
        raise VendorModelError(f"op-amp model file {path}: cannot read it ({exc.strerror})") from None


def _names_no_file(line: str, where: str) -> str:
    """`line`, unless a word of it names a file (`FILE_WORD`): then a one-line `VendorModelError`."""
    found = FILE_WORD.search(line)
    if found:
        raise VendorModelError(f"{where}: {line[:60]!r} names a file ({found.group(0)}); a model file is data: "
                               "piezo-smc lets ngspice open no file a model names")
    return line


def _cards(path: Path, folder: Path, stack: tuple[Path, ...], used: list[int], section: str | None,
           notes: list[str]) -> list[str]:
    """The allowed cards of `path` (`section` of it for ``.lib FILE SECTION``), includes inlined; the control
    bytes dropped are noted in `notes`."""
    text = _read_model(path, used[0])
    used[0] += len(text.encode())
    out, current, found = [], None, section is None
    for number, line in _logical_lines(text, notes, str(path)):
        words = line.split()
        card, where = words[0].lower(), f"{path}:{number}"
        if card in (".include", ".inc", ".lib"):
            try:
                words = shlex.split(line)                    # a quoted file name may hold spaces
            except ValueError:
                raise VendorModelError(f"{where}: {words[0]}: unbalanced quotes") from None
        if card == ".lib" and len(words) == 2 and section is None and not stack:
            raise VendorModelError(f"{where}: .lib {words[1]} names no section; write .lib FILE SECTION "
                                   "(or .include FILE)")
        if card == ".lib" and len(words) == 2:
            current = words[1].lower()
            found |= current == section
            continue
        if card == ".endl":
            current = None
            continue
        if current != section:
            continue                                     # a section nobody asked for
        if card in (".include", ".inc", ".lib"):
            if len(words) < 2:
                raise VendorModelError(f"{where}: {words[0]} names no file")
            target = Path(path.parent, words[1]).resolve()
            if not target.is_relative_to(folder):
                raise VendorModelError(f"{where}: {words[0]} {words[1]} is outside the model's folder {folder}; "
                                       "piezo-smc reads only files beside the model")
            if target in stack + (path,):
                raise VendorModelError(f"{where}: {words[0]} {words[1]} includes a file that includes it "
                                       "(a cycle); remove that line")
            if len(stack) + 1 >= MAX_INCLUDE_DEPTH:
                raise VendorModelError(f"{where}: includes nested over {MAX_INCLUDE_DEPTH} files deep")
            if not target.exists():
                raise VendorModelError(f"{where}: {words[0]} {words[1]}: no such file beside the model")
            out += _cards(target, folder, stack + (path,), used, words[2].lower() if card == ".lib" and
                          len(words) > 2 else None, notes)
        elif card == ".control":
            raise VendorModelError(f"{where}: a .control block runs ngspice commands (shell among them); a model "
                                   f"file may hold only {', '.join(CARDS)} and element lines")
        elif card.startswith("."):
            if card == ".end":
                continue
            if card not in CARDS:
                raise VendorModelError(f"{where}: {words[0]} is not a model card; a model file may hold only "
                                       f"{', '.join(CARDS)} and element lines")
            if card == ".model":
                kind = re.match(r"\.model\s+\S+\s+([A-Za-z_]\w*)", line, re.IGNORECASE)
                if kind is None or kind.group(1).lower() not in MODEL_TYPES:
                    raise VendorModelError(f"{where}: {line[:60]!r}: model type "
                                           f"{kind.group(1) if kind else '(none)'!r} is not a SPICE primitive (an "
                                           "XSPICE code model runs C code that may read files); allowed: "
                                           f"{', '.join(sorted(MODEL_TYPES))}")
            out.append(_names_no_file(line, where))
        elif card[0] == "a":
            raise VendorModelError(f"{where}: {words[0]!r} is an XSPICE code-model instance (A element: C code that "
                                   "may read files); a model file may hold SPICE primitives only")
        elif card[0].isalpha():
            out.append(_names_no_file(line, where))
        else:
            raise VendorModelError(f"{where}: {words[0][:20]!r} starts no SPICE card")
    if not found:
        raise VendorModelError(f"{path} has no section {section!r} (.lib {section} ... .endl)")
    return out


def model_cards(path: Path, notes: list[str] | None = None) -> str:
    """The cards of model file `path` that ngspice may see (module docstring); one-line
    `VendorModelError` for anything else; what was dropped goes into `notes`."""
    path = Path(path).resolve()
    return "\n".join(_cards(path, path.parent, (), [0], None, [] if notes is None else notes))


def subckt_ports(text: str) -> dict[str, list[str]]:
    """Every ``.subckt`` of a model file: name (as written) -> its ports (parameters dropped)."""
    found = {}
    for _, line in _logical_lines(text):
        words = line.split()
        if words[0].lower() == ".subckt" and len(words) >= 2:
            ports = []
            for w in words[2:]:
                if "=" in w or w.lower() in ("params:", "optional:"):
                    break
                ports.append(w)
            found[words[1]] = ports
    return found


def parse_pins(text: str) -> tuple[str, ...]:
    """A pin order such as ``in+,in-,v+,v-,out`` (roles of `PINS`; 'in+,in-,out' without supplies)."""
    pins = tuple(p.strip().lower() for p in text.split(",") if p.strip())
    allowed = (set(PINS), {"in+", "in-", "out"})
    if len(set(pins)) != len(pins) or set(pins) not in allowed:
        raise VendorModelError(f"pins {text!r}: give each of {','.join(PINS)} once in the subcircuit's port "
                               "order (or in+,in-,out for a model without supply pins)")
    return pins


def vendor_opamp(spec: str, pins: str | None = None) -> VendorOpAmp:
    """Resolve ``FILE:SUBCKT[:PINS]`` (`pins` overrides the spec's; a `GBW_TAG` is ignored here); one-line
    `VendorModelError`s for a missing file, an unknown subcircuit and a wrong pin count."""
    parts = given_gbw(spec)[0].split(":")
    if len(parts) >= 3 and "," in parts[-1]:
        pins = pins or parts[-1]
        parts = parts[:-1]
    if len(parts) < 2 or not parts[-1] or not ":".join(parts[:-1]):
        raise VendorModelError(f"op-amp {spec!r}: a vendor model is written FILE.lib:SUBCKT")
    path, name = Path(":".join(parts[:-1])).expanduser(), parts[-1]
    if not path.exists():
        raise VendorModelError(f"op-amp model file {path} does not exist")
    notes: list[str] = []
    text = model_cards(path, notes)
    found = subckt_ports(text)
    match = {k.lower(): k for k in found}
    if name.lower() not in match:
        known = ", ".join(found) or "none"
        raise VendorModelError(f"{path} has no subcircuit {name!r} (it defines: {known})")
    real = match[name.lower()]
    order = parse_pins(pins) if pins else PINS
    if len(found[real]) != len(order):
        raise VendorModelError(f"{path}:{real} has {len(found[real])} ports ({' '.join(found[real])}) but the pin "
                               f"order {','.join(order)} names {len(order)}; give its order with --pins "
                               f"(or FILE:SUBCKT:{','.join(PINS)})")
    return VendorOpAmp(path.resolve(), real, order, PSPICE_MODE if PSPICE_MARKERS.search(text) else "", cards=text,
                       notes=tuple(notes))


def resolve_opamp(name: str) -> OpAmp | VendorOpAmp:
    """The ``--opamp`` model `name`: a built-in (`OPAMP_MODELS`) or a vendor model ``FILE.lib:SUBCKT[:PINS]``
    as checked in a child (`checked_opamp`); a ValueError lists the known names or says what is wrong."""
    if name in OPAMP_MODELS:
        return OPAMP_MODELS[name]
    if ":" in name:
        return checked_opamp(name)
    raise ValueError(f"unknown op-amp {name!r}; choose from {', '.join(OPAMPS)} or give FILE.lib:SUBCKT")


def boyle_model(name: str, gain: float, gbw: float, slew: float, rail_low: float, rail_high: float,
                r_out: float, source: str = "") -> str:
    """A Boyle-style ``.subckt NAME 1 2 3 4 5`` (IN+ IN- V+ V- OUT) with A0 `gain` [V/V], `gbw` [Hz],
    `slew` [V/s], output swing `rail_low`..`rail_high` [V] at +-`SUPPLY` and DC output resistance
    `r_out` [ohm] (design equations: module docstring)."""
    c2 = BOYLE_C2
    iss = slew * c2
    ga = 2 * math.pi * gbw * c2
    beta = ga * ga / (2 * iss)
    ro2 = r_out / 2
    gb = gain / (ga * ro2)
    i_clamp = gb * iss / CLAMP_GAIN                   # diode current at full drive
    v_diode = THERMAL_VOLTAGE * math.log(i_clamp / DIODE_IS)
    vc, ve = SUPPLY - rail_high + v_diode, SUPPLY + rail_low + v_diode
    f = "{:.6g}".format
    return "\n".join([
        f"* {name}: Boyle-style macromodel generated by piezo-smc (circuits/vendor.py) from datasheet figures",
        f"* A0 {f(gain)} V/V, GBW {f(gbw)} Hz, SR {f(slew)} V/s, swing {rail_low:g}..{rail_high:g} V at "
        f"+-{SUPPLY:g} V, Rout {r_out:g} ohm. {source}",
        "* connections: 1 IN+, 2 IN-, 3 V+, 4 V-, 5 OUT",
        f".subckt {name} 1 2 3 4 5",
        f"ISS 3 10 dc {f(iss)}", "J1 11 2 10 JX", "J2 12 1 10 JX",
        f"RD1 4 11 {f(1 / ga)}", f"RD2 4 12 {f(1 / ga)}", "RSS 10 99 1e9",
        "EGND 99 0 POLY(2) (3,0) (4,0) 0 0.5 0.5",
        f"GA 6 0 11 12 {f(ga)}", "R2 6 9 100e3", "VB 9 0 dc 0", f"C2 6 7 {f(c2)}",
        f"FB 7 99 POLY(3) VB VC VE 0 {f(gb)} {f(-CLAMP_GAIN)} {f(CLAMP_GAIN)}",
        f"RO2 7 99 {f(ro2)}", f"RO1 7 5 {f(r_out - ro2)}",
        "DC 5 53 DX", "DE 54 5 DX", f"VC 3 53 dc {f(vc)}", f"VE 54 4 dc {f(ve)}", "DP 4 3 DX",
        f".model DX D(IS={DIODE_IS:g})",
        f".model JX PJF(IS=15e-12 BETA={f(beta)} VTO=-1)",
        ".ends", ""])


def write_boyle_lib(path: Path, opamp_name: str = BOARD_OPAMP) -> Path:
    """Write the Boyle model of built-in op-amp `opamp_name` to `path` as subckt ``<NAME>_BOYLE``."""
    oa = OPAMP_MODELS[opamp_name]
    path = Path(path)
    path.write_text(boyle_model(f"{oa.name.upper()}_BOYLE", oa.gain, oa.gbw, oa.slew, oa.rail_low, oa.rail_high,
                                oa.r_out, oa.source))
    return path


#: Input current [A] above which a pin wired as an input is taken for a driven output: real inputs draw
#: < 1 uA at 1 mV (bipolar bias currents 80-250 nA, JFET pA), an output pushes mA into the 1 mV source.
INPUT_CURRENT_MAX = 10e-6
#: Output swing [V] between -1 mV and +1 mV open loop below which the output "does not move": an open-loop
#: gain under 500 V/V, where an op-amp has >= 1e4 (or rails at both ends).
MIN_OPEN_LOOP_SWING = 1.0
def _check_deck(oa: VendorOpAmp) -> str:
    """Follower of 1 V (X1), open loop at +1 mV (X2, its inputs through Vd / Vm) and at -1 mV (X3)."""
    return "\n".join([f"* load check of {oa.subckt_model}", oa.subckt(), "Vin in 0 dc 1",
                      f"X1 in out out {oa.subckt_name}", "Rload out 0 10k",
                      "Vd dp 0 dc 1m", "Vm dm 0 dc 0", f"X2 dp dm ol {oa.subckt_name}", "Rol ol 0 10k",
                      "Vn dn 0 dc -1m", f"X3 dn 0 oln {oa.subckt_name}", "Roln oln 0 10k"])


def _swapped(oa: VendorOpAmp, a: str, b: str) -> str:
    """`oa`'s pin order with roles `a` and `b` exchanged, as ``--pins`` takes it."""
    return ",".join({a: b, b: a}.get(p, p) for p in oa.pins)


def _working(oa: VendorOpAmp, pins: str, probes: list[str]) -> dict | None:
    """The check deck's operating point with the pin order `pins` (as ``--pins`` takes it), found afresh (plain,
    then with the aids), when it passes `_pin_fault`; None when it does not: an order is suggested only once
    it works, so the advice never leads back to the start."""
    from piezo_smc.circuits import ngspice
    other = replace(oa, pins=tuple(pins.split(",")), aids=False)
    try:
        vec = ngspice.run(_check_deck(other) + "\n.op", probes, deck="pin probe")
    except ngspice.NgspiceError:
        return None
    v = {k: float(x[0].real) for k, x in vec.items()}
    return None if _pin_fault(other, v) else v


def _supplies_reversed(oa: VendorOpAmp, probes: list[str], wired: str) -> str | None:
    """The one line for swapped supply pins when `oa` works with v+ and v- exchanged (the model's V- to V+
    protection diode conducts at 30 V when they are reversed; `wired`: what it does as wired), else None."""
    if "v+" not in oa.pins:
        return None
    pins = _swapped(oa, "v+", "v-")
    v = _working(oa, pins, probes)
    if v is None:
        return None
    return (f"{oa.path}:{oa.subckt_model}: pins v+,v- look swapped ({wired}; with them exchanged it follows 1 V "
            f"with {v['v(out)']:.4g} V and swings {v['v(oln)']:.3g}..{v['v(ol)']:.3g} V open loop): give --pins {pins}")


def _diagnosis(oa: VendorOpAmp, v: dict, probes: list[str]) -> str | None:
    """The one line on a wrong pin order from the check deck's operating point `v` (None: none seen): the
    supplies checked first, then the swap `_pin_fault` suggests, advised only when it works (`_working`)."""
    fault = _pin_fault(oa, v)
    if fault is None:
        return None
    text, suggestion = fault
    supplies = _supplies_reversed(oa, probes, "as wired: " + text.removeprefix(f"{oa.path}:{oa.subckt_model}: "))
    if supplies:
        return supplies
    if suggestion and _working(oa, suggestion, probes) is not None:
        return f"{text}: give --pins {suggestion}"
    return f"{text}; check the pin order ({','.join(oa.pins)}) against the model's header and give it with --pins"


def _pin_fault(oa: VendorOpAmp, v: dict) -> tuple[str, str | None] | None:
    """What looks wrong from the check deck's operating point `v` and the order that would mend it (or None),
    or None when nothing does."""
    where = f"{oa.path}:{oa.subckt_model}"
    for role, branch in (("in+", "vd#branch"), ("in-", "vm#branch")):
        if abs(v[branch]) > INPUT_CURRENT_MAX:
            return (f"{where}: pins out,{role} look swapped (the {role} pin drives {abs(v[branch]):.3g} A into the "
                    f"source holding it; an input draws < {INPUT_CURRENT_MAX:g} A)", _swapped(oa, "out", role))
    gain = (v["v(ol)"] - v["v(oln)"]) / 2e-3
    if abs(v["v(ol)"] - v["v(oln)"]) < MIN_OPEN_LOOP_SWING:
        return (f"{where}: pin out does not move ({v['v(oln)']:.3g} V at -1 mV, {v['v(ol)']:.3g} V at +1 mV open "
                f"loop; expected >= {MIN_OPEN_LOOP_SWING:g} V apart): out looks like another pin", None)
    if gain < 0:
        return (f"{where}: pins in+,in- look swapped (gain {gain:.3g} V/V between -1 mV and +1 mV; expected > 0)",
                _swapped(oa, "in+", "in-"))
    if abs(v["v(out)"] - 1.0) > 0.01:
        return f"{where} gives {v['v(out)']:.4g} V as a follower of 1 V (expected 1 V within 1 %)", None
    return None


def _load_checks(oa: VendorOpAmp) -> tuple[float, bool]:
    """The checks of `check_loads`, in this process (the child's side): (GBW [Hz], whether the model's
    operating point needs `ngspice.OP_AIDS`)."""
    from piezo_smc.circuits import ngspice
    name = f"{oa.path.name}:{oa.subckt_model}"
    probes = ["v(out)", "v(ol)", "v(oln)", "vd#branch", "vm#branch"]
    try:
        try:
            vec = ngspice.run(_check_deck(oa) + "\n.op", probes, deck=name, aids=False)
        except ngspice.OperatingPointError:
            oa = replace(oa, aids=True)                  # every later deck of the model gets them from the start
            vec = ngspice.run(_check_deck(oa) + "\n.op", probes, deck=name)
        fault = _diagnosis(oa, {k: float(x[0].real) for k, x in vec.items()}, probes)
        if fault:
            raise VendorModelError(fault)
        ac = ngspice.run(_open_loop_deck(oa), ["frequency", "v(out)"], deck=name)
        ngspice.run(_check_deck(oa).replace("Vin in 0 dc 1", "Vin in 0 pulse(0 1 1e-6 1e-6)") + "\n.tran 1e-6 1e-4",
                    ["v(out)"], deck=name)
    except ngspice.OperatingPointError as exc:
        raise VendorModelError(_supplies_reversed(oa, probes, "no operating point as wired") or
                               str(ngspice.OperatingPointError(f"{name} (load-check deck)", exc.words))) from None
    except ngspice.NgspiceError as exc:
        raise VendorModelError(f"ngspice cannot use {oa.path}:{oa.subckt_model}: {exc}") from None
    return gbw_of(ac["frequency"].real, np.abs(ac["v(out)"])), oa.aids


#: The open-loop deck's DC feedback (out to IN- through `OPEN_LOOP_L`, IN- to ground through `OPEN_LOOP_C`):
#: a follower at DC (the operating point stays inside the rails), open at 1 Hz and above, where the loop
#: through them is 1/(1 - w^2 L C) ~ 2.5e-11 of the gain (A0 <= 1e7: under 3e-4) [H], [F].
OPEN_LOOP_L = 1e9
OPEN_LOOP_C = 1.0


def _open_loop_deck(oa: VendorOpAmp) -> str:
    """The model's open-loop gain v(out)/v(in) by .ac (1 Hz - 1 GHz) into 10 kohm, DC-biased as a follower."""
    return "\n".join([f"* open-loop gain of {oa.subckt_model}", oa.subckt(), "Vin in 0 dc 0 ac 1",
                      f"X1 in fb out {oa.subckt_name}", f"Lfb out fb {OPEN_LOOP_L:g}", f"Cfb fb 0 {OPEN_LOOP_C:g}",
                      "Rload out 0 10k", ".ac dec 20 1 1e9"])


def gbw_of(frequency: np.ndarray, open_loop: np.ndarray) -> float:
    """[Hz] the open-loop gain's unity crossover |A| = 1 (log-interpolated): the GBW of a one-pole op-amp
    (a second pole near it lowers it: the loop sees that too); inf when |A| stays above 1 to the last
    frequency."""
    below = np.nonzero(open_loop < 1.0)[0]
    if below.size == 0:
        return math.inf
    i = int(below[0])
    if i == 0:
        return float(frequency[0])
    lf, lm = np.log(frequency[i - 1:i + 1]), np.log(open_loop[i - 1:i + 1])
    return float(math.exp(lf[0] - lm[0] * (lf[1] - lf[0]) / (lm[1] - lm[0])))


def _limits(parent: int, memory: int, seconds: float) -> None:
    """The child's first step, before ngspice: no core file, at most `memory` bytes of address space and
    `seconds` of CPU time (the kernel's own limits: they hold even when the parent was killed), and
    death with the `parent` process (Linux ``PR_SET_PDEATHSIG``; gone already: exit at once). Set here,
    not in a ``preexec_fn``: the parent runs threads (ngspice's, the executors'), and Python code between
    its fork and the exec can deadlock on a lock one of them held (it did, on this machine)."""
    import ctypes
    import resource
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    cpu = math.ceil(seconds) + 1
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)          # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(1)


def sandboxed(args: list[str], what: str, timeout: float | None = None, memory: int | None = None) -> str:
    """Run ``python -m piezo_smc.circuits.vendor ARGS`` in a child with `timeout` [s] and `memory`
    [bytes] and return its output; its one-line refusal (exit 2), a crash, a time-out or running out of
    memory become a one-line `VendorModelError` about `what` (defaults: `CHECK_TIMEOUT_S`,
    `CHECK_MEMORY_BYTES`)."""
    timeout, memory = timeout or CHECK_TIMEOUT_S, memory or CHECK_MEMORY_BYTES
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    limits = [str(os.getpid()), str(int(memory)), repr(float(timeout))]          # `_child` sets them first
    # a session of its own: a terminal's Ctrl-C reaches the parent, which ends the child
    with subprocess.Popen([sys.executable, "-m", "piezo_smc.circuits.vendor", *limits, *args], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=env, start_new_session=True) as child:
        try:
            out, err = child.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            child.kill()
            child.communicate()
            raise VendorModelError(f"ngspice did not finish with {what} within {timeout:g} s; the model "
                                   "is refused") from None
        except BaseException:
            child.kill()
            raise
    if child.returncode == 0:
        return out
    lines = [ln for ln in out.splitlines() if ln.startswith("piezo-smc-vendor: ")]
    if child.returncode == 2 and lines:
        raise VendorModelError(lines[-1].removeprefix("piezo-smc-vendor: "))
    if "MemoryError" in err or "std::bad_alloc" in err or "out of memory" in err.lower():
        raise VendorModelError(f"ngspice ran out of memory with {what} (limit {memory / 2**30:g} GiB); the "
                               "model is refused")
    if child.returncode == -signal.SIGXCPU:
        raise VendorModelError(f"ngspice did not finish with {what} within {timeout:g} s of CPU time; the model "
                               "is refused")
    if child.returncode < 0:
        name = signal.Signals(-child.returncode).name
        raise VendorModelError(f"ngspice crashed ({name}) on {what}; the model is refused")
    raise VendorModelError(f"ngspice failed on {what} (exit {child.returncode}); the model is refused")


def check_loads(oa: VendorOpAmp) -> VendorOpAmp:
    """`oa` if ngspice loads it (.op, .ac and .tran, in a child process: `sandboxed`), it follows 1 V
    as a unity follower (within 1 %) and, open loop, its output rises from -1 mV to +1 mV at the inputs
    (a static follower cannot tell swapped inputs); a one-line `VendorModelError` otherwise, naming the
    pins that look wrong (`_diagnosis`: the supplies first, an order advised only when it works) or with
    ngspice's own message. The returned
    `oa` carries its measured GBW and whether its operating point needs `ngspice.OP_AIDS`."""
    out = sandboxed([f"{oa.path}:{oa.subckt_model}:{','.join(oa.pins)}"], f"{oa.path}:{oa.subckt_model}")
    found = [ln.removeprefix(_GBW_LINE).split() for ln in out.splitlines() if ln.startswith(_GBW_LINE)]
    return replace(oa, gbw=float(found[-1][0]), aids=found[-1][1] == "aids") if found else oa


#: The child's line that reports the measured GBW [Hz] and "aids" or "plain" (`_load_checks`).
_GBW_LINE = "piezo-smc-vendor-gbw: "


#: How a spec carries a GBW the user gave for the rule's loop model (``verify --redesign --gbw HZ``):
#: ``FILE:SUBCKT:PINS@gbw=3e+06`` (`given_gbw`); the design's key then holds it.
GBW_TAG = "@gbw="


def given_gbw(spec: str) -> tuple[str, float | None]:
    """(the spec without its `GBW_TAG`, the GBW it gives [Hz] or None)."""
    base, tag, value = spec.rpartition(GBW_TAG)
    return (base, float(value)) if tag else (spec, None)


@lru_cache(maxsize=32)
def checked_opamp(spec: str) -> VendorOpAmp:
    """The vendor model ``FILE:SUBCKT[:PINS]`` as `check_loads` returns it (once per process); with a
    `GBW_TAG`, its GBW the one given instead of the measured one."""
    base, gbw = given_gbw(spec)
    oa = check_loads(vendor_opamp(base))
    return oa if gbw is None else replace(oa, gbw=gbw)


def measured_gbw(spec: str) -> float:
    """[Hz] the GBW of the vendor model ``FILE:SUBCKT[:PINS]`` (`check_loads`, once per process)."""
    return checked_opamp(spec).gbw


def _child(argv: list[str]) -> int:
    """The child of `sandboxed`: ``argv`` = parent pid, memory [bytes], time [s] (`_limits`), the spec;
    run `_load_checks` on the spec."""
    _limits(int(argv[0]), int(argv[1]), float(argv[2]))
    try:
        gbw, aids = _load_checks(vendor_opamp(argv[3]))
    except VendorModelError as exc:
        print(f"piezo-smc-vendor: {' '.join(str(exc).split())}", flush=True)
        return 2
    print(f"{_GBW_LINE}{gbw!r} {'aids' if aids else 'plain'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
