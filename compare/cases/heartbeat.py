"""How much fig11 depends on the heartbeat's assumed shape: QRS width and heart rate.

The paper gives neither its heartbeat waveform nor its rate; the reference is McSharry
et al.'s Table 1 beat at 60 beats/min (`compare.cases.references.Heartbeat`). These variants rerun
fig11 with the QRS complex 0.63x as wide (the widths used before 0.2), 1.5x as wide, and at
72 beats/min, on the ideal loop (the circuit follows it to about a nanometre) and the DSP,
each as the same seed ensemble as the main table (the table: `compare.report.sections`).
"""

from __future__ import annotations

from dataclasses import replace

from piezo_smc.compare.cases.experiments import EXPERIMENTS, STARTUP

#: (label, QRS width factor, heart rate [Hz])
VARIANTS = (("as in the main table", 1.0, 1.0), ("QRS 0.63x as wide (before 0.2)", 0.63, 1.0),
            ("QRS 1.5x as wide", 1.5, 1.0), ("72 beats/min", 1.0, 1.2))
REALIZATIONS = ("ideal", "dsp")


def experiments() -> list[tuple[str, object]]:
    """(label, Experiment) of every variant, each evaluated over one beat after the usual start-up."""
    base = EXPERIMENTS["yannier-fig11"]
    out = []
    for label, width, rate in VARIANTS:
        ref = replace(base.reference, qrs_width=width, f=rate)
        out.append((label, replace(base, reference=ref, duration=STARTUP + 1.0 / rate, startup=STARTUP)))
    return out
