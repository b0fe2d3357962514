"""The one place that adapts PySpice 1.5 to ngspice 39 (shared library).

Everything else in `circuits/` hands this module plain netlist text and gets
numpy arrays back. What is adapted, and why (measured on Debian ngspice 39):

- PySpice warns "Unsupported Ngspice version 39": harmless, silenced here.
- PySpice's ``exec_command`` raises `NgSpiceCommandError` on *any* stderr line,
  including notes such as ``Note: ... dc value used for op``. Commands are sent
  through the raw ``ngSpice_Command`` instead and ngspice's own output is
  classified here (`_is_error`): only real errors become `NgspiceError`.
- Vectors are read with ``ngGet_Vec_Info`` and copied with ``np.frombuffer``
  (the binary ``np.fromstring`` is gone from numpy 2).
- ``libngspice.so`` comes only with Debian's ``libngspice0-dev``; ``spinit`` and
  the XSPICE code models only with the ``ngspice`` package (the sensor noise needs
  neither: an external source in the PySpice run, seeded ``trrandom`` in the checked-in decks,
  `circuits.closed_loop`). A missing library is a one-line `NgspiceError` saying how
  to install it.
- An external source is written ``Vname n+ n- external`` (``dc 0 external`` crashed
  libngspice 39); ngspice calls it at every Newton iteration, rejected points too, and the
  synchronization callback twice per point: ~6 calls per time point. As cffi callbacks into
  Python (the name pointer -> a `Table` of cubic coefficients, evaluated inline, ~1 us per call;
  PySpice's own took 5.3 us) they were ~45 % of the ngspice thread of a noisy run; in C
  (`circuits.native_sources`, built once by the system compiler) a noisy fig8 transient takes
  1.6-1.9x less CPU (noise from 0.45 s / from 0), bit-identical. A process without a compiler and without an earlier build keeps
  the Python callbacks; `solver_name` says which ran.
- The max step can change during a transient: shared ngspice's synchronization callback
  (``GetSyncData``, `_sync_callback`) caps every proposed step from a given time on (`run`'s
  ``step_cap``; the analog loop's noise-free start-up runs coarse, its noisy window fine), and takes each
  step ngspice proposes after an accepted point at a safety factor of itself (``step_safety``): ngspice
  uses its truncation error's step with no margin and rejects a third of a noisy transient's points.
- Interrupts: a transient runs in ngspice's own background thread (``bg_run``) while
  the calling thread waits in Python, where SIGINT/SIGTERM handlers run. An exception
  there (KeyboardInterrupt) halts the run with ngspice's ``bg_halt`` and propagates;
  nothing is ever raised inside a C callback. ngspice's init replaces the SIGINT
  handler and each command installs its own: the caller's handler is put back after
  init, and SIGINT/SIGTERM are blocked in the calling thread while a command runs (the
  background thread inherits that mask), so a signal waits until Python can handle it.
- ``NGSPICE_LIBRARY_PATH`` naming a library that is not ngspice is a one-line
  `NgspiceError`.
- An operating point that fails (`_OP_FAILURE`: singular matrix, gmin or source stepping and
  ngspice 39's transient op all failed) is retried once with `OP_AIDS`; a second failure is an
  `OperatingPointError` with ngspice's words and the node it named. ``ngspice -b`` takes a
  singular matrix for a warning and prints whatever the stepping left; the shared library's
  output is classified here, and a floating node is an error until `OP_AIDS` ties it down.
- ngspice 39 calls ``clock()`` at every accepted time point to throttle its "Reference value" progress
  print (``outitf.c``), a ``clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`` system call (212 758 of them in a noisy
  fig8 transient; as many take 0.22 CPU-s in a C loop, in the transient's CPU-s they are below the noise);
  ``set norefvalue``, set once per process, skips print and call (3 calls left; the traces are bit-identical),
  as the checked-in decks do in their ``.control`` block.

One ngspice instance per process (the shared library is not re-entrant);
`compare.run.runner` uses processes for parallel runs.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import signal
import subprocess
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

INSTALL_HINT = "install it with 'apt-get install ngspice libngspice0-dev' (or 'make install')"

_lock = threading.Lock()
_instance = None
_version: str | None = None
#: why the shared library could not be loaded, raised again on every later call: PySpice declares its C API
#: once per process, so a second load attempt fails differently ("duplicate declaration of struct ngcomplex")
_load_failure: NgspiceError | None = None
_background_done = threading.Event()     # set by ngspice when its background thread has exited
#: how often [s] the waiting thread wakes while a background run goes on (signals interrupt the wait anyway)
_POLL_S = 0.05
_SIGNALS = {signal.SIGINT, signal.SIGTERM}

#: ngspice output lines that mean a run failed (anything else - notes, warnings,
#: progress - is kept for messages but is not an error).
_ERROR_PATTERNS = re.compile(
    r"(^\s*(error|fatal)\b|timestep too small|singular matrix|simulation\(s\) aborted|"
    r"doanalyses|no such vector|could not find|unknown subckt|unable to find definition|"
    r"cannot open|can't open|cannot compute)", re.IGNORECASE)
_HARMLESS = re.compile(r"^\s*(note:|warning:|circuit:|\*|$)", re.IGNORECASE)


#: ngspice's words for a failed DC operating point (of a .op, or the one before a .ac / .tran).
_OP_FAILURE = re.compile(r"(singular matrix|gmin stepping failed|source stepping failed|transient op failed|"
                         r"dc solution failed|op:\s*timestep too small)", re.IGNORECASE)
#: The convergence aids of the one retry: 1e12 ohm from every node to ground (ties down a node without a DC
#: path; it moves a node of 1 Mohm source resistance by 1e-6 relative) and 10x the Newton iterations of the
#: first try (ITL1 100) and of each gmin / source step (ITL2 50).
OP_AIDS = ".options rshunt=1e12 itl1=1000 itl2=500"
_NODE = re.compile(r"(?:check node|trouble with node)\s+\"?([^\s\")]+)", re.IGNORECASE)


class NgspiceError(RuntimeError):
    """ngspice is missing or a run failed; the message is one line (deck + ngspice's words)."""


class OperatingPointError(NgspiceError):
    """The DC operating point of deck `where` failed, and again with `OP_AIDS`; `words`: ngspice's."""

    def __init__(self, where: str, words: str):
        super().__init__(where, words)
        self.where, self.words = where, words

    def __str__(self) -> str:
        return (f"{self.where}: operating point failed after gmin and source stepping (also with rshunt and 10x "
                f"the iterations): {self.words}; check the model's supply pins and pin order (--pins), and "
                "that every node has a DC path")

    @property
    def node(self) -> str:
        """The node ngspice named (lower case, e.g. ``xctl.xtau_filter.xu4a.x1.n5``), or ''."""
        found = _NODE.search(self.words)
        return found.group(1).lower() if found else ""


def _is_error(line: str) -> bool:
    """True for an ngspice output line that reports a failure (notes are not errors)."""
    line = line.strip()
    if _HARMLESS.match(line) and "timestep too small" not in line.lower():
        return False
    return bool(_ERROR_PATTERNS.search(line))


class Table:
    """An external source's waveform from t = 0 at `rate` [Hz]: `values` [V] (1-D, linearly
    interpolated) or a (n, 4) table of per-interval cubic coefficients (c0 + c1 f + c2 f^2 +
    c3 f^3, f the fraction of the interval; `plants.pea.noise_table`). Held at t < 0, the last
    interval extended past the end. `run`'s `sources` hold these."""

    __slots__ = ("coeffs", "rate", "last", "_columns")

    def __init__(self, values, rate: float):
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            if len(v) < 2:
                raise ValueError("a source table needs >= 2 samples")
            v = np.column_stack([v[:-1], np.diff(v), np.zeros(len(v) - 1), np.zeros(len(v) - 1)])
        if v.ndim != 2 or v.shape[1] != 4 or len(v) < 1 or not rate > 0:
            raise ValueError("a source table needs >= 2 samples (or a (n, 4) cubic table) and a positive rate")
        self.coeffs = np.ascontiguousarray(v)
        self.rate = float(rate)
        self.last = len(v) - 1
        self._columns = None

    def columns(self) -> tuple[list, list, list, list]:
        """c0..c3 as Python lists (the Python callback's fast path), made at first use."""
        if self._columns is None:
            self._columns = tuple(self.coeffs[:, k].tolist() for k in range(4))
        return self._columns

    def __call__(self, t: float) -> float:
        c0, c1, c2, c3 = self.columns()
        x = max(t, 0.0) * self.rate
        i = min(int(x), self.last)
        f = x - i
        return c0[i] + f * (c1[i] + f * (c2[i] + f * c3[i]))


_tables: dict = {}        # Python callbacks: source name pointer (cdata) or lower-case name -> Table
_keep: list = []          # cffi objects that must outlive the shared library's use of them
_step_cap = [float("inf"), float("inf"), 1.0]    # [from time [s], max step [s], safety [1]] of the running transient
_NO_CAP = (float("inf"), float("inf"), 1.0)
_native = None            # the C callbacks (`circuits.native_sources.NativeSources`), or None: Python's
#: what serves the external sources and the step cap: "C", or "Python (why not C)"; set at init
_callbacks = ""


def _vsrc_callback_factory(ffi):
    tables = _tables
    string = ffi.string

    @ffi.callback("int (double *, double, char *, int, void *)")
    def _vsrc_callback(voltage, t, name, ident, user):
        f = tables.get(name)
        if f is None:                         # first call from this source: look its name up once
            f = tables.get(string(name).decode().lower(), 0.0)
            if f != 0.0:
                f = (*f.columns(), f.rate, f.last)
            tables[name] = f
        if f == 0.0:
            voltage[0] = 0.0
        else:                                 # inline cubic of the interval (the hot path)
            c0, c1, c2, c3, rate, last = f
            x = t * rate if t > 0.0 else 0.0
            i = int(x)
            if i > last:
                i = last
            x -= i
            voltage[0] = c0[i] + x * (c1[i] + x * (c2[i] + x * c3[i]))
        return 0
    return _vsrc_callback


def _sync_callback_factory(ffi):
    cap = _step_cap

    @ffi.callback("int (double, double *, double, int, int, int, void *)")
    def _sync_callback(t, delta, old_delta, redo, ident, location, user):
        # ngspice proposes the next step `delta` (already capped by the .tran's tmax); from
        # cap[0] on it may be at most cap[1], and after an accepted point (location 1, no redo) it is
        # taken at cap[2] of itself. Returning 0 accepts the (capped) proposal.
        if location == 1 and not redo and t >= cap[0]:
            delta[0] *= cap[2]
        if delta[0] > cap[1] and t + delta[0] > cap[0]:
            delta[0] = cap[1]
        return 0
    return _sync_callback


@contextmanager
def _signals_held():
    """Block SIGINT/SIGTERM in this thread while ngspice runs a command (they are delivered after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _not_ngspice(exc: Exception) -> NgspiceError:
    path = os.environ.get("NGSPICE_LIBRARY_PATH")
    where = f"NGSPICE_LIBRARY_PATH={path}" if path else "the library found"
    return NgspiceError(f"{where} is not a usable libngspice ({type(exc).__name__}: {exc}); "
                        "point NGSPICE_LIBRARY_PATH at libngspice.so or unset it")


def _shared():
    """The process's PySpice shared ngspice, created on first use."""
    global _instance, _version, _load_failure
    with _lock:
        if _instance is not None:
            return _instance
        if _load_failure is not None:
            raise _load_failure
        logging.getLogger("PySpice").setLevel(logging.CRITICAL)   # "Unsupported Ngspice version 39"
        try:
            from PySpice.Spice.NgSpice.Shared import NgSpiceShared
        except ImportError as exc:
            raise NgspiceError(f"PySpice is not importable ({exc}); run 'make install'") from None

        class _Shared(NgSpiceShared):
            """Collects ngspice's output lines (external sources: `_vsrc_callback`)."""

            def __init__(self):
                self.lines: list[str] = []
                super().__init__(ngspice_id=0, send_data=False)

            def send_char(self, message, ngspice_id):
                prefix, _, content = message.partition(" ")
                self.lines.append(content if prefix in ("stdout", "stderr") else message)
                return 0

            @staticmethod
            def _background_thread_running(exited, ngspice_id, user_data):
                if exited:
                    _background_done.set()
                return 0

        from PySpice.Spice.NgSpice.Shared import ffi
        cb, sync = _callbacks_for(ffi)         # built (an interrupt here leaves nothing half set up) before init
        in_main = threading.current_thread() is threading.main_thread()
        sigint = signal.getsignal(signal.SIGINT) if in_main else None
        try:
            with _signals_held():
                inst = _Shared()
        except OSError as exc:
            _load_failure = NgspiceError(f"libngspice.so could not be loaded ({exc}); {INSTALL_HINT}")
            raise _load_failure from None
        except (AttributeError, NameError, KeyError) as exc:     # a library without ngspice's API
            _load_failure = _not_ngspice(exc)
            raise _load_failure from None
        finally:
            if in_main and sigint is not None:
                signal.signal(signal.SIGINT, sigint)        # ngSpice_Init installed its own
        rc = inst._ngspice_shared.ngSpice_Init_Sync(cb, inst._get_isrc_data_c, sync, inst._ngspice_id,
                                                    inst._self_c)
        if rc:
            _load_failure = NgspiceError(f"ngSpice_Init_Sync returned {rc}")
            raise _load_failure
        _instance = inst                       # only now: every run of the process gets these callbacks
        _command("set norefvalue", deck="(setup)")           # no clock() syscall per time point (module docstring)
        out = _command("version -f", deck="(version)")
        m = re.search(r"ngspice-(\S+)", out)
        _version = m.group(1) if m else str(inst.ngspice_version)
        return inst


def _callbacks_for(ffi):
    """The source and synchronization callbacks to register: the C ones (`circuits.native_sources`), or
    where they cannot be built or loaded (no compiler and no build from before, a cache folder that cannot
    be written), the Python ones."""
    global _native, _callbacks
    from piezo_smc.circuits import native_sources
    try:
        _native = native_sources.built()
    except native_sources.Unavailable as exc:
        _native, _callbacks = None, f"Python ({str(exc).split(';')[0]})"
        cb, sync = _vsrc_callback_factory(ffi), _sync_callback_factory(ffi)
        _keep.extend([cb, sync])
        return cb, sync
    _callbacks = "C"
    vsrc, sync = _native.pointers()
    return (ffi.cast("int (*)(double *, double, char *, int, void *)", vsrc),             # GetVSRCData *
            ffi.cast("int (*)(double, double *, double, int, int, int, void *)", sync))   # GetSyncData *


def _load_sources(sources: dict[str, Table], step_cap: tuple[float, float, float]) -> None:
    """Hand the next run's sources and step cap to the callbacks."""
    if _native is not None:
        _native.load({k.lower(): (v.coeffs, v.rate) for k, v in sources.items()}, step_cap)
        return
    _tables.clear()
    _tables.update({k.lower(): v for k, v in sources.items()})
    _step_cap[:] = step_cap


def _command(cmd: str, deck: str) -> str:
    """Send one command; return its output; raise `NgspiceError` on a reported error."""
    inst = _instance
    inst.lines = []
    with _signals_held():
        rc = inst._ngspice_shared.ngSpice_Command(cmd.encode("ascii"))
    return _checked(inst.lines, rc, cmd, deck)


#: Lines after an error line that ends in ":" ("Error on line:") that complete it: the card it names and why.
_ERROR_TAIL = 2


def _errors(lines: list[str]) -> list[str]:
    """ngspice's error lines, each with the lines that complete it when it ends in ":" ("Error on line:", then
    the card and, e.g., "Unable to find definition of model ...")."""
    out = []
    for k, ln in enumerate(lines):
        if _is_error(ln):
            text = ln.strip()
            if text.endswith(":"):
                text = " ".join([text] + [t.strip() for t in lines[k + 1:k + 1 + _ERROR_TAIL] if t.strip()])
            out.append(text)
    return out


def _words(errors: list[str]) -> str:
    """The first error line, its progress prefix ("Trying gmin = ...") dropped, with the node that any
    line names."""
    first = " ".join(re.sub(r"^(trying gmin\s*=\s*\S+|supplies reduced to\s*\S+)\s*", "", errors[0],
                            flags=re.IGNORECASE).split())
    node = next((m.group(1) for m in map(_NODE.search, errors) if m), None)
    return first if node is None or _NODE.search(first) else f"{first} (check node {node})"


def _checked(lines: list[str], rc: int, cmd: str, deck: str) -> str:
    """ngspice's output of `cmd` as text; `NgspiceError` when it reports an error."""
    errors = _errors(lines)
    if rc or errors:
        msg = _words(errors) if errors else f"ngSpice_Command({cmd!r}) returned {rc}"
        raise NgspiceError(f"{deck}: ngspice: {msg}")
    return "\n".join(lines)


def _run_interruptible(deck: str) -> None:
    """``run`` the loaded circuit in ngspice's background thread; wait here, where signals are handled.

    Any exception while waiting (KeyboardInterrupt from a signal handler) halts
    ngspice with ``bg_halt`` before it propagates.
    """
    inst = _instance
    shared = inst._ngspice_shared
    inst.lines = []
    _background_done.clear()
    with _signals_held():                       # the background thread inherits the blocked mask
        rc = shared.ngSpice_Command(b"bg_run")
    try:
        while not _background_done.wait(_POLL_S):
            pass
    except BaseException:
        with _signals_held():
            shared.ngSpice_Command(b"bg_halt")
        raise
    _checked(inst.lines, rc, "run", deck)


def version() -> str:
    """ngspice's version string, e.g. '39' (from the shared library)."""
    _shared()
    return _version or "unknown"


def solver_name() -> str:
    """What to record as the solver of a run (and which callbacks serve its external sources)."""
    import PySpice
    return f"ngspice {version()} via PySpice {PySpice.__version__} shared, source callbacks in {_callbacks}"


def run(netlist: str, vectors: list[str], deck: str = "(in memory)",
        sources: dict[str, Table] | None = None,
        step_cap: tuple[float, float] | None = None, aids: bool | None = None,
        step_safety: float = 1.0, stats: dict | None = None) -> dict[str, np.ndarray]:
    """Load `netlist` (its analysis card included), run it, return the named vectors; an operating
    point that fails is retried once with `OP_AIDS`, then an `OperatingPointError` (`aids` True: with
    them from the start, as a ``* piezo-smc: op aids`` line in `netlist` asks; False: never).

    `vectors` are ngspice names (``time``, ``frequency``, ``v(out)``); complex
    vectors come back complex. `sources` maps an external source's name
    (lower case, e.g. ``vnoise``) to a `Table`;
    a source missing from `sources` gives 0 V. `step_cap` = (t_from, max_step) [s]: from
    t_from on a transient's steps are at most max_step (before it, the .tran's tmax), set
    through shared ngspice's synchronization callback; `step_safety` (0.5 < s <= 1): from t_from on, the
    step ngspice proposes after each accepted point is taken at s times itself (ngspice takes its truncation
    error's step with no margin, so about a third of a noisy transient's points are rejected and solved
    again; `circuits.closed_loop.STEP_SAFETY`). 1: ngspice's own control.
    `stats`: a dict that a transient fills with ngspice's counts (`rusage`): ``solved_points`` (every time point
    it solved, the rejected ones too), ``rejected_points`` and ``newton_iterations`` - the cost of a run in
    numbers a loaded machine does not move.
    `deck` names the netlist in error messages.
    """
    if re.search(r"^\* piezo-smc: op aids\s*$", netlist, re.MULTILINE):
        aids = True
    tries = {None: [netlist, f"{netlist}\n{OP_AIDS}"], False: [netlist], True: [f"{netlist}\n{OP_AIDS}"]}[aids]
    if not 0.5 < step_safety <= 1.0:
        raise ValueError(f"step_safety must be in (0.5, 1], got {step_safety!r}")
    cap = (*(step_cap or _NO_CAP[:2]), float(step_safety))
    for k, text in enumerate(tries):
        try:
            return _run_once(text, vectors, deck, sources, cap, stats)
        except NgspiceError as exc:
            if not _OP_FAILURE.search(str(exc)):
                raise
            if k == len(tries) - 1:
                raise OperatingPointError(deck, str(exc).removeprefix(f"{deck}: ngspice: ")) from None


#: `run`'s ``stats`` keys and the ngspice ``rusage`` words that give them.
_STATS = {"solved_points": ("tranpoints", "Transient timepoints"), "rejected_points": ("rejected", "Rejected timepoints"),
          "newton_iterations": ("traniter", "Transient iterations")}


def _run_once(netlist: str, vectors: list[str], deck: str, sources, step_cap, stats=None) -> dict[str, np.ndarray]:
    """`run` without the retry."""
    inst = _shared()
    from PySpice.Spice.NgSpice.Shared import ffi
    # a vendor model in PSpice syntax asks for ngspice's compatibility mode (circuits/vendor.py)
    compat = re.search(r"^\* ngbehavior=(\w+)\s*$", netlist, re.MULTILINE)
    _command(f"set ngbehavior={compat.group(1)}" if compat else "unset ngbehavior", deck)
    bad = next((k for k, v in (sources or {}).items() if not isinstance(v, Table)), None)
    if bad is not None:
        raise TypeError(f"external source {bad!r}: a circuits.ngspice.Table, got {type(sources[bad]).__name__}")
    _load_sources(sources or {}, step_cap)
    lines = [ln for ln in netlist.splitlines() if ln.strip()]
    if any(re.match(r"\s*\.opt\w*\s.*\binterp\b", ln, re.IGNORECASE) for ln in lines):
        # outitf.c keeps a static `interpolated` that only ever turns on: every later circuit of this
        # process would be interpolated too (measured: 5009 -> 5000 points on the next, plain deck)
        raise NgspiceError(f"{deck}: .options interp is refused in shared ngspice 39: it stays on for every later "
                           "circuit of the process; resample the output instead (ngspice -b is unaffected)")
    if lines and lines[-1].strip().lower() != ".end":
        lines.append(".end")
    keep = [ffi.new("char[]", ln.encode("utf8")) for ln in lines] + [ffi.NULL]
    inst.lines = []
    with _signals_held():
        rc = inst._ngspice_shared.ngSpice_Circ(ffi.new("char *[]", keep))
    errors = _errors(inst.lines)
    if rc or errors:
        raise NgspiceError(f"{deck}: ngspice: {_words(errors) if errors else f'ngSpice_Circ returned {rc}'}")
    try:
        _run_interruptible(deck)
        plot = ffi.string(inst._ngspice_shared.ngSpice_CurPlot()).decode()
        result = {}
        for name in vectors:
            info = inst._ngspice_shared.ngGet_Vec_Info(f"{plot}.{name}".encode())
            if info == ffi.NULL:
                raise NgspiceError(f"{deck}: ngspice: no vector {name!r} in plot {plot}")
            n = info.v_length
            if info.v_compdata != ffi.NULL:
                raw = np.frombuffer(ffi.buffer(info.v_compdata, n * 16), dtype=np.float64).copy()
                result[name] = raw[0::2] + 1j * raw[1::2]
            else:
                result[name] = np.frombuffer(ffi.buffer(info.v_realdata, n * 8), dtype=np.float64).copy()
        if "time" in result and len(result["time"]) < 2:
            raise NgspiceError(f"{deck}: ngspice: transient stopped at the start")
        if stats is not None and "time" in result:
            for key, (word, label) in _STATS.items():
                found = re.search(rf"{label}\s*=\s*(\d+)", _command(f"rusage {word}", deck))
                stats[key] = int(found.group(1)) if found else None
        return result
    finally:
        _load_sources({}, _NO_CAP)
        try:
            _command("destroy all", deck)
            _command("remcirc", deck)
        except NgspiceError:
            pass


def run_batch(deck: Path, timeout: float = 600.0) -> str:
    """Run a deck file with the ``ngspice -b`` executable (as a user would); return its output."""
    exe = shutil.which("ngspice")
    if exe is None:
        raise NgspiceError(f"{deck}: the ngspice executable is missing; {INSTALL_HINT}")
    proc = subprocess.run([exe, "-b", str(deck)], capture_output=True, text=True, timeout=timeout,
                          cwd=Path(deck).parent)
    out = proc.stdout + proc.stderr
    errors = _errors(out.splitlines())
    if proc.returncode or errors:
        raise NgspiceError(f"{deck}: ngspice: {errors[0] if errors else f'exit code {proc.returncode}'}")
    return out
