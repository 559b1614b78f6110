"""What the signal tests (test_sweep_signals.py, test_worker_signals.py) share: a real `robosim`
command started in a session of its own, waited on until it reaches the point to signal it at,
signalled (the coordinator alone or its whole process group), and checked to have ended with
128 + the signal's number and to have left no process running.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")  # comes with distributed (the test extra)


def _own_session() -> None:
    """A session and process group of its own (so a test can signal and inspect exactly it),
    with Ctrl-C at its default: a child of a shell that ignores Ctrl-C must still get it."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def launch(args: list[str], *, cwd: Path | None = None,
           env: dict[str, str] | None = None) -> subprocess.Popen:
    """``python -m robosim ARGS`` in a session of its own (``cwd``, ``env``: as for Popen,
    ``None`` this process's), stdout and stderr piped as text."""
    return subprocess.Popen([sys.executable, "-m", "robosim", *args], cwd=cwd, env=env,
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=_own_session)


def wait_until(proc: subprocess.Popen, ready: Callable[[], bool], *, what: str,
               timeout_s: float, every_s: float) -> None:
    """Ask ``ready()`` every ``every_s`` seconds until it says yes. Fails with the command's
    output if the command ends first, and with ``no WHAT after N s`` after ``timeout_s``
    seconds."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        if ready():
            return
        time.sleep(every_s)
    raise AssertionError(f"no {what} after {timeout_s} s")


def store_rows(db: Path, columns: str = "*") -> list[tuple]:
    """The ``runs`` rows of the store ``db`` (``columns`` of each), by job key, once SQLite
    has found the file whole. ``sqlite3.OperationalError`` while there is no store yet."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        return con.execute(f"SELECT {columns} FROM runs ORDER BY job_key").fetchall()
    finally:
        con.close()


def group_left(pgid: int) -> list:
    """The processes of group ``pgid`` still running (not zombies: a zombie has ended, and this
    container's init may never reap an orphan's)."""
    left = []
    for p in psutil.process_iter(["pid", "status"]):
        try:
            if os.getpgid(p.pid) == pgid and p.info["status"] != psutil.STATUS_ZOMBIE:
                left.append(p)
        except (ProcessLookupError, psutil.Error):
            continue
    return left


def signal_and_check(proc: subprocess.Popen, sig: int, *, to: str, workers: list,
                     not_in_err: tuple[str, ...]) -> str:
    """Send ``sig`` to the command's coordinator alone (``to="coordinator"``: ``kill PID``) or
    to its whole process group (``"group"``: a terminal's Ctrl-C or hang-up, a batch system's
    ``scancel``); check that it exits with 128 + ``sig`` within 60 s, with none of
    ``not_in_err`` on its stderr, and that within 10 s none of ``workers`` runs on and no
    process of its group is left. Its stderr."""
    if to == "group":
        # The command leads a group of its own (launch's setsid), never this process's: a group
        # signal cannot reach pytest or, under pytest-xdist, its worker and their other tests.
        assert os.getpgid(proc.pid) == proc.pid != os.getpgrp()
        os.killpg(proc.pid, sig)
    elif to == "coordinator":
        proc.send_signal(sig)
    else:
        raise ValueError(f"to: expected 'coordinator' or 'group', got {to!r}")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    for text in not_in_err:
        assert text not in err, err
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not [w for w in alive if w.is_running() and w.status() != psutil.STATUS_ZOMBIE], alive
    end = time.monotonic() + 10
    while group_left(proc.pid) and time.monotonic() < end:
        time.sleep(0.1)
    assert not group_left(proc.pid)  # by process group: nothing the command started survives
    return err
