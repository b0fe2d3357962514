"""The public Python API, re-exported flat by the top package: ``import piezo_smc as ps``.

`public` holds the functions a script calls (`plant`, `design`, `simulate`, `experiment`, `run`, `sweep`,
`verify_board`, `write_board`, `params` ...), the options they share (`RunOptions`) and the types they return;
`parameters` reads and lists parameter files. The rooms below are the implementation. Imports `run`, `liu`
(through `run.registry`), `report` and `cases`; the command line (`cli`) is its client: every command parses
its options and calls one of these functions, never the reverse.
"""
