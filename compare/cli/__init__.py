"""The ``piezo-smc`` command line: the entry point that installs the signal handlers first
(`entry`), the program and how its outcomes map onto exit codes (`main`), the parser and its help
texts (`parser`), the checks of what was typed and the exit codes 0/1/2 (`inputs`; 130 is
`compare.run.console`'s), and one function per subcommand (`commands`).

Owns argument parsing and exit codes only; imports `run`, `report` and `cases`, and no room imports it.
"""
