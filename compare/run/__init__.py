"""Running: the frozen and searched designs (`design`), the checks before a run (`preflight`), tasks
and their execution (`runner`, `executors`, `ensemble`), the full comparison (`comparison`), the error
budget's runs (`budget`), sweeps, calibration, verification and code generation, and the output
folder they are written into (`output`).

Owns every simulation and the output folder (staging, signing, the swap into place); `report` writes
the pages and figures into it. Imports `cases`, `report` (to lay out what it computed) and the layers
below `compare`, and `liu`, whose experiments `registry` assembles with the Yannier ones into the one
registry of both papers; never `cli` or `api`.
`console` is the terminal the runs report to (progress lines, one-line messages, signals).
"""
