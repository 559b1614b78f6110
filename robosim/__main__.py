"""``python -m robosim`` and the ``robosim`` command: the command line, with Ctrl-C at any
moment (the libraries loading, the parser being built) one line and exit status 130."""

import os
import sys

#: The exit statuses of a run ended by SIGHUP, SIGINT or SIGTERM (128 + the signal's number).
_INTERRUPTED = (129, 130, 143)


def entry() -> int:
    """The ``robosim`` command: :func:`robosim.cli.main`, interruptible from the first import."""
    import signal

    from robosim import signals

    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not ignored (nohup)
        signal.signal(signal.SIGINT, signals.note_sigint)
    try:
        from robosim.cli import main

        status = main()
    except KeyboardInterrupt:  # before main's own handling began: nothing was written yet
        print("robosim: interrupted", file=sys.stderr)
        status = 130
    except Exception:
        # Ctrl-C inside a library's C start-up comes out as that library's error (numpy's
        # import raises ImportError): an interrupt all the same, and nothing was written yet.
        if signals.interrupted_status() is None:
            raise
        print("robosim: interrupted", file=sys.stderr)
        status = signals.interrupted_status()
    if status in _INTERRUPTED:
        # A signal can land inside a native library's start-up (numba's LLVM), whose half-made
        # state then crashes the interpreter's own shutdown (seen: SIGSEGV after the message).
        # The writers have cleaned up already; leave without that shutdown.
        _release_semaphores()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(status)
    return status


def _release_semaphores() -> None:
    """Free the semaphores of the worker pools' queues, which ``os._exit`` would leave to
    multiprocessing's resource tracker: it frees them too, but first prints a warning of
    "leaked semaphore objects" after robosim's own last line (seen after a Ctrl-C to the whole
    process group of ``compare --workers 2``, one run in several). multiprocessing registers
    their release as finalizers of priority 0, run at a normal exit; the queues' joins (below
    0) are not run, since a dead worker's pipe could hold them."""
    util = sys.modules.get("multiprocessing.util")
    run = getattr(util, "_run_finalizers", None)  # private, stable since Python 3.4
    if run is not None:
        try:
            run(0)
        except Exception:  # noqa: BLE001 - leaving anyway: the tracker then frees them
            pass


if __name__ == "__main__":
    sys.exit(entry())
