"""The circuit's own noise at the stage: ngspice `.noise` of the closed loop, beside the sensor's.

The deck is the loop-gain deck's circuit closed (`circuits.loop_gain`: the plant linearized at rest,
on one hysteresis bracket), ``.noise v(xum)`` (the stage position [um]) over `BAND_HZ`. Sources:

- every resistor of the controller (thermal, 4kTR at ngspice's 27 C);
- each op-amp: the built-in macromodels have no noise of their own, so each is wrapped with its
  datasheet input voltage noise as a series resistor at IN+ (`EN_DENSITY`: R = e_n^2 / 4kT; no
  current flows into IN+, so it changes nothing else); a vendor model (``FILE.lib:SUBCKT``) brings the
  noise of its own devices, whatever its author gave them;
- the sensor: its noise (`plants.pea.SensorParams.noise_rms`, white through the RC at its bandwidth) as
  a resistor's open-circuit noise buffered onto node nz, the same density.

The plant's behavioural resistors are model devices, not parts (``noisy=0``). ngspice reports each
source's contribution at the output (``onoise_<device>``); `NoiseResult` sums them by group.
"""

from __future__ import annotations

import math
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from piezo_smc.circuits.blocks import CircuitSpec, controller_blocks
from piezo_smc.circuits.closed_loop import controller_netlist
from piezo_smc.circuits.ngspice import run_batch
from piezo_smc.circuits.opamps import BOARD_OPAMP
from piezo_smc.circuits.plant_circuit import plant_subckt
from piezo_smc.laws.smc_dob import SmcDobGains
from piezo_smc.plants.pea import PlantParams

#: Boltzmann's constant [J/K] and ngspice's default circuit temperature (27 C) [K].
BOLTZMANN = 1.380649e-23
SPICE_KELVIN = 300.15
#: Band of the position noise [Hz] (past the sensor's 10 kHz and the loop's 0.3-2 kHz poles) and points per decade.
BAND_HZ = (1.0, 1.0e5)
POINTS = 20
#: Datasheet input voltage noise density [V/sqrt(Hz)] of the built-in op-amps (white; the 1/f rise below
#: ~100 Hz is left out), and where it is from.
EN_DENSITY = {
    "tl07x": (18e-9, "TI SLOS080: Vn typ 18 nV/sqrt(Hz) at f = 1 kHz, RS = 20 ohm"),
    "op27": (3.0e-9, "ADI OP27: en typ 3.0 nV/sqrt(Hz) at 1 kHz"),
}


def noise_resistance(density: float, kelvin: float = SPICE_KELVIN) -> float:
    """[ohm] The resistor whose thermal noise is `density` [V/sqrt(Hz)]: e^2 / (4 k T)."""
    return density ** 2 / (4 * BOLTZMANN * kelvin)


def sensor_density(plant: PlantParams) -> float:
    """[V/sqrt(Hz)] The white density at the sensor output that, through the first-order RC at the sensor
    bandwidth f_c, has the sensor's rms: sigma^2 = S0 pi f_c / 2."""
    n = plant.sensor
    return n.sensitivity * n.noise_rms * math.sqrt(2 / (math.pi * n.bandwidth_hz))


@dataclass(frozen=True)
class NoiseResult:
    """Position noise of the closed loop. frequency [Hz]; density per group [m/sqrt(Hz)] ('resistors',
    'op-amps', 'sensor'); `opamp` the model; `bracket` the hysteresis bracket."""

    frequency: np.ndarray
    density: dict[str, np.ndarray]
    opamp: str
    bracket: str

    def rms(self, group: str, band: tuple[float, float] = BAND_HZ) -> float:
        """[m] The rms of `group` ('controller': resistors and op-amps together) over `band` [Hz]."""
        f = self.frequency
        psd = (self.density["resistors"] ** 2 + self.density["op-amps"] ** 2 if group == "controller"
               else self.density[group] ** 2)
        keep = (f >= band[0] * (1 - 1e-9)) & (f <= band[1] * (1 + 1e-9))
        return float(math.sqrt(np.trapezoid(psd[keep], f[keep])))


def _noisy_opamp(name: str, density: float) -> str:
    return "\n".join([f".subckt {name}_en inp inn out", f"* {name} with its input voltage noise {density:g} V/rtHz",
                      f"Ren inp inpn {noise_resistance(density):.6g}", f"X1 inpn inn out {name}", ".ends"])


def noise_deck(plant: PlantParams, gains: SmcDobGains, opamp: str = BOARD_OPAMP, values: dict | None = None,
               cs: CircuitSpec = CircuitSpec()) -> str:
    """The `.noise` deck (module docstring); writes ``noise.raw`` (ASCII) into its folder."""
    from piezo_smc.circuits.vendor import resolve_opamp
    blocks = controller_blocks(plant, gains, cs)
    text = controller_netlist(blocks, opamp, values)
    model = resolve_opamp(opamp).subckt_name
    if opamp in EN_DENSITY:
        wrapper = _noisy_opamp(model, EN_DENSITY[opamp][0])
        text = re.sub(rf"^(XU\w+ .*) {model}$", rf"\1 {model}_en", text, flags=re.M) + "\n" + wrapper
    plant_text = re.sub(r"^(R\w+ \S+ \S+ \S+)$", r"\1 noisy=0", plant_subckt(plant), flags=re.M)
    sensor = noise_resistance(sensor_density(plant))
    n = plant.sensor
    r_f = 10e3
    return "\n".join([
        f"* position noise of the closed loop: .noise v(xum), op-amp {opamp}", text, plant_text,
        "Vxd xd 0 dc 0 ac 1",
        f"* sensor noise: {sensor_density(plant):.6g} V/rtHz white, RC at {n.bandwidth_hz:g} Hz",
        f"Rsensor nw 0 {sensor:.6g}", "Ensensor nwb 0 nw 0 1",
        f"Rnz nwb nz {r_f:g} noisy=0", f"Cnz nz 0 {1 / (2 * math.pi * n.bandwidth_hz * r_f):.6g}",
        "Xplant u xs xum pea_plant", "Exm xm xs nz 0 1", "Xctl xd xm u smc_dob",
        f".noise v(xum) Vxd dec {POINTS} {BAND_HZ[0]:g} {BAND_HZ[1]:g} 1",
        ".control", "set filetype=ascii", "run", "setplot noise1", "write noise.raw", "quit", ".endc", ".end", ""])


def _read_raw(path: Path) -> dict[str, np.ndarray]:
    """The vectors of an ngspice ASCII raw file (one plot, real)."""
    lines = path.read_text().splitlines()
    n_vars = int(next(ln for ln in lines if ln.startswith("No. Variables:")).split(":")[1])
    n_points = int(next(ln for ln in lines if ln.startswith("No. Points:")).split(":")[1])
    start = lines.index("Variables:") + 1
    names = [lines[start + k].split()[1] for k in range(n_vars)]
    values = " ".join(lines[lines.index("Values:") + 1:]).split()
    numbers = [float(v) for k, v in enumerate(values) if k % (n_vars + 1)]          # drop the point index
    data = np.array(numbers).reshape(n_points, n_vars)
    return {name: data[:, k] for k, name in enumerate(names)}


def group_of(device: str) -> str | None:
    """'resistors', 'op-amps', 'sensor' or None (a plant model device) for ngspice's noise vector name."""
    path = device.removeprefix("onoise_").split(".")
    path = path[1:] if len(path) > 1 else path          # a subcircuit's device is named after its kind: r.xctl...
    if path[-1] == "rsensor":
        return "sensor"
    if path[0] == "xplant" or path[-1].endswith(("_1overf", "_thermal", "_shot", "_flicker")):
        return None
    if any(p.startswith("xu") for p in path[:-1]):
        return "op-amps"
    return "resistors" if path[0] == "xctl" else None


def position_noise(plant: PlantParams, gains: SmcDobGains, opamp: str = BOARD_OPAMP, values: dict | None = None,
                   bracket: str = "a=0") -> NoiseResult:
    """`NoiseResult` of the closed loop run by ``ngspice -b`` (its per-device contributions summed by group)."""
    with tempfile.TemporaryDirectory(prefix="piezo-smc-noise-") as tmp:
        deck = Path(tmp) / "noise.cir"
        deck.write_text(noise_deck(plant, gains, opamp, values))
        run_batch(deck)
        vec = _read_raw(Path(tmp) / "noise.raw")
    f = vec["frequency"]
    psd = {"resistors": np.zeros_like(f), "op-amps": np.zeros_like(f), "sensor": np.zeros_like(f)}
    for name, v in vec.items():
        group = group_of(name) if name.startswith("onoise_") and name != "onoise_spectrum" else None
        if group:
            psd[group] += v ** 2
    um = 1e-6
    return NoiseResult(f, {g: np.sqrt(p) * um for g, p in psd.items()}, opamp, bracket)
