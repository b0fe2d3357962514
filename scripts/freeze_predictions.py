"""Freeze the predictions of a full run for `tests/test_predictions.py`.

    .venv/bin/python scripts/freeze_predictions.py results/summary.json > tests/data/predictions.json

Keeps, per predicted (experiment, realization) pair (fig9-11 analog, fig6-7 DSP; and fig8 analog,
the calibrated case), the ensemble's mean, sigma and n of the pp error, the analog control
variate's ngspice offset, and the noise RMS they were made with.
"""

from __future__ import annotations

import json
import sys

PAIRS = [("yannier-fig6", "dsp"), ("yannier-fig7", "dsp"), ("yannier-fig8", "analog"),
         ("yannier-fig9", "analog"), ("yannier-fig10", "analog"), ("yannier-fig11", "analog")]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    summary = json.loads(open(argv[0]).read())
    rows = {(r["experiment"], r["realization"]): r for r in summary["rows"]}
    out = {"source": f"piezo-smc {summary.get('version')} `run` with the defaults; regenerate with "
                      "scripts/freeze_predictions.py results/summary.json > tests/data/predictions.json",
           "pairs": []}
    for exp, real in PAIRS:
        e = rows[(exp, real)]["ensemble"]["error_pp_m"]
        out["pairs"].append({"experiment": exp, "realization": real, "mean_m": e["mean"], "std_m": e["std"],
                             "n": rows[(exp, real)]["ensemble"]["n"], "ngspice_offset_m": e.get("offset")})
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
