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

