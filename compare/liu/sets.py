"""Named parameter sets of the Liu et al. (2005) experiments: each interpretation of an
inconsistent printed number is a set, nothing is tuned silently.

A set bundles the plant (Fig. 14-15), the IVSC of Fig. 13 (rigid design model), the rough
IVSC and the IFC of the dual controller of Fig. 15, and its switching settings.  Fig. 15
*variants* (`fig15_variants`) replace one part of a set's dual controller by the paper's
own version, to show what the suite's additions buy.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, fields, replace

from piezo_smc.discrete.vcm_dual import DualConfig
from piezo_smc.laws.vcm_ifc import IFCDesign, ifc_c, ifc_threshold
from piezo_smc.laws.vcm_ivsc import IVSCDesign, gains_from_poles, plant_model_coefficients
from piezo_smc.plants.liu_paper import (DISTURBANCE_N, IFC_HOLD_THRUST_N, IFC_HOLD_V, PRELOAD_N, PRINTED_COEFFS,
                                        PRINTED_DELTA, PRINTED_GAINS, PRINTED_GAINS_POLES, PRINTED_PHI, STATED_POLES)
from piezo_smc.plants.vcm import DAMPED_PLANT, PRELOAD_PLANT, TABLE_PLANT, VCMPlantParams

#: Margin on the Eq. 24 bound of phi4 for the friction the rough stage must overcome [-].
PHI4_MARGIN = 1.2
#: Boundary layer delta0 of the suite's rough IVSC [m/s^2] (with 0 the M_delta of Eq. 25 is a sign).
ROUGH_DELTA0 = 1e-3
#: Margin on the Eq. 24 bound of phi4 for the 10 N disturbance in set 'robust' [-].
ROBUST_MARGIN = 1.1
#: The suite's IFC: largest step one pulse aims at [m] and the ratchet after a pulse that did not move [V].
IFC_STEP_MAX_M, IFC_RATCHET_V = 2e-6, 0.1
#: Hold voltage on the Table-2 plant [V]: 2 V gives 2.204 N > mu_k Fn = 2.159 N, which violates
#: Eq. 30 while sliding, so the hold is lowered to 1.98 N.
HOLD_V_WEIGHT = 1.8


@dataclass(frozen=True)
class LiuSet:
    """One named interpretation of the paper.

    Attributes
    ----------
    name, description : str
    plant : VCMPlantParams  plant of Fig. 14-15
    fig13 : IVSCDesign  IVSC on the rigid-VCM design model (Fig. 13)
    fig15 : IVSCDesign  rough IVSC of the dual controller (Fig. 15)
    ifc : IFCDesign  fine stage of the dual controller
    dual : DualConfig  switching/settling settings of the Fig. 15 run
    """

    name: str
    description: str
    plant: VCMPlantParams
    fig13: IVSCDesign
    fig15: IVSCDesign
    ifc: IFCDesign
    dual: DualConfig = DualConfig()


def loaded_ivsc(p: VCMPlantParams, gains: tuple[float, float, float],
                coeffs: tuple[float, float, float] | None = None) -> IVSCDesign:
    """The suite's rough IVSC for Fig. 15 (see docs/liu.md, 'Fig. 15 design').

    Coefficients of Eq. 16 with the moving mass shaft + hammer + table (what X1 = x means
    during rough positioning).  The disturbance d of Eq. 16 is the friction ``R1 Ft / (m L1)``;
    its nominal kinetic part (mu_k Fn) goes into Ueq as the feed-forward
    ``u_ff = R1 mu_k Fn / Kv``, and phi4 covers the uncertain rest by Eq. 24:
    ``|phi4| = PHI4_MARGIN R1 (mu_s - mu_k) Fn / Kv``; phi1..3 = 0, delta0 = ROUGH_DELTA0, delta1 = 0.
    """
    a2, a3, b = coeffs if coeffs is not None else plant_model_coefficients(p, p.m_total + p.M)
    u_ff = p.R1 * p.mu_k * p.Fn / p.Kv
    phi4 = -PHI4_MARGIN * p.R1 * (p.mu_s - p.mu_k) * p.Fn / p.Kv
    return IVSCDesign(a2, a3, b, *gains, (0.0, 0.0, 0.0, phi4), ROUGH_DELTA0, 0.0, u_ff=u_ff)


def paper_model_ivsc(p: VCMPlantParams, gains: tuple[float, float, float]) -> IVSCDesign:
    """Rough IVSC closer to the paper: Table-1 (63 g) coefficients of Eq. 16, no feed-forward,
    phi4 of Eq. 24 for the whole static friction ``|phi4| = PHI4_MARGIN R1 mu_s Fn / Kv``."""
    phi4 = -PHI4_MARGIN * p.R1 * p.static_friction() / p.Kv
    return IVSCDesign(*plant_model_coefficients(p), *gains, (0.0, 0.0, 0.0, phi4), ROUGH_DELTA0, 0.0)


def suite_ifc(p: VCMPlantParams, v_hold: float) -> IFCDesign:
    """The suite's IFC: Eq. 34-35 as the initial step law, threshold V0 from the breakaway
    force, the law re-learned after each pulse, at most `IFC_STEP_MAX_M` per pulse, `IFC_RATCHET_V`
    above a pulse that did not move (aim: `IFCDesign`'s default)."""
    Fv = p.Kv * v_hold / p.R1
    return IFCDesign(c=ifc_c(p.m_shaft, p.m_hammer + p.M, p.static_friction(), Fv), ks=p.ks,
                     xi_per_volt=p.xi_per_volt, v_hold=v_hold,
                     v0=ifc_threshold(p.static_friction(), Fv, p.ks, p.kc, p.xi_per_volt),
                     step_max=IFC_STEP_MAX_M, ratchet=IFC_RATCHET_V)


def paper_ifc(ifc: IFCDesign) -> IFCDesign:
    """The paper's IFC as printed: the fixed c of Eq. 35, Eq. 36 for the whole remaining error,
    no threshold, no re-learning, no step cap or ratchet (same hold voltage as ``ifc``)."""
    return IFCDesign(c=ifc.c, ks=ifc.ks, xi_per_volt=ifc.xi_per_volt, v_hold=ifc.v_hold,
                     aim=1.0, adapt=False)


def _abc(coeff) -> str:
    return "a2={:.4g}, a3={:.3g}, b={:.3g}".format(*coeff)


def _gains(gains) -> str:
    return "c1={:.4g}, c2={:.4g}, KI={:.4g}".format(*gains)


def _poles(poles) -> str:
    real = [f"{z.real:g}" for z in poles if z.imag == 0]
    pairs = [f"{z.real:g}+-j{z.imag:g}" for z in poles if z.imag > 0]
    return ", ".join(real + pairs)


def _build_sets() -> dict[str, LiuSet]:
    p = TABLE_PLANT
    coeff = plant_model_coefficients(p)
    stated = gains_from_poles(STATED_POLES)
    fig13 = IVSCDesign(*coeff, *stated, PRINTED_PHI, *PRINTED_DELTA)
    d_max = p.R1 / (p.m_total * p.L1) * DISTURBANCE_N
    phi4_rob = -ROBUST_MARGIN * d_max / coeff[2]
    robust13 = IVSCDesign(*coeff, *stated, (0.0, 0.0, 0.0, phi4_rob), 2 * coeff[2] * abs(phi4_rob) * 1e-3, 0.0)
    ifc_w = suite_ifc(p, HOLD_V_WEIGHT)
    hold = f"IFC hold {IFC_HOLD_V} V ({IFC_HOLD_THRUST_N} N, as printed)"
    d = DAMPED_PLANT
    sets = [
        LiuSet("stated", f"Table 1 coefficients ({_abc(coeff)}), the stated poles {_poles(STATED_POLES)} "
               f"({_gains(stated)}), phi/delta as printed in SI; Table 2 plant (Fn = table weight {p.Fn:.4g} N), "
               f"IFC hold {HOLD_V_WEIGHT} V", p, fig13, loaded_ivsc(p, stated), ifc_w),
        LiuSet("printed-gains", f"as 'stated' but the printed {_gains(PRINTED_GAINS)} (poles "
               f"{_poles(PRINTED_GAINS_POLES)}); unstable with Eq. 20 as printed (c2 - a3 > 0), stable with "
               "sigma_dot = 0 solved with the measured X3 (the audit runs both)", p,
               replace(fig13, c1=PRINTED_GAINS[0], c2=PRINTED_GAINS[1], KI=PRINTED_GAINS[2]),
               loaded_ivsc(p, PRINTED_GAINS), ifc_w),
        LiuSet("printed-coefficients", "printed a2, a3, b and printed gains in the controller; the "
               "plant stays Table 1/2", p, IVSCDesign(*PRINTED_COEFFS, *PRINTED_GAINS, PRINTED_PHI, *PRINTED_DELTA),
               loaded_ivsc(p, PRINTED_GAINS, PRINTED_COEFFS), ifc_w),
        LiuSet("robust", f"stated poles; phi4 sized by Eq. 24 for the {DISTURBANCE_N:g} N disturbance "
               f"(x{ROBUST_MARGIN:g}), boundary layer for 1 kHz sampling", p, robust13, loaded_ivsc(p, stated), ifc_w),
        LiuSet("preload-12N", f"as 'stated' on the plant with the {PRELOAD_N:g} N preload of the Fig. 14 text "
               f"(Fn = {PRELOAD_PLANT.Fn:.5g} N), {hold}", PRELOAD_PLANT, fig13,
               loaded_ivsc(PRELOAD_PLANT, stated), suite_ifc(PRELOAD_PLANT, IFC_HOLD_V),
               DualConfig(correct_overshoot=True)),
        LiuSet("damping-ratio", f"as 'stated' on the plant with Table 2's cs = {p.cs:.3f}, cc = {p.cc:.3f} read "
               f"as damping ratios (cs = {d.cs:.3g}, cc = {d.cc:.3g} N s/m instead of Q ~ 1000), {hold}", d, fig13,
               loaded_ivsc(DAMPED_PLANT, stated), suite_ifc(DAMPED_PLANT, IFC_HOLD_V)),
    ]
    return {s.name: s for s in sets}


_SETS = _build_sets()
PAPER_SETS: tuple[str, ...] = tuple(_SETS)


def get_set(name: str) -> LiuSet:
    """The named parameter set; ValueError for an unknown name."""
    if name not in _SETS:
        raise ValueError(f"unknown Liu parameter set '{name}'; choose one of: {', '.join(PAPER_SETS)}")
    return _SETS[name]


def fig15_variants(s: LiuSet) -> dict[str, LiuSet]:
    """The set's Fig. 15 controller and the paper's versions of its parts.

    ``suite``: as the set; ``paper-IFC``: the paper's IFC as printed (`paper_ifc`);
    ``paper-IVSC``: the rough IVSC closer to the paper (`paper_model_ivsc`, same IFC).
    """
    gains = (s.fig15.c1, s.fig15.c2, s.fig15.KI)
    return {"suite": s, "paper-IFC": replace(s, ifc=paper_ifc(s.ifc)),
            "paper-IVSC": replace(s, fig15=paper_model_ivsc(s.plant, gains))}


def liu_parameters(parameter_set: str = PAPER_SETS[0]) -> list[tuple[str, object, str, str]]:
    """(name, value, unit, source) of every Liu parameter of a set, for ``piezo-smc params``:
    ``liu.plant.*``, ``liu.dsp.*`` (sampling and converters), ``liu.dual.*`` (switching), ``liu.ifc.*``."""
    from piezo_smc.discrete.vcm_dsp import SampledConfig
    from piezo_smc.support.config import describe

    s = get_set(parameter_set)
    rows = []
    for group, obj in (("plant", s.plant), ("dsp", SampledConfig()), ("dual", s.dual), ("ifc", s.ifc)):
        defaults = {f.name: f.default for f in fields(obj)}
        for name, value, unit, source in describe(obj):
            default = defaults[name]
            if default is not MISSING and value != default:
                source = f"set '{s.name}' (field default {default:g}; {source})"
            rows.append((f"liu.{group}.{name}", value, unit, source))
    return rows
