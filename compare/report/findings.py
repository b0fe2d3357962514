"""The report's findings: the main table, how far each row lands from the paper, the headline ratios.

Every verdict is computed from the rows and a stated tolerance (`AGREEMENT_FACTOR`);
every table goes through `compare.report.tables.md_table`. A row (`compare.cases.rows.RunRow`) MAY carry a
noise ensemble (``row.ensemble``, then ``error_pp_m``/``error_pct`` hold its mean) and a DSP row a
band over the compute delay (``row.delay_band``); without them plain values show. A row whose design has a
searched figure at its search bound (`search_bounds_hit`, the design rule's own test) is flagged where it shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from piezo_smc.compare.cases.experiments import CALIBRATION_EXPERIMENT, CALIBRATION_REALIZATION, EXPERIMENTS
from piezo_smc.compare.cases.rows import RunRow, Stat
from piezo_smc.compare.report.tables import delay_band, md_table, nm, pct, spread
from piezo_smc.discrete.law import filter_rate_max
from piezo_smc.laws.design_rule import bounds_hit
from piezo_smc.laws.smc_dob import DesignSpec

#: A simulated figure "lands within" the paper when sim/paper is in [1/F, F].
AGREEMENT_FACTOR = 1.5
#: The experiments of the paper's headline ratio: DSP at Fig. 6 over analog at Fig. 8.
HEADLINE = ("yannier-fig6", "yannier-fig8")


def search_bounds_hit(spec: dict | None, sample_rate_hz: float | None = None) -> list[str]:
    """The searched figures of a design (a run's ``settings["spec"]``) at a bound of the rule's search, by the
    rule's own test (`laws.design_rule.bounds_hit`, what `Design.binding` names: within 2 % of a bound in ln; a
    DSP's, `sample_rate_hz` [Hz] given, with 1/tau and g capped at its code's own limit,
    `discrete.law.filter_rate_max`): there the design is shaped by the search's limit, not by the loop.
    E.g. ["gain_scale 0.1 at its lower bound"]."""
    if not spec:
        return []
    design = DesignSpec(**{k: v for k, v in spec.items() if k in DesignSpec.__dataclass_fields__})
    limit = math.inf if sample_rate_hz is None else filter_rate_max(sample_rate_hz)
    return [f"{name} {getattr(design, name.split()[0]):g} at its {side} bound" for name, side in bounds_hit(design, limit)]


def row_bounds(row: RunRow | None) -> list[str]:
    """`search_bounds_hit` of the design a row ran (its settings' spec and sample rate; [] for a row without a
    spec in its settings: the analog and ideal realizations record none)."""
    settings = {} if row is None else row.settings
    return search_bounds_hit(settings.get("spec"), settings.get("sample_rate_hz"))


def bound_note(row: RunRow | None) -> str:
    """"design at a search bound: ..." for a row whose design is at one (`row_bounds`), else ""."""
    hit = row_bounds(row)
    return "design at a search bound: " + ", ".join(hit) if hit else ""


def band_bounds(row: RunRow | None) -> str:
    """The delay band's designs at a search bound, e.g. "; at 1 sample the design at a search bound: ..."."""
    band = row.delay_band if row is not None else None
    rate = None if row is None else row.settings.get("sample_rate_hz")
    hits = [] if band is None else [(d, search_bounds_hit(spec, rate)) for d, spec in zip(band.delay_samples, band.spec)]
    return "".join(f"; at {d:g} sample{'' if d <= 1 else 's'} the design at a search bound: {', '.join(hit)}"
                   for d, hit in hits if hit)


#: The flag of a row whose design is at a search bound, in the tables (`bounds_footnote` says what it means).
BOUND_FLAG = "at a search bound"


def bounds_footnote(rows: list[RunRow], names: dict[str, str] | None = None, flag: str = f"**{BOUND_FLAG}**") -> str:
    """What a table's `flag` on a row at a search bound means and which designs carry it, per realization and
    design, e.g. "**at a search bound**: ...: dsp (yannier-fig6, yannier-fig8): gain_scale 0.1 at its lower bound."
    ("" when no row's design is at a bound); `flag` as the table shows it (a terminal's plain text: its own)."""
    found: dict[tuple[str, tuple[str, ...]], list[str]] = {}
    for r in rows:
        hit = tuple(row_bounds(r))
        if hit:
            found.setdefault((r.name, hit), []).append((names or {}).get(r.experiment, r.experiment))
    if not found:
        return ""
    which = "; ".join(f"{real} ({', '.join(dict.fromkeys(exps))}): {', '.join(hit)}" for (real, hit), exps in found.items())
    return (f"{flag}: the design has a searched figure at a bound of the rule's search (within 2 %), so the bound, "
            f"not the loop, stops it and the row is not the rule's optimum (docs/design.md, \"A stiffer plant\"): "
            f"{which}.\n")


def _by(rows: list[RunRow]) -> dict[tuple[str, str], RunRow]:
    return {(r.experiment, r.name): r for r in rows}


def _ensemble(row: RunRow | None, key: str) -> Stat | None:
    """The ensemble statistics of `key` when `row` is the mean of more than one run, else None."""
    return None if row is None else row.stat(key)


def standard_error(row: RunRow | None) -> str:
    """A row's standard error of the mean [nm] and its seed count, e.g. "0.58 (64)" ("-" without an ensemble)."""
    stats = _ensemble(row, "error_pp_m")
    return "-" if not stats or stats.se is None else f"{stats.se * 1e9:.2f} ({row.ensemble.n})"


def ensemble_note(rows: list[RunRow]) -> str:
    """What "±" means in the tables, when any row carries an ensemble ("" otherwise)."""
    runs = [r for r in rows if r.ensemble and r.ensemble.n > 1]
    if not runs:
        return ""
    sizes = {}
    for r in runs:
        sizes.setdefault(r.name, set()).add(r.ensemble.n)
    counts = "; ".join(f"{real} {'/'.join(map(str, sorted(n)))}" for real, n in sizes.items())
    methods = sorted({r.ensemble.method for r in runs if r.name == "analog"} - {""})
    how = f" (analog: {methods[0]})" if len(methods) == 1 else ""
    return (f"Noisy figures are the mean over noise seeds ({counts}){how}; ± is one standard deviation of the "
            "ensemble, min..max are in each experiment's captions. The DSP's main rows take seeds in batches of 64 "
            "until the standard error of the mean, sigma / sqrt(n), is below 1 nm (its column); its delay band "
            "runs on the ideal loop's seed count.")


def sim_over_paper(row: RunRow) -> tuple[float, float | None] | None:
    """(simulated / paper pp, its ± 1 sigma from the ensemble or None) of a row with a paper figure."""
    if row.paper_error_pp_m is None or row.error_pp_m is None:
        return None
    stats = _ensemble(row, "error_pp_m")
    ratio = row.error_pp_m / row.paper_error_pp_m
    return ratio, None if not stats else stats.std / row.paper_error_pp_m


def _ratio_text(value: tuple[float, float | None] | None, digits: int = 2) -> str:
    if value is None:
        return "-"
    ratio, sigma = value
    return f"{ratio:.{digits}f}" + ("" if sigma is None else f" ± {sigma:.{digits}f}")


def dsp_over_analog(rows: list[RunRow], exp: str, exp_analog: str | None = None) -> tuple[float, float | None] | None:
    """DSP % at `exp` over analog % at `exp_analog` (default: the same experiment), with ± 1 sigma
    by first-order propagation of both ensembles' spreads (taken as independent) when both have one."""
    by = _by(rows)
    d, a = by.get((exp, "dsp")), by.get((exp_analog or exp, "analog"))
    if not (d and a) or not a.error_pct or d.error_pct is None:
        return None
    ratio = d.error_pct / a.error_pct
    sd, sa = _ensemble(d, "error_pct"), _ensemble(a, "error_pct")
    if not (sd and sa):
        return ratio, None
    return ratio, ratio * math.hypot(sd.std / sd.mean, sa.std / sa.mean)


def printed(exp: str, rows: list[RunRow]) -> tuple[float, float | None, str] | None:
    """(pp [m], % , realization) the paper printed for `exp`, from a row or the registry."""
    paper = next((r for r in rows if r.experiment == exp and r.paper_error_pp_m is not None), None)
    if paper is not None:
        return paper.paper_error_pp_m, paper.paper_error_pct, paper.name
    e = EXPERIMENTS.get(exp)
    if e is None or e.paper_error_pp is None:
        return None
    return e.paper_error_pp, e.paper_error_pct, e.paper_realization


#: A tracking row is flagged **large** when its pp error exceeds this share of the reference's pp [%]
#: (the paper's worst printed figure is 2.5 %; the default run's worst ~3 %).
LARGE_ERROR_PCT = 10.0


def large_error(row: RunRow) -> bool:
    """Whether a row that tracks has a pp error above `LARGE_ERROR_PCT` of its reference's pp."""
    return row.error_pct is not None and row.error_pct > LARGE_ERROR_PCT and not row.tracking_lost


def markdown_table(rows: list[RunRow], names: dict[str, str] | None = None) -> str:
    """The findings as two tables: the headline (`headline_table`) and its diagnostics
    (`diagnostics_table`) apart, so that the headline fits a narrow page."""
    return headline_table(rows, names) + "\n" + diagnostics_table(rows, names)


def headline_table(rows: list[RunRow], names: dict[str, str] | None = None) -> str:
    """Paper vs each realization, one line per experiment: pp error [nm] and [%].

    The realizations' columns come from the rows, in their order (a new realization is a new
    column); `paper` names the realization the paper measured, and its columns are left out when no
    experiment has a paper figure. `names` maps an experiment to the name shown (default: its own).
    """
    realizations = list(dict.fromkeys(r.name for r in rows))
    experiments = list(dict.fromkeys(r.experiment for r in rows))
    by = _by(rows)
    head = ["experiment", "reference pp [um]", "paper [nm]", "paper [%]"]
    for real in realizations:
        head += [f"{real} [nm]", f"{real} [%]"]
    body, any_lost, any_large = [], False, False
    for exp in experiments:
        first = next(r for r in rows if r.experiment == exp)
        paper = printed(exp, rows)
        ref_pp = first.reference_pp_m
        cells = [(names or {}).get(exp, exp), "-" if ref_pp is None else f"{ref_pp * 1e6:.2f}",
                 "-" if paper is None else f"{nm(paper[0])} ({paper[2]})",
                 "-" if paper is None else pct(paper[1])]
        for real in realizations:
            r = by.get((exp, real))
            lost, large = r is not None and r.tracking_lost, r is not None and large_error(r)
            any_lost, any_large = any_lost or lost, any_large or large
            flag = " **no tracking**" if lost else " (**large**)" if large else ""
            flag += f" (**{BOUND_FLAG}**)" if row_bounds(r) else ""
            cells += ["-" if r is None else spread(r, "error_pp_m", 1e9, 1) + flag,
                      "-" if r is None else pct_spread(r)]
        body.append(cells)
    keep = list(range(len(head)))
    if all(c[2] == "-" for c in body):
        keep = [i for i in keep if i not in (2, 3)]
    text = md_table([head[i] for i in keep], [[c[i] for i in keep] for c in body])
    if any_lost:
        text += ("\n**no tracking**: the pp error exceeds the reference's own pp, so the loop was unstable or "
                 "saturated and the figure is not a tracking error (check the parameters).\n")
    if any_large:
        text += (f"\n**large**: the pp error is above {LARGE_ERROR_PCT:g} % of the reference's pp: the loop "
                 "tracks, but this reference asks more than it follows well (see its captures; a lower frequency "
                 "or a smaller pp asks less).\n")
    footnote = bounds_footnote(rows, names)
    return text + (f"\n{footnote}" if footnote else "")


def diagnostics_table(rows: list[RunRow], names: dict[str, str] | None = None) -> str:
    """Beside the headline, per experiment: each realization's RMS error [nm], the DSP mean's standard
    error and delay band, sim/paper and dsp/analog; columns that would be all "-" are left out ("" when
    every one would be)."""
    realizations = list(dict.fromkeys(r.name for r in rows))
    by = _by(rows)
    head = (["experiment"] + [f"{real} RMS [nm]" for real in realizations]
            + ["dsp mean: standard error [nm] (seeds)", "dsp, delay band", "sim/paper", "dsp/analog"])
    body = []
    for exp in dict.fromkeys(r.experiment for r in rows):
        paper_row = next((r for r in rows if r.experiment == exp and r.paper_error_pp_m is not None), None)
        dsp = by.get((exp, "dsp"))
        body.append([(names or {}).get(exp, exp)]
                    + ["-" if (exp, real) not in by else spread(by[(exp, real)], "error_rms_m", 1e9, 1)
                       for real in realizations]
                    + [standard_error(dsp), delay_band(dsp) + band_bounds(dsp),
                       _ratio_text(paper_row and sim_over_paper(paper_row)), _ratio_text(dsp_over_analog(rows, exp), 1)])
    keep = [0] + [i for i in range(1, len(head)) if any(c[i] != "-" for c in body)]
    if len(keep) == 1:
        return ""
    return ("Diagnostics: the RMS of each error (the pp's companion, less sensitive to one noise extreme), how well "
            "the DSP's mean is known, its spread over the compute delay, and the ratios:\n\n"
            + md_table([head[i] for i in keep], [[c[i] for i in keep] for c in body]))


#: At most this many decimals more than a mean's own 3 significant digits, for its sigma to show.
SIGMA_DECIMALS_MORE = 2


def pct_spread(row: RunRow) -> str:
    """A row's error [%] as "mean ± sigma" over its ensemble, else plain: the mean's 3 significant digits, more
    decimals where the sigma would round to 0 there (up to `SIGMA_DECIMALS_MORE`: "21.87 ± 0.04", not "21.9 ± 0.0")."""
    stats = _ensemble(row, "error_pct")
    if not stats:
        return pct(row.error_pct)
    mean = pct(stats.mean)
    if "e" in mean:
        return f"{mean} ± {stats.std:.2e}"
    decimals = shown = len(mean.partition(".")[2])
    while stats.std > 0 and round(stats.std, decimals) == 0 and decimals < shown + SIGMA_DECIMALS_MORE:
        decimals += 1
    if decimals > shown:
        mean = f"{stats.mean:.{decimals}f}"
    return f"{mean} ± {stats.std:.{decimals}f}"


@dataclass(frozen=True)
class Agreement:
    """A row with a paper figure against it: sim/paper (with its ± 1 sigma or None), whether it lands within
    `AGREEMENT_FACTOR`, and its role ("calibration" or "prediction")."""

    row: RunRow
    ratio: tuple[float, float | None]
    within: bool
    role: str


def agreement(rows: list[RunRow], calibrated: bool = True) -> list[Agreement]:
    """Every row with a paper figure: sim/paper, whether it lands within `AGREEMENT_FACTOR`,
    and its role (the one calibration when `calibrated`, else a prediction)."""
    out = []
    for r in rows:
        value = sim_over_paper(r)
        if value is None:
            continue
        role = "calibration" if calibrated and (r.experiment, r.name) == (
            CALIBRATION_EXPERIMENT, CALIBRATION_REALIZATION) else "prediction"
        within = 1 / AGREEMENT_FACTOR <= value[0] <= AGREEMENT_FACTOR and not r.tracking_lost
        out.append(Agreement(r, value, within, role))
    return out


def agreement_markdown(rows: list[RunRow], calibrated: bool = True) -> str:
    """What lands within `AGREEMENT_FACTOR` of the paper and what does not, as a list and a table."""
    found = agreement(rows, calibrated)
    if not found:
        return ""

    def names(items):
        return ", ".join(f"{a.row.experiment} {a.row.name} ({_ratio_text(a.ratio)}x)" for a in items) or "none"
    predictions = [a for a in found if a.role == "prediction"]
    inside = [a for a in predictions if a.within]
    outside = [a for a in predictions if not a.within]
    lines = [f"### Against the paper (tolerance: within {AGREEMENT_FACTOR:g}x)\n",
             f"A simulated pp error lands within {AGREEMENT_FACTOR:g}x of the paper's when sim/paper is between "
             f"{1 / AGREEMENT_FACTOR:.2f} and {AGREEMENT_FACTOR:g}.\n",
             f"- **Within {AGREEMENT_FACTOR:g}x** ({len(inside)} of {len(predictions)} predictions): {names(inside)}",
             f"- **Outside {AGREEMENT_FACTOR:g}x** ({len(outside)} of {len(predictions)}): {names(outside)}"]
    calibration = [a for a in found if a.role == "calibration"]
    if calibration:
        lines.append(f"- **Calibrated, not a prediction**: {names(calibration)}")
    table = md_table(["experiment", "realization", "paper [nm]", "simulated [nm]", "sim/paper",
                      f"within {AGREEMENT_FACTOR:g}x", "role"],
                     [[a.row.experiment, a.row.name + (f" (**{BOUND_FLAG}**)" if row_bounds(a.row) else ""),
                       nm(a.row.paper_error_pp_m), spread(a.row, "error_pp_m", 1e9, 1),
                       _ratio_text(a.ratio), "yes" if a.within else "no", a.role] for a in found])
    return "\n".join(lines) + "\n\n" + table


def paper_headline() -> tuple[float, float] | None:
    """The paper's headline ratio (DSP Fig. 6 % / analog Fig. 8 %): (from its rounded printed
    percentages, from its unrounded pp errors and amplitudes)."""
    dsp, ana = (EXPERIMENTS.get(n) for n in HEADLINE)
    if dsp is None or ana is None:
        return None
    rounded = dsp.paper_error_pct / ana.paper_error_pct
    unrounded = (dsp.paper_error_pp / dsp.reference.pp) / (ana.paper_error_pp / ana.reference.pp)
    return rounded, unrounded


def ratio_markdown(rows: list[RunRow], names: dict[str, str] | None = None) -> str:
    """The DSP/analog ratios: at equal reference first (with their spread), then, when both of its experiments
    ran, the paper's cross-amplitude headline beside the simulated one (its denominator is the calibrated row).
    `names`: the experiments' shown names."""
    equal = [(exp, dsp_over_analog(rows, exp)) for exp in dict.fromkeys(r.experiment for r in rows)]
    equal = [(exp, v) for exp, v in equal if v is not None]
    cross = dsp_over_analog(rows, *HEADLINE)
    if not equal and cross is None:
        return ""
    body = [[f"DSP % / analog % at equal reference, {(names or {}).get(exp, exp)}", "-", _ratio_text(v, 1)]
            for exp, v in equal]
    paper = paper_headline()
    with_headline = cross is not None and paper is not None
    if with_headline:
        rounded, unrounded = paper
        dsp, ana = (EXPERIMENTS[n] for n in HEADLINE)
        body.append([f"DSP {HEADLINE[0]} % / analog {HEADLINE[1]} % (the paper's, different amplitudes)",
                     f"{rounded:.1f} from the printed {dsp.paper_error_pct:g} % / {ana.paper_error_pct:g} %; "
                     f"{unrounded:.2f} unrounded, ({dsp.paper_error_pp * 1e9:g}/{dsp.reference.pp * 1e6:g})"
                     f"/({ana.paper_error_pp * 1e9:g}/{ana.reference.pp * 1e6:g})",
                     _ratio_text(cross, 1) + " (denominator calibrated)"])
    spread_note = (" ± is one sigma, propagated to first order from both ensembles (taken as independent)."
                   if any(v[1] is not None for _, v in equal) else "")
    if not with_headline:
        return ("### DSP vs analog at equal reference\n\nThe DSP's error % over the analog circuit's on the same "
                f"reference.{spread_note}\n\n" + md_table(["ratio", "simulated"], [[b[0], b[2]] for b in body]))
    return ("### DSP vs analog: the ratios\n\nThe fair comparison is at equal reference (first rows). The paper's "
            "\"almost 18 times better\" divides the DSP's error at 4.5 um (Fig. 6) by the analog circuit's at "
            "35.69 um (Fig. 8); in the simulation that denominator is the one calibrated row, so the simulated "
            f"cross ratio is not an independent result.{spread_note}\n\n"
            + md_table(["ratio", "paper", "simulated"], body))
