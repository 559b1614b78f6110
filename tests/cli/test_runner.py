"""The tests' in-process runner of the command (tests/_cli.py): what a process would give
(status, streams, argparse's exits, a traceback, warnings), and this process as it was after."""

from __future__ import annotations

import gc
import os
import signal
import sys
import warnings

import pytest

from robosim import cli, signals
from tests._cli import robosim


def test_argparse_exits_are_statuses_and_streams():
    v = robosim("--version")
    assert v.returncode == 0 and v.stdout.startswith("robosim ") and v.stderr == ""
    bad = robosim("run")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.startswith("usage: robosim run") and "error:" in bad.stderr


def test_cwd_and_env_apply_to_the_call_only(tmp_path, monkeypatch):
    seen = {}

    def look(args):
        seen.update(cwd=os.getcwd(), env=dict(os.environ), argv=list(sys.argv))
        os.environ["ROBOSIM_TEST_LEAK"] = "1"  # a command that changes the environment
        os.chdir("/")
        return 0

    monkeypatch.setitem(cli.COMMANDS, "worlds", look)
    before = (os.getcwd(), dict(os.environ), list(sys.argv))
    assert robosim("worlds", cwd=tmp_path, env={"ONLY": "this"}).returncode == 0
    assert seen == {"cwd": str(tmp_path), "env": {"ONLY": "this"}, "argv": ["robosim", "worlds"]}
    assert (os.getcwd(), dict(os.environ), list(sys.argv)) == before


def test_handlers_hook_interrupts_and_collector_put_back(monkeypatch):
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    hook = sys.unraisablehook

    def mess(args):
        for s in handlers:
            signal.signal(s, signal.SIG_IGN)
        sys.unraisablehook = print
        signals._noted(signal.SIGTERM)  # what a handler does: noted, the collector stopped
        return 0

    monkeypatch.setitem(cli.COMMANDS, "worlds", mess)
    assert robosim("worlds").returncode == 0
    assert {s: signal.getsignal(s) for s in handlers} == handlers
    assert sys.unraisablehook is hook and signals.received == [] and gc.isenabled()


def test_an_escaping_exception_is_a_traceback_and_status_1(monkeypatch):
    def boom(args):
        raise ZeroDivisionError("x")

    monkeypatch.setitem(cli.COMMANDS, "worlds", boom)
    p = robosim("--debug", "worlds")  # --debug: the guard lets it through
    assert p.returncode == 1
    assert "Traceback" in p.stderr and "ZeroDivisionError: x" in p.stderr


def test_warnings_reach_stderr_as_a_plain_python_shows_them(monkeypatch):
    def warn(args):
        warnings.warn("a user warning", UserWarning, stacklevel=1)
        warnings.warn("a deprecation in a library", DeprecationWarning, stacklevel=1)
        return 0

    monkeypatch.setitem(cli.COMMANDS, "worlds", warn)
    err = robosim("worlds").stderr
    assert "UserWarning: a user warning" in err
    assert "a deprecation in a library" not in err  # ignored outside __main__, as by python


def test_a_command_that_blocks_fails_at_its_timeout(monkeypatch):
    def block(args):
        signal.pause()  # until a signal: the runner's alarm
        return 0

    monkeypatch.setitem(cli.COMMANDS, "worlds", block)
    with pytest.raises(AssertionError, match="robosim worlds: still running after 0.5 s"):
        robosim("worlds", timeout_s=0.5)
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
