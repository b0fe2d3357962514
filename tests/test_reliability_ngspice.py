"""ngspice's interrupt path: a signal during a transient halts ngspice and propagates, never in a C callback."""

import os
import signal
import threading

import pytest

from piezo_smc.circuits import ngspice

#: an RC driven by an external source, long enough (2 s at 1 us steps) that it is still running when signalled
LONG = "long\nVx a 0 external\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-6 2 0 1e-6\n"
SHORT = "rc\nV1 a 0 1\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-5 5e-3 uic\n"


@pytest.mark.ngspice
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_transient_halts_it_and_the_next_run_is_sound(signum):
    def interrupt(*_):
        raise KeyboardInterrupt
    ngspice.version()                               # ngspice initialized: its own SIGINT handler is undone
    old = signal.signal(signum, interrupt)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signum))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            ngspice.run(LONG, ["time", "v(b)"], deck="long.cir", sources={"vx": ngspice.Table([1.0, 1.0], 1.0)})
    finally:
        timer.cancel()
        signal.signal(signum, old)
    vec = ngspice.run(SHORT, ["time", "v(b)"], deck="rc.cir")
    assert vec["v(b)"][-1] == pytest.approx(1 - 2.718281828 ** -5, abs=2e-3)


def test_a_library_that_failed_to_load_fails_the_same_way_every_time():
    """A worker process runs many tasks: the second ngspice call after a failed load says the same one line
    (PySpice can declare its C API only once per process, so a second attempt used to fail differently)."""
    import subprocess
    import sys
    libc = next((p for p in ("/lib/x86_64-linux-gnu/libc.so.6", "/usr/lib/x86_64-linux-gnu/libc.so.6",
                             "/lib64/libc.so.6") if os.path.exists(p)), None)
    if libc is None:
        pytest.skip("no libc.so.6 at a known path to stand in for a wrong library")
    code = ("from piezo_smc.circuits import ngspice\n"
            "for _ in range(2):\n"
            "    try:\n        ngspice.version()\n"
            "    except ngspice.NgspiceError as exc:\n        print(str(exc).split(' (')[0])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         env={**os.environ, "NGSPICE_LIBRARY_PATH": libc}).stdout.splitlines()
    assert out == [f"NGSPICE_LIBRARY_PATH={libc} is not a usable libngspice"] * 2, out
