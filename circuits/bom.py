"""The bill of materials of a board (`circuits.parts.Board`), written and read back in one format.

``bom.csv`` has one row per part (`HEADERS`): designator, value, series, tolerance, distribution,
matched group and its ratio tolerance, block, part (the block's own reference, e.g. ``Rf``),
count; then the op-amp packages, their unused sections (tied off) and the supply decoupling. A text cell
that a spreadsheet would take for a formula is quoted (`spreadsheet_safe`, in bom.csv and bom.md alike) and
read back as written (`from_spreadsheet`); a ``--parts`` file is a regular file of at most `MAX_BOM_BYTES`.
A user edits the file and feeds it back (`read_bom`, ``verify --parts FILE``, ``run --parts
FILE``): only the parts' rows are read into the board; the rest is checked for known designators.

Designators are numbered in block order (`circuits.blocks.controller_blocks`): R1.., C1..;
op-amp k sits in package U(k // per + 1), section A-D.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from piezo_smc.circuits.blocks import Block
from piezo_smc.circuits.ngspice import OperatingPointError
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.circuits.parts import Board, PartSpec, check_value, parse_distribution, parse_percent, parse_value
from piezo_smc.support.config import ParameterError

#: op-amp model -> (orderable package, op-amps per package). OP27 is a single; a vendor model fills the
#: TL074's sections (`_package`).
PACKAGES = {"tl07x": ("TL074 quad (TL07x)", 4), "ideal": ("TL074 quad (for the ideal model)", 4),
            "op27": ("OP27 single", 1)}
HEADERS = ("designator", "value", "series", "tolerance", "distribution", "match", "match tolerance", "block",
           "part", "count")
#: Supply decoupling: per package one ceramic at each supply pin, per board one bulk capacitor per rail
#: (TI SLOS080 layout guidelines: 0.1 uF low-ESR ceramic bypass at each supply pin, close to the device).
BYPASS = ("100 nF", "X7R 50 V ceramic, at each supply pin (V+ and V-) of each package")
BULK = ("10 uF", "X7R/tantalum 35 V, one per rail (+15 V, -15 V) at the supply entry")
TIE_OFF = "unused section: IN+ to 0 V, OUT to IN- (follower; TI SLOS080 / SBOA204)"


@dataclass(frozen=True)
class BomLine:
    designator: str
    value: str
    series: str
    tolerance: str
    distribution: str
    match: str
    match_tolerance: str
    block: str
    part: str
    count: int

    def row(self) -> tuple:
        """The cells under `HEADERS`, the text ones `spreadsheet_safe`."""
        return tuple(spreadsheet_safe(c) if isinstance(c, str) else c for c in (
            self.designator, self.value, self.series, self.tolerance, self.distribution, self.match,
            self.match_tolerance, self.block, self.part, self.count))


#: A text cell starting with one of these (and longer than it) is a formula to a spreadsheet (OWASP "CSV
#: injection"): `spreadsheet_safe` quotes it with a leading apostrophe, `from_spreadsheet` takes it off.
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
#: A ``--parts`` file larger than this is refused [bytes] (verify's own bom.csv has ~5 kB).
MAX_BOM_BYTES = 1 << 20


def spreadsheet_safe(text: str) -> str:
    """`text` as a cell a spreadsheet shows and does not evaluate ('=HYPERLINK(..)' -> "'=HYPERLINK(..)")."""
    return "'" + text if len(text) > 1 and text.startswith(FORMULA_STARTS) else text


def from_spreadsheet(text: str) -> str:
    """The cell `spreadsheet_safe` made of `text`, back (a round trip through ``verify --parts``)."""
    return text[1:] if text.startswith("'") and spreadsheet_safe(text[1:]) == text else text


def check_parts_file(path: Path) -> None:
    """Refuse a ``--parts`` file that is no regular file or over `MAX_BOM_BYTES` (`ParameterError`), before
    anything is computed; `read_bom` checks the file it opens again."""
    _read_bounded(path, 0)


def _read_bounded(path: Path, limit: int = MAX_BOM_BYTES) -> str:
    """A ``--parts`` file's text (its first `limit` bytes): a regular file (a FIFO or a device is refused at
    once, without blocking) of at most `MAX_BOM_BYTES`; `ParameterError` otherwise."""
    import os
    import stat
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise ParameterError(f"--parts {path}: cannot read it ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ParameterError(f"--parts {path}: not a regular file; give a bom.csv file")
        if info.st_size > MAX_BOM_BYTES:
            raise ParameterError(f"--parts {path}: over the {MAX_BOM_BYTES} bytes a parts file may have")
        data = fh.read(limit + 1)
    if len(data) > MAX_BOM_BYTES:
        raise ParameterError(f"--parts {path}: over the {MAX_BOM_BYTES} bytes a parts file may have")
    try:
        return data[:limit].decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"--parts {path}: not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


def eng(value: float, unit: str) -> str:
    """A value with an SI prefix, e.g. 20.5 kohm, 4.7 nF."""
    for exp, pre in ((1e6, "M"), (1e3, "k"), (1, ""), (1e-3, "m"), (1e-6, "u"), (1e-9, "n"), (1e-12, "p")):
        if abs(value) >= exp * 0.9999:
            return f"{value / exp:.4g} {pre}{unit}"
    return f"{value:.4g} {unit}"


def designators(blocks: list[Block]) -> dict[tuple[str, str], str]:
    """(block, part ref) -> reference designator (R1.., C1..)."""
    counters = {"R": 0, "C": 0}
    out = {}
    for b in blocks:
        for p in b.parts:
            counters[p.kind] += 1
            out[(b.name, p.ref)] = f"{p.kind}{counters[p.kind]}"
    return out


def _package(opamp: str) -> tuple[str, int]:
    """(package, op-amps per package) of `opamp`: a vendor model fills each section of the frozen board's
    TL074 quads (one model per section, the designators of the board kept)."""
    if opamp in PACKAGES:
        return PACKAGES[opamp]
    from piezo_smc.circuits.vendor import vendor_opamp
    package, per = PACKAGES[BOARD_OPAMP]
    return f"{package}, each section simulated by the vendor model {vendor_opamp(opamp).subckt_model}", per


def opamp_designators(blocks: list[Block], per_package: int) -> dict[str, str]:
    """block -> op-amp designator, e.g. U1A (sections A-D of a quad; U1, U2.. for singles)."""
    out = {}
    for k, b in enumerate(blocks):
        pkg, section = divmod(k, per_package)
        out[b.name] = f"U{pkg + 1}" + ("ABCD"[section] if per_package > 1 else "")
    return out


def netlist_names(blocks: list[Block], opamp: str = BOARD_OPAMP) -> dict[str, dict[str, str]]:
    """block -> part ref -> its element name in the netlists: the BOM's designator (``Rin`` -> ``R5``; the
    op-amp ``X1`` -> ``XU1A``)."""
    refs = designators(blocks)
    units = opamp_designators(blocks, _package(opamp)[1])
    return {b.name: {**{p.ref: refs[(b.name, p.ref)] for p in b.parts}, "X1": f"X{units[b.name]}"} for b in blocks}


def block_label(block: str, blocks: list[Block], opamp: str = BOARD_OPAMP) -> str:
    """A block with its op-amp's element name in the netlists and its package: 'tau_filter (XU4A, U4)'."""
    unit = opamp_designators(blocks, _package(opamp)[1])[block]
    return f"{block} (X{unit}, {unit.rstrip('ABCD')})"


def named_failure(exc: OperatingPointError, blocks: list[Block], opamp: str, deck: str) -> OperatingPointError:
    """`exc` said of the block whose subcircuit holds the node ngspice named (``xctl.xtau_filter.xu4a.x1.n5``
    -> 'tau_filter (XU4A, U4)'), or of `deck` when it named none of them."""
    names = {f"x{b.name.lower()}": b.name for b in blocks}
    block = next((names[p] for p in exc.node.split(".") if p in names), None)
    return OperatingPointError(deck if block is None else f"{block_label(block, blocks, opamp)} in {deck}", exc.words)


def unused_sections(blocks: list[Block], per_package: int) -> list[str]:
    """Designators of the package sections no block uses (U4B, U4C, U4D for 13 op-amps in quads)."""
    if per_package == 1:
        return []
    used = len(blocks)
    total = -(-used // per_package) * per_package
    return [f"U{k // per_package + 1}{'ABCD'[k % per_package]}" for k in range(used, total)]


def decoupling(blocks: list[Block], per_package: int) -> list[tuple[str, str, str]]:
    """(designator, value, series) of the supply capacitors, numbered after the circuit's C's."""
    n_c = sum(p.kind == "C" for b in blocks for p in b.parts)
    n_pkg = -(-len(blocks) // per_package)
    out = [(f"C{n_c + k + 1}", *BYPASS) for k in range(2 * n_pkg)]
    return out + [(f"C{n_c + 2 * n_pkg + k + 1}", *BULK) for k in range(2)]


def bom_lines(blocks: list[Block], board: Board, opamp: str = BOARD_OPAMP) -> list[BomLine]:
    """One line per part of `board` (its values and specs), then the op-amp packages, the unused
    sections and the decoupling."""
    refs = designators(blocks)
    lines = []
    for b in blocks:
        for p in b.parts:
            s = board.specs[(b.name, p.ref)]
            lines.append(BomLine(refs[(b.name, p.ref)], eng(board.values[b.name][p.ref], "ohm" if p.kind == "R" else "F"),
                                 s.series, f"{100 * s.tolerance:g} %", s.distribution_text(), s.match,
                                 f"{100 * s.ratio:g} %" if s.match else "", b.name, p.ref, 1))
    package, per = _package(opamp)
    units = opamp_designators(blocks, per)
    for k in range(-(-len(blocks) // per)):
        members = [b.name for b in blocks if units[b.name].rstrip("ABCD") == f"U{k + 1}"]
        lines.append(BomLine(", ".join(units[m] for m in members), package, "op-amp", "", "", "", "", ", ".join(members),
                             "", 1))
    spare = unused_sections(blocks, per)
    if spare:
        lines.append(BomLine(", ".join(spare), "-", TIE_OFF, "", "", "", "", "", "", 0))
    for designator, value, series in decoupling(blocks, per):
        lines.append(BomLine(designator, value, series, "", "", "", "", "supply", "", 1))
    return lines


def write_bom_csv(path: Path, lines: list[BomLine]) -> Path:
    """Write `lines` as CSV with `HEADERS`; return `path`."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADERS)
        w.writerows(line.row() for line in lines)
    return path


def read_bom(path: Path, blocks: list[Block], opamp: str = BOARD_OPAMP) -> Board:
    """The board of a ``bom.csv`` (as `write_bom_csv` writes it, edited by a user) for the sized `blocks`.

    Every part of `blocks` needs a row (a row may name several designators, ``R1, R2``); a row of an
    op-amp, an unused section or a decoupling capacitor is accepted and not simulated. Anything else
    (an unknown or repeated designator, a missing part, a value that is not positive or more than
    `circuits.parts.MAX_FACTOR` off the design, a tolerance of 50 %, a matched group of one part or with
    two ratio tolerances, a malformed file) raises `ParameterError` naming the file, the line and the field."""
    path = Path(path)
    refs = designators(blocks)
    by_name = {d: key for key, d in refs.items()}
    kinds = {(b.name, p.ref): p.kind for b in blocks for p in b.parts}
    designed = {(b.name, p.ref): p.value for b in blocks for p in b.parts}
    _, per = _package(opamp)
    other = set(opamp_designators(blocks, per).values()) | set(unused_sections(blocks, per)) \
        | {d for d, _, _ in decoupling(blocks, per)}
    text = _read_bounded(path)
    try:
        rows = list(csv.reader(text.splitlines(), strict=True))
    except csv.Error as exc:
        raise ParameterError(f"--parts {path}: not a CSV file ({exc})") from None
    if not rows:
        raise ParameterError(f"--parts {path}: empty; write it as verify's bom.csv ({','.join(HEADERS)})")
    head = [h.strip().lower() for h in rows[0]]
    missing = [h for h in ("designator", "value", "tolerance") if h not in head]
    if missing:
        raise ParameterError(f"--parts {path} line 1: no column {missing[0]!r}; the header is verify's bom.csv's "
                             f"({','.join(HEADERS)})")
    col = {h: k for k, h in enumerate(head)}
    values: dict[tuple[str, str], float] = {}
    specs: dict[tuple[str, str], PartSpec] = {}
    seen: dict[str, int] = {}
    for line_no, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue
        if len(row) > len(head):
            raise ParameterError(f"--parts {path} line {line_no}: {len(row)} fields, the header has {len(head)} "
                                 "(a value with a comma needs quotes)")

        def field(name: str) -> str:
            k = col.get(name)
            return from_spreadsheet(row[k].strip()) if k is not None and k < len(row) else ""

        names = [d.strip() for d in field("designator").split(",") if d.strip()]
        if not names:
            raise ParameterError(f"--parts {path} line {line_no}: no designator")
        for d in names:
            if d in seen:
                raise ParameterError(f"--parts {path} line {line_no}: {d} is also on line {seen[d]}")
            seen[d] = line_no
            if d not in by_name and d not in other:
                raise ParameterError(f"--parts {path} line {line_no}: unknown designator {d!r} (the board has "
                                     f"R1..R{sum(k == 'R' for k in kinds.values())}, "
                                     f"C1..C{sum(k == 'C' for k in kinds.values())} and the rows verify writes "
                                     "for op-amps and decoupling)")
        parts = [by_name[d] for d in names if d in by_name]
        if not parts:
            continue
        if len(parts) < len(names):
            raise ParameterError(f"--parts {path} line {line_no}: {field('designator')!r} mixes circuit parts "
                                 "with other rows")
        where = f"--parts {path} line {line_no} ({names[0]})"
        try:
            tolerance = parse_percent(field("tolerance"), "tolerance")
            distribution, sigmas = parse_distribution(field("distribution"))
            match = field("match")
            ratio = parse_percent(field("match tolerance"), "match tolerance") if match else 0.0
            for key in parts:
                value = parse_value(field("value"), kinds[key])
                check_value(value, designed[key], kinds[key])
                values[key] = designed[key] if abs(value / designed[key] - 1) < 1e-9 else value
                specs[key] = PartSpec(tolerance, field("series"), distribution, sigmas, match, ratio)
        except ValueError as exc:
            raise ParameterError(f"{where}: {exc}") from None
        block = field("block")
        if block and "block" in col and any(block != key[0] for key in parts):
            raise ParameterError(f"{where}: block {block!r}, but {names[0]} is in {parts[0][0]}")
    absent = [d for key, d in refs.items() if key not in values]
    if absent:
        raise ParameterError(f"--parts {path}: no row for {', '.join(absent[:6])}{' ...' if len(absent) > 6 else ''} "
                             "(every part of the board needs one)")
    board = Board({b.name: {p.ref: values[(b.name, p.ref)] for p in b.parts} for b in blocks}, specs, str(path))
    for group, members in board.groups().items():
        ratios = {specs[m].ratio for m in members}
        if len(members) < 2 or len(ratios) > 1:
            raise ParameterError(f"--parts {path}: matched group {group!r} "
                                 + ("has one part" if len(members) < 2 else
                                    f"lists match tolerances {', '.join(f'{100 * r:g} %' for r in sorted(ratios))}")
                                 + "; give each group two or more parts and one match tolerance")
    return board


def differences(blocks: list[Block], board: Board) -> list[tuple[str, str, str, float, float]]:
    """The parts whose board value is not the sized one: (designator, block, part, designed, board)."""
    refs = designators(blocks)
    return [(refs[(b.name, p.ref)], b.name, p.ref, p.value, board.values[b.name][p.ref])
            for b in blocks for p in b.parts if board.values[b.name][p.ref] != p.value]

