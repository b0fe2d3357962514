"""Where simulations run: local processes by default, a Dask cluster on request.

Both executors take a picklable function and items and return the results in
item order; a progress bar counts finished items and names the ones in progress.

Local workers do not inherit the main process's signal handlers (SIGINT is ignored,
SIGTERM kills), and die with the main process (Linux ``PR_SET_PDEATHSIG``; elsewhere a
thread that watches the parent). When anything goes wrong in the main process - a
task's exception, a worker that died, an interrupt - the other workers are killed at
once, not waited for.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Protocol

from threadpoolctl import threadpool_limits

from piezo_smc.compare.run.console import check_interrupt

_PR_SET_PDEATHSIG = 1


class Executor(Protocol):
    """`map(fn, items)`: `fn` of each item, in item order. `more(item, result) -> list` (optional), called in this
    process as each item finishes, returns items to run after the others in the same map; their results follow
    the items' in the order `more` returned them."""

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], label: Callable[[Any], str] = str,
            what: str = "simulations", more: Callable[[Any, Any], list] | None = None) -> list: ...


class WorkerDied(RuntimeError):
    """A worker process ended without a result (killed, out of memory); the other runs were cancelled."""


def default_jobs() -> int:
    """Worker processes: one per core this process may use."""
    return max(1, len(os.sched_getaffinity(0)))


def _bar(total: int, progress: bool, what: str = "simulations"):
    """A progress bar on a terminal (tqdm); elsewhere (CI, a pipe, a file) throttled whole lines (`_Lines`);
    `what` names the phase ("designs", "simulations", "captures")."""
    from tqdm import tqdm
    if progress and not sys.stderr.isatty():
        return _Lines(total, what)
    return tqdm(total=total, desc=what, unit="item", disable=not progress, leave=True)


class _Lines:
    """Progress of one phase as whole lines on stderr, for logs without a terminal (tqdm's own `mininterval`
    would still redraw one line with carriage returns): one line when the phase starts, at most one per
    `PERIOD` [s] while it runs (with the items in flight), and one when it ends. `clock`: seconds, monotonic."""

    PERIOD = 10.0

    def __init__(self, total: int, what: str = "simulations", clock: Callable[[], float] = time.monotonic):
        self.total, self.what, self.clock = total, what, clock
        self.done, self.running = 0, ""
        self.started = self.last = clock()
        if total:
            self._say(f"{total} to do")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def _say(self, text: str) -> None:
        print(f"{self.what}: {text}", file=sys.stderr, flush=True)

    def set_postfix_str(self, text: str) -> None:
        self.running = text

    def update(self, n: int = 1) -> None:
        self.done += n
        now = self.clock()
        if self.done >= self.total:
            self._say(f"{self.done}/{self.total} done in {now - self.started:.1f} s")
        elif now - self.last >= self.PERIOD:
            self.last = now
            self._say(f"{self.done}/{self.total} done after {now - self.started:.1f} s"
                      + (f" (running {self.running})" if self.running else ""))


def _timed_call(fn, item) -> tuple[Any, float, float, float]:
    """(fn(item), its start and end on the system's monotonic clock [s], its CPU time in this process [s])."""
    start, cpu = time.monotonic(), time.process_time()
    out = fn(item)
    return out, start, time.monotonic(), time.process_time() - cpu


def idle_seconds(spans: list[tuple[float, float]], begin: float, end: float, workers: int) -> float:
    """Seconds of [`begin`, `end`] during which fewer than `workers` of the items' `spans` (start, end) [s] ran."""
    events = sorted([(max(a, begin), 1) for a, _ in spans] + [(min(b, end), -1) for _, b in spans])
    idle, busy, last = 0.0, 0, begin
    for t, step in events:
        if busy < workers:
            idle += max(0.0, t - last)
        busy, last = busy + step, max(last, t)
    return idle + (max(0.0, end - last) if busy < workers else 0.0)


@dataclass
class PhaseProfile:
    """What one phase (one `map`) cost: wall [s], the items' CPU [s], and the seconds with fewer busy workers
    than `workers` (the pool's tail and any gap between items)."""

    what: str
    items: int
    workers: int
    wall_s: float
    cpu_s: float
    idle_s: float

    def line(self) -> str:
        """The log's line of this phase (`scripts/benchmark.py` reads it back)."""
        return (f"profile: {self.what}: {self.items} items, {self.wall_s:.2f} s wall, {self.cpu_s:.2f} CPU-s, "
                f"{self.idle_s:.2f} s with fewer than {self.workers} busy")


#: A profile line of the log (`PhaseProfile.line`).
PROFILE_LINE = re.compile(r"^profile: (?P<what>[^:]+): (?P<items>\d+) items, (?P<wall>[0-9.]+) s wall, "
                          r"(?P<cpu>[0-9.]+) CPU-s, (?P<idle>[0-9.]+) s with fewer than (?P<workers>\d+) busy$")


class Phase:
    """`executor` with every `map` logged as the phase `what` (its own counter and lines in the log)."""

    def __init__(self, executor: Executor, what: str):
        self.executor, self.what = executor, what

    def map(self, fn, items, label=str, what=None, more=None):
        return self.executor.map(fn, items, label, what or self.what, more)


def _die_with(parent: int) -> None:
    """Make this process end when `parent` does."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent:          # the parent died before the call
                os._exit(1)
            return
    except (OSError, AttributeError):
        pass

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, daemon=True).start()


def _line(text: str) -> None:
    """`text` on stderr in one write: the workers' lines and the main process's do not interleave."""
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def _compile_listener():
    """A numba event listener that says on stderr, once, that numba starts compiling (a cache miss)."""
    from numba.core import event

    class Compiling(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said:
                self.said = True
                kernel = ev.data["dispatcher"].py_func
                _line(f"piezo-smc: numba is compiling the simulation kernels ({kernel.__module__}.{kernel.__name__} "
                      f"first; once after an install or an edit, then cached)")

        def on_end(self, ev):
            pass
    return Compiling()


def _announce_silent_steps() -> Callable[[], None]:
    """From now on, in this process, a line on stderr before each step that is otherwise silent for seconds
    to minutes: numba compiling the kernels (a cache miss: the first run after an install or an edit of
    them; numba's event API says when) and the C compiler building an extension (`support.native`).
    Returns the function that stops it."""
    from numba.core import event
    from piezo_smc.support import native
    listener, before = _compile_listener(), native.say_builds
    event.register("numba:compile", listener)
    native.say_builds = True

    def stop():
        event.unregister("numba:compile", listener)
        native.say_builds = before
    return stop


@contextlib.contextmanager
def silent_steps_announced():
    """Within: the silent steps announced (`_announce_silent_steps`)."""
    stop = _announce_silent_steps()
    try:
        yield
    finally:
        stop()


#: Address space [bytes] of a worker running ngspice on a user's (vendor) model: ~9x what a noisy
#: fig8 transient's worker peaks at (0.88 GB of virtual memory measured here).
WORKER_MEMORY_BYTES = 8 << 30


def _worker_init(parent: int, memory: int | None = None, announce: bool = False) -> None:
    """Runs first in every worker: one BLAS thread, the parent's handlers undone, death with the parent arranged, no core
    file when it crashes (ngspice on a vendor model: `WorkerDied` says so in one line), at most
    `memory` bytes of address space when given, the silent steps announced when `announce`."""
    import resource
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    if memory is not None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")    # one BLAS thread, also in a library
    threadpool_limits(1)          # loaded later; the workers are the parallelism (BLAS's idle threads spun)
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # Ctrl-C reaches the whole group: the parent decides
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    _die_with(parent)
    if announce:
        _announce_silent_steps()                 # for the worker's life


def _deaths(workers: list, wait_s: float = 1.0) -> str:
    """'pid N killed by SIGKILL' of each worker that ended; waits up to `wait_s` [s] for one to be seen: the
    pool hears of a death when the worker's pipes close, which the kernel does just before the worker
    can be waited for."""
    deadline = time.monotonic() + wait_s
    while True:
        dead = "; ".join(f"pid {p.pid} {d}" for p in workers if (d := _death(p)) is not None)
        if dead or time.monotonic() > deadline:
            return dead
        time.sleep(0.01)


def _death(process) -> str | None:
    """How a worker ended, or None while it runs (WNOWAIT: it is left for the pool to reap)."""
    if process.exitcode is not None:
        code = process.exitcode
    else:
        try:
            info = os.waitid(os.P_PID, process.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
        except ChildProcessError:          # already reaped by the pool
            return "ended"
        if info is None:
            return None
        code = -info.si_status if info.si_code in (os.CLD_KILLED, os.CLD_DUMPED) else info.si_status
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _stop(pool: ProcessPoolExecutor, before: set) -> None:
    """Kill the pool's workers (the children not in `before`) now, then let the pool clean up."""
    for p in multiprocessing.active_children():
        if p not in before:
            p.kill()
    try:
        pool.shutdown(wait=True, cancel_futures=True)
    except RuntimeError:          # interrupted inside submit, before the pool's own thread had started
        pass


#: Items in flight per worker: one running and one queued behind it, so that a worker that finishes starts
#: its next item at once instead of after the main process's round trip (~1-3 ms: 10-20 % of a 15 ms DSP run).
PER_WORKER = 2


class LocalExecutor:
    """A process pool of `jobs` workers (1: run in this process, easiest to debug).

    memory : address space of each worker [bytes] (`WORKER_MEMORY_BYTES` for a user's model);
    given, the items always run in workers, never in this process.
    Every `map` adds its `PhaseProfile` to `profiles` (and, in a log without a terminal, its line)."""

    def __init__(self, jobs: int | None = None, progress: bool = True, memory: int | None = None):
        self.jobs = jobs or default_jobs()
        self.progress = progress
        self.memory = memory
        self.profiles: list[PhaseProfile] = []

    def map(self, fn, items, label=str, what="simulations", more=None):
        items = list(items)
        begin = time.monotonic()
        with _bar(len(items), self.progress, what) as bar:
            def added(item, result) -> None:
                new = more(item, result) if more else []
                items.extend(new)
                bar.total += len(new)
            if (self.jobs <= 1 or len(items) <= 1 and more is None) and self.memory is None:
                timed, workers = [], 1
                with silent_steps_announced() if self.progress else contextlib.nullcontext():   # not in a forked pool
                    for item in items:                      # grows while it runs (`added`)
                        bar.set_postfix_str(label(item))
                        timed.append(_timed_call(fn, item))
                        check_interrupt()
                        added(item, timed[-1][0])
                        bar.update()
            else:
                workers = min(self.jobs, len(items)) if more is None else self.jobs
                timed = self._pool_map(fn, items, label, bar, added, workers)
            bar.set_postfix_str("done")
        end = time.monotonic()
        profile = PhaseProfile(what, len(items), workers, end - begin, sum(t[3] for t in timed),
                               idle_seconds([t[1:3] for t in timed], begin, end, workers))
        self.profiles.append(profile)
        if self.progress and items and not sys.stderr.isatty():
            _line(profile.line())
        return [t[0] for t in timed]

    def _pool_map(self, fn, items, label, bar, added, jobs: int) -> list:
        """`_timed_call` of `fn` over `items` on `jobs` workers with `PER_WORKER` in flight per worker; the pool
        hands them out in order, so the `jobs` oldest in flight are the ones running (the progress names those).
        `added(item, result)` extends `items` as each finishes, before the next is submitted."""
        before = set(multiprocessing.active_children())
        pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init,
                                   initargs=(os.getpid(), self.memory, self.progress))
        out: dict[int, Any] = {}
        running: dict = {}
        queued = [0]                   # items submitted so far (`items` may grow)

        def fill():
            while len(running) < PER_WORKER * jobs and queued[0] < len(items):
                running[pool.submit(_timed_call, fn, items[queued[0]])] = queued[0]
                queued[0] += 1

        gc.freeze()         # what this process holds stays out of the workers' collections (forked at the first submit)
        limits = threadpool_limits(1)   # and its BLAS one thread meanwhile: idle BLAS threads spin beside the workers
        try:
            fill()
            workers: list = []
            while running:
                # the pool may start its workers one submit at a time: keep every one seen, to name the one that dies
                workers += [p for p in multiprocessing.active_children() if p not in before and p not in workers]
                bar.set_postfix_str(", ".join(label(items[i]) for i in sorted(running.values())[:jobs]))
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                check_interrupt()
                for fut in done:
                    i = running.pop(fut)
                    try:
                        out[i] = fut.result()
                    except BrokenProcessPool:
                        in_flight = ", ".join(label(items[j]) for j in sorted([i, *running.values()]))
                        dead = _deaths(workers)
                        _stop(pool, before)
                        raise WorkerDied(f"a worker process died ({dead or 'no exit status'}) with "
                                         f"{in_flight} in flight; the other runs were cancelled") from None
                    added(items[i], out[i][0])
                    bar.update()
                    fill()
        except BaseException:
            _stop(pool, before)
            raise
        finally:
            limits.restore_original_limits()
            gc.unfreeze()
        pool.shutdown(wait=True)
        return [out[i] for i in range(len(items))]


#: Time [s] a Dask scheduler has to accept a connection and to answer the client's handshake.
PROBE_TIMEOUT_S = 5.0


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away during the runs (exit 1; the old results stay)."""


#: Largest first frame [bytes] a Dask scheduler's handshake has (it is a few hundred).
_HANDSHAKE_MAX = 1 << 20


def _probe(address: str) -> None:
    """Refuse (ConnectionError, one line) an `address` that is not host:port, where nothing listens,
    or (tcp://, the default) where what listens does not open with a Dask scheduler's handshake
    (its first frame's 8-byte length, sent unasked, within `PROBE_TIMEOUT_S`). An in-process
    scheduler (inproc://) is not probed."""
    import socket
    import struct
    from distributed.comm.addressing import get_address_host_port, parse_address
    from piezo_smc.compare.run.console import shorten
    try:
        scheme, _ = parse_address(address)
        if scheme == "inproc":
            return
        host, port = get_address_host_port(address)
    except (ValueError, TypeError) as exc:
        raise ConnectionError(f"--scheduler {shorten(address)}: not a scheduler address like "
                              f"tcp://10.0.0.5:8786 ({shorten(' '.join(str(exc).split()))})") from None
    head: bytes | None = b""
    try:
        with socket.create_connection((host, port), timeout=PROBE_TIMEOUT_S) as sock:
            while scheme == "tcp" and len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
    except TimeoutError:
        head = None
    except OSError as exc:
        raise ConnectionError(f"cannot reach the Dask scheduler at {address}: "
                              f"{exc.strerror or type(exc).__name__}") from None
    if head is None or scheme == "tcp" and (len(head) < 8 or not 0 < struct.unpack("Q", head)[0] <= _HANDSHAKE_MAX):
        raise ConnectionError(f"{address} does not answer as a Dask scheduler (no handshake within "
                              f"{PROBE_TIMEOUT_S:g} s); give the scheduler's address, e.g. tcp://10.0.0.5:8786")


def _quiet_distributed() -> None:
    import logging
    for name in [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"] + ["distributed"]:
        logging.getLogger(name).disabled = True


class DaskExecutor:
    """Items as tasks on a Dask distributed scheduler at `address` (e.g. tcp://host:8786).

    The address is probed first (`_probe`), and the client must be connected within
    `PROBE_TIMEOUT_S`: something else listening there (a web server) is one line, not a hang."""

    def __init__(self, address: str, progress: bool = True):
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'piezo-smc[cluster]'") from None
        _probe(address)
        made: list = []

        def connect():
            try:
                made.append(Client(address, timeout=f"{PROBE_TIMEOUT_S}s"))
            except BaseException as exc:       # noqa: BLE001 - handed to the main thread below
                made.append(exc)
        thread = threading.Thread(target=connect, daemon=True)
        thread.start()
        thread.join(2 * PROBE_TIMEOUT_S)
        if not made:
            raise ConnectionError(f"no Dask scheduler answered at {address} within {2 * PROBE_TIMEOUT_S:g} s "
                                  "(something listens there, but not a Dask scheduler)")
        if isinstance(made[0], BaseException):
            raise ConnectionError(f"cannot reach the Dask scheduler at {address}: "
                                  f"{' '.join(str(made[0]).split()) or type(made[0]).__name__}") from None
        self.client, self.address = made[0], address
        self.progress = progress

    def map(self, fn, items, label=str, what="simulations", more=None):
        import asyncio
        from concurrent.futures import CancelledError
        from distributed import as_completed as dask_completed
        items = list(items)
        out: dict[int, Any] = {}
        futures = []
        try:
            futures = self.client.map(fn, items, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            with _bar(len(items), self.progress, what) as bar:
                finished = dask_completed(futures)
                for fut in finished:
                    i = index[fut.key]
                    out[i] = fut.result()
                    new = more(items[i], out[i]) if more else []
                    if new:
                        added = self.client.map(fn, new, pure=False)
                        index.update({f.key: len(items) + k for k, f in enumerate(added)})
                        items += new
                        futures += added
                        finished.update(added)
                        bar.total += len(new)
                    bar.update()
        except (asyncio.CancelledError, CancelledError, OSError, TimeoutError) as exc:
            lost = isinstance(exc, (asyncio.CancelledError, CancelledError)) or self.client.status != "running"
            if not lost:
                raise
            _quiet_distributed()             # its reconnect attempts would add lines after ours
            raise SchedulerLost(f"lost the Dask scheduler at {self.address} during the runs "
                                f"({type(exc).__name__}); nothing was written") from None
        except BaseException:
            if futures:
                self.client.cancel(futures)
            raise
        return [out[i] for i in range(len(items))]
