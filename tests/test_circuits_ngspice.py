"""The PySpice adaptation module."""

import pytest

from circuits import ngspice


def test_notes_are_not_errors():
    assert not ngspice._is_error("Note: Starting dynamic gmin stepping")
    assert not ngspice._is_error("Warning: ... dc value used for op")
    assert not ngspice._is_error("Circuit: * error subtractor bench")
    assert ngspice._is_error("Error: unknown subckt: xq a b foo")
    assert ngspice._is_error("doAnalyses: TRAN:  Timestep too small; time = 1e-3")


@pytest.mark.ngspice
def test_version_is_recorded():
    assert ngspice.version().startswith("39") or ngspice.version()[0].isdigit()
    assert "PySpice 1.5 shared" in ngspice.solver_name()


@pytest.mark.ngspice
def test_bad_deck_is_one_line_error():
    with pytest.raises(ngspice.NgspiceError) as exc:
        ngspice.run("bad\nR1 a 0 1k\nXq a b foo\n.tran 1e-6 1e-3\n", ["time"], deck="bad.cir")
    msg = str(exc.value)
    assert msg.startswith("bad.cir: ngspice: ") and "unknown subckt" in msg and "\n" not in msg


@pytest.mark.ngspice
def test_run_after_error_still_works():
    vec = ngspice.run("rc\nV1 a 0 1\nR1 a b 1k\nC1 b 0 1e-6\n.tran 1e-5 5e-3 uic\n", ["time", "v(b)"], deck="rc.cir")
    assert vec["v(b)"][-1] == pytest.approx(1 - 2.718281828 ** -5, abs=2e-3)


def test_missing_library_message():
    # A fresh process: PySpice's cffi declarations can be loaded only once per process.
    import subprocess
    import sys
    code = ("from PySpice.Spice.NgSpice import Shared\n"
            "Shared.NgSpiceShared.LIBRARY_PATH = 'libngspice_missing{}.so'\n"
            "from circuits import ngspice\n"
            "try:\n    ngspice.version()\nexcept ngspice.NgspiceError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert "libngspice.so could not be loaded" in out and "apt-get install ngspice libngspice0-dev" in out
    assert len(out.strip().splitlines()) == 1
