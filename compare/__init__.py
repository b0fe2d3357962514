"""The comparison layer: everything below it (plants, laws, circuits, discrete) put to work.

Rooms, each importing only the rooms below it in this list (tests/test_layers.py):

- `cli`: the ``piezo-smc`` command line;
- `run`: the runs themselves: designs, tasks, ensembles, executors, budgets, verification, the output folder;
- `liu`: the second paper's system (Liu et al. 2005), its experiments and their sections;
- `report`: the report's Markdown, HTML, tables and figures, from rows already computed;
- `cases`: the experiments of both papers, their references, the budget's variants and the error metrics.
"""
