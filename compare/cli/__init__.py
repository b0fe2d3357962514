"""The ``piezo-smc`` command line: the entry point that installs the signal handlers first
(`entry`), the program and how its outcomes map onto exit codes (`main`), the parser and its help
texts (`parser`), the checks of what was typed and the exit codes 0/1/2 (`inputs`; 130 is
`compare.run.console`'s), and one function per subcommand (`commands`).

Owns argument parsing and exit codes only: every command calls the public API (`compare.api`), and from the
rooms and layers below it takes only what checks the options typed, the constants its help shows, the error
types of its exit codes and the terminal's output (`tests/test_cli_api_client.py`). No room imports it.
"""
