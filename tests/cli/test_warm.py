"""tests/_warm.py, the warm-up of the kernel cache under pytest-xdist: a worker waits until every
part has ended, and a command of a part that fails is named at the session's end."""

from __future__ import annotations

from pathlib import Path

from tests import _warm


def test_wait_returns_once_every_part_has_ended_and_finish_leaves_nothing():
    lock, procs = _warm.start({"one": [["worlds"]], "two": [["worlds"], ["limits"]]})
    _warm.wait(lock, timeout_s=300)
    assert [p.poll() for p in procs.values()] == [0, 0]  # ended, each well
    assert _warm.finish(lock, procs) == []
    assert not Path(lock).parent.exists()


def test_a_failed_command_is_named_with_its_status(tmp_path):
    absent = tmp_path / "absent.yaml"
    lock, procs = _warm.start({"bad": [["run", str(absent)], ["worlds"]], "good": [["worlds"]]})
    _warm.wait(lock, timeout_s=300)
    (line,) = _warm.finish(lock, procs)
    assert line == f"warming the kernel cache, part bad: status 1: failed: robosim run {absent} " \
                   "(status 2)"
