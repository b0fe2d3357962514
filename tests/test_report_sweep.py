"""The sweep as small ensembles: every point the mean over its seeds with ± one sigma, in its table, its
figures' error bars and sweep.json; the page says where the two sweeps are coupled."""

import json

from piezo_smc.compare.cli.main import main
from piezo_smc.compare.report.build import SWEEP_NOTE


def test_each_sweep_point_is_an_ensemble_with_its_spread(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sweep", "--realizations", "dsp", "--frequencies", "1,5", "--sample-rates", "10000", "--seeds", "3",
                 "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [(r["frequency_hz"], r["sample_rate_hz"]) for r in rows] == [(1.0, None), (5.0, None), (1.0, 10000.0)]
    for r in rows:
        e = r["ensemble"]
        assert e["n"] == 3 and e["seeds"] == [1, 2, 3] and e["error_pp_m"]["std"] > 0
        assert r["error_pp_m"] == e["error_pp_m"]["mean"]
    # the 1 Hz point at 10 kHz is the same runs in both sweeps: same seeds, same mean
    assert rows[0]["error_pp_m"] == rows[2]["error_pp_m"]
    assert text.count(" ± ") >= 2 * len(rows) and "| 3 |" in text
    page = (out / "sweep.md").read_text()
    assert SWEEP_NOTE in page and "coupled" in SWEEP_NOTE
