"""The command line's top-level guard: every way a command can end becomes an exit status and at
most one line on stderr, never a traceback (unless ``--debug`` asks for it).

- bad input (:class:`~robosim.errors.RobosimError`): ``robosim: error: <message>``, status 2;
- Ctrl-C, SIGTERM, SIGHUP (:mod:`robosim.signals`): ``robosim: interrupted``, 128 + signal;
- stdout closed or full (``BrokenPipeError``, ``ENOSPC``): one line, status 2;
- recursion too deep or memory exhausted: one line naming the limit, status 2;
- anything else is a bug: one line naming the exception and where it was raised, and where to
  report it, status 70 (``EX_SOFTWARE``); with ``--debug`` the full traceback instead.
"""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Callable

from robosim.errors import EXIT_BAD_INPUT, RobosimError
from robosim.signals import exit_status, handle_termination, interrupted_status

#: Exit status of an unexpected error (a bug): sysexits.h's EX_SOFTWARE.
EXIT_INTERNAL = 70
#: Where bugs are reported.
REPORT_TO = "the robosim issue tracker (`issues` in the repository), with the command line"


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of a closed pipe does not
    print 'Exception ignored ... BrokenPipeError' after our message."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):
        pass


#: Any run of characters without a space longer than this (a path, a key, a value echoed in a
#: message) is shown by its two ends; a message longer than :data:`MAX_LINE` by its two ends.
MAX_RUN, MAX_LINE = 160, 600


def shorten(text: str, *, max_run: int = MAX_RUN, max_line: int = MAX_LINE) -> str:
    """``text`` with every run of non-space characters over ``max_run`` cut to its ends
    (``abc...[98,000 characters]...xyz``), and the whole cut likewise to ``max_line``: a
    100 kB path in a message gives a line of a few hundred characters that still names both
    ends of it."""
    def cut(run: str, keep: int) -> str:
        head, tail = keep * 2 // 3, keep // 3
        return f"{run[:head]}...[{len(run) - head - tail:,} characters]...{run[-tail:]}"

    words = [cut(w, max_run) if len(w) > max_run else w for w in text.split(" ")]
    out = " ".join(words)
    return cut(out, max_line) if len(out) > max_line else out


def _say(text: str) -> None:
    try:
        print(shorten(text), file=sys.stderr)
    except (OSError, ValueError):  # stderr closed too: the exit status must say it
        pass


def _where(exc: BaseException) -> str:
    """``file:line in function`` of the innermost robosim frame of ``exc``'s traceback (else
    the innermost frame)."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "an unknown place"
    ours = [f for f in frames if f"{os.sep}robosim{os.sep}" in f.filename] or frames
    f = ours[-1]
    parts = f.filename.split(os.sep)
    name = os.sep.join(parts[parts.index("robosim"):]) if "robosim" in parts else f.filename
    return f"{name}:{f.lineno} in {f.name}"


def run_guarded(command: Callable[[], int], *, debug: bool = False) -> int:
    """Run ``command()`` (a command with its arguments bound) and turn however it ends into an
    exit status (see the module); ``debug``: a bug's full traceback instead of one line."""
    if sys.stdout is None:
        # Started with descriptor 1 closed: what the command prints would be lost, and the
        # next file it opened would get descriptor 1. Refused before anything runs.
        _say("robosim: error: the output (stdout) is closed; give robosim one, e.g. "
             "> /dev/null")
        return EXIT_BAD_INPUT
    try:
        with handle_termination():
            status = command()
            sys.stdout.flush()  # a closed pipe shows here, inside the guard
            return status
    except RobosimError as exc:
        _say(f"robosim: error: {exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        _say("robosim: interrupted")
        return exit_status(exc)
    except BrokenPipeError:
        _silence_stdout()
        _say("robosim: error: the output was closed before robosim finished writing")
        return EXIT_BAD_INPUT
    except RecursionError:
        if debug:
            raise
        _say("robosim: error: input nested too deeply (Python's recursion limit); "
             "see `robosim limits`")
        return EXIT_BAD_INPUT
    except MemoryError:
        if debug:
            raise
        _say("robosim: error: out of memory; `robosim limits` lists the sizes robosim allows")
        return EXIT_BAD_INPUT
    except OSError as exc:
        if debug:
            raise
        if exc.errno is not None and getattr(exc, "filename", None) is None:
            # stdout full, or another stream robosim writes to
            _silence_stdout()
            _say(f"robosim: error: cannot write the output: {exc.strerror or exc}")
            return EXIT_BAD_INPUT
        _say(f"robosim: error: {exc.filename}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    except Exception as exc:
        if interrupted_status() is not None:  # an interrupt a library turned into its own error
            _say("robosim: interrupted")
            return interrupted_status()  # type: ignore[return-value]
        if debug:
            raise
        _say(f"robosim: internal error: {type(exc).__name__}: {str(exc)[:200]} "
             f"(at {_where(exc)}); this is a bug: please report it to {REPORT_TO}; "
             "--debug shows the traceback")
        return EXIT_INTERNAL
