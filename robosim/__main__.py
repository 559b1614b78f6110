"""``python -m robosim`` and the ``robosim`` command: the command line, with Ctrl-C at any
moment (the libraries loading, the parser being built) one line and exit status 130."""

import os
import sys

#: The exit statuses of a run ended by SIGHUP, SIGINT or SIGTERM (128 + the signal's number).
_INTERRUPTED = (129, 130, 143)


def entry() -> int:
    """The ``robosim`` command: :func:`robosim.cli.main`, interruptible from the first import."""
    try:
        from robosim.cli import main

        status = main()
    except KeyboardInterrupt:  # before main's own handling began: nothing was written yet
        print("robosim: interrupted", file=sys.stderr)
        status = 130
    if status in _INTERRUPTED:
        # A signal can land inside a native library's start-up (numba's LLVM), whose half-made
        # state then crashes the interpreter's own shutdown (seen: SIGSEGV after the message).
        # The writers have cleaned up already; leave without that shutdown.
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(status)
    return status


if __name__ == "__main__":
    sys.exit(entry())
