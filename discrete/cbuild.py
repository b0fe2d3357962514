"""The generated C law compiled for the loop: built at first use by `support.native` (cffi and the
system compiler) and kept in its cache ($PIEZO_SMC_CACHE/c-law, else
$XDG_CACHE_HOME/piezo-smc/c-law, ~/.cache by default; PIEZO_SMC_CACHE=off: a temporary folder).
Beside the law the module holds one state and three entry points for the numba loop (scalars only)::

    loop_reset()                      the state to rest
    loop_step(adc_code, x_ref) -> dac_code
    loop_replay(adc[], x_ref[], dac[], n)   n steps from rest (open-loop replay)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piezo_smc.support import native

#: The cache folder of built laws (`support.native.build_dir`).
KIND = "c-law"

_GLUE = """
static piezo_law_state loop_state;
void loop_reset(void) { piezo_law_init(&loop_state); }
int32_t loop_step(int32_t adc_code, double x_ref)
{
    return piezo_law_step(&loop_state, adc_code, piezo_law_ref_of(x_ref));
}
void loop_replay(const int32_t *adc, const double *x_ref, int32_t *dac, long n)
{
    long k;
    piezo_law_state s;
    piezo_law_init(&s);
    for (k = 0; k < n; k++)
        dac[k] = piezo_law_step(&s, adc[k], piezo_law_ref_of(x_ref[k]));
}
"""
_CDEF = """
void loop_reset(void);
int32_t loop_step(int32_t adc_code, double x_ref);
void loop_replay(const int32_t *adc, const double *x_ref, int32_t *dac, long n);
"""


def build_dir() -> Path:
    """Where compiled laws are kept (see the module docstring)."""
    return native.build_dir(KIND)


class CompiledLaw:
    """A generated law compiled and loaded: `step` for the numba loop, `replay` for code sequences."""

    def __init__(self, module) -> None:
        self.module = module
        self.step = module.lib.loop_step
        self.reset = module.lib.loop_reset

    def replay(self, adc: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
        """DAC codes of the law from rest on the ADC codes `adc` and references `x_ref` [m]."""
        ffi = self.module.ffi
        adc = np.ascontiguousarray(adc, dtype=np.int32)
        x_ref = np.ascontiguousarray(x_ref, dtype=np.float64)
        dac = np.empty(adc.size, dtype=np.int32)
        self.module.lib.loop_replay(ffi.cast("int32_t *", ffi.from_buffer(adc)),
                                    ffi.cast("double *", ffi.from_buffer(x_ref)),
                                    ffi.cast("int32_t *", ffi.from_buffer(dac, require_writable=True)), adc.size)
        return dac


_LOADED: dict[tuple[str, str], CompiledLaw] = {}


def compiled(header: str, source: str) -> CompiledLaw:
    """The law of `header` + `source` (`discrete.codegen.law_sources`), built at first use, else loaded."""
    if (header, source) in _LOADED:
        return _LOADED[header, source]
    body = source.replace('#include "piezo_law.h"', header, 1)
    module = native.extension(KIND, "_piezo_law", _CDEF, body + _GLUE, "the C law")
    from numba.core.typing import cffi_utils
    cffi_utils.register_module(module)              # numba may call its functions from a jitted loop
    _LOADED[header, source] = law = CompiledLaw(module)
    return law
