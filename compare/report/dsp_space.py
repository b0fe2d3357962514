"""The report's DSP-design-space section: the stiffness/noise front per method, the best 10 kHz code, and its rows.

Laid out from plain data (`compare.run.dsp_space.section_data`): the front's points as dicts
(``method``, ``differentiator_hz`` [Hz] or None, ``error_coefficient_s2``, ``noise_position_rms_m``,
``noise_measured_rms_m``, ``binding``, ``at_bound``, ``source``), the circuit's point, the rule's factor and pick, and the run's
rows of the circuit, the paper's Euler code and the best code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from piezo_smc.compare.cases.rows import RunRow, Variant
from piezo_smc.compare.report.tables import md_table, spread

#: The section's heading.
HEADING = "The DSP design space: derivative bandwidth and method (the best 10 kHz code)"
#: The realizations of its rows table, in order, with their column names.
ROW_COLUMNS = (("analog", "circuit"), ("dsp", "DSP, the paper's Euler code"),
               (Variant(best=True).name("dsp"), "DSP, the best 10 kHz code"))


def point_label(p: dict[str, Any]) -> str:
    """"euler" or "tustin, w_d 6 kHz"."""
    w_d = p["differentiator_hz"]
    return p["method"] + ("" if w_d is None else f", w_d {w_d / 1e3:g} kHz")


def front_figure(data: dict[str, Any], path: Path) -> Path:
    """The front into `path` (PNG at `compare.report.figures.DPI`, `_save`): error coefficient [s^2] (log) against
    noise position RMS [nm], one marker per method, the circuit's point, the rule's noise cap and its pick
    ringed."""
    from piezo_smc.compare.report.figures import _save
    return _save(_front(data), path)


#: The front figure's layout (`Figure.subplots_adjust`): what `Figure.tight_layout` gave the section's data (the
#: frozen designs' front, the same in every run) when the figure was laid out at matplotlib's 100 dpi (the same
#: frame as before); tight_layout measured its text on every draw. `tests/test_dsp_space.py` holds it to
#: tight_layout's.
FRONT_LAYOUT = {"left": 0.1109, "right": 0.9786, "bottom": 0.13, "top": 0.9193}


def _front(data: dict[str, Any]):
    """`front_figure`'s figure, laid out (`FRONT_LAYOUT`), not written."""
    from piezo_smc.compare.report.figures import DPI, _light_minor_ticks, _pyplot
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=DPI)
    for method, marker in (("euler", "s"), ("tustin", "o")):
        pts = [p for p in data["front"] if p["method"] == method]
        pts.sort(key=lambda p: p["noise_position_rms_m"])
        ax.plot([p["noise_position_rms_m"] * 1e9 for p in pts], [p["error_coefficient_s2"] for p in pts],
                marker=marker, linestyle="-" if len(pts) > 1 else "none", label=method)
        for p in pts:
            if p["differentiator_hz"] is not None:
                ax.annotate(f"{p['differentiator_hz'] / 1e3:g} kHz" + (" (at a search bound)" if p["at_bound"] else ""),
                            (p["noise_position_rms_m"] * 1e9, p["error_coefficient_s2"]),
                            textcoords="offset points", xytext=(6, 4), fontsize=8)
    c = data["circuit"]
    ax.plot([c["noise_position_rms_m"] * 1e9], [c["error_coefficient_s2"]], marker="*", markersize=12,
            linestyle="none", color="k", label="circuit")
    ax.axvline(data["factor"] * c["noise_position_rms_m"] * 1e9, color="grey", linestyle="--",
               label=f"noise cap: {data['factor']:g} x the circuit's")
    best = data["best"]
    ax.plot([best["noise_position_rms_m"] * 1e9], [best["error_coefficient_s2"]], marker="o", markersize=16,
            markerfacecolor="none", markeredgecolor="r", linestyle="none", label="the best 10 kHz code")
    ax.set_yscale("log")
    ax.set_xlabel("sensor-noise position RMS [nm] (a = 0, nominal loop gain)")
    ax.set_ylabel("error coefficient [s^2] (less is stiffer)")
    ax.set_title("DSP at 10 kHz, each point designed by the rule")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _light_minor_ticks(fig)
    fig.subplots_adjust(**FRONT_LAYOUT)
    return fig


def markdown(data: dict[str, Any], rows: list[RunRow]) -> str:
    """The section's text: the front's table, the rule and its pick, and the rows of the circuit, the paper's
    Euler code and the best code (pp error, mean ± one standard deviation over the seeds)."""
    c = data["circuit"]
    cap = data["factor"] * c["noise_position_rms_m"]
    front = md_table(
        ["design (10 kHz, delay {:g})".format(data["delay_samples"]), "error coefficient [s^2]", "x circuit",
         "noise position RMS [nm]", "x circuit", "noise in the measured error [nm]", "binds", "from"],
        [[point_label(p) + (" **(at a search bound)**" if p["at_bound"] else ""), f"{p['error_coefficient_s2']:.4g}",
          f"{p['error_coefficient_s2'] / c['error_coefficient_s2']:.3g}", f"{p['noise_position_rms_m'] * 1e9:.2f}",
          f"{p['noise_position_rms_m'] / c['noise_position_rms_m']:.3f}", f"{p['noise_measured_rms_m'] * 1e9:.2f}",
          p["binding"], p["source"]]
         for p in data["front"]]
        + [["circuit (analog-tl07x)", f"{c['error_coefficient_s2']:.4g}", "1", f"{c['noise_position_rms_m'] * 1e9:.2f}",
            "1", f"{c['noise_measured_rms_m'] * 1e9:.2f}", c["binding"], c["source"]]])
    best = data["best"]
    verdict = (f"its noise {best['noise_position_rms_m'] * 1e9:.2f} nm is within the cap {cap * 1e9:.2f} nm"
               if data["met"] else f"no design of the front is within the cap {cap * 1e9:.2f} nm: the quietest is taken")
    by = {(r.experiment, r.name): r for r in rows}
    experiments = list(dict.fromkeys(r.experiment for r in rows if r.variant.best))
    columns = [(real, name) for real, name in ROW_COLUMNS if any((e, real) in by for e in experiments)]
    seeds = {name: sorted({by[(e, real)].ensemble.n if by[(e, real)].ensemble else 1
                           for e in experiments if (e, real) in by})
             for real, name in columns}
    how = "; ".join(f"{name} {'/'.join(map(str, n))}" for name, n in seeds.items())
    table = md_table(["experiment"] + [f"{name} [nm]" for _, name in columns],
                     [[e] + [spread(by[(e, real)], "error_pp_m", 1e9, 1) if (e, real) in by else "-"
                             for real, _ in columns] for e in experiments])
    flagged = ("" if not any(p["at_bound"] for p in data["front"] + [best]) else
               "\n\nA design flagged **at a search bound** has a searched figure at its search bound (its "
               "\"binds\" column names it): the bound, not the loop, stops it. For gain_scale's lower bound that is "
               "the rule asking for k -> 0, where the SMC's e'' path vanishes and the law becomes a PI with the "
               "observer; the bound keeps the paper's law (docs/design.md, \"Where the search's bounds bind\").")
    return (f"Each point is the design rule's optimum on the 10 kHz loop with that method and derivative pole "
            f"(`compare.run.dsp_space`, docs/dsp.md); the noise is the sensor noise alone through the loop to "
            f"the stage position, read in the frequency domain (`laws.frequency.noise_readout`, a = 0, nominal "
            f"loop gain). The rule for the best 10 kHz code, written down before this front was computed: the "
            f"stiffest design whose noise position RMS is at most {data['factor']:g} x the circuit's "
            f"({c['noise_position_rms_m'] * 1e9:.2f} nm). Euler's backward difference has no pole to set: one "
            f"point.\n\n" + front + flagged
            + f"\n\n**The best 10 kHz code: {point_label(best)}**"
              + (" **(at a search bound)**" if best["at_bound"] else "") + " (error coefficient "
              f"{best['error_coefficient_s2']:.4g} s^2, {best['error_coefficient_s2'] / c['error_coefficient_s2']:.3g}"
              f" x the circuit's; {verdict}). The noise position RMS is the stage's own motion; the measured "
              "error the paper's scope shows holds the sensor noise itself through S (its column), which the rule "
              "as written does not weigh. Its runs, as built (16-bit ADC, 12-bit DAC, compute "
              "delay), beside the paper's Euler code and the circuit (pp error [nm], mean ± one standard deviation "
              f"over the noise seeds; seeds: {how}):\n\n" + table + noise_price(data, rows))


def _mean_and_se(row: RunRow) -> tuple[float, float]:
    """A row's pp error [m]: (the ensemble's mean, its standard error; 0 for a single run)."""
    stats = row.ensemble.error_pp_m if row.ensemble else None
    if row.ensemble and row.ensemble.n > 1 and stats.mean is not None:
        return stats.mean, stats.se or 0.0
    return row.error_pp_m, 0.0


def noise_price(data: dict[str, Any], rows: list[RunRow]) -> str:
    """The sentence that says where the best code's pp error is above the paper's Euler code's, by how much (nm
    and standard errors of the difference, the two SEs combined as if independent) and why: the sensor noise
    its wider derivative band puts into the measured error, which neither rule weighs ("" without both rows)."""
    by = {(r.experiment, r.name): r for r in rows}
    worse = []
    for e in dict.fromkeys(r.experiment for r in rows):
        if (e, "dsp") in by and (e, "dsp-best") in by:
            (paper, se_p), (best, se_b) = _mean_and_se(by[(e, "dsp")]), _mean_and_se(by[(e, "dsp-best")])
            if best > paper:
                se = (se_p ** 2 + se_b ** 2) ** 0.5
                worse.append(f"{e} {(best - paper) * 1e9:+.1f} nm" + (f" ({(best - paper) / se:.1f} SE)" if se else ""))
    if not worse:
        return ""
    euler = next((p for p in data["front"] if p["method"] == "euler"), None)
    b = data["best"]
    than = "" if euler is None else f" against the paper's Euler code's {euler['noise_measured_rms_m'] * 1e9:.2f} nm"
    return ("\n\n**Where \"best\" is worse:** " + "; ".join(worse) + ". That is the best code's noise price, "
            f"not a lag: its wider derivative band puts {b['noise_measured_rms_m'] * 1e9:.2f} nm RMS of sensor noise "
            f"into the measured error{than} (the front's column), which neither the design rule (stiffness) nor "
            "the second rule (the stage's own noise motion) weighs. \"The best 10 kHz code\" is the second "
            "rule's pick, the stiffest design within the noise cap, not the least error on every reference.")


def sections(data: dict[str, Any], rows: list[RunRow], png: Path) -> list[tuple[str, str, list]]:
    """The section as the report's (heading, markdown, [(caption, PNG)]), `png` its figure (`front_figure`)."""
    return [(HEADING, markdown(data, rows), [("the DSP's stiffness/noise front per method", png)])]
