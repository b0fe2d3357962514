"""Speed figures of piezo-smc against its peers on this machine (run by `make bench`); prints, asserts nothing.

    python scripts/benchmark.py [--quick] [--full-run]

Each line gives both wall times and their ratio (best of `--repeat`), and how well the two agree:
- analog: the closed-loop deck in PySpice shared mode vs plain `ngspice -b` in CPU seconds (the identical
  deck and noise, as PWL sources: both take the same steps; macromodels and linear twins), one noisy fig8
  transient before 0.2, at 0.2 and 0.3, and as the runs do it now: issue 23's start (macromodels, Python
  source callbacks), the linear twins with the Python and with the C callbacks (the runs), and the twins
  with ngspice-native B-source noise instead of the callbacks, each against a converged run
  (max |x - x_converged|)
- DSP: the 10 kHz loop vs python-control's `input_output_response` on the same sampled loop (same
  law matrices, same RK4 plant sub-steps, ideal converters, one sample of delay)
- ideal: the loop's fixed-step RK4 (5 us) vs scipy `solve_ivp` LSODA and Radau at matched accuracy
- a noise ensemble (8 seeds, ideal loop) on a Dask LocalCluster with 1 and 2 workers
- with --full-run: the whole `piezo-smc run` into a temporary folder
- with --yardstick N: N times the default `piezo-smc run --quiet` between two plain `ngspice -b` runs of the
  frozen noisy fig8 deck (`../shared/yardstick/closed_loop_fig8.cir`, issue 36's yardstick), back to back, and
  each ratio run / mean of the two decks beside it (the issue asks for <= 2.0); alone, nothing else runs
The machine is shared: the load average is printed, and wall times scale with it.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.cases.metrics import tracking_metrics
from piezo_smc.compare.run.design import analog_design, dsp_design
from piezo_smc.compare.run.ensemble import NOISE_SETTLE, seeded
from piezo_smc.compare.run.runner import Task, run_task
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams

FIG8 = EXPERIMENTS["yannier-fig8"]
PLANT = PlantParams()
QUIET = replace(PLANT, sensor=replace(PLANT.sensor, noise_rms=0.0))


def _timed(fn, *args, repeat: int = 1, **kw):
    """(result, best wall time [s] of `repeat` calls)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn(*args, **kw)
        best = min(best, time.perf_counter() - start)
    return out, best


def _line(name: str, ours: float, peer: float, peer_name: str, agree: str) -> None:
    print(f"{name:<8s}: {ours:8.3f} s vs {peer_name} {peer:8.3f} s  ->  {peer / ours:6.1f}x  ({agree})", flush=True)


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bench_analog(spec, duration: float, repeat: int) -> None:
    """Shared ngspice vs ``ngspice -b`` on the identical noisy deck (reference and noise as PWL voltage sources,
    so both take the same steps), with the macromodels and with the linear twins the runs use: CPU seconds
    (best of `repeat`; -b's from the child's rusage, its start-up included); then the noisy fig8 transients."""
    from piezo_smc.circuits import ngspice
    from piezo_smc.circuits.closed_loop import MAX_STEP, QUIET_MAX_STEP, closed_loop_netlist, simulate_analog
    from piezo_smc.laws.smc_dob import design
    from piezo_smc.plants.pea import NOISE_RATE, noise_sequence, noise_values
    S = PLANT.sensor.sensitivity
    t = np.arange(round(duration * NOISE_RATE) + 2) / NOISE_RATE
    noise = noise_values(noise_sequence(PLANT.sensor, duration + 2 / NOISE_RATE), NOISE_RATE, t)

    def pwl(name, values):
        pts = " ".join(f"{a:.9g} {b:.9g}" for a, b in zip(t, values))
        return f"V{name} {name} 0 PWL({pts})"

    source = "\n".join([pwl("xd", S * FIG8.reference(t)), pwl("nz", S * noise)])
    exe = shutil.which("ngspice")
    for linear in (False, True):
        deck = closed_loop_netlist(PLANT, design(PLANT, spec), "tl07x", duration, MAX_STEP, source, linear=linear)
        cpu = {"shared": float("inf"), "batch": float("inf")}
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "deck.cir"
            path.write_text(deck + "\n.save v(xum)\n.control\nrun\nprint length(time)\nquit\n.endc\n.end\n")
            for _ in range(repeat):
                start = time.process_time()
                vec = ngspice.run(deck + "\n.save v(xum)\n.end\n", ["time", "v(xum)"])
                cpu["shared"] = min(cpu["shared"], time.process_time() - start)
                start = _cpu_children()
                proc = subprocess.run([exe, "-b", str(path)], capture_output=True, text=True)
                cpu["batch"] = min(cpu["batch"], _cpu_children() - start)
        points = next((ln.split("=")[-1].strip() for ln in proc.stdout.splitlines() if "length(time)" in ln), "?")
        print(f"analog  : shared ngspice {cpu['shared']:.2f} CPU-s vs ngspice -b {cpu['batch']:.2f} CPU-s  ->  "
              f"{cpu['shared'] / cpu['batch']:.3f}x  ({duration:g} s of fig8 with noise, identical PWL deck, "
              f"{'linear twins' if linear else 'macromodels'}: shared {len(vec['time'])} points, batch "
              f"{float(points):.0f}; best of {repeat})", flush=True)
    for label, onset, dur, startup, smooth, quiet in (
            ("before 0.2: 2 s, linear noise from t = 0", 0.0, 2.0, 1.0, False, MAX_STEP),
            ("2 s, C2 noise from 0.95 s", 1.0 - NOISE_SETTLE, 2.0, 1.0, True, MAX_STEP),
            ("0.2: 1.5 s, C2 noise from 0.45 s", FIG8.startup - NOISE_SETTLE, FIG8.duration, FIG8.startup, True,
             MAX_STEP),
            ("0.3: the same, start-up at 100 us", FIG8.startup - NOISE_SETTLE, FIG8.duration, FIG8.startup, True,
             QUIET_MAX_STEP)):
        p = replace(PLANT, sensor=replace(PLANT.sensor, noise_onset=onset))
        r, w = _timed(simulate_analog, FIG8.reference, dur, p, spec, smooth_noise=smooth, quiet_max_step=quiet,
                      stages="nonlinear")
        m = tracking_metrics(r.time, r.reference, r.error, startup)
        print(f"analog  : noisy fig8 {label}: {w:.1f} s wall, {r.metadata['time_points']} points, "
              f"pp {m.error_pp * 1e9:.1f} nm", flush=True)
    bench_noisy_fig8(spec)


#: Pairs per behavioural pwl source of the native variant. ngspice 39 parses a B-source's pwl in a time
#: quadratic in its length (glibc's sscanf measures the rest of the line at every number: 40 000 pairs
#: 1.7 CPU-s as one source, 0.3 s as 20 of 2 000), and every source costs ~0.35 us a time point.
PWL_CHUNK = 8000
#: Knots of the native noise per noise interval (1/NOISE_RATE). Their linear interpolant is off the C2 cubic
#: by up to 75 / 33 / 12 / 3.3 % of the noise rms (rms 15 / 6.2 / 1.7 / 0.43 %) at 1 / 2 / 4 / 8 knots.
NATIVE_KNOTS = 2
#: Rate [Hz] of the native reference's knots: a linear interpolant within h^2/8 max|x''| = 0.0002 nm of fig8's sine.
NATIVE_REF_RATE = 20e3


def _pwl_sources(name: str, node: str, t: np.ndarray, v: np.ndarray) -> str:
    """`node` driven to the linear interpolant of (t [s], v [V]) by behavioural sources, which set no
    breakpoints (a PWL voltage source or XSPICE filesource cuts the step at every knot): the hat
    functions in groups of `PWL_CHUNK`, each ``B<name><k> 0 <node> I=pwl(time, ...)`` (zero outside its
    group), into ``R<name> <node> 0 1``."""
    out = []
    for k, a in enumerate(range(0, len(t), PWL_CHUNK)):
        b = min(a + PWL_CHUNK, len(t))
        lo, hi = max(a - 1, 0), min(b + 1, len(t))
        idx = np.arange(lo, hi)
        tt = np.concatenate([[t[0] - 1.0], t[lo:hi], [t[-1] + 1.0]])
        vv = np.concatenate([[0.0], np.where((idx >= a) & (idx < b), v[lo:hi], 0.0), [0.0]])
        out.append(f"B{name}{k} 0 {node} I=pwl(time," + ",".join(f"{x:.12g},{y:.9g}" for x, y in zip(tt, vv)) + ")")
    return "\n".join(out + [f"R{name} {node} 0 1"])


def native_drive(reference, duration: float, plant, knots: int = NATIVE_KNOTS) -> str:
    """`simulate_analog`'s reference and noise (same seed, same samples) as ngspice-native sources: the
    reference on a `NATIVE_REF_RATE` grid, the noise's C2 cubic at `knots` knots a noise interval from its
    onset on (zero before it)."""
    from piezo_smc.plants.pea import NOISE_RATE, noise_sequence, noise_values
    S = plant.sensor.sensitivity
    tr = np.arange(int(np.ceil(duration * NATIVE_REF_RATE)) + 2) / NATIVE_REF_RATE
    table = noise_sequence(plant.sensor, duration + 2 / NOISE_RATE)
    first = max(int(np.flatnonzero(np.any(table != 0, axis=1))[0]) - 1, 1)
    tn = np.concatenate([[0.0], np.arange(first * knots, len(table) * knots + 1) / (knots * NOISE_RATE)])
    return "\n".join([_pwl_sources("xd", "xd", tr, S * np.asarray(reference(tr), float)),
                      _pwl_sources("nz", "nz", tn, S * noise_values(table, NOISE_RATE, tn))])


#: One noisy fig8 transient in a child process without a C compiler (Python callbacks): prints its CPU-s and
#: points, saves the position trace to argv[3]. argv: the stages ("auto"/"nonlinear"), the noise onset [s].
_PYTHON_CALLBACKS_RUN = """
import sys, time
from dataclasses import replace
import numpy as np
from piezo_smc.circuits import ngspice
from piezo_smc.circuits.closed_loop import simulate_analog
from piezo_smc.compare.cases.experiments import EXPERIMENTS
from piezo_smc.compare.run.design import analog_design
from piezo_smc.laws.design_rule import DesignRule
from piezo_smc.laws.smc_dob import DesignSpec
from piezo_smc.plants.pea import PlantParams
fig8, plant = EXPERIMENTS["yannier-fig8"], PlantParams()
spec = analog_design(plant, DesignSpec(), DesignRule()).spec
p = replace(plant, sensor=replace(plant.sensor, noise_onset=float(sys.argv[2])))
start = time.process_time()
r = simulate_analog(fig8.reference, fig8.duration, p, spec, stages=sys.argv[1])
print(time.process_time() - start, r.metadata["time_points"], ngspice.solver_name().split("callbacks in ")[-1])
np.save(sys.argv[3], r.position)
"""


def _python_callbacks_run(stages: str, onset: float) -> tuple[float, int, np.ndarray]:
    """(CPU-s, points, position [m]) of one noisy fig8 transient with the Python source callbacks: a child
    process without a compiler and without an earlier build of the C ones, as a machine without gcc runs."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "x.npy"
        done = subprocess.run([sys.executable, "-c", _PYTHON_CALLBACKS_RUN, stages, repr(onset), str(out)],
                              capture_output=True, text=True, check=True,
                              env={**os.environ, "CC": "/nonexistent/gcc", "PIEZO_SMC_CACHE": "off"})
        cpu, points, used = done.stdout.split(maxsplit=2)
        if not used.startswith("Python"):
            raise RuntimeError(f"the child ran the {used.strip()} callbacks, not Python's")
        return float(cpu), int(points), np.load(out)


def bench_noisy_fig8(spec) -> None:
    """One noisy fig8 transient as the runs do it (noise from 0.45 s): issue 23's start (macromodels, noise
    by external sources through Python callbacks), the linear twins with the Python and with the C callbacks
    (the runs), and with ngspice-native sources instead (`native_drive`): CPU seconds of the simulating
    process (ngspice runs in it), points, and max |x - x_converged| on the window against a converged run
    (reltol 1e-5, 1 us, macromodels, external sources)."""
    from piezo_smc.circuits.closed_loop import simulate_analog
    onset = FIG8.startup - NOISE_SETTLE
    p = replace(PLANT, sensor=replace(PLANT.sensor, noise_onset=onset))
    conv = simulate_analog(FIG8.reference, FIG8.duration, p, spec, stages="nonlinear", max_step=1e-6,
                           quiet_max_step=1e-6, tran_options=".options reltol=1e-5 chgtol=1e-5")
    window = conv.time >= FIG8.startup
    cpu = {}
    for name, stages, drive in (("issue 23's start: macromodels, external sources, Python callbacks", "nonlinear", None),
                                ("linear twins, external sources, Python callbacks", "auto", None),
                                ("now: linear twins, external sources, C callbacks", "auto", ""),
                                (f"linear twins, native B-source pwl ({NATIVE_KNOTS} knots a noise sample)", "auto",
                                 native_drive(FIG8.reference, FIG8.duration, p))):
        if drive is None:
            cpu[name], points, x = _python_callbacks_run(stages, onset)
        else:
            start = time.process_time()
            r = simulate_analog(FIG8.reference, FIG8.duration, p, spec, stages=stages, drive=drive or None)
            cpu[name], points, x = time.process_time() - start, r.metadata["time_points"], r.position
        dx = np.max(np.abs(x - conv.position)[window])
        print(f"analog  : noisy fig8, {name}: {cpu[name]:.1f} CPU-s, {points} points "
              f"({cpu[name] / points * 1e6:.0f} us a point), max |x - x_converged| {dx * 1e9:.2f} nm", flush=True)
    first, *rest = cpu
    for name in rest:
        print(f"analog  : {name}: {cpu[first] / cpu[name]:.2f}x less CPU than issue 23's start", flush=True)


def bench_dsp(spec, duration: float, repeat: int) -> None:
    import control
    from piezo_smc.discrete.law import discrete_law
    from piezo_smc.discrete.loop import simulate_dsp
    from piezo_smc.laws.smc_dob import design
    from piezo_smc.plants.pea import N_STATES, XS, plant_rhs
    T, sub = 1e-4, 10
    h = T / sub
    kw = dict(adc=None, dac=None, delay=1.0, integrator="rk4", plant_step=h)
    from piezo_smc.discrete import loop

    def whole(*args, **kw):
        loop._start_ups.clear()             # a noise-free run is all start-up: every repeat simulates it
        return simulate_dsp(*args, **kw)
    simulate_dsp(FIG8.reference, 0.01, QUIET, spec, **kw)                       # compile
    ours, w_ours = _timed(whole, FIG8.reference, duration, QUIET, spec, repeat=repeat, **kw)
    law = discrete_law(design(QUIET, spec), T)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (law.A, law.B, law.C, law.D))
    nc, p = A.shape[0], QUIET.packed()
    k = [np.empty(N_STATES) for _ in range(4)]

    def update(t, x, u, params):
        xl, s, held = x[:nc], x[nc:nc + N_STATES].copy(), x[-1]
        y = np.array([u[0], s[XS]])
        v = float((C @ xl + D @ y)[0])
        for _ in range(sub):                                                     # RK4 sub-steps, u held
            plant_rhs(s, held, 0.0, p, k[0])
            plant_rhs(s + 0.5 * h * k[0], held, 0.0, p, k[1])
            plant_rhs(s + 0.5 * h * k[1], held, 0.0, p, k[2])
            plant_rhs(s + h * k[2], held, 0.0, p, k[3])
            s = s + h / 6 * (k[0] + 2 * k[1] + 2 * k[2] + k[3])
        return np.concatenate([A @ xl + B @ y, s, [v]])

    sys_ = control.nlsys(update, lambda t, x, u, params: x[nc:nc + 1], dt=T, states=nc + N_STATES + 1,
                         inputs=1, outputs=1)
    tk = np.arange(round(duration / T)) * T
    resp, w_peer = _timed(control.input_output_response, sys_, tk, FIG8.reference(tk))
    dx = np.max(np.abs(resp.outputs - np.interp(tk, ours.time, ours.position)))
    _line("dsp", w_ours, w_peer, "python-control input_output_response",
          f"{duration:g} s of fig8, noise-free; max |x difference| {dx * 1e9:.3f} nm")


def bench_ideal(spec, repeat: int) -> None:
    from scipy.integrate import solve_ivp
    from piezo_smc.laws.ideal import _law_output, _loop_rhs, simulate_ideal
    from piezo_smc.laws.smc_dob import controller, design
    from piezo_smc.plants.pea import N_STATES, NOISE_RATE, noise_at, noise_sequence
    span = 0.05
    from piezo_smc.laws import ideal

    def whole(*args):
        ideal._start_ups.clear()            # a noise-free run is all start-up: every repeat integrates it
        return simulate_ideal(*args)
    ref_run = simulate_ideal(FIG8.reference, span, QUIET, spec, step=1e-6)
    fast, w_ours = _timed(whole, FIG8.reference, span, QUIET, spec, repeat=repeat)
    law = controller(design(QUIET, spec))
    A, B, C, D = (np.ascontiguousarray(m, dtype=float) for m in (law.A, law.B, law.C, law.D))
    p, noise = QUIET.packed(), noise_sequence(QUIET.sensor, span + 1e-3)
    out, po = np.empty(N_STATES + A.shape[0]), np.empty(N_STATES)

    def rhs(t, y):
        xd = float(FIG8.reference(np.array([t]))[0])
        u, xm = _law_output(y, noise_at(noise, NOISE_RATE, t), xd, C, D)
        _loop_rhs(y, u, xm, xd, 0.0, A, B, p, out, po, math.nan)   # NaN: the plant driven by u itself (no delay)
        return out.copy()

    dx_ours = np.max(np.abs(fast.position - ref_run.position))
    for method, rtol in (("LSODA", 1e-7), ("Radau", 1e-6)):
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0, span), np.zeros(N_STATES + A.shape[0]), method=method, rtol=rtol, atol=1e-12,
                        t_eval=ref_run.time, max_step=2e-5)
        w = time.perf_counter() - start
        dx = np.max(np.abs(sol.y[0] - ref_run.position))
        _line("ideal", w_ours, w, f"solve_ivp {method} rtol {rtol:g}",
              f"{span:g} s noise-free; max |x - x_RK4(1 us)|: ours {dx_ours * 1e9:.3f} nm, peer {dx * 1e9:.3f} nm")


def bench_dask(spec) -> None:
    import logging
    logging.getLogger("distributed").setLevel(logging.ERROR)
    try:
        from distributed import LocalCluster
    except ImportError:
        print("dask    : dask.distributed is not installed (pip install 'piezo-smc[cluster]')")
        return
    from piezo_smc.compare.run.executors import DaskExecutor
    tasks = [seeded(Task(FIG8, "ideal", PLANT, spec, traces=False), s) for s in range(1, 9)]
    walls = {}
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            ex = DaskExecutor(cluster.scheduler_address, progress=False)
            ex.map(run_task, tasks[:n])                                           # warm the workers (numba)
            _, walls[n] = _timed(ex.map, run_task, tasks)
            ex.client.close()
    print(f"dask    : 8-seed ideal ensemble of fig8 on a LocalCluster: 1 worker {walls[1]:.2f} s, "
          f"2 workers {walls[2]:.2f} s  ->  {walls[1] / walls[2]:.2f}x scaling", flush=True)


#: The generated profile `--write-profile` writes (docs/speed.md includes it).
PROFILE_MD = Path(__file__).resolve().parent.parent / "docs" / "speed_profile.md"


def _main_cpu(pid: int) -> float:
    """CPU seconds (user + system) process `pid` has used so far, its own only (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


#: A phase's first line in the run's log (`compare.run.executors._Lines`).
PHASE_START = re.compile(r"^(?P<what>[a-z][a-z ]*): \d+ to do$")


def run_phases(argv: list[str]) -> tuple[list[dict], float, float, int]:
    """`piezo-smc run` with `argv` in a subprocess, its log read line by line. Per phase, in order: the executor's
    maps (their start lines and profile lines, `compare.run.executors.PhaseProfile`) and the serial stretches
    between them (start-up, the main process's work, the report): wall [s], CPU in the workers and in the
    main process [s] (/proc at each boundary), seconds with fewer busy cores than workers (a serial stretch's
    whole wall). Returns (phases, total wall [s], total CPU [s] of the run and its workers, workers)."""
    from piezo_smc.compare.run.executors import PROFILE_LINE, default_jobs
    cpu0, begin = _cpu_children(), time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    phases: list[dict] = []
    mark, main_mark = begin, 0.0                  # the last boundary: its time [s], the main process's CPU then [s]

    def close(name: str, now: float, main: float, workers_cpu: float = 0.0, fewer: float | None = None, **kw):
        nonlocal mark, main_mark
        phases.append({"phase": name, "wall": now - mark, "workers_cpu": workers_cpu, "main_cpu": main - main_mark,
                       "fewer": now - mark if fewer is None else fewer, **kw})
        mark, main_mark = now, main

    tail: list[str] = []
    for line in proc.stderr:
        now, line = time.monotonic(), line.strip()
        tail = [*tail[-19:], line]
        start, done = PHASE_START.match(line), PROFILE_LINE.match(line)
        if not (start or done):
            continue
        try:
            main = _main_cpu(proc.pid)
        except (OSError, IndexError):            # it has just ended
            main = main_mark
        if start:
            close("start-up" if not phases else f"main process, before {start['what']}", now, main)
        else:
            close(done["what"], now, main, float(done["cpu"]), float(done["idle"]), items=int(done["items"]))
    if proc.wait() != 0:
        raise SystemExit("\n".join(tail) + f"\npiezo-smc run {' '.join(argv)} failed (exit {proc.returncode})")
    end, total = time.monotonic(), _cpu_children() - cpu0
    rest = total - sum(p["workers_cpu"] + p["main_cpu"] for p in phases)
    close("report and exit", end, main_mark + rest)
    return phases, end - begin, total, default_jobs()


def print_phases(phases: list[dict], wall: float, cpu: float, workers: int) -> str:
    """The per-phase lines (printed) and the same as a markdown table (returned)."""
    rows = []
    for p in phases:
        items = f"{p['items']} items" if "items" in p else "serial"
        print(f"phase   : {p['phase']:<34s} {p['wall']:6.2f} s wall, {p['workers_cpu'] + p['main_cpu']:6.2f} CPU-s "
              f"({p['workers_cpu']:.2f} in the workers, {p['main_cpu']:.2f} main), {p['fewer']:5.2f} s with fewer "
              f"than {workers} busy ({items})", flush=True)
        rows.append(f"| {p['phase']} | {items} | {p['wall']:.2f} | {p['workers_cpu']:.2f} | {p['main_cpu']:.2f} | "
                    f"{p['fewer']:.2f} |")
    fewer = sum(p["fewer"] for p in phases)
    print(f"run     : whole `piezo-smc run` in {wall:.1f} s wall, {cpu:.1f} CPU-s, {fewer:.1f} s with fewer than "
          f"{workers} busy", flush=True)
    return "\n".join([f"| phase | items | wall [s] | CPU in the workers [s] | CPU in the main process [s] | "
                      f"fewer than {workers} busy [s] |", "|---|---|---:|---:|---:|---:|", *rows,
                      f"| **whole run** | | **{wall:.2f}** | **{cpu:.2f}** (both) | | **{fewer:.2f}** |"])


#: The frozen deck `piezo-smc run` is timed against (docs/speed.md), beside the checkout.
YARDSTICK = Path(__file__).resolve().parents[2] / "shared" / "yardstick" / "closed_loop_fig8.cir"


def _wall(command: list[str], cwd: Path) -> float:
    """Wall seconds of `command` run in `cwd`, its output discarded; a failure ends the script with its tail."""
    start = time.monotonic()
    done = subprocess.run(command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command[:3])} failed (exit {done.returncode}): {done.stderr[-400:]}")
    return time.monotonic() - start


def yardstick_ratios(trios: int, deck: Path = YARDSTICK) -> list[float]:
    """`trios` times, back to back: `ngspice -b` on a copy of `deck` in a scratch folder, the default
    `piezo-smc run --quiet` into another, the deck again; prints each trio's wall seconds and its ratio (the run
    over the mean of the two decks beside it) and returns the ratios."""
    ngspice = shutil.which("ngspice")
    if not deck.is_file():
        raise SystemExit(f"benchmark: the yardstick deck {deck} is not there; give the checkout its ../shared folder")
    if ngspice is None:
        raise SystemExit("benchmark: no ngspice on PATH (Debian: apt install ngspice; `make install` does)")
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        shutil.copy(deck, scratch / deck.name)
        before = _wall([ngspice, "-b", deck.name], scratch)
        for k in range(1, trios + 1):
            run = _wall([sys.executable, "-m", "piezo_smc.compare.cli.main", "run", "--quiet", "--out",
                         str(scratch / f"run{k}")], scratch)
            after = _wall([ngspice, "-b", deck.name], scratch)
            ratios.append(run / (0.5 * (before + after)))
            print(f"yardstick: ngspice {before:.2f} s, piezo-smc run {run:.2f} s, ngspice {after:.2f} s: "
                  f"ratio {ratios[-1]:.2f}", flush=True)
            shutil.rmtree(scratch / f"run{k}")
            before = after
    if trios > 1:
        print(f"yardstick: ratio mean {np.mean(ratios):.2f}, {min(ratios):.2f}..{max(ratios):.2f} over {trios} trios")
    return ratios


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter analog and DSP spans")
    ap.add_argument("--repeat", type=int, default=3, help="best of N for the fast lines")
    ap.add_argument("--full-run", action="store_true", help="also time the whole `piezo-smc run`, phase by phase")
    ap.add_argument("--only-run", action="store_true", help="only the whole run, phase by phase (no peer comparisons)")
    ap.add_argument("--write-profile", action="store_true",
                    help=f"with the whole run: its phase table into {PROFILE_MD.name} (docs/speed.md shows it)")
    ap.add_argument("--yardstick", type=int, metavar="N", default=0,
                    help="only this: N default runs, each between two `ngspice -b` of ../shared/yardstick's deck, "
                         "and their ratios")
    args = ap.parse_args(argv)
    if args.repeat < 1 or args.yardstick < 0:
        ap.error("--repeat must be >= 1 and --yardstick >= 0")
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores")
    if args.yardstick:
        yardstick_ratios(args.yardstick)
        return 0
    if not args.only_run:
        a_spec = analog_design(PLANT, DesignSpec(), DesignRule()).spec
        d_spec = dsp_design(PLANT, DesignSpec(), DesignRule()).spec
        bench_dsp(d_spec, 0.1 if args.quick else 0.5, args.repeat)
        bench_ideal(a_spec, args.repeat)
        bench_dask(a_spec)
        bench_analog(a_spec, 0.05 if args.quick else 0.2, args.repeat)
    if args.full_run or args.only_run or args.write_profile:
        with tempfile.TemporaryDirectory() as tmp:
            table = print_phases(*run_phases(["--out", str(Path(tmp) / "r")]))
        if args.write_profile:
            PROFILE_MD.write_text(f"<!-- written by `python scripts/benchmark.py --write-profile`; do not edit -->\n"
                                  f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {os.cpu_count()} "
                                  f"cores, load average {load:.2f} before the run:\n\n{table}\n")
            print(f"profile : written to {PROFILE_MD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
