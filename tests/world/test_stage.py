"""Player/Stage world files: the worldfile syntax, the floorplan and the Pioneer read into a
robosim world in Stage's own frame, the default goal, what is ignored, and the messages of bad
files; the shared Stage set where it is present."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from robosim.cli import main
from robosim.errors import EXIT_BAD_INPUT, WorldError
from robosim.world import load_world
from robosim.world.loading import load_stage_world
from robosim.world.stage import (
    P2DX_TYPES,
    parse_stage,
    read_stage_bitmap,
    stage_world,
)

MAP_INC = """# map.inc, as Stage ships it (shortened)
define floorplan model
(
  color "gray30"
  boundary 1
  gui_nose 0
  obstacle_return 0
)
"""
PIONEER_INC = """# pioneer.inc (shortened): the chain pioneer2dx -> pioneer2dx_base -> position
define pioneer_base position
(
  color "red"
  drive "diff"
)
define pioneer2dx_base_no_sonar pioneer_base ( size [0.44 0.38 0.22] )
define pioneer2dx_base pioneer2dx_base_no_sonar ( )
define pioneer2dx pioneer2dx_base
(
  block( points 4 point[0] [-0.2 0.12] point[1] [-0.2 -0.12] point[2] [0.2 -0.12]
         point[3] [0.2 0.12] z [0 0.22] )
)
define fancypioneer2dx pioneer2dx_base ( )
"""


def room_png(path: Path, *, w: int = 100, h: int = 80, margin: int = 0) -> Path:
    """A room bitmap: a 1-pixel black frame round a white floor, inside ``margin`` white
    pixels (which Stage crops away)."""
    img = np.full((h + 2 * margin, w + 2 * margin), 255, np.uint8)
    m = margin
    img[m, m:m + w] = img[m + h - 1, m:m + w] = 0
    img[m:m + h, m] = img[m:m + h, m + w - 1] = 0
    Image.fromarray(img).save(path)
    return path


def write_world(tmp_path: Path, body: str, *, name: str = "t.world") -> Path:
    (tmp_path / "map.inc").write_text(MAP_INC)
    (tmp_path / "pioneer.inc").write_text(PIONEER_INC)
    if not (tmp_path / "room.png").exists():
        room_png(tmp_path / "room.png")
    p = tmp_path / name
    p.write_text(body)
    return p


BASIC = """# a basic world
include "pioneer.inc"
include "map.inc"   # the floorplan type
resolution 0.02
window ( size [ 635.000 666.000 ] scale 36.995 )
floorplan
(
  name "room"
  size [10.000 8.000 0.800]
  pose [0 0 0 0]
  bitmap "room.png"
)
pioneer2dx
(
  name "r0"
  pose [ -4.0 -3.0 0 45.000 ]
  ctrl "wander"
)
pioneer2dx( name "r1" pose [ 3.0 2.0 0 -90 ] )
"""


# ------------------------------------------------------------------------------------ syntax


def test_parse_defines_includes_tuples_and_nesting(tmp_path: Path) -> None:
    wf = parse_stage(write_world(tmp_path, BASIC))
    assert list(wf.globals) == ["resolution"]
    words = [m.chain[0] for m in wf.models]
    assert words == ["window", "floorplan", "pioneer2dx", "pioneer2dx"]
    robot = wf.models[2]
    assert robot.chain == ("pioneer2dx", "pioneer2dx_base", "pioneer2dx_base_no_sonar",
                           "pioneer_base", "position")
    assert robot.name == "r0" and robot.derives_from(P2DX_TYPES)
    # Properties of every definition along the chain, the nearest winning.
    assert robot.props["drive"].values[0].text == "diff"
    assert [t.text for t in robot.props["size"].values] == ["0.44", "0.38", "0.22"]
    # A nested model (the body's block), with point[0] as one word.
    (block,) = robot.children
    assert block.chain == ("block",) and "point[0]" in block.props
    assert [t.text for t in wf.models[1].props["size"].values] == ["10.000", "8.000", "0.800"]


def test_the_use_site_wins_and_a_later_define_replaces(tmp_path: Path) -> None:
    body = (BASIC + 'define bot pioneer2dx ( color "blue" )\n'
            'define bot fancypioneer2dx ( color "green" )\n'
            'bot( name "b" color "black" )\nbot( name "c" )\n')
    wf = parse_stage(write_world(tmp_path, body))
    b, c = wf.models[-2:]
    assert b.props["color"].values[0].text == "black"
    assert c.props["color"].values[0].text == "green"
    assert c.chain[:2] == ("bot", "fancypioneer2dx")


def test_include_resolves_against_the_main_files_folder(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    write_world(tmp_path, "")
    (tmp_path / "sub" / "w.world").write_text('include "../map.inc"\ninclude "../pioneer.inc"\n'
                                              'floorplan( bitmap "../room.png" size [5 4 1] )\n'
                                              "pioneer2dx( pose [0 0 0 0] )\n")
    w = load_stage_world(tmp_path / "sub" / "w.world")
    assert w.arena.bounds == pytest.approx((-2.5, -2.0, 2.5, 2.0))


@pytest.mark.parametrize(("text", "message"), [
    ('floorplan( bitmap "room.png\n)', r"t\.world: line 1: unterminated string"),
    ("floorplan( size [1 2 3 )\n", r"line 1: size: expected a number, a string or '\]'"),
    ("floorplan(\n size [1 2 3]\n", r"missing '\)' for the '\(' of 'floorplan' at line 1"),
    ("floorplan( size [1 2] ) )\n", r"line 1: syntax error: expected a name, got '\)'"),
    ("define x\n( )\n", r"line 1: define: expected 'define NAME PARENT \( \.\.\. \)'"),
    ("define a b ( )\ndefine b a ( )\na( )\n", r"define b: its type derives from itself"),
    ("include room.png\n", r'line 1: include: expected a file name in quotes'),
    ("pose @ 1\n", r"line 1: syntax error at '@'"),
])
def test_syntax_errors_name_the_line(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(WorldError, match=message):
        parse_stage(write_world(tmp_path, text))


def test_a_gazebo_world_is_not_a_stage_world(tmp_path: Path) -> None:
    p = tmp_path / "g.world"
    p.write_text('<?xml version="1.0"?>\n<sdf version="1.6"><world name="x"/></sdf>\n')
    with pytest.raises(WorldError, match=r"g\.world: an XML file \(a Gazebo SDF world\?\)"):
        load_world(p)


def test_an_error_in_an_include_names_its_file(tmp_path: Path) -> None:
    write_world(tmp_path, "")
    (tmp_path / "bad.inc").write_text("\n\ndefine broken model (\n")
    with pytest.raises(WorldError, match=r"t\.world: bad\.inc line 3: missing '\)'"):
        parse_stage(write_world(tmp_path, 'include "bad.inc"\n'))


def test_an_include_that_includes_itself(tmp_path: Path) -> None:
    write_world(tmp_path, "")
    (tmp_path / "loop.inc").write_text('include "loop.inc"\n')
    with pytest.raises(WorldError, match=r"nested more than 16 deep"):
        parse_stage(write_world(tmp_path, 'include "loop.inc"\n'))


def test_a_missing_include_is_listed_not_fatal(tmp_path: Path) -> None:
    w = load_stage_world(write_world(tmp_path, 'include "hokuyo.inc"\n' + BASIC))
    assert "include 'hokuyo.inc': not found, skipped" in w.ignored


# ------------------------------------------------------------------------------------ the world


def test_floorplan_and_pioneer_in_stages_frame(tmp_path: Path) -> None:
    w = load_stage_world(write_world(tmp_path, BASIC))
    assert w.name == "t.world (room)"
    assert w.arena.bounds == pytest.approx((-5.0, -4.0, 5.0, 4.0))
    assert w.arena.border  # map.inc's boundary 1
    # pose [x y z a]: the heading is the fourth value, degrees.
    assert (w.start.x, w.start.y, w.start.heading) == (-4.0, -3.0, 45.0)
    _, _, placed = w._geometry()
    assert (placed.cell_w_m, placed.cell_h_m) == pytest.approx((0.1, 0.1))
    # The frame: the bitmap's top-left pixel is at the plan's top-left corner.
    assert placed.blocked_at(-4.95, 3.95) and not placed.blocked_at(-4.85, 3.85)


def test_the_bitmap_is_cropped_to_its_solid_pixels(tmp_path: Path) -> None:
    room_png(tmp_path / "room.png", w=100, h=80, margin=7)
    assert read_stage_bitmap(tmp_path / "room.png").blocked.shape == (80, 100)
    w = load_stage_world(write_world(tmp_path, BASIC))
    # The 100 x 80 solid box, not the 114 x 94 image, fills the 10 x 8 m model.
    assert w._geometry()[2].blocked_at(-4.95, 3.95)


def test_read_stage_bitmap_rule(tmp_path: Path) -> None:
    # The first channel decides: <= 127 solid. A red pixel (255, 0, 0) is free (its red is
    # bright), a cyan one (0, 255, 255) solid; alpha is ignored.
    rgba = np.array([[[127, 255, 255, 0], [128, 0, 0, 255], [255, 0, 0, 255],
                      [0, 255, 255, 255]]], np.uint8)
    Image.fromarray(rgba).save(tmp_path / "c.png")
    np.testing.assert_array_equal(read_stage_bitmap(tmp_path / "c.png").blocked,
                                  [[True, False, False, True]])
    one = Image.fromarray(np.array([[0, 255, 255]], np.uint8)).convert("1")
    one.save(tmp_path / "b.png")  # a 1-bit bitmap, as autolab.png is
    np.testing.assert_array_equal(read_stage_bitmap(tmp_path / "b.png").blocked, [[True]])


def test_pose_origin_and_turn_of_the_floorplan(tmp_path: Path) -> None:
    body = BASIC.replace("pose [0 0 0 0]\n  bitmap", "pose [1 2 0 90]\n  origin [0.5 0 0 0]\n"
                         "  bitmap").replace("[ -4.0 -3.0 0 45.000 ]", "[1.5 2 0 0]")
    w = load_stage_world(write_world(tmp_path, body))
    # The centre: pose (1, 2) plus the origin (0.5, 0) turned by 90 deg: (1, 2.5); the 10 x 8
    # m plan turned by 90 deg covers 8 x 10 m.
    assert w.arena.bounds == pytest.approx((1 - 4, 2.5 - 5, 1 + 4, 2.5 + 5))
    placed = w._geometry()[2]
    assert placed.yaw_rad == pytest.approx(math.pi / 2)
    # The image's top-left pixel (the plan's top-left corner before the turn) is now at the
    # lower-left: (-3, -2.5) + (0.05, 0.05).
    assert placed.blocked_at(-2.95, -2.45)


def test_units(tmp_path: Path) -> None:
    body = ('unit_length "cm"\nunit_angle "radians"\n' + BASIC.replace(
        "[10.000 8.000 0.800]", "[1000 800 80]").replace("[ -4.0 -3.0 0 45.000 ]",
                                                          "[ -400 -300 0 0.5 ]"))
    w = load_stage_world(write_world(tmp_path, body))
    assert w.arena.bounds == pytest.approx((-5.0, -4.0, 5.0, 4.0))
    assert (w.start.x, w.start.y) == pytest.approx((-4.0, -3.0))
    assert w.start.heading == pytest.approx(math.degrees(0.5))


def test_robot_by_name_and_the_first_p2dx_by_default(tmp_path: Path) -> None:
    body = BASIC.replace('pioneer2dx\n(\n  name "r0"', 'model\n(\n  name "r0"')
    w = load_stage_world(write_world(tmp_path, body))
    assert (w.start.x, w.start.y, w.start.heading) == (3.0, 2.0, -90.0)  # r1: the first P2DX
    w = load_stage_world(tmp_path / "t.world", robot="r0")
    assert (w.start.x, w.start.y) == (-4.0, -3.0)
    assert any("not a Pioneer 2 DX" in s for s in w.ignored)
    with pytest.raises(WorldError, match=r"--robot: no model named 'r9' \(named: 'room', 'r0', "
                                         r"'r1'\)"):
        load_stage_world(tmp_path / "t.world", robot="r9")


def test_fancypioneer2dx_is_a_pioneer(tmp_path: Path) -> None:
    body = BASIC.replace('pioneer2dx\n(\n  name "r0"', 'define rob fancypioneer2dx ( )\n'
                         'define redrob rob( color "red" )\nredrob\n(\n  name "r0"')
    w = load_stage_world(write_world(tmp_path, body))
    assert (w.start.x, w.start.y) == (-4.0, -3.0)


def test_no_pioneer_needs_a_start(tmp_path: Path) -> None:
    body = BASIC.split("pioneer2dx\n(")[0]
    p = write_world(tmp_path, body)
    with pytest.raises(WorldError, match=r"start: no Pioneer 2 DX model .*give --start X Y "
                                         r"HEADING or --robot NAME"):
        load_stage_world(p)
    w = load_stage_world(p, start=(1.0, 1.0, 180.0), goal=(-3.0, -2.0))
    assert (w.start.heading, w.goal.x, w.goal.y) == (180.0, -3.0, -2.0)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('bitmap "room.png"', ""), r"floorplan\.bitmap: the floorplan \(line "
                                                   r"6\) has no bitmap"),
    (lambda t: t.replace('bitmap "room.png"', 'bitmap "none.png"'),
     r"map\.file: .*none\.png: no such file"),
    (lambda t: t.replace("size [10.000 8.000 0.800]", ""), r"floorplan\.size: .*has no size"),
    (lambda t: t.replace("size [10.000 8.000 0.800]", "size [10 -8 1]"),
     r"floorplan\.size: expected a size > 0"),
    (lambda t: t.replace("[ -4.0 -3.0 0 45.000 ]", "[ -4 -3 45 ]"),
     r"pioneer2dx\.pose: expected \[x y z a\] \(Stage 4\), got 3 values \(line 16"),
    (lambda t: t.replace("[ -4.0 -3.0 0 45.000 ]", '[ -4 "a" 0 45 ]'),
     r"pioneer2dx\.pose: expected \[x y z a\], got 'a'"),
    (lambda t: t.replace("floorplan\n", "model\n"), r"floorplan: no floorplan model"),
    (lambda t: t.replace("[ -4.0 -3.0 0 45.000 ]", "[ -4.9 -3 0 45 ]"),
     r"start: the robot's footprint at \(-4\.9, -3\.0\) overlaps"),
    (lambda t: 'unit_length "feet"\n' + t, r"unit_length: expected one of m, cm, mm"),
])
def test_bad_stage_worlds_get_one_message(tmp_path: Path, edit, message: str) -> None:
    p = write_world(tmp_path, edit(BASIC))
    with pytest.raises(WorldError, match=message):
        load_stage_world(p)


def test_png_that_is_not_an_image(tmp_path: Path) -> None:
    write_world(tmp_path, BASIC)
    (tmp_path / "room.png").write_text("not a png")
    with pytest.raises(WorldError, match=r"map\.file: .*room\.png: not an image"):
        load_stage_world(tmp_path / "t.world")


def test_default_goal_is_the_farthest_by_path(tmp_path: Path) -> None:
    """A U: the start at the bottom of the left arm; the point farthest by path lies at the
    bottom of the right arm, though the top of the left arm is as far as the crow flies."""
    img = np.full((100, 100), 255, np.uint8)  # 10 x 10 m at 0.1 m
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[20:, 48:52] = 0  # a wall up from the floor, leaving the top 2 m open
    Image.fromarray(img).save(tmp_path / "room.png")
    body = BASIC.replace("size [10.000 8.000 0.800]", "size [10 10 1]").replace(
        "[ -4.0 -3.0 0 45.000 ]", "[ -4 -4 0 0 ]")
    data, _, _ = stage_world(write_world(tmp_path, body))
    gx, gy = data["goal"]["x"], data["goal"]["y"]
    assert gx > 0.5 and gy < -3.0, (gx, gy)
    # The time limit: four times the path's driving time plus a minute, at least 300 s.
    assert data["limits"]["max_time"] >= 300


def test_ignored_is_listed_once(tmp_path: Path, capsys) -> None:
    w = load_stage_world(write_world(tmp_path, BASIC))
    assert w.ignored == ("settings resolution", "models window, pioneer2dx",
                         "the robot's (a Pioneer 2 DX) ctrl (robosim simulates its own P2DX "
                         "and 16-sonar ring)")
    assert main(["run", str(tmp_path / "t.world"), "--goal", "3", "2",
                 "--controller", "planner"]) == 0
    out = capsys.readouterr().out
    assert out.count("ignored") == 1 and "models window, pioneer2dx" in out


def test_cli_start_goal_and_json(tmp_path: Path, capsys) -> None:
    p = write_world(tmp_path, BASIC)
    assert main(["run", str(p), "--start", "-3", "-2", "0", "--goal", "3", "2", "--json",
                 "--controller", "planner"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["collisions"] == 0
    assert "models window, pioneer2dx x2" in out["ignored"]


def test_cli_bad_input_exits_2(tmp_path: Path, capsys) -> None:
    p = write_world(tmp_path, BASIC.replace('"room.png"', '"none.png"'))
    assert main(["run", str(p)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.png" in err[0]
    y = tmp_path / "w.yaml"
    y.write_text("name: y\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n")
    assert main(["run", str(y), "--robot", "r0"]) == EXIT_BAD_INPUT
    assert "--robot NAME: only for Stage world files" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", str(y), "--goal", "1", "nan"])


def test_start_and_goal_override_a_yaml_world_too(tmp_path: Path) -> None:
    from robosim.world.loading import load_world as lw

    y = tmp_path / "w.yaml"
    y.write_text("name: y\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n")
    w = lw(y).with_overrides(start=(2.0, 1.5, 90.0), goal=(3.0, 3.0))
    assert w.start_pose[:2] == (2.0, 1.5) and w.goal_xy == (3.0, 3.0)


def test_load_world_reads_a_stage_file(tmp_path: Path) -> None:
    assert load_world(write_world(tmp_path, BASIC)).start.heading == 45.0


# ------------------------------------------------------------------------------------ shared set


def test_simple_world(shared_datasets: Path) -> None:
    w = load_stage_world(shared_datasets / "stage" / "worlds" / "simple.world")
    assert w.arena.bounds == pytest.approx((-8.0, -8.0, 8.0, 8.0))
    assert (w.start.x, w.start.y, w.start.heading) == (-6.946, -6.947, 45.0)
    assert "the robot's (a Pioneer 2 DX) localization" in "; ".join(w.ignored)


@pytest.mark.parametrize(("name", "robot", "start"), [
    ("everything.world", None, (-10.071, 3.186, -2.333)),  # trickedoutpioneer -> pioneer2dx
    ("uoa_robotics_lab.world", None, (0.0, 0.0, 0.0)),  # autorob -> fancypioneer2dx
    ("benchmark/cave.world", None, (-5.285, 4.915, 150.459)),  # redrob -> rob -> fancy...
    ("everything.world", "p3", (-6.492, 2.156, 160.219)),
])
def test_shared_worlds_find_their_pioneer(shared_datasets: Path, name: str, robot: str | None,
                                          start: tuple[float, float, float]) -> None:
    w = load_stage_world(shared_datasets / "stage" / "worlds" / name, robot=robot)
    assert (w.start.x, w.start.y, w.start.heading) == start


def test_uoa_lab_is_cropped_to_its_walls(shared_datasets: Path) -> None:
    """uoa_robotics_lab.png has a white margin (rows 22-1239, columns 30-534 of 1262 x 566 are
    its walls' box): Stage stretches that box, not the image, to the lab's 6.27 x 15.7 m."""
    w = load_stage_world(shared_datasets / "stage" / "worlds" / "uoa_robotics_lab.world")
    placed = w._geometry()[2]
    assert placed.blocked.shape == (1218, 505)
    assert placed.cell_w_m == pytest.approx(6.27 / 505)
    assert placed.cell_h_m == pytest.approx(15.7 / 1218)


def test_autolab_needs_a_start_and_lists_its_missing_include(shared_datasets: Path) -> None:
    p = shared_datasets / "stage" / "worlds" / "autolab.world"
    with pytest.raises(WorldError, match="no Pioneer 2 DX model"):
        load_stage_world(p)
    w = load_stage_world(p, start=(-8.0, -8.0, 0.0))
    assert w.ignored[0] == "include 'hokuyo.inc' (from chatterbox.inc): not found, skipped"


def test_hospital_loads_in_under_5_s(shared_datasets: Path) -> None:
    p = shared_datasets / "stage" / "worlds" / "benchmark" / "hospital.world"
    load_stage_world(p, start=(-59.0, -15.0, 0.0))  # compiles and caches the kernels first
    t0 = time.perf_counter()
    w = load_stage_world(p, start=(-59.0, -15.0, 0.0))
    elapsed = time.perf_counter() - t0
    assert w.arena.bounds == pytest.approx((-70.0, -29.5, 70.0, 30.5))
    assert w._geometry()[2].blocked.shape == (1188, 3116)  # cropped by one row and column
    assert elapsed < 5.0, f"{elapsed:.2f} s"


# ------------------------------------------------------------------------------------ large maps


def test_indexed_clearance_equals_the_full_scan() -> None:
    """Physics measures the footprint's clearance through a bucket index from 512 capsules on:
    the same value as over every capsule, near walls and far from them."""
    from robosim import pioneer
    from robosim.sim import physics
    from robosim.world.maps import occupancy_capsules

    rng = np.random.default_rng(3)
    occ = rng.random((60, 80)) < 0.04
    caps = occupancy_capsules(occ, cell_size_m=0.25)
    assert len(caps) >= physics.INDEX_MIN_CAPSULES
    body = np.ascontiguousarray(pioneer.FOOTPRINT_M)
    p = physics.Physics(caps, start_pose=(-30.0, -30.0, 0.0))  # outside the map: no contact
    ix = p._index
    assert ix is not None
    for x, y, th in np.column_stack([rng.uniform(-5, 25, 300), rng.uniform(-5, 20, 300),
                                     rng.uniform(-3, 3, 300)]):
        full = physics._footprint_clearance(body, x, y, th, pioneer.FOOTPRINT_RADIUS_M,
                                            caps.a, caps.b, caps.radius)
        fast = physics._footprint_clearance_indexed(
            body, x, y, th, pioneer.FOOTPRINT_RADIUS_M, caps.a, caps.b, caps.radius, ix.x0_m,
            ix.y0_m, ix.bucket_m, ix.nx, ix.ny, ix.starts, ix.items)
        assert fast == full
