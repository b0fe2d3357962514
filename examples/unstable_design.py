"""A design the rule refuses: `simulate` raises a `ValueError` naming the figure, `check=False` runs it anyway.

Takes the frozen 10 kHz DSP design, raises one figure (the gain scale, x8), and asks `simulate` to run it
on a 10 um pp, 5 Hz sine: the design rule's cases find the linearized loop unstable, and the refusal
(`ps.DesignRejected`, a `ValueError`) names the case and the figure that differs from the frozen
design. `check=False` runs it anyway, to watch the stage lose the reference. About 2 CPU-seconds.

    python examples/unstable_design.py
"""

import dataclasses

import piezo_smc as ps

REFERENCE = ps.Sine(pp=10e-6, f=5)
#: The evaluation window starts after one period (the start-up of a user reference, at least 0.1 s) [s].
WINDOW = 0.2


def main() -> None:
    frozen = ps.design("dsp").spec
    bold = dataclasses.replace(frozen, gain_scale=8 * frozen.gain_scale)
    try:
        ps.simulate("dsp", REFERENCE, design=bold)
    except ValueError as refusal:                   # ps.DesignRejected
        print(f"{type(refusal).__name__}: {refusal}")
    for name, spec in (("frozen", frozen), ("gain x8", bold)):
        m = ps.simulate("dsp", REFERENCE, design=spec, check=False).metrics(WINDOW)
        print(f"{name:<8} gain_scale {spec.gain_scale:.4g}: pp error {m.error_pp * 1e9:8.1f} nm "
              f"on {m.reference_pp * 1e9:.0f} nm ({m.error_pct:.1f} %)")


if __name__ == "__main__":
    main()
