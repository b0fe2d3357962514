"""piezo-smc: SMC + disturbance-observer control of a piezo stage, as op-amp circuits (ngspice) and as DSP code.

The public API is flat (`compare.api.public`, listed in `__all__`)::

    import piezo_smc as ps
    result = ps.simulate("dsp", ps.Sine(pp=10e-6, f=5))      # the frozen DSP design
    result.metrics(0.2).error_pp                             # [m]

Its names load on first use, so ``import piezo_smc`` (and ``import piezo_smc.plants``) stays light.

The layers live in the top-level folders `plants/`, `laws/`, `circuits/`, `discrete/` and
`compare/`; pyproject's ``package-dir`` installs them as ``piezo_smc.plants`` ...
``piezo_smc.compare``, so they cannot collide with PyPI's packages of the same names
(`compare`, `laws`, `circuits`, `discrete`) in a user's environment. Beside this file, one link per
layer (``compare -> ../compare``) lets static tools, which do not run the install's import hook,
find each module by its path.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

#: The public names (`compare.api.public.__all__`; a test holds the two equal).
__all__ = ["REALIZATIONS", "BoardVerdict", "Design", "DesignRejected", "DesignRule", "DesignSpec", "EnsembleResult",
           "ExperimentResult", "ExperimentRunner", "Heartbeat", "LoadSine", "LoadStep", "Metrics", "Parameter",
           "Params", "PlantParams", "Pulse", "Rest", "RunInfo", "RunOptions", "Sine", "Statistic", "TrackingResult",
           "Triangle", "board_parts", "calibrate", "check_designs", "codegen", "design", "design_text", "executor",
           "experiment", "experiments", "params", "plant", "read_params", "run", "simulate", "stale_netlists", "sweep",
           "verify", "verify_board", "write_board", "write_designs", "write_netlists"]

if TYPE_CHECKING:                           # static tools see the names and their types
    from piezo_smc.compare.api.public import (REALIZATIONS, BoardVerdict, Design, DesignRejected, DesignRule,
                                              DesignSpec, EnsembleResult, ExperimentResult, ExperimentRunner,
                                              Heartbeat, LoadSine,
                                              LoadStep, Metrics, Parameter, Params, PlantParams, Pulse, Rest,
                                              RunInfo, RunOptions, Sine, Statistic, TrackingResult, Triangle,
                                              board_parts, calibrate, check_designs, codegen, design, design_text,
                                              executor, experiment, experiments, params, plant, read_params, run,
                                              simulate, stale_netlists, sweep, verify, verify_board, write_board,
                                              write_designs, write_netlists)


def __getattr__(name: str):
    """A public name, imported from `compare.api.public` when first asked for."""
    if name in __all__:
        from piezo_smc.compare.api import public
        return getattr(public, name)
    raise AttributeError(f"module 'piezo_smc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
