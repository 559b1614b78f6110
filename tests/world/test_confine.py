"""Every file a world reads stays within its folder (robosim.world.confine): a map file,
a Stage world's include files and bitmap, a ROS map YAML's image; each way out ("..", an
absolute path, a symbolic link) refused in one line that never quotes the file, unless
ROBOSIM_ALLOW_MAP_OUTSIDE=1."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests._cli import one_line_error, robosim, world
from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


def test_map_file_confined_to_the_world_folder(tmp_path):
    secret = tmp_path / "secret.map"
    secret.write_text("top secret line that must not be quoted\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    w = world(sub, "name: x\narena: {width: 4, height: 4}\nmap: {file: ../secret.map}\n"
                   "start: {x: 1, y: 1}\n")
    p = robosim("run", str(w))
    one_line_error(p, "lies outside the world file's folder", "ROBOSIM_ALLOW_MAP_OUTSIDE")
    p = robosim("run", str(w), env={**os.environ, "ROBOSIM_ALLOW_MAP_OUTSIDE": "1"})
    one_line_error(p, "secret.map")
    assert "must not be quoted" not in p.stderr


ESCAPES = ["dotdot", "absolute", "symlink"]


def _escape(folder: Path, secret: Path, how: str) -> str:
    """The name, as a world file would write it, that reaches ``secret`` from ``folder``."""
    if how == "dotdot":
        return os.path.relpath(secret, folder)
    if how == "absolute":
        return str(secret)
    link = folder / ("link" + secret.suffix)
    link.symlink_to(secret)
    return link.name


def _stage_folder(tmp_path: Path) -> tuple[Path, Path]:
    """A Stage world's folder (its own include files and bitmap) below ``tmp_path``, and the
    folder above it where the secrets lie."""
    from tests.world.test_stage import MAP_INC, PIONEER_INC, room_png

    top = tmp_path / "outside"
    top.mkdir()
    folder = top / "world"
    folder.mkdir()
    (folder / "map.inc").write_text(MAP_INC)
    (folder / "pioneer.inc").write_text(PIONEER_INC)
    room_png(folder / "room.png")
    return folder, top


STAGE_BODY = ('include "map.inc"\ninclude "pioneer.inc"\n{include}'
              'floorplan( bitmap "{bitmap}" size [5 4 1] )\npioneer2dx( pose [0 0 0 0] )\n')


@pytest.mark.parametrize("how", ESCAPES)
def test_stage_include_confined(tmp_path, how, monkeypatch):
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world

    folder, top = _stage_folder(tmp_path)
    secret = top / "secret.inc"
    secret.write_text("define secretmodel model ( color \"top secret\" )\n")
    name = _escape(folder, secret, how)
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include=f'include "{name}"\n', bitmap="room.png"))
    with pytest.raises(WorldError) as e:
        load_stage_world(w)
    msg = str(e.value)
    assert "line 3: include" in msg and "lies outside the Stage world's folder" in msg, msg
    assert str(folder.resolve()) in msg and "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    assert "top secret" not in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_stage_world(w).arena.width == pytest.approx(5.0)  # the option lifts it


def test_stage_include_outside_is_refused_even_when_missing(tmp_path):
    """No probing: an include outside the tree is refused whether or not the file exists."""
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world

    folder, _ = _stage_folder(tmp_path)
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include='include "../nowhere.inc"\n', bitmap="room.png"))
    with pytest.raises(WorldError, match="lies outside the Stage world's folder"):
        load_stage_world(w)


@pytest.mark.parametrize("how", ESCAPES)
def test_stage_bitmap_confined(tmp_path, how, monkeypatch):
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world
    from tests.world.test_stage import room_png

    folder, top = _stage_folder(tmp_path)
    secret = room_png(top / "secret.png")
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include="", bitmap=_escape(folder, secret, how)))
    with pytest.raises(WorldError) as e:
        load_stage_world(w)
    msg = str(e.value)
    assert ": floorplan.bitmap: " in msg and "lies outside the Stage world's folder" in msg, msg
    assert "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_stage_world(w).arena.width == pytest.approx(5.0)


def test_stage_tree_rule(tmp_path):
    """A world in a subfolder of a Stage worlds folder reaches its include files and bitmaps by
    "..", as Stage's benchmark/hospital.world does; a world that brings its own include files,
    or sits where no folder above holds any, cannot reach up."""
    from robosim.errors import WorldError
    from robosim.world.confine import stage_root
    from robosim.world.loading import load_stage_world
    from tests.world.test_stage import MAP_INC, PIONEER_INC, room_png

    tree = tmp_path / "worlds"
    (tree / "bitmaps").mkdir(parents=True)
    (tree / "map.inc").write_text(MAP_INC)
    (tree / "pioneer.inc").write_text(PIONEER_INC)
    room_png(tree / "bitmaps" / "room.png")
    sub = tree / "benchmark"
    sub.mkdir()
    body = ('include "../map.inc"\ninclude "../pioneer.inc"\n'
            'floorplan( bitmap "../bitmaps/room.png" size [5 4 1] )\n'
            'pioneer2dx( pose [0 0 0 0] )\n')
    (sub / "w.world").write_text(body)
    assert stage_root(sub / "w.world") == tree.resolve()
    assert load_stage_world(sub / "w.world").arena.width == pytest.approx(5.0)
    # the same world beside an include file of its own: its folder is its tree
    (sub / "own.inc").write_text("# nothing\n")
    assert stage_root(sub / "w.world") == sub.resolve()
    with pytest.raises(WorldError, match="include '../map.inc' lies outside"):
        load_stage_world(sub / "w.world")
    # a world with no include file anywhere above it: its own folder
    lone = tmp_path / "downloads" / "x"
    lone.mkdir(parents=True)
    room_png(tmp_path / "downloads" / "photo.png")
    (lone / "w.world").write_text('floorplan( bitmap "../photo.png" size [5 4 1] )\n')
    assert stage_root(lone / "w.world") == lone.resolve()
    with pytest.raises(WorldError, match="floorplan.bitmap: '../photo.png' lies outside"):
        load_stage_world(lone / "w.world", start=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("how", ESCAPES)
def test_ros_map_image_confined(tmp_path, how, monkeypatch):
    from PIL import Image

    from robosim.errors import WorldError
    from robosim.world.loading import load_world
    from tests.world.test_ros import YAML, room_pixels

    folder = tmp_path / "world"
    folder.mkdir()
    secret = tmp_path / "secret.pgm"
    Image.fromarray(room_pixels()).save(secret)
    (folder / "m.yaml").write_text(YAML.format(image=_escape(folder, secret, how), res=0.1,
                                               origin="[0, 0, 0]", negate=0))
    w = world(folder, "name: x\nmap: {file: m.yaml}\nstart: {x: 1, y: 1}\n")
    with pytest.raises(WorldError) as e:
        load_world(w)
    msg = str(e.value)
    assert "m.yaml: image: " in msg and "lies outside the world file's folder" in msg, msg
    assert str(folder.resolve()) in msg and "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_world(w).arena.width == pytest.approx(3.0)


def test_ros_map_image_anywhere_in_the_world_folder(tmp_path):
    """The root is the world file's folder, not the YAML's: maps/ and images/ side by side."""
    from PIL import Image

    from robosim.world.loading import load_world
    from tests.world.test_ros import YAML, room_pixels

    (tmp_path / "maps").mkdir()
    (tmp_path / "images").mkdir()
    Image.fromarray(room_pixels()).save(tmp_path / "images" / "m.pgm")
    (tmp_path / "maps" / "m.yaml").write_text(YAML.format(image="../images/m.pgm", res=0.1,
                                                          origin="[0, 0, 0]", negate=0))
    w = world(tmp_path, "name: x\nmap: {file: maps/m.yaml}\nstart: {x: 1, y: 1}\n")
    assert load_world(w).arena.width == pytest.approx(3.0)


def test_confinement_messages_on_the_command_line(tmp_path):
    """Through the CLI: one line, status 2, paths named, the file's content never quoted."""
    from tests.world.test_stage import room_png

    folder, top = _stage_folder(tmp_path)
    (top / "secret.inc").write_text("top secret line that must not be quoted\n")
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include='include "../secret.inc"\n', bitmap="room.png"))
    p = robosim("run", str(w))
    one_line_error(p, "include '../secret.inc' lies outside the Stage world's folder",
                   "ROBOSIM_ALLOW_MAP_OUTSIDE")
    assert "must not be quoted" not in p.stderr
    room_png(top / "secret.png")
    w.write_text(STAGE_BODY.format(include="", bitmap="../secret.png"))
    one_line_error(robosim("run", str(w)), "floorplan.bitmap", "lies outside")


STAGE_WORLDS = Path(__file__).resolve().parents[3] / "shared" / "datasets" / "stage" / "worlds"


@pytest.mark.skipif(not STAGE_WORLDS.is_dir(),
                    reason="Stage's worlds (../shared/datasets/stage/worlds) are not here")
def test_stages_own_worlds_still_load():
    """Every world perf/bench_buildings.py runs loads under the confinement rule, including
    benchmark/hospital.world, whose include files and bitmap lie in the folder above."""
    from perf import bench_buildings
    from robosim.world.loading import load_stage_world

    for file, start, goal in bench_buildings.CASES.values():
        assert load_stage_world(STAGE_WORLDS / file, start=start, goal=goal).arena.width > 0

