"""piezo-smc: the command line.

Exit codes: 0 done, 1 a simulation failed (or a worker died, or the results could
not be printed), 2 bad input (usage, parameters, references, experiment names, a
design that cannot be built or cannot work, output folder), 130 interrupted
(SIGINT, SIGTERM or SIGHUP: the runs stop, the old results stay as they were; a
second signal exits at once).

Beside it in `compare.cli`: `parser` (the arguments), `commands` (one ``cmd_<name>`` per
subcommand), `inputs` (exit codes, parameter files, checks before anything runs).
"""

from __future__ import annotations

import sys

from piezo_smc.compare.cases.experiments import UnknownExperiment
from piezo_smc.compare.cases.references import ReferenceError
from piezo_smc.compare.cli.inputs import EXIT_FAILED, EXIT_OK, EXIT_USAGE, UsageError
from piezo_smc.compare.cli.parser import build_parser
from piezo_smc.compare.run.console import (EXIT_INTERRUPTED, INTERRUPTED, StdoutLost, catch_interrupts, one_line, say,
                                           silence_stdout)
from piezo_smc.compare.run.output import OutputError
from piezo_smc.support.config import ParameterError


def main(argv: list[str] | None = None) -> int:
    """Run the command line `argv` (default: sys.argv[1:]); return the exit code."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        getattr(args, "command_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    catch_interrupts()
    from piezo_smc.circuits.ngspice import OperatingPointError
    from piezo_smc.compare.run.runner import SimulationFailed
    try:
        code = args.func(args)
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutLost(f"cannot write to standard output ({exc.strerror or exc})") from None
        return code
    except (ParameterError, ReferenceError, UnknownExperiment, OutputError, UsageError,
            OperatingPointError) as exc:                  # a model on which no operating point is found
        say(f"piezo-smc: error: {one_line(str(exc))}")
        return EXIT_USAGE
    except StdoutLost as exc:
        silence_stdout()
        say(f"piezo-smc: error: {exc}")
        return EXIT_FAILED
    except (SimulationFailed, RuntimeError) as exc:      # NgspiceError and WorkerDied are RuntimeErrors
        say(f"piezo-smc: simulation failed: {one_line(str(exc))}")
        return EXIT_FAILED
    except MemoryError as exc:                           # a worker's limit on a user's model, or this machine's
        say(f"piezo-smc: simulation failed: out of memory ({one_line(str(exc)) or 'no detail'})")
        return EXIT_FAILED
    except BrokenPipeError:                                # e.g. `piezo-smc params | head`
        silence_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        say(INTERRUPTED)
        return EXIT_INTERRUPTED


if __name__ == "__main__":             # the installed program is `compare.cli.entry` (signals from the start)
    sys.exit(main())
