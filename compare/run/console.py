"""The command line's terminal: one-line messages, stdout that may fail, and the interrupt signals.

Exit code of an interrupt: `EXIT_INTERRUPTED` (130). The first SIGINT/SIGTERM/SIGHUP
raises KeyboardInterrupt in the main thread; on its way out ngspice halts
(`circuits.ngspice`), the workers are killed (`compare.run.executors`) and the staging
folder is removed (`compare.run.output`). A second signal exits at once: the workers die
with this process (parent-death signal) and the next run removes the staging folder.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

EXIT_INTERRUPTED = 130
#: The line an interrupted command ends with.
INTERRUPTED = "piezo-smc: interrupted; the output folder was left as it was"
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StdoutLost(OSError):
    """Standard output refused the closing text (a full disk, /dev/full); the results are safe (exit 1)."""


def emit(text: str, results: Path) -> None:
    """Print a command's closing `text`; if stdout cannot take it, say where the `results` are."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise StdoutLost(f"cannot write to standard output ({exc.strerror or exc}); the results are in "
                         f"{results}") from None


def silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


#: an echoed value longer than this [characters] is shortened in error lines
ECHO_MAX = 80


def shorten(text: str, limit: int = ECHO_MAX) -> str:
    """`text` whole when it fits in `limit` [characters]; else cut once, at the last space before the
    limit (inside the first word only when that word alone is longer), and followed by its length:
    ``start... (N characters)``. Nothing after the cut is kept, so no two pieces are ever joined."""
    if len(text) <= limit:
        return text
    head = text[:limit - 3]                  # with its "...", a word that `one_line` keeps whole
    if not (head[-1].isspace() or text[len(head)].isspace()) and " " in head.strip():
        head = head.rstrip().rsplit(" ", 1)[0]          # drop the word the limit cuts
    return f"{head.rstrip()}... ({len(text)} characters)"


#: a word longer than this [characters] is shortened in error lines (a path is kept whole up to it)
WORD_MAX = 4 * ECHO_MAX


def one_line(message: str) -> str:
    """`message` on one line: every word over `WORD_MAX` characters (a long echoed value) `shorten`ed,
    and the whole line at most 12 `ECHO_MAX`."""
    return shorten(" ".join(shorten(word, WORD_MAX) for word in message.split()), 12 * ECHO_MAX)


_interrupted = False


def _interrupt(signum, frame):
    """The first signal: KeyboardInterrupt; a second one: exit at once."""
    global _interrupted
    if _interrupted:
        os._exit(EXIT_INTERRUPTED)
    _interrupted = True
    raise KeyboardInterrupt


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a signal came: the handler's own raise can be swallowed when the
    signal lands inside a callback that ignores exceptions (seen: logging's at-fork lock release
    while the pool forks), so the waiting loops and the output swap check the flag too."""
    if _interrupted:
        raise KeyboardInterrupt


def catch_interrupts() -> None:
    """Handle `SIGNALS` in this (main) process as the module docstring says."""
    for sig in SIGNALS:
        signal.signal(sig, _interrupt)


def say(line: str) -> None:
    try:
        print(line, file=sys.stderr)
    except OSError:                       # a hung-up terminal: nobody to tell
        pass
