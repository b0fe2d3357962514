"""The comparison layer: everything below it (plants, laws, circuits, discrete) put to work.

Rooms, each importing only rooms below it in this list (`tests/test_layers.py`, ``ROOMS``):

- `cli`: the ``piezo-smc`` command line (imports run, report, cases);
- `api`: the public Python API, ``import piezo_smc as ps`` (imports run, liu, report, cases);
- `run`: the runs themselves: designs, tasks, ensembles, executors, budgets, verification, the output
  folder, the registry of both papers' experiments (imports liu, report, cases);
- `liu`: the second paper's system (Liu et al. 2005), its experiments and their sections (imports
  report, cases);
- `report`: the report's Markdown, HTML, tables and figures, from rows already computed (imports cases);
- `cases`: the experiments of both papers, their references, the budget's variants and the error metrics.
"""
