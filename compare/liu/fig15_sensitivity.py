"""How fragile the +-10 nm result of liu-fig15 is: one choice or plant value changed at a time.

The controller stays designed for the nominal plant; the plant (hammer mass, friction) or the
sensor (resolution) or the IFC aim changes.  Each row runs both moves of Fig. 15.
"""

from __future__ import annotations

from dataclasses import replace

from piezo_smc.compare.liu.common import row, yes_no
from piezo_smc.compare.liu.fig15_moves import run_moves
from piezo_smc.compare.liu.sets import LiuSet
from piezo_smc.compare.report.tables import md_table
from piezo_smc.discrete.vcm_dsp import SampledConfig
from piezo_smc.plants.liu_paper import FINAL_TOL_M

#: IFC aims tried (the suite's default is `IFCDesign.aim`) [-].
AIMS = (0.3, 0.35, 0.45, 0.5)
#: Hammer masses tried [kg] (chosen 10 g).
HAMMER_MASSES = (8e-3, 12e-3)
#: Relative errors of both friction coefficients of the plant [-].
FRICTION_ERRORS = (-0.05, 0.05)
#: Sensor resolutions tried [m] (paper 10 nm).
SENSOR_LSBS = (5e-9, 20e-9)


def _cases(s: LiuSet, cfg: SampledConfig):
    for aim in AIMS:
        yield "IFC aim", f"{aim:g}", replace(s, ifc=replace(s.ifc, aim=aim)), cfg
    for m in HAMMER_MASSES:
        yield "hammer mass (plant)", f"{m*1e3:g} g", replace(s, plant=replace(s.plant, m_hammer=m)), cfg
    for f in FRICTION_ERRORS:
        p = replace(s.plant, mu_s=s.plant.mu_s * (1 + f), mu_k=s.plant.mu_k * (1 + f))
        yield "friction mu_s, mu_k (plant)", f"{f:+.0%}", replace(s, plant=p), cfg
    for lsb in SENSOR_LSBS:
        yield "sensor resolution", f"{lsb*1e9:g} nm", replace(s, ifc=replace(s.ifc, lsb=lsb)), \
            replace(cfg, sensor_lsb=lsb)


def sensitivity_rows(s: LiuSet, cfg: SampledConfig, t_end: float) -> list[dict]:
    """One summary row per (changed quantity, value, move)."""
    rows = []
    for quantity, value, variant, c in _cases(s, cfg):
        _, moves = run_moves(variant, c, t_end)
        rows += [row("liu-fig15-sensitivity", "dsp", parameter_set=s.name, quantity=quantity, value=value,
                     direction=mv["direction"], true_final_error_m=mv["true_final_error_m"],
                     final_error_m=mv["final_error_m"], reading_within=mv["reading_within"],
                     max_overshoot_m=mv["max_overshoot_m"], t_total_s=mv["t_total_s"], within_tol=mv["within_tol"])
                 for mv in moves]
    return rows


def flips(nominal: dict, sens: list[dict], key: str) -> list[str]:
    """The sensitivity cases ('quantity value') of the nominal move's direction whose verdict ``key``
    differs from the nominal row's (docs/liu.md, fragile rule 2)."""
    return [f"{r['quantity']} {r['value']}" for r in sens
            if r["direction"] == nominal["direction"] and r[key] != nominal[key]]


def sensitivity_markdown(rows: list[dict]) -> str:
    """The sensitivity table: quantity, value, true final error and verdict per move."""
    keyed = {}
    for r in rows:
        keyed.setdefault((r["quantity"], r["value"]), {})[r["direction"]] = r
    table = []
    for (q, v), by in keyed.items():
        cells = []
        for d in ("forward", "backward"):
            r = by.get(d)
            cells += ["n/a", "-"] if r is None else [f"{r['true_final_error_m']*1e9:.4g}", yes_no(r["within_tol"])]
        table.append([q, v, *cells])
    return ("#### liu-fig15 sensitivity (suite controller, one change at a time)\n\n"
            + md_table(["changed", "value", "forward true error [nm]", f"within +-{FINAL_TOL_M*1e9:g} nm?",
                        "backward true error [nm]", f"within +-{FINAL_TOL_M*1e9:g} nm?"], table))
