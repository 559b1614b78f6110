"""A trace is self-contained: it replays from itself alone, never opening a file it names, and a
trace that cannot (its world names a map file, its walls are not in it) is refused, saying how to
record it again."""

from __future__ import annotations

import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from robosim.sim.trace import Trace, replay_grid
from tests._cli import SMALL, one_line_error, robosim, world

#: Paths opened while :data:`_WATCHING` is on (an audit hook: it cannot be removed, so it is
#: added once and gated).
_OPENED: list[str] = []
_WATCHING = [False]


def _audit(event: str, args: tuple) -> None:
    if _WATCHING[0] and event == "open" and isinstance(args[0], (str, bytes, Path)):
        _OPENED.append(str(args[0] if not isinstance(args[0], bytes) else args[0].decode()))


sys.addaudithook(_audit)


def _opened_during(fn):
    _OPENED.clear()
    _WATCHING[0] = True
    try:
        result = fn()
    finally:
        _WATCHING[0] = False
    return result, list(_OPENED)


def _map_world_trace(folder: Path) -> Path:
    """A run in a ROS map world, its trace and final grid saved, then the map's files deleted."""
    from tests.world.test_ros import WORLD, room_pixels, ros_map

    ros_map(folder, room_pixels())
    (folder / "w.yaml").write_text(WORLD + "limits: {max_time: 4}\n")
    r = robosim("run", "w.yaml", "--save-trace", "t.npz", "--save-grid", "g.npz", cwd=folder)
    assert r.returncode == 0, r.stderr
    for name in ("building.yaml", "building.pgm", "w.yaml"):
        (folder / name).unlink()
    return folder / "t.npz"


def _rewrite(path: Path, out: Path, *, drop: tuple[str, ...] = (), **arrays) -> Path:
    """The trace file ``path`` as ``out`` with members ``drop`` left out and ``arrays`` set."""
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if k not in drop}
    members.update(arrays)
    np.savez_compressed(out, **members)
    return out


def test_a_map_worlds_trace_replays_without_its_files(tmp_path):
    tr = _map_world_trace(tmp_path)
    trace = Trace.load(tr)
    assert trace.walls_a is not None and len(trace.walls_radius) > 4  # the map's walls too
    with np.load(tmp_path / "g.npz") as g:
        masses = g["masses"]
    assert np.array_equal(replay_grid(trace).copy_masses(), masses)  # bit for bit, no map file
    r = robosim("replay", "t.npz", "--html", "r.html", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "r.html").stat().st_size > 1000


def test_replay_never_opens_a_file_the_trace_names(tmp_path):
    tr = _map_world_trace(tmp_path)
    secret = tmp_path / "secret.txt"
    secret.write_text("image: top secret\n")
    with np.load(tr, allow_pickle=False) as z:
        w = json.loads(str(z["world_json"]))
    w["map"] = {"file": str(secret)}
    crafted = _rewrite(tr, tmp_path / "crafted.npz", world_json=np.array(json.dumps(w)))
    r, opened = _opened_during(lambda: robosim("replay", str(crafted), "--html",
                                               str(tmp_path / "r.html")))
    assert r.returncode == 0, r.stderr
    assert str(secret) not in opened and "top secret" not in r.stderr + r.stdout
    assert str(crafted) in opened  # the hook sees what replay opens


def test_a_trace_without_walls_naming_a_map_is_refused_unread(tmp_path):
    tr = _map_world_trace(tmp_path)
    secret = tmp_path / "secret.txt"
    secret.write_text("image: top secret\n")
    with np.load(tr, allow_pickle=False) as z:
        w = json.loads(str(z["world_json"]))
    w["map"] = {"file": str(secret)}
    old = _rewrite(tr, tmp_path / "old.npz", drop=("walls_a", "walls_b", "walls_radius"),
                   world_json=np.array(json.dumps(w)))
    r, opened = _opened_during(lambda: robosim("replay", str(old), "--html",
                                               str(tmp_path / "r.html")))
    one_line_error(r, "old.npz: world_json: the world names a map file",
                   "record the run again with robosim run --save-trace")
    assert str(secret) not in opened and "top secret" not in r.stderr
    assert not (tmp_path / "r.html").exists()


def test_a_trace_without_walls_of_a_world_without_a_map_still_replays(tmp_path):
    world(tmp_path, SMALL + "walls: [{points: [[2, 0.5], [2, 3]]}]\nlimits: {max_time: 3}\n")
    assert robosim("run", "w.yaml", "--save-trace", "t.npz", cwd=tmp_path).returncode == 0
    old = _rewrite(tmp_path / "t.npz", tmp_path / "old.npz",
                   drop=("walls_a", "walls_b", "walls_radius"))
    with zipfile.ZipFile(old) as z:
        assert "walls_a.npy" not in z.namelist()
    trace = Trace.load(old)
    assert trace.walls_a is None
    assert np.array_equal(replay_grid(trace).copy_masses(),
                          replay_grid(Trace.load(tmp_path / "t.npz")).copy_masses())
    r = robosim("replay", "old.npz", "--html", "r.html", cwd=tmp_path)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("edit, needle", [
    (lambda a: {"walls_radius": a["walls_radius"] + 0.01}, "digest is not the trace's"),
    (lambda a: {"walls_a": a["walls_a"][:, :1]}, "walls_a: expected float64 of shape (k, 2)"),
    (lambda a: {"walls_b": a["walls_b"].astype(np.float32)}, "walls_b: expected float64"),
    (lambda a: {"walls_radius": np.full_like(a["walls_radius"], np.nan)},
     "walls_radius: expected finite numbers"),
])
def test_damaged_walls_are_named(tmp_path, edit, needle):
    world(tmp_path, SMALL + "limits: {max_time: 2}\n")
    assert robosim("run", "w.yaml", "--save-trace", "t.npz", cwd=tmp_path).returncode == 0
    with np.load(tmp_path / "t.npz") as z:
        arrays = {k: z[k] for k in ("walls_a", "walls_b", "walls_radius")}
    bad = _rewrite(tmp_path / "t.npz", tmp_path / "bad.npz", **edit(arrays))
    one_line_error(robosim("replay", str(bad), "--html", str(tmp_path / "r.html")), needle)
    one_line_error(robosim("replay", str(_rewrite(tmp_path / "t.npz", tmp_path / "half.npz",
                                                  drop=("walls_b",))),
                           "--html", str(tmp_path / "r.html")), "walls_b: missing")
