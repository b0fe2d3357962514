"""CPU-s of the analog side's cuts of issue 36, each before and after, in one process (imports made first).

    .venv/bin/python scripts/bench_side_jobs.py

- schematics: drawn (the cache off) against copied from the cache (`circuits.schematics`);
- the frequency section's "frequency domain" job: computed against read from the cache
  (`compare.run.frequency._frequency_domain`);
- the analog budget's noise-free fig8 variant at the 20 us max step against the 100 us quiet step it now takes,
  and its "ideal op-amps" variant (seed 1) with the nonlinear HV amplifier against its checked linear twin, each
  beside a converged run of the variant (reltol 1e-5, 1 us; the ideal one with the nonlinear HV amplifier): time points, CPU-s, max |x - x_converged| on the
  window and the pp error's change (the ideal variant's converged run: ~1.7 million points, a few CPU-minutes).

- every shared-ngspice transient: the noisy fig8 (seed 1) with ngspice 39's per-point clock() call (its progress
  print) and with ``set norefvalue`` (`circuits.ngspice`), `PAIRS` pairs back to back, the traces compared to the bit.

The caches are a private temporary folder, so the first pass computes and the second reads.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path


#: Back-to-back pairs of the noisy fig8 transient with and without ngspice's per-point clock() call.
PAIRS = 5


def _cpu(fn, *args):
    start = time.process_time()
    out = fn(*args)
    return time.process_time() - start, out


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder) / "cache"
        cache.mkdir(mode=0o700)
        import numpy as np
        from piezo_smc.circuits.closed_loop import MAX_STEP, simulate_analog, tran_options
        from piezo_smc.circuits.schematics import write_schematics
        from piezo_smc.compare.cases.experiments import EXPERIMENTS
        from piezo_smc.compare.cases.metrics import tracking_metrics
        from piezo_smc.compare.cases.variants import analog_variants
        from piezo_smc.compare.run import frequency
        from piezo_smc.compare.run.design import analog_design
        from piezo_smc.laws.design_rule import DesignRule
        from piezo_smc.laws.smc_dob import DesignSpec
        from piezo_smc.plants.pea import PlantParams
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
        os.environ["PIEZO_SMC_CACHE"] = "off"
        write_schematics(Path(folder) / "warm")                 # matplotlib's and schemdraw's first use
        drawn, _ = _cpu(write_schematics, Path(folder) / "drawn")
        os.environ["PIEZO_SMC_CACHE"] = str(cache)
        write_schematics(Path(folder) / "keep")
        copied, _ = _cpu(write_schematics, Path(folder) / "copied")
        print(f"schematics: drawn {drawn:.2f} CPU-s, copied from the cache {copied:.3f} CPU-s", flush=True)
        computed, _ = _cpu(frequency._frequency_domain)
        read, _ = _cpu(frequency._frequency_domain)
        print(f"frequency domain: computed {computed:.2f} CPU-s, read from the cache {read:.3f} CPU-s", flush=True)

        exp = EXPERIMENTS["yannier-fig8"]
        plant, options = next((p, o) for label, p, o in analog_variants(PlantParams(), {}) if label == "noise-free sensor")
        spec = analog_design(PlantParams(), DesignSpec(), DesignRule(), "tl07x").spec

        def run(step, **extra):
            cpu, r = _cpu(lambda: simulate_analog(exp.reference, exp.duration, plant, spec, max_step=step,
                                                  **{"tran_options": tran_options(5e-4), **extra}))
            return cpu, r, tracking_metrics(r.time, r.reference, r.error, exp.startup).error_pp
        _, conv, conv_pp = run(1e-6, tran_options=tran_options(1e-5), quiet_max_step=1e-6)
        window = conv.time >= exp.startup
        for label, step in (("before", MAX_STEP), ("now", options["max_step"])):
            cpu, r, pp = run(step)
            dx = float(np.max(np.abs(r.position[window] - conv.position[window])))
            print(f"noise-free fig8 variant {label}, max step {step * 1e6:g} us: {r.metadata['time_points']} points, "
                  f"{cpu:.2f} CPU-s, max |x - x_converged| {dx * 1e9:.4f} nm, pp {pp * 1e9:.4f} nm "
                  f"({(pp - conv_pp) * 1e9:+.4f} against the converged run's)", flush=True)

        from piezo_smc.compare.run.ensemble import seeded
        from piezo_smc.compare.run.runner import Task
        plant = seeded(Task(exp, "analog", PlantParams()), 1).plant             # the run's seed-1 plant
        plant, options = next((p, o) for label, p, o in analog_variants(plant, {}) if label == "ideal op-amps")
        opamp = options["opamp"]
        _, conv, conv_pp = run(1e-6, tran_options=tran_options(1e-5), quiet_max_step=1e-6, opamp=opamp,
                            stages="nonlinear")              # the clipping, slewing HV amplifier: the truth
        for label, stages in (("before (nonlinear HV amplifier)", "nonlinear"), ("now (its checked twin)", "auto")):
            cpu, r, pp = run(MAX_STEP, opamp=opamp, stages=stages)
            dx = float(np.max(np.abs(r.position[window] - conv.position[window])))
            print(f"ideal op-amps variant {label}: {r.metadata['time_points']} points, {cpu:.2f} CPU-s, "
                  f"max |x - x_converged| {dx * 1e9:.3f} nm, pp {pp * 1e9:.3f} nm ({(pp - conv_pp) * 1e9:+.3f} against "
                  f"the converged run's)", flush=True)

        from piezo_smc.circuits import ngspice
        plant = seeded(Task(exp, "analog", PlantParams()), 1).plant             # as built, at the run's tolerance
        for pair in range(PAIRS):
            cpu, out = {}, {}
            for setting in ("unset", "set"):                 # ngspice 39's clock() per point, then without it
                ngspice._command(f"{setting} norefvalue", deck="(bench)")
                cpu[setting], out[setting] = _cpu(simulate_analog, exp.reference, exp.duration, plant, spec)
            same = all(np.array_equal(getattr(out["unset"], f), getattr(out["set"], f))
                       for f in ("position", "measured", "control"))
            print(f"noisy fig8 (seed 1), pair {pair + 1}: {out['set'].metadata['time_points']} points, "
                  f"{cpu['unset']:.2f} CPU-s with the progress print's clock() per point, {cpu['set']:.2f} with "
                  f"norefvalue; traces {'bit-identical' if same else 'DIFFERENT'}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
