"""The ``piezo-smc`` command line: the entry point that installs the signal handlers first
(`entry`), the parser and its help texts (`parser`), the checks of what was typed (`inputs`),
one function per subcommand (`commands`) and the exit codes (`main`).

Owns argument parsing and exit codes only; imports every other room, and no room imports it.
"""
