"""Words and the figure of `piezo-smc board`: the circuit's own noise beside the sensor's, the static
error over temperature (`circuits.noise`, `circuits.drift`)."""

from __future__ import annotations

from pathlib import Path

from piezo_smc.circuits.drift import OFFSET_DRIFT, TCR, Drift
from piezo_smc.circuits.noise import BAND_HZ, EN_DENSITY, NoiseResult
from piezo_smc.circuits.opamps import BOARD_OPAMP

GROUPS = ("resistors", "op-amps", "sensor")


def opamp_label(opamp: str) -> str:
    """A model's name as said: 'tl07x', or a vendor model's file name and subcircuit ('tl074.mod:TL074')."""
    if ":" not in opamp:
        return opamp
    path, subckt, *_ = opamp.rsplit(":", 2) if opamp.count(":") >= 2 else (*opamp.split(":"), "")
    return f"{Path(path).name}:{subckt}"


def noise_text(results: list[NoiseResult]) -> str:
    """One line per op-amp model and bracket: rms at the stage of the controller's noise and the sensor's."""
    band = f"{BAND_HZ[0]:g} Hz - {BAND_HZ[1] / 1e3:g} kHz"
    lines = [f"Position noise at the stage (ngspice .noise of the closed loop, rms over {band}):"]
    for r in results:
        en = f" (input noise {EN_DENSITY[r.opamp][0] * 1e9:g} nV/rtHz: {EN_DENSITY[r.opamp][1]})" \
            if r.opamp in EN_DENSITY else " (the model's own noise sources)"
        lines.append(f"  {opamp_label(r.opamp)}, bracket {r.bracket}: circuit {r.rms('controller') * 1e9:.3f} nm (resistors "
                     f"{r.rms('resistors') * 1e9:.3f}, op-amps {r.rms('op-amps') * 1e9:.3f}{en}) beside the sensor's "
                     f"{r.rms('sensor') * 1e9:.3f} nm: the circuit is {r.rms('sensor') / r.rms('controller'):.0f}x below")
    return "\n".join(lines)


def drift_text(d: Drift, opamp: str = BOARD_OPAMP) -> str:
    """The static error's worst case over the range, its largest shares, and the TCRs used."""
    lines = [f"Static error over {d.range_c[0]:g}..{d.range_c[1]:g} C (worst case, +-{d.span:g} K from 25 C) holding "
             f"x_d = {d.reference * 1e6:.4g} um: {d.total * 1e9:.3f} nm = resistors {d.parts * 1e9:.4f} nm + op-amp "
             f"offset drift {d.offsets * 1e9:.3f} nm ({d.offset_source})"]
    for r in d.rows[:4]:
        lines.append(f"  {r.designator} ({r.block} {r.part}, {r.tcr * 1e6:g} ppm/K): {r.worst * 1e9:.4f} nm "
                     f"(sensitivity {r.sensitivity * 1e9:.4g} nm per unit change)")
    lines.append("  TCRs: " + "; ".join(f"{series.split(' (')[0]}: {source}" for series, (_, _, source) in TCR.items()))
    if opamp in OFFSET_DRIFT:
        lines.append(f"  op-amp: {OFFSET_DRIFT[opamp][1]}")
    return "\n".join(lines)


def drift_rows(d: Drift) -> list[tuple]:
    """CSV rows (header first) of the per-part drift."""
    head = ("designator", "block", "part", "series", "tcr_ppm_per_K", "sensitivity_m", "worst_m")
    return [head] + [(r.designator, r.block, r.part, r.series, f"{r.tcr * 1e6:g}", f"{r.sensitivity:.6g}",
                      f"{r.worst:.6g}") for r in d.rows]


def noise_figure(path: Path, results: list[NoiseResult]) -> Path:
    """Position noise densities [m/rtHz] per group against frequency, one panel per result (minor ticks drawn light,
    `_light_minor_ticks`: the same pixels)."""
    from piezo_smc.compare.report.figures import _light_minor_ticks, _pyplot, _save
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4), squeeze=False)
    for ax, r in zip(axes[0], results):
        for g in GROUPS:
            ax.loglog(r.frequency, r.density[g] * 1e12, label=f"{g}: {r.rms(g) * 1e9:.3f} nm rms")
        ax.set(xlabel="frequency [Hz]", ylabel="position noise [pm/rtHz]", title=f"{opamp_label(r.opamp)}, bracket {r.bracket}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    _light_minor_ticks(fig)
    fig.tight_layout()
    return _save(fig, path)
