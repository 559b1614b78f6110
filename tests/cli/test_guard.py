"""The command line's guard (robosim.guard): a bug is one line and status 70, its
traceback only with --debug."""

from __future__ import annotations

import pytest

from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


def test_guard_turns_a_bug_into_one_line(monkeypatch, capsys):
    from robosim import cli

    def boom(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setitem(cli.COMMANDS, "worlds", boom)
    assert cli.main(["worlds"]) == 70
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in err and "report" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ZeroDivisionError):
        cli.main(["--debug", "worlds"])

