"""The dual switching controller of Liu et al. (2005) on the two-sided three-body plant (Fig. 5, 15).

One *move* per reference step.  The actuator on the side of the motion runs the IVSC
(rough stage, `laws.vcm_switch.Mode.ROUGH`) on its VCM with the table position in its own
coordinate; once Eq. 15 switches (|e| < eps) the fine stage runs through named phases:

* ``BRAKE``   VCM at ``brake_v`` until the table rests (the back-EMF-damped VCM keeps the
  hammer on the table while friction stops it);
* ``RAMP``    the hold voltage ramped in along a smoothstep over ``hold_ramp``;
* ``HOLD``    hold voltage; an IFC pulse (one sample) every ``ifc.period`` while the table
  rests and the mode is FINE; in DONE (within tol, at rest) the PZT is idle;
* ``APPROACH`` after a hand-over to the opposite actuator (``correct_overshoot``): its VCM
  closes the gap at ``approach_v`` until the coil current shows the shaft stopped on the
  table, then RAMP.

The released actuator gets a retract pulse, otherwise 0 V.  SI units.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum

import numpy as np

from piezo_smc.discrete.vcm_dsp import (CommandDelay, IVSCLoop, SampledConfig, piecewise, position_noise, pzt_dac, sense,
                                          vcm_dac)
from piezo_smc.laws.result import TrackingResult
from piezo_smc.laws.vcm_ifc import IFCController, IFCDesign
from piezo_smc.laws.vcm_ivsc import IVSCDesign
from piezo_smc.laws.vcm_switch import DualSwitch, Mode
from piezo_smc.support.config import param
from piezo_smc.plants.liu_paper import FINAL_TOL_M, SWITCH_EPS_M
from piezo_smc.plants.vcm import VCMPlantParams
from piezo_smc.plants.vcm_threebody import ThreeBodyPlant


class Phase(Enum):
    """Phase of the fine stage (see the module docstring)."""

    BRAKE = "brake"
    RAMP = "ramp"
    HOLD = "hold"
    APPROACH = "approach"


@dataclass(frozen=True)
class DualConfig:
    """Settings of the dual switching controller (unit and source per field)."""

    eps: float = param(SWITCH_EPS_M, "m", "> 0", "Eq. 15: rough/fine switching error 10 um")
    tol: float = param(FINAL_TOL_M, "m", "> 0", "Fig. 15: final accuracy 10 nm")
    retract_v: float = param(-0.5, "V", "any", "chosen: retract pulse of the released actuator "
                             "(not in the paper; -0.5 V for 30 ms backs the hammer off ~2 mm)")
    retract_t: float = param(0.03, "s", ">= 0", "chosen: duration of the retract pulse")
    rest_window: float = param(0.005, "s", "> 0", "chosen: 'at rest' = the reading moved <= "
                               "rest_codes LSB over this time")
    rest_codes: float = param(1.5, "1", "> 0", "chosen: 'at rest' threshold in sensor codes")
    brake_v: float = param(0.0, "V", "any", "chosen: VCM voltage on entering the fine stage until "
                           "the table rests (a negative one lifts the hammer off)")
    hold_ramp: float = param(0.05, "s", ">= 0", "chosen: smoothstep ramp of the hold voltage")
    correct_overshoot: bool = field(default=False, metadata={"source": "chosen: hand an overshoot at rest to "
                                                             "the opposite actuator (Fig. 1(5))"})
    approach_v: float = param(0.006, "V", "any", "chosen: VCM voltage closing the gap after a "
                              "hand-over (~1 mm/s)")
    approach_min_t: float = param(0.01, "s", ">= 0", "chosen: shortest approach before contact is judged")
    approach_current: float = param(0.8, "1", "0..1", "chosen: contact when the coil current reaches "
                                    "this fraction of the stall value approach_v/R1")
    approach_timeout: float = param(0.3, "s", "> 0", "chosen: longest approach")
    settle_fraction: float = param(0.5, "1", "0..1", "chosen: a hand-over waits this fraction of "
                                   "the IFC period after the last pulse")
    max_handovers: int = param(2, "1", "integer >= 0", "chosen: hand-overs per move at most")
    latch: bool = field(default=True, metadata={"source": "chosen: keep the fine stage once Eq. 15 switched "
                                                "(Eq. 15 as printed re-evaluates sw every sample)"})


@dataclass
class Move:
    """One reference step and its event times [s] (None = not reached)."""

    reference: float
    t_start: float
    side: int
    t_contact: float | None = None
    t_fine: float | None = None
    t_done: float | None = None
    handovers: int = 0
    fine_entries: int = 0
    phase: Phase = Phase.BRAKE
    t_phase: float = 0.0
    ramp_from_v: float = 0.0


def _smoothstep(q: float) -> float:
    q = min(max(q, 0.0), 1.0)
    return q * q * (3.0 - 2.0 * q)


class DualController:
    """State machine of the dual controller for one run (see the module docstring).

    Parameters
    ----------
    plant : ThreeBodyPlant  (read: contact forces, coil current, R1)
    design : IVSCDesign  rough stage
    ifc : IFCDesign  fine stage
    cfg : SampledConfig
    dual : DualConfig
    """

    def __init__(self, plant: ThreeBodyPlant, design: IVSCDesign, ifc: IFCDesign,
                 cfg: SampledConfig, dual: DualConfig):
        self.pl, self.ifc_design, self.cfg, self.dual = plant, ifc, cfg, dual
        self.ivsc = IVSCLoop(design, cfg)
        self.switch = DualSwitch(dual.eps, dual.tol, dual.latch)
        self.prev_mode = Mode.ROUGH
        self.ifc = IFCController(ifc)
        self.moves: list[Move] = []
        self.retract_until = {1: -np.inf, -1: -np.inf}
        self.period_samples = int(round(ifc.period * cfg.fs))
        self.since_pulse = self.period_samples

    @property
    def move(self) -> Move:
        return self.moves[-1]

    def start_move(self, t: float, r: float, y: float) -> None:
        """A new reference ``r`` [m] at ``t`` [s] with the table read at ``y`` [m]."""
        side = 1 if r >= y else -1
        if self.moves and self.move.side != side:
            self.retract_until[self.move.side] = t + self.dual.retract_t
        self.moves.append(Move(r, t, side))
        self.ivsc.reset(side * y)
        self.ifc = IFCController(self.ifc_design)

    def _overshoot(self, e: float, mode: Mode, at_rest: bool) -> bool:
        d, mv = self.dual, self.move
        return (d.correct_overshoot and mode is not Mode.ROUGH and e < -d.tol and at_rest
                and mv.phase in (Phase.RAMP, Phase.HOLD) and mv.handovers < d.max_handovers
                and self.since_pulse >= d.settle_fraction * self.period_samples)

    def _hand_over(self, t: float) -> None:
        mv = self.move
        mv.side = -mv.side
        mv.handovers += 1
        mv.phase, mv.t_phase = Phase.APPROACH, t
        self.ifc = IFCController(self.ifc_design)
        self.switch.force_fine()
        self.since_pulse = self.period_samples

    def _fine_voltage(self, t: float, at_rest: bool) -> float:
        """VCM voltage [V] of the fine stage; advances the phase."""
        d, mv = self.dual, self.move
        if mv.phase is Phase.APPROACH:
            stall = d.approach_v / self.pl.params.R1
            elapsed = t - mv.t_phase
            if (elapsed > d.approach_min_t and self.pl.coil_current(mv.side) >= d.approach_current * stall) \
                    or elapsed > d.approach_timeout:
                mv.phase, mv.t_phase, mv.ramp_from_v = Phase.RAMP, t, d.approach_v
            return d.approach_v
        if mv.phase is Phase.BRAKE:
            if not at_rest:
                return d.brake_v
            mv.phase, mv.t_phase, mv.ramp_from_v = Phase.RAMP, t, d.brake_v
        v_hold = self.ifc_design.v_hold
        if mv.phase is Phase.RAMP:
            q = 1.0 if d.hold_ramp <= 0 else (t - mv.t_phase) / d.hold_ramp
            if q < 1.0:
                return mv.ramp_from_v + (v_hold - mv.ramp_from_v) * _smoothstep(q)
            mv.phase = Phase.HOLD
        return v_hold

    def step(self, t: float, r: float, y: float, at_rest: bool) -> tuple[np.ndarray, dict]:
        """Inputs of the plant (`plants.vcm_threebody.INPUT_NAMES`) for this sample and the recorded values."""
        mv = self.move
        if mv.t_contact is None and self.pl.contact_forces()[0 if mv.side > 0 else 1] > 0.0:
            mv.t_contact = t
        ys, rs = mv.side * y, mv.side * r
        mode = self.switch.update(rs, ys, at_rest)
        if self._overshoot(rs - ys, mode, at_rest):
            self._hand_over(t)
            ys, rs, mode = mv.side * y, mv.side * r, Mode.FINE
        U = ueq = du = vpzt = 0.0
        if mode is Mode.ROUGH:
            U, ueq, du, _ = self.ivsc.step(ys, rs)
        else:
            if mv.t_fine is None or self.prev_mode is Mode.ROUGH:      # (re-)entering the fine stage
                mv.t_fine = t if mv.t_fine is None else mv.t_fine
                mv.phase, mv.fine_entries = Phase.BRAKE, mv.fine_entries + 1
                self.since_pulse = self.period_samples
            U = self._fine_voltage(t, at_rest)
            if mode is Mode.FINE and mv.phase is Phase.HOLD:
                if self.since_pulse >= self.period_samples and at_rest:
                    vpzt = self.ifc.next_pulse(rs - ys, ys)
                    self.since_pulse = 0
                else:
                    self.since_pulse += 1
        if mode is Mode.DONE and mv.t_done is None:
            mv.t_done = t
        elif mode is not Mode.DONE:
            mv.t_done = None
        self.prev_mode = mode
        U, vpzt = vcm_dac(U, self.cfg), pzt_dac(vpzt, self.cfg)
        v_other = self.dual.retract_v if t < self.retract_until[-mv.side] else 0.0
        u = np.array([U, vpzt, v_other, 0.0, 0.0]) if mv.side > 0 else np.array([v_other, 0.0, U, vpzt, 0.0])
        return u, {"u": U, "ueq": ueq, "du": du, "mode": mode.value, "side": mv.side, "V_pzt": vpzt,
                   "V_vcm_f": u[0], "V_vcm_b": u[2]}


def run_dual(plant: VCMPlantParams, design: IVSCDesign, ifc: IFCDesign, cfg: SampledConfig,
             steps: list[tuple[float, float]], t_end: float, dual: DualConfig = DualConfig()
             ) -> TrackingResult:
    """Dual switching controller (Fig. 5, Eq. 14-15) on the two-sided three-body plant.

    Parameters
    ----------
    plant, design, ifc, cfg, dual : parameter objects (``cfg.noise_x``, ``noise_seed``: position noise
        before the sensor; ``cfg.delay_samples``: compute delay of the whole input vector)
    steps : list of (t [s], r [m])
    t_end : float  [s]

    Returns
    -------
    TrackingResult; signals: ueq, du [V], mode (`Mode` values), side (+1 forward, -1 backward),
    V_pzt, V_vcm_f, V_vcm_b [V]; metadata['moves']: one dict per move (`Move` fields); metadata['latch_held']:
    `DualSwitch.latch_held` at the end (False: the same run with ``dual.latch`` False is this run).
    """
    pl = ThreeBodyPlant(plant, cfg.dt_plant)
    ctl = DualController(pl, design, ifc, cfg, dual)
    n = int(round(t_end * cfg.fs))
    lag = max(1, int(round(dual.rest_window * cfg.fs)))
    keys = ("t", "r", "x", "y", "u", "ueq", "du", "mode", "side", "V_pzt", "V_vcm_f", "V_vcm_b")
    rec = {k: np.zeros(n) for k in keys}
    noise = position_noise(cfg, n)
    delay = CommandDelay(cfg.delay_samples, np.zeros(5))
    for k in range(n):
        t = k * cfg.T
        r = piecewise(steps, t)
        y = sense(pl.x + noise[k], cfg)
        if not ctl.moves or r != ctl.move.reference:
            ctl.start_move(t, r, y)
        at_rest = k >= lag and abs(y - rec["y"][k - lag]) <= dual.rest_codes * cfg.sensor_lsb
        u, values = ctl.step(t, r, y, at_rest)
        rec["t"][k], rec["r"][k], rec["x"][k], rec["y"][k] = t, r, pl.x, y
        for key, val in values.items():
            rec[key][k] = val
        pl.advance(delay(u), cfg.T)
    moves = [asdict(m) | {"phase": m.phase.value} for m in ctl.moves]
    return TrackingResult(rec["t"], rec["r"], rec["x"], rec["y"], rec["u"],
                          {"realization": "dsp", "fs_Hz": cfg.fs, "moves": moves,
                           "latch_held": ctl.switch.latch_held},
                          {k: rec[k] for k in keys[5:]})
