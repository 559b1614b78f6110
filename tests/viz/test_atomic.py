"""The atomic writers' temporaries (robosim.atomic): a writer removes only the stale
ones of its own pattern."""

from __future__ import annotations

from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


def test_remove_stale_temporaries_only_its_own(tmp_path):
    from robosim.atomic import remove_stale_temporaries

    dead = 2**22 + 12345  # above pid_max's default: no such process
    mine = tmp_path / f".a.gif.tmp-{dead}-0123abcd.gif"
    wrong_suffix = tmp_path / f".a.gif.tmp-{dead}-0123abcd.png"
    folder = tmp_path / f".d.gif.tmp-{dead}-0123abcd.gif"
    for p in (mine, wrong_suffix):
        p.write_bytes(b"")
    folder.mkdir()
    assert remove_stale_temporaries(tmp_path) == [mine]
    assert wrong_suffix.exists() and folder.exists()



def test_write_bytes_atomic_replaces_whole_or_not_at_all(tmp_path, monkeypatch):
    """The page and plot writers' base: the target holds the new bytes after a write, and the
    old ones, with no temporary left beside it, after a write that fails half way."""
    import os

    from robosim import atomic

    target = tmp_path / "page.html"
    target.write_bytes(b"old")
    atomic.write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    try:
        atomic.write_bytes_atomic(target, b"newer")
    except OSError as exc:
        assert exc.errno == 28
    else:
        raise AssertionError("the failed write did not raise")
    assert target.read_bytes() == b"new" and sorted(tmp_path.iterdir()) == [target]
