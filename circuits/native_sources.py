"""Shared ngspice's external-source and step callbacks in C (`circuits.ngspice` registers them).

ngspice asks an external source for its value at every Newton iteration, rejected points too,
and the synchronization callback twice per time point: six calls per point on the closed loop.
As Python (cffi) callbacks they took ~45 % of the ngspice thread of a noisy run (perf, 2026-12-17);
these C functions evaluate the same per-interval cubic tables (`circuits.ngspice.Table`) with the
same operations in the same order, so a run is bit-identical to the Python callbacks' run.
Built by `support.native` at first use (cache folder ``ngspice-sources``); without a compiler and
without a build from before, `circuits.ngspice` keeps its Python callbacks.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from piezo_smc.support import native

#: Sources one run can name (the closed loop has two).
MAX_SOURCES = 16

_CDEF = """
void sources_clear(void);
int sources_add(const char *name, const double *coeffs, long intervals, double rate);
void step_cap_set(double from, double step, double safety);
int vsrc_data(double *voltage, double t, char *name, int ident, void *user);
int sync_data(double t, double *delta, double old_delta, int redo, int ident, int location, void *user);
"""

_SOURCE = f"""
#include <strings.h>
#include <string.h>
#include <math.h>
#define MAX_SOURCES {MAX_SOURCES}
#define NAME_LEN 64

typedef struct {{ char name[NAME_LEN]; const double *c; long last; double rate; }} source_table;

static source_table tables[MAX_SOURCES];
static int n_tables;
static double cap_from = INFINITY, cap_step = INFINITY, cap_safety = 1.0;

void sources_clear(void) {{ n_tables = 0; }}

/* `coeffs`: `intervals` rows of (c0, c1, c2, c3), owned by the caller while the run lasts. */
int sources_add(const char *name, const double *coeffs, long intervals, double rate)
{{
    if (n_tables >= MAX_SOURCES || strlen(name) >= NAME_LEN || intervals < 1)
        return -1;
    strcpy(tables[n_tables].name, name);
    tables[n_tables].c = coeffs;
    tables[n_tables].last = intervals - 1;
    tables[n_tables].rate = rate;
    n_tables++;
    return 0;
}}

void step_cap_set(double from, double step, double safety) {{ cap_from = from; cap_step = step; cap_safety = safety; }}

/* The value of source `name` at `t` (the cubic of its interval, held before 0, the last interval
   extended); a source without a table gives 0 V. */
int vsrc_data(double *voltage, double t, char *name, int ident, void *user)
{{
    int k;
    (void)ident; (void)user;
    for (k = 0; k < n_tables; k++) {{
        if (strcasecmp(name, tables[k].name) == 0) {{
            const source_table *f = &tables[k];
            double x = t > 0.0 ? t * f->rate : 0.0;
            long i = x < (double)f->last ? (long)x : f->last;     /* clamped before the cast (NaN: 0) */
            const double *c;
            x -= (double)i;
            c = f->c + 4 * i;
            *voltage = c[0] + x * (c[1] + x * (c[2] + x * c[3]));
            return 0;
        }}
    }}
    *voltage = 0.0;
    return 0;
}}

/* ngspice proposes the next step `*delta` (already capped by the .tran's tmax); from cap_from on it
   may be at most cap_step, and after an accepted point (location 1, no redo) from cap_from on the
   proposal is taken at cap_safety of itself. Returning 0 accepts the (capped) proposal. */
int sync_data(double t, double *delta, double old_delta, int redo, int ident, int location, void *user)
{{
    (void)old_delta; (void)ident; (void)user;
    if (location == 1 && !redo && t >= cap_from)
        *delta *= cap_safety;
    if (*delta > cap_step && t + *delta > cap_from)
        *delta = cap_step;
    return 0;
}}
"""


class Unavailable(RuntimeError):
    """The C callbacks cannot be built or loaded here; the message says why and what to do (one line)."""


@lru_cache(maxsize=1)
def built() -> "NativeSources":
    """The process's C callbacks, built at first use or loaded (once: `run`'s preflight and ngspice's init
    share them); `Unavailable` when neither can be done (no compiler and no build from before, a cache
    folder that cannot be written, a build that does not load)."""
    try:
        return NativeSources()
    except (ValueError, RuntimeError, OSError, ImportError) as exc:    # CompilerMissing is a ValueError
        raise Unavailable(" ".join(str(exc).split())) from None


class NativeSources:
    """The built callbacks: `pointers` for ngSpice_Init_Sync, `load` before each run."""

    def __init__(self) -> None:
        self._module = native.extension("ngspice-sources", "_piezo_ngspice_sources", _CDEF, _SOURCE,
                                        "building the ngspice callbacks")
        self._held: list[np.ndarray] = []
        self._last: list[np.ndarray] = []

    def pointers(self) -> tuple[int, int]:
        """Addresses of the source and the synchronization callbacks (cast them in the caller's FFI)."""
        ffi, lib = self._module.ffi, self._module.lib
        return tuple(int(ffi.cast("uintptr_t", ffi.addressof(lib, f))) for f in ("vsrc_data", "sync_data"))

    def load(self, sources: dict[str, tuple[np.ndarray, float]], step_cap: tuple[float, float, float]) -> None:
        """The next run's sources (name -> (n, 4) cubic coefficients per interval, rate [Hz]) and its step cap
        (from time [s], max step [s], safety factor [1]; `circuits.ngspice.run`)."""
        ffi, lib = self._module.ffi, self._module.lib
        lib.sources_clear()
        # the last run's tables live on until the next load: a run that `bg_halt` could not stop may still read them
        self._held, self._last = [], self._held
        for name, (coeffs, rate) in sources.items():
            coeffs = np.ascontiguousarray(coeffs, dtype=np.float64)
            self._held.append(coeffs)                         # ngspice reads it while the run lasts
            if lib.sources_add(name.encode(), ffi.cast("double *", ffi.from_buffer(coeffs)), len(coeffs), rate):
                raise ValueError(f"external source {name!r}: at most {MAX_SOURCES} sources, names shorter than "
                                 "64 characters")
        lib.step_cap_set(*step_cap)
