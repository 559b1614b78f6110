"""The two ways the tests run the ``robosim`` command.

- :func:`robosim`: :func:`robosim.cli.main` in this process, for the tests of what a command
  answers (its output, its one-line messages, its exit status, the files it leaves). No
  interpreter start and no numba cache load per call (1-2 s each). Each call gets its own
  arguments, working folder and environment, and leaves this process as it found it: ``cwd``,
  ``os.environ``, ``sys.argv``, the signal handlers, ``sys.unraisablehook``, the interrupts
  :mod:`robosim.signals` noted and the garbage collector's state are put back after it.
- :func:`robosim_process`: ``python -m robosim`` as a process of its own, for the tests about
  the process: signals, the interpreter's exit, a fresh process's caches and imports, a closed
  or full stdout.

Both return an object with ``returncode``, ``stdout`` and ``stderr`` (text), so that one
check (:func:`one_line_error`) reads either.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import io
import os
import signal
import subprocess
import sys
import traceback
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Protocol

#: The signals robosim's command line may handle (those this platform has).
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Ran(Protocol):
    """What a run of the command gives: its exit status and its two streams, as text."""

    returncode: int
    stdout: str
    stderr: str


@dataclasses.dataclass(frozen=True)
class InProcess:
    """A command run by :func:`robosim`: exit status, stdout and stderr."""

    returncode: int
    stdout: str
    stderr: str


def _exit_status(code: object, err: io.StringIO) -> int:
    """The status a ``SystemExit(code)`` gives a process, as the interpreter computes it (a
    code that is no number is printed on stderr and gives 1)."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=err)
    return 1


def _interpreter_warning_filters() -> None:
    """The warning filters of a plain ``python`` (no ``-W``, no dev mode): what a user sees on
    stderr, not pytest's own filters."""
    warnings.resetwarnings()
    for category in (ResourceWarning, ImportWarning, PendingDeprecationWarning,
                     DeprecationWarning):
        warnings.filterwarnings("ignore", category=category)
    warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")


@contextlib.contextmanager
def _restored_process_state() -> Iterator[None]:
    """Put back, on leaving, whatever of this process a command can change."""
    from robosim import signals

    cwd, env, argv = os.getcwd(), dict(os.environ), list(sys.argv)
    handlers = {s: signal.getsignal(s) for s in _SIGNALS}
    hook, gc_enabled, received = sys.unraisablehook, gc.isenabled(), list(signals.received)
    try:
        yield
    finally:
        os.chdir(cwd)
        if dict(os.environ) != env:
            os.environ.clear()
            os.environ.update(env)
        sys.argv[:] = argv
        for s, h in handlers.items():
            if h is not None:  # None: a handler not set from Python; nothing to put back
                signal.signal(s, h)
        sys.unraisablehook = hook
        signals.received[:] = received
        if gc_enabled:
            gc.enable()


class _Overran(BaseException):
    """Raised by the alarm of :func:`robosim` (no ``Exception``: the guard must not catch it)."""


def _overran(signum: int, frame: object) -> None:
    raise _Overran


def robosim(*args: str, cwd: Path | str | None = None, env: Mapping[str, str] | None = None,
            timeout_s: float = 900) -> InProcess:
    """``robosim ARGS`` run by :func:`robosim.cli.main` in this process, in folder ``cwd``
    (``None``: this process's) with exactly the environment ``env`` (``None``: this
    process's). An exception that leaves ``main`` is printed on stderr as the interpreter
    prints it, status 1 (a ``SystemExit``: its status); warnings are printed on stderr as a
    plain ``python`` prints them. A command still running after ``timeout_s`` seconds (a read
    that blocks for ever) fails the test, as ``subprocess.run``'s timeout does."""
    from robosim import cli

    out, err = io.StringIO(), io.StringIO()
    with _restored_process_state(), _alarm(timeout_s, " ".join(args)):
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        if cwd is not None:
            os.chdir(cwd)
        sys.argv[:] = ["robosim", *args]
        with warnings.catch_warnings(record=True) as caught:
            _interpreter_warning_filters()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    status = cli.main(list(args))
                except SystemExit as exc:  # argparse: --help, --version, a bad argument
                    status = _exit_status(exc.code, err)
                except _Overran:
                    raise
                except BaseException:  # noqa: BLE001 - the interpreter's answer to any other
                    traceback.print_exc(file=err)
                    status = 1
        for w in caught:
            err.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno,
                                             w.line))
    return InProcess(status, out.getvalue(), err.getvalue())


@contextlib.contextmanager
def _alarm(timeout_s: float, what: str) -> Iterator[None]:
    """Fail with ``robosim WHAT: still running after N s`` when the block lasts longer than
    ``timeout_s`` seconds; the alarm and handler set before are put back after."""
    old_handler = signal.signal(signal.SIGALRM, _overran)
    old_delay_s, old_interval_s = signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        yield
    except _Overran:
        raise AssertionError(f"robosim {what}: still running after {timeout_s} s") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if old_delay_s:
            signal.setitimer(signal.ITIMER_REAL, old_delay_s, old_interval_s)


def robosim_process(*args: str, cwd: Path | str | None = None,
                    env: Mapping[str, str] | None = None,
                    timeout_s: float = 300) -> subprocess.CompletedProcess:
    """``python -m robosim ARGS`` as a process of its own (``cwd``, ``env``: as for
    :func:`subprocess.run`), its output captured as text; ``timeout_s`` seconds at most."""
    return subprocess.run([sys.executable, "-m", "robosim", *args], capture_output=True,
                          text=True, timeout=timeout_s, cwd=cwd, env=env)


def one_line_error(p: Ran, *needles: str, status: int = 2) -> None:
    """Exit ``status``, no traceback, one line on stderr holding every needle."""
    assert p.returncode == status, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    # argparse's own errors come after its usage lines; the message is the one line else
    lines = [ln for ln in p.stderr.splitlines()
             if ln.strip() and not ln.startswith(("usage:", " "))]
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], p.stderr


#: A small world, 4 m square, for the command tests to add to.
SMALL = "name: small\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n"


def world(folder: Path, text: str, name: str = "w.yaml") -> Path:
    """A world file ``folder/name`` holding ``text``."""
    p = folder / name
    p.write_text(text)
    return p
