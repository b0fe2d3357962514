"""Bounded inputs (issue 20, items 10 and 11 of its list): every count, delay and plant value has a
stated range checked before anything is allocated, a Dask address is probed with a short
time-out, and each refusal is one line, exit 2."""

import http.server
import threading
import time

import pytest

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.run.executors import PROBE_TIMEOUT_S

QUICK = ["run", "--realizations", "ideal", "--reference", "sine:pp=10e-6,f=100", "--no-budget", "--quiet"]
SWEEP = ["sweep", "--frequencies", "1", "--sample-rates", "10000", "--quiet"]


def _one_line(capsys, argv) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:                   # argparse's own exit
        code = exc.code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


def test_a_sweep_of_too_many_points_is_refused(tmp_path, capsys):
    many = ",".join(str(i + 1) for i in range(201))
    code, err = _one_line(capsys, ["sweep", "--frequencies", many, "--out", str(tmp_path / "o")])
    assert code == 2 and "201 values; a sweep takes at most 200" in err, err


@pytest.mark.parametrize("extra, says", [
    (["--seeds", "99999999999999999999"], "--seeds: must be a whole number > 0 and <= 1000"),
    (["--analog-seeds", "5000"], "--analog-seeds: must be a whole number > 0 and <= 1000"),
    (["--delay", "1e9"], "--delay: must be a number >= 0 and <= 10"),
    (["--jobs", "100000"], "--jobs: must be a whole number > 0 and <= 256"),
])
def test_counts_and_delays_beyond_their_range_are_refused(tmp_path, capsys, extra, says):
    code, err = _one_line(capsys, QUICK + extra + ["--out", str(tmp_path / "o")])
    assert code == 2 and says in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("toml, says", [
    ("[stage]\nstiffness = 1e308\n", "stage.stiffness: must be between 1000 and 1e+10, got 1e+308"),
    ("[stage]\nresonance_hz = 1e9\n", "stage.resonance_hz: must be between 10 and 20000"),
    ("[sensor]\nnoise_seed = 1e30\n", "sensor.noise_seed: must be a whole number in 0..4.29497e+09"),
    ("[amplifier]\nrail_high = 1e300\n", "amplifier.rail_high: must be between -10000 and 10000"),
    ("[rule]\nmax_sensitivity = 1e308\n", "rule.max_sensitivity: must be between 1.1 and 10, got 1e+308"),
    ("[rule]\ngain_headroom = 1e300\n", "rule.gain_headroom: must be between 1 and 10, got 1e+300"),
    ("x = " + "[" * 5000 + "]" * 5000 + "\n", "malformed TOML"),
])
def test_plant_values_beyond_their_range_are_refused(tmp_path, capsys, toml, says):
    (tmp_path / "p.toml").write_text(toml)
    code, err = _one_line(capsys, QUICK + ["--params", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")])
    assert code == 2 and says in err, err
    assert not (tmp_path / "o").exists()


@pytest.fixture
def web_server():
    """A plain HTTP server on a free port: something listens, but it is not a Dask scheduler."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


@pytest.mark.parametrize("address, says", [
    ("notanaddress", "not a scheduler address like tcp://10.0.0.5:8786 (missing port number"),
    ("tcp://127.0.0.1:1", "cannot reach the Dask scheduler at tcp://127.0.0.1:1: Connection refused"),
    ("web", "does not answer as a Dask scheduler"),
])
def test_a_scheduler_address_that_is_no_scheduler_is_one_line_within_the_probe_time(tmp_path, capsys, web_server,
                                                                                     address, says):
    address = web_server if address == "web" else address
    started = time.monotonic()
    code, err = _one_line(capsys, SWEEP + ["--scheduler", address, "--out", str(tmp_path / "o")])
    assert code == 2 and says in err, err
    assert time.monotonic() - started < 3 * PROBE_TIMEOUT_S + 10     # the probe, not a hang (load margin)
    assert list(tmp_path.iterdir()) == []


def test_the_shortener_cuts_at_a_word_boundary_and_never_splices():
    from piezo_smc.compare.run.console import WORD_MAX, one_line, shorten
    assert shorten("alpha beta gamma delta", 14) == "alpha beta... (22 characters)"
    assert shorten("alpha beta", 14) == "alpha beta"
    assert shorten("x" * 100, 20) == "x" * 17 + "... (100 characters)"
    value = "yan" * 150
    line = one_line(f"unknown experiment '{value}'; known: a, b (globs like 'yannier-*' work)")
    assert line == f"unknown experiment '{value[:WORD_MAX - 4]}... (453 characters) known: a, b (globs like " \
                   "'yannier-*' work)"
    assert one_line(line) == line                                   # shortening twice changes nothing


def test_the_stroke_of_a_slow_amplifier_reaches_its_rails():
    """A 50 Hz amplifier needs a slower rail cycle than the default 3 kHz one; fig8 (0..35.69 um) is
    within the stage's reach either way (it was refused as 'beyond 0.4..108.6 um')."""
    from dataclasses import replace

    from piezo_smc.compare.cases.experiments import EXPERIMENTS
    from piezo_smc.compare.run.preflight import check_reach
    from piezo_smc.plants.pea import PlantParams, stroke
    plant = PlantParams()
    slow = replace(plant, amplifier=replace(plant.amplifier, bandwidth_hz=50.0))
    lo, hi = stroke(slow)
    assert lo < 0 < 35.69e-6 < hi
    assert hi == pytest.approx(stroke(plant)[1], rel=5e-3)          # Bouc-Wen is rate-independent
    check_reach([EXPERIMENTS["yannier-fig8"]], slow)
