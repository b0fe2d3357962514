"""The `piezo-smc` program: the interrupt handlers first, then the command line (`compare.cli.main`).

Importing the command line takes seconds (numpy, scipy, python-control, matplotlib...), so
the handlers of `compare.run.console` are installed before it: a signal during the imports is
the same one line and exit 130 as later. An interrupted run ends with ``os._exit(130)`` once
its cleanup is done, so that a signal during the interpreter's own shutdown cannot turn
the exit code into 143 or 129.
"""

from __future__ import annotations

import os
import sys

from piezo_smc.compare.run.console import EXIT_INTERRUPTED, INTERRUPTED, catch_interrupts, say


def main(argv: list[str] | None = None) -> int:
    """`compare.cli.main.main` with the signals handled from the start; return (or exit with) its code."""
    catch_interrupts()
    try:
        from piezo_smc.compare.cli.main import main as command_line
        code = command_line(argv)
    except KeyboardInterrupt:
        say(INTERRUPTED)
        code = EXIT_INTERRUPTED
    if code == EXIT_INTERRUPTED:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(EXIT_INTERRUPTED)
    return code


if __name__ == "__main__":
    sys.exit(main())
