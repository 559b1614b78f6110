"""Termination signals handled like Ctrl-C, so that a run stopped by any of them cleans up.

Python turns SIGINT into :class:`KeyboardInterrupt`, which every writer already answers by
deleting its temporary file (:mod:`robosim.atomic`). SIGTERM (``kill``, a batch system's
time limit) and SIGHUP (a closed terminal) by default end the process at once and leave those
files behind. :func:`handle_termination` makes them raise :class:`Terminated`, a
``KeyboardInterrupt``, so the same clean-up runs; the command line then exits with status
``128 + signal number`` (:func:`exit_status`), as a shell reports a process killed by it.

SIGKILL cannot be caught: the temporaries it leaves are removed by the next writer that uses
the folder (:func:`robosim.atomic.remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import gc
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

#: The signals handled like SIGINT (those this platform has).
SIGNALS: tuple[int, ...] = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when a termination signal arrives; ``signum`` is its number."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"terminated by {signal.Signals(signum).name}")


#: The numbers of the interrupts that have reached this process, noted by robosim's handlers
#: before they raise: a library may turn the exception into its own (a KeyboardInterrupt in
#: numpy's C start-up comes out as an ImportError), and must not hide that one arrived.
received: list[int] = []


def _noted(signum: int) -> None:
    """Note an interrupt, and stop the cyclic garbage collector for the rest of the process,
    which is now cleaning up to leave: collected there, the objects of a numba compilation the
    signal cut short run llvmlite's ``__del__``, which fails and prints a traceback after
    robosim's last line (seen at the lowest versions, one run in several)."""
    received.append(signum)
    gc.disable()


#: How deep this process is in numba compilations (robosim._jit counts them): an interrupt
#: that arrives then is noted and raised when the outermost one ends, never inside it, where
#: an exception cut into llvmlite's work and the process died of SIGSEGV (seen in CI, one
#: cold-cache run in several, on SIGINT).
compiling = [0]


def _raise(signum: int, frame: FrameType | None) -> None:
    _noted(signum)
    if compiling[0]:
        return  # raised by raise_if_lost() when the compilation ends
    raise Terminated(signum)


def note_sigint(signum: int, frame: FrameType | None) -> None:
    """A SIGINT handler: Python's own (``KeyboardInterrupt``), the signal noted in
    :data:`received` first (see :func:`_noted`)."""
    _noted(signum)
    if compiling[0]:
        return  # raised by raise_if_lost() when the compilation ends
    raise KeyboardInterrupt


def interrupted_status() -> int | None:
    """128 + the number of the first interrupt received, or None if none was."""
    return 128 + received[0] if received else None


def raise_if_lost() -> None:
    """Raise again the first interrupt received, if one was: for the points a run must not
    pass once one has arrived (each step of a simulation, a writer's commit). A handler's
    exception raised while Python runs a ``__del__`` (llvmlite frees its objects in one all
    through a numba compilation) is printed as "Exception ignored" and dropped, and the run went
    on to the end, writing its outputs and exiting 0 (seen: SIGTERM in a cold-cache run)."""
    if received:
        signum = received[0]
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)


def _quiet_lost_interrupts(previous):
    """An ``sys.unraisablehook`` that drops the report of an interrupt robosim noted (one
    raised inside a ``__del__``; :func:`raise_if_lost` raises it again) and hands every other
    report to ``previous``."""
    def hook(unraisable) -> None:
        if received and isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        previous(unraisable)

    return hook


@contextlib.contextmanager
def handle_termination() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated`, and the report of an
    interrupt lost in a ``__del__`` is not printed (:func:`raise_if_lost` raises it again); the
    old handlers and hook are put back after. Outside the main thread (where Python allows no
    handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}
    for s in SIGNALS:
        with contextlib.suppress(OSError, ValueError):
            old[s] = signal.signal(s, _raise)
    old_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_lost_interrupts(old_hook)
    try:
        yield
    finally:
        sys.unraisablehook = old_hook
        for s, h in old.items():
            with contextlib.suppress(OSError, ValueError, TypeError):
                signal.signal(s, h)


def exit_status(exc: KeyboardInterrupt) -> int:
    """The exit status for an interrupt: 128 + the signal's number (130 for Ctrl-C)."""
    return 128 + getattr(exc, "signum", int(signal.SIGINT))


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP back within the block (they arrive after it). For the
    few steps that must not be cut in two: an ffmpeg process started but not yet in the hands
    of the code that stops it would outlive the run and write its file after the clean-up.
    Where signals cannot be blocked (not POSIX, not the main thread) it does nothing."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {int(signal.SIGINT), *SIGNALS}
    old = block(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        block(signal.SIG_SETMASK, old)



@contextlib.contextmanager
def shielded_children() -> Iterator[None]:
    """Block SIGINT and SIGHUP in this thread within the block, for starting worker processes
    (and multiprocessing's resource tracker): a process started within inherits the mask
    through fork and exec, so it never sees them, from its first instruction.

    A terminal's Ctrl-C and hang-up reach the whole process group. Without this, each worker
    raised KeyboardInterrupt wherever it was (importing numpy, say) and printed a traceback,
    and a hang-up killed the resource tracker, whose successor then printed a traceback for
    every semaphore it had never seen. The coordinator alone decides what stops: it catches
    these signals and terminates its workers (SIGTERM, not blocked). A signal that arrives
    within the block reaches this process after it. Where signals cannot be blocked (not POSIX,
    not the main thread) it does nothing."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {int(signal.SIGINT)} | ({int(signal.SIGHUP)} if hasattr(signal, "SIGHUP") else set())
    old = block(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        block(signal.SIG_SETMASK, old)
