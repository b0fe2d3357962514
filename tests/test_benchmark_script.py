"""`scripts/benchmark.py` (`make bench`) still runs against the kernels it times: its peer lines call private
kernels, which a speed change may re-sign (the ideal line broke that way once without a test noticing)."""
import importlib.util
import re
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "benchmark.py"
MATCH_NM = 0.01               # [nm] the ideal loop's RK4 against its 1 us twin and solve_ivp, noise-free 0.05 s


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("benchmark_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_ideal_line_runs_and_its_peers_agree(bench, capsys):
    """The ideal line's two peers (LSODA, Radau) integrate the same right-hand side as the compiled loop: each
    lands within `MATCH_NM` of the 1 us RK4 run, and so does the loop itself."""
    from piezo_smc.laws.smc_dob import DesignSpec
    spec = bench.analog_design(bench.PLANT, DesignSpec(), bench.DesignRule()).spec
    bench.bench_ideal(spec, 1)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("ideal")]
    assert len(lines) == 2
    for line in lines:
        ours, peer = (float(v) for v in re.search(r"ours ([\d.]+) nm, peer ([\d.]+) nm", line).groups())
        assert ours < MATCH_NM and peer < MATCH_NM, line


def test_the_yardstick_without_its_deck_says_where_it_looked(bench, tmp_path):
    """`--yardstick` without the frozen deck: one line naming the path it looked at, no run."""
    with pytest.raises(SystemExit, match="none.cir is not there"):
        bench.yardstick_ratios(1, tmp_path / "none.cir")
