"""The public Python API, re-exported flat by the top package: ``import piezo_smc as ps``.

`public` holds the functions a script calls (`plant`, `design`, `simulate`, `experiment`, `verify`),
the options they share (`RunOptions`) and the types they return; the rooms below are the
implementation. Imports `run`, `liu` (through `run.registry`), `report` and `cases`; the command line
(`cli`) is its client (the run options' defaults, `run`, `design`, `verify_board`, `codegen`, `calibrate`, the netlists), never the reverse.
"""
