"""Running: the frozen and searched designs (`design`), tasks and their execution (`runner`,
`executors`, `ensemble`), the full comparison (`comparison`), budgets, sweeps, calibration,
verification and code generation, and the output folder they are written into (`output`).

Owns every simulation and every file written; imports `cases`, `report` (to lay out what it
computed) and the layers below `compare`, never `cli`. `console` is the terminal the runs
report to (progress lines, one-line messages, signals).
"""
