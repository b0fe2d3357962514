"""The plant of `plants.pea` as behavioural ngspice subcircuits (same parameter set).

Three subcircuits, one per physical box, wired as ``pea_plant u xs xum``:

- ``hv_amp u v vdot`` (MP108-like stage): v' = clip(w_a (clip(G u, rails) - v), +-slew)
- ``pea_stage v vdot xum``: m x'' + c x' + k x = T (v - h), Bouc-Wen
  h' = A v' - B |v'| h - G v' |h|
- ``strain_gauge xum xs``: x_s' = w_s (x - x_s), output S x_s [V]

States are 1 F capacitors charged by source currents (so a node's dV/dt is
the current): B-sources where the law is nonlinear (amplifier clip and slew,
Bouc-Wen), linear G-sources and resistors elsewhere (a B-source costs ~0.3 us per
Newton iteration in ngspice 39, a G-source next to nothing). Scaled so that node voltages are O(1..100): x and x_s in [um],
x' in [mm/s], v and h in [V]. Each state capacitor has a 1e12 ohm leak so the
operating point is defined (time constant 3e4 years: no effect on a run).

With ``load``, the stage takes a fourth port ``fext``, the load force F_ext [N] as a voltage [V], which
enters Eq. 10 as ``- F_ext`` (``pea_stage v vdot xum fext``, ``pea_plant u xs xum fext``); without it the
decks are as before, element for element.
"""

from __future__ import annotations

import math

from piezo_smc.plants.pea import PlantParams

LEAK = 1e12   # [ohm]


def _f(x: float) -> str:
    return f"{x:.10g}"


def hv_amp_subckt(plant: PlantParams, linear: bool = False) -> str:
    """The HV amplifier; `linear`: without its clip and slew (an E-source), for a run that stays inside both."""
    a = plant.amplifier
    w_a = 2 * math.pi * a.bandwidth_hz
    stage = (f"Evd vdot vda u 0 {_f(w_a * a.gain)}\nEva vda 0 v 0 {_f(-w_a)}" if linear else
             f"Bvd vdot 0 V=min(max({_f(w_a)}*(min(max({_f(a.gain)}*v(u),{_f(a.rail_low)}),{_f(a.rail_high)})-v(v)),"
             f"{_f(-a.slew_rate)}),{_f(a.slew_rate)})")
    return "\n".join([
        ".subckt hv_amp u v vdot",
        f"* HV amplifier (MP108-like): gain {a.gain:g}, {a.bandwidth_hz:g} Hz, slew {a.slew_rate:g} V/s, "
        f"rails {a.rail_low:g}..{a.rail_high:g} V" + (" (linear: no clip, no slew limit)" if linear else ""),
        stage,
        "Gv 0 v vdot 0 1",
        "Cv v 0 1",
        f"Rv v 0 {LEAK:g}",
        ".ends"])


def stage_subckt(plant: PlantParams, load: bool = False) -> str:
    """The stage; `load`: with the port ``fext`` (the load force [N] as a voltage), m x'' = ... - F_ext."""
    s = plant.stage
    m, c, k, T = s.mass, s.damping, s.stiffness, s.transformation_ratio
    force = [f"Gwf w 0 fext 0 {_f(1e3 / m)}"] if load else []
    return "\n".join([
        ".subckt pea_stage v vdot xum" + (" fext" if load else ""),
        f"* piezo stage Eq. 10: m {m:.6g} kg, c {c:.6g} N s/m, k {k:.6g} N/m, T {T:.6g} N/V; "
        f"Bouc-Wen A {s.bw_alpha:g}, B {s.bw_beta:g}, G {s.bw_gamma:g}",
        "* x in um (xum), x' in mm/s (w), h in V",
        f"Bh 0 h I={_f(s.bw_alpha)}*v(vdot)-{_f(s.bw_beta)}*abs(v(vdot))*v(h)-{_f(s.bw_gamma)}*v(vdot)*abs(v(h))",
        "Ch h 0 1",
        f"Rh h 0 {LEAK:g}",
        "* w' = (1e3/m) (T (v - h) - c 1e-3 w - k 1e-6 xum)",
        f"Gwv 0 w v h {_f(1e3 / m * T)}",
        f"Rwc w 0 {_f(1 / (1e3 / m * c * 1e-3))}",
        f"Gwx w 0 xum 0 {_f(1e3 / m * k * 1e-6)}",
        *force,
        "Cw w 0 1",
        f"Rw w 0 {LEAK:g}",
        "Gx 0 xum w 0 1000",
        "Cx xum 0 1",
        f"Rx xum 0 {LEAK:g}",
        ".ends"])


def strain_gauge_subckt(plant: PlantParams) -> str:
    n = plant.sensor
    w_s = 2 * math.pi * n.bandwidth_hz
    return "\n".join([
        ".subckt strain_gauge xum xs",
        f"* strain-gauge amplifier (SCM5B38-like): {n.bandwidth_hz:g} Hz first order, "
        f"{n.sensitivity:g} V/m",
        f"Gs 0 xsum xum 0 {_f(w_s)}",
        f"Rsw xsum 0 {_f(1 / w_s)}",
        "Cs xsum 0 1",
        f"Rs xsum 0 {LEAK:g}",
        f"Eo xs 0 xsum 0 {_f(n.sensitivity * 1e-6)}",
        ".ends"])


def plant_subckt(plant: PlantParams, linear_amplifier: bool = False, load: bool = False) -> str:
    """All three boxes and ``pea_plant u xs xum`` [V in, sensor V out, x in um]; `load`: ``pea_plant u xs xum
    fext`` with the load force [N] as the voltage of ``fext``."""
    port = " fext" if load else ""
    return "\n".join([
        hv_amp_subckt(plant, linear_amplifier), stage_subckt(plant, load), strain_gauge_subckt(plant),
        ".subckt pea_plant u xs xum" + port,
        "Xhv u v vdot hv_amp",
        f"Xst v vdot xum{port} pea_stage",
        "Xsg xum xs strain_gauge",
        ".ends"])
