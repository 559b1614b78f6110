"""ROS map_server maps: the YAML and its image read as map_server reads them, placed in a world
at their origin, cleaned (unknown cells, speckles), and the messages of bad maps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from robosim.cli import main
from robosim.errors import EXIT_BAD_INPUT, MapError, WorldError
from robosim.world import load_world, world_from_dict
from robosim.world.maps import (
    MapData,
    PlacedMap,
    occupancy_capsules,
    place_map,
    read_map,
    read_map_data,
    remove_speckles,
)
from robosim.world.ros import occupancy_classes, read_ros_map

YAML = ("image: {image}\nresolution: {res}\norigin: {origin}\nnegate: {negate}\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def ros_map(tmp_path: Path, pixels: np.ndarray, *, name: str = "building", res: float = 0.1,
            origin: str = "[0.0, 0.0, 0.0]", negate: int = 0, extra: str = "",
            image_name: str | None = None) -> Path:
    """A map_server map in ``tmp_path``: ``pixels`` (uint8, grey or with channels) saved as
    PGM (grey) or PNG, and its YAML; returns the YAML's path."""
    image_name = image_name or (f"{name}.pgm" if pixels.ndim == 2 else f"{name}.png")
    Image.fromarray(pixels).save(tmp_path / image_name)
    y = tmp_path / f"{name}.yaml"
    y.write_text(YAML.format(image=image_name, res=res, origin=origin, negate=negate) + extra)
    return y


def room_pixels(h: int = 20, w: int = 30) -> np.ndarray:
    """A room: black walls (0) round a free floor (254, map_saver's free grey)."""
    img = np.full((h, w), 254, np.uint8)
    img[0, :] = img[-1, :] = 0
    img[:, 0] = img[:, -1] = 0
    return img


# ------------------------------------------------------------------------------------ reading


def test_trinary_classes_as_map_server(tmp_path: Path) -> None:
    # 0 black, 254 free, 205 map_saver's unknown grey (p = 0.19608 > 0.196), 100 (p = 0.608:
    # between the thresholds), 89 (p = 0.651 > 0.65).
    img = np.array([[0, 254, 205, 100, 89]], np.uint8)
    data = read_ros_map(ros_map(tmp_path, img))
    np.testing.assert_array_equal(data.blocked, [[True, False, False, False, True]])
    np.testing.assert_array_equal(data.unknown, [[False, False, True, True, False]])
    assert data.cell_size_m == 0.1 and data.origin_m == (0.0, 0.0) and data.yaw_rad == 0.0


def test_negate_inverts_the_shade(tmp_path: Path) -> None:
    img = np.array([[0, 255]], np.uint8)
    data = read_ros_map(ros_map(tmp_path, img, negate=1))
    np.testing.assert_array_equal(data.blocked, [[False, True]])


def test_row_zero_is_the_top_and_the_origin_the_lower_left_corner(tmp_path: Path) -> None:
    img = np.full((3, 4), 254, np.uint8)
    img[0, 3] = 0  # the image's top-right pixel
    y = ros_map(tmp_path, img, res=0.5, origin="[-1.0, 2.0, 0.0]")
    data = read_map_data(y)  # by the .yaml extension
    assert data.blocked[0, 3] and data.blocked.sum() == 1
    placed = place_map(data)
    assert placed.bounds() == pytest.approx((-1.0, 2.0, 1.0, 3.5))
    assert placed.blocked_at(0.75, 3.25) and not placed.blocked_at(0.75, 2.25)


def test_trinary_averages_alpha_in_scale_leaves_it_out(tmp_path: Path) -> None:
    # Black and fully transparent: trinary's mean of (0, 0, 0, 0) is black (occupied); scale
    # averages the colour only (black, occupied too); a grey pixel half transparent:
    # trinary (128*3 + 128)/4 = 128 -> p = 0.498 (unknown); scale 128 -> p = 0.498 unknown.
    # White and transparent: trinary (255*3 + 0)/4 = 191 -> p = 0.25, unknown; scale: free.
    rgba = np.array([[[0, 0, 0, 0], [255, 255, 255, 0], [255, 255, 255, 255]]], np.uint8)
    y = ros_map(tmp_path, rgba)
    tri = read_ros_map(y)
    np.testing.assert_array_equal(tri.blocked, [[True, False, False]])
    np.testing.assert_array_equal(tri.unknown, [[False, True, False]])
    y.write_text(y.read_text() + "mode: scale\n")
    sc = read_ros_map(y)
    np.testing.assert_array_equal(sc.blocked, [[True, False, False]])
    assert sc.unknown is None


def test_raw_mode_reads_percent(tmp_path: Path) -> None:
    # raw: the shade is the occupancy in percent; > 100 (255 = ROS's -1) is unknown.
    img = np.array([[0, 19, 50, 66, 100, 255]], np.uint8)
    data = read_ros_map(ros_map(tmp_path, img, extra="mode: raw\n"))
    np.testing.assert_array_equal(data.blocked, [[False, False, False, True, True, False]])
    np.testing.assert_array_equal(data.unknown, [[False, False, True, False, False, True]])


def test_occupancy_classes_of_an_rgb_image() -> None:
    colour = np.array([[[0, 0, 0], [255, 255, 255], [255, 0, 0]]], float)  # red: avg 85
    occ, unk = occupancy_classes(colour, None, negate=False, occupied_thresh=0.65,
                                 free_thresh=0.196, mode="trinary")
    np.testing.assert_array_equal(occ, [[True, False, True]])  # p(red) = 0.667
    assert not unk.any()


def test_read_map_counts_unknown_as_blocked(tmp_path: Path) -> None:
    img = np.array([[0, 254, 205]], np.uint8)
    np.testing.assert_array_equal(read_map(ros_map(tmp_path, img)), [[True, False, True]])


def test_absolute_image_path_and_yml(tmp_path: Path) -> None:
    Image.fromarray(room_pixels()).save(tmp_path / "abs.pgm")
    y = tmp_path / "sub" / "m.yml"
    y.parent.mkdir()
    y.write_text(YAML.format(image=tmp_path / "abs.pgm", res=0.05, origin="[0, 0, 0]",
                             negate="false"))
    assert read_map_data(y).blocked.shape == (20, 30)


# ------------------------------------------------------------------------------------ bad maps


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("negate: 0\n", ""), r"negate: required key missing"),
    (lambda t: t.replace("occupied_thresh", "occupied_threshold"),
     r"occupied_threshold: unknown map_server key; did you mean 'occupied_thresh'\?"),
    (lambda t: t + "colour: 1\n", r"colour: unknown map_server key; expected one of: image"),
    (lambda t: t.replace("building.pgm", "nowhere.pgm"), r"image: no such file: .*nowhere\.pgm"),
    (lambda t: t.replace("resolution: 0.1", "resolution: 0"), r"resolution: must be > 0"),
    (lambda t: t.replace("resolution: 0.1", "resolution: '0.1'"),
     r"resolution: expected a finite number, got '0.1'"),
    (lambda t: t.replace("[0.0, 0.0, 0.0]", "[0.0, 0.0]"), r"origin: expected \[x, y, yaw\]"),
    (lambda t: t.replace("negate: 0", "negate: 2"), r"negate: expected 0 or 1"),
    (lambda t: t.replace("free_thresh: 0.196", "free_thresh: 0.7"),
     r"free_thresh: must not exceed occupied_thresh \(0.65\)"),
    (lambda t: t.replace("occupied_thresh: 0.65", "occupied_thresh: 1.5"),
     r"occupied_thresh: must lie in \[0, 1\]"),
    (lambda t: t + "mode: ternary\n", r"mode: expected one of trinary, scale, raw"),
    (lambda t: "- a list\n", r"expected a mapping of map_server keys"),
    (lambda t: t + "image: again.pgm\n", r"duplicate key 'image'"),
    (lambda t: "image: [unclosed\n", r"line 2, column 1: invalid YAML"),
])
def test_bad_yaml_gets_one_message(tmp_path: Path, edit, message: str) -> None:
    y = ros_map(tmp_path, room_pixels())
    y.write_text(edit(y.read_text()))
    with pytest.raises(MapError, match=message):
        read_ros_map(y)


def test_an_image_that_is_not_one(tmp_path: Path) -> None:
    y = ros_map(tmp_path, room_pixels())
    (tmp_path / "building.pgm").write_text("P5 this is not a PGM\n")
    with pytest.raises(MapError, match=r"image: not an image Pillow can read|cannot read"):
        read_ros_map(y)


def test_missing_yaml(tmp_path: Path) -> None:
    with pytest.raises(MapError, match=r"nope\.yaml: no such file"):
        read_ros_map(tmp_path / "nope.yaml")


WORLD = "name: ros building\nstart: {x: 0.5, y: 0.5}\nmap: {file: building.yaml}\n"


def test_bad_map_is_the_world_loaders_message_and_exit_2(tmp_path: Path, capsys) -> None:
    y = ros_map(tmp_path, room_pixels())
    y.write_text(y.read_text().replace("negate: 0\n", ""))
    w = tmp_path / "w.yaml"
    w.write_text(WORLD)
    with pytest.raises(WorldError, match=r"w\.yaml: map\.file: .*building\.yaml: negate: "
                                         r"required key missing"):
        load_world(w)
    assert main(["run", str(w)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosim: error: ") and "negate" in err[0]


def test_a_map_yaml_run_as_a_world_says_what_it_is(tmp_path: Path) -> None:
    y = ros_map(tmp_path, room_pixels())
    with pytest.raises(WorldError, match=r"building\.yaml: a ROS map_server map, not a world "
                                         r"file: .*map: \{file: building\.yaml\}"):
        load_world(y)


# ------------------------------------------------------------------------------------ worlds


def test_world_places_the_map_at_its_origin_and_the_arena_round_it(tmp_path: Path) -> None:
    ros_map(tmp_path, room_pixels(), origin="[-1.0, -0.5, 0.0]")
    (tmp_path / "w.yaml").write_text(WORLD)
    w = load_world(tmp_path / "w.yaml")
    assert w.arena.origin == pytest.approx((-1.0, -0.5))
    assert (w.arena.width, w.arena.height) == pytest.approx((3.0, 2.0))
    x0, y0, x1, y1 = w.capsules().bounds()
    assert (x0, y0, x1, y1) == pytest.approx((-1.05, -0.55, 2.05, 1.55))  # the border's radius
    # The default goal is the arena's upper-right cell, wherever the arena lies.
    assert w.goal_xy == pytest.approx((2.0 - 0.4, 1.5 - 0.4))


def test_format_ros_names_the_reader_whatever_the_extension(tmp_path: Path) -> None:
    y = ros_map(tmp_path, room_pixels())
    y.rename(tmp_path / "building.cfg")
    data = {"name": "x", "start": {"x": 0.5, "y": 0.5},
            "map": {"file": "building.cfg", "format": "ros"}}
    assert world_from_dict(data, base_dir=tmp_path).arena.width == pytest.approx(3.0)


def test_world_keys_override_the_files_placement(tmp_path: Path) -> None:
    ros_map(tmp_path, room_pixels(), origin="[-1.0, -0.5, 0.0]")
    data = {"name": "x", "arena": {"width": 10, "height": 10}, "start": {"x": 1.0, "y": 1.0},
            "map": {"file": "building.yaml", "cell_size": 0.2, "origin": [2.0, 3.0]}}
    w = world_from_dict(data, base_dir=tmp_path)
    _, _, placed = w._geometry()
    assert placed.bounds() == pytest.approx((2.0, 3.0, 8.0, 7.0))


def test_yaw_turns_the_map_about_its_origin(tmp_path: Path) -> None:
    img = np.full((2, 4), 254, np.uint8)
    img[1, 0] = 0  # the lower-left pixel
    ros_map(tmp_path, img, res=1.0, origin=f"[5.0, 1.0, {math.pi / 2}]")
    data = {"name": "x", "arena": {"width": 10, "height": 10}, "start": {"x": 8.0, "y": 8.0},
            "map": {"file": "building.yaml"}}
    _, _, placed = world_from_dict(data, base_dir=tmp_path)._geometry()
    # Turned a quarter turn counter-clockwise about (5, 1): the 4 x 2 map covers x in [3, 5],
    # y in [1, 5], its lower-left pixel now at x in [4, 5], y in [1, 2].
    assert placed.bounds() == pytest.approx((3.0, 1.0, 5.0, 5.0))
    assert placed.blocked_at(4.5, 1.5) and not placed.blocked_at(3.5, 1.5)
    assert placed.cell_center(1, 0) == pytest.approx((4.5, 1.5))
    caps = placed.capsules()
    assert len(caps) == 4 and caps.bounds()[:2] == pytest.approx((4.0 - 0.01, 1.0 - 0.01))


def test_unknown_cells_are_solid_by_default_and_free_on_request(tmp_path: Path) -> None:
    img = room_pixels()
    img[5:10, 5:10] = 205  # unknown
    ros_map(tmp_path, img)
    base = {"name": "x", "start": {"x": 2.0, "y": 1.5}, "map": {"file": "building.yaml"}}
    solid = world_from_dict(base, base_dir=tmp_path)
    assert solid._geometry()[2].blocked_at(0.7, 1.3)
    free = world_from_dict({**base, "map": {"file": "building.yaml", "unknown": "free"}},
                           base_dir=tmp_path)
    assert not free._geometry()[2].blocked_at(0.7, 1.3)
    assert len(free.capsules()) == len(solid.capsules()) - 4


def test_speckles_go_by_default_and_the_key_tunes_it(tmp_path: Path) -> None:
    img = room_pixels(40, 40)
    img[10, 10] = 0  # a lone pixel: 0.0025 m² at 5 cm
    img[20:22, 20:22] = 0  # a 10 x 10 cm post: 0.01 m², kept by the default 0.01 m²
    img[30, 30] = 254
    ros_map(tmp_path, img, res=0.05)
    base = {"name": "x", "start": {"x": 1.0, "y": 0.5}, "map": {"file": "building.yaml"}}
    placed = world_from_dict(base, base_dir=tmp_path)._geometry()[2]
    assert not placed.blocked_at(0.525, 1.475)  # the lone pixel (row 10, col 10) is gone
    assert placed.blocked_at(1.025, 0.975)  # the post stays
    keep = world_from_dict({**base, "map": {"file": "building.yaml", "speckle": 0}},
                           base_dir=tmp_path)._geometry()[2]
    assert keep.blocked_at(0.525, 1.475)
    more = world_from_dict({**base, "map": {"file": "building.yaml", "speckle": 0.02}},
                           base_dir=tmp_path)._geometry()[2]
    assert not more.blocked_at(1.025, 0.975)


@pytest.mark.parametrize(("spec", "message"), [
    ({"unknown": "grey"}, r"map\.unknown: should be 'solid' or 'free'"),
    ({"speckle": -1}, r"map\.speckle: should be greater than or equal to 0"),
    ({"cell_size": 0.1, "size": [3, 2]}, r"map: give 'cell_size' or 'size', not both"),
    ({"yaw": "90"}, r"map\.yaw: should be a valid number"),
    ({"speckel": 0.1}, r"map\.speckel: unknown key; did you mean 'speckle'\?"),
])
def test_map_keys_are_validated(tmp_path: Path, spec: dict, message: str) -> None:
    ros_map(tmp_path, room_pixels())
    data = {"name": "x", "start": {"x": 0.5, "y": 0.5}, "map": {"file": "building.yaml", **spec}}
    with pytest.raises(WorldError, match=message):
        world_from_dict(data, base_dir=tmp_path)


def test_a_world_with_neither_arena_nor_map(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match=r"arena: required key missing"):
        world_from_dict({"name": "x", "start": {"x": 0.5, "y": 0.5}})


def test_a_missing_map_without_arena(tmp_path: Path) -> None:
    data = {"name": "x", "start": {"x": 0.5, "y": 0.5}, "map": {"file": "none.yaml"}}
    with pytest.raises(WorldError, match=r"map\.file: map file not found: .*none\.yaml"):
        world_from_dict(data, base_dir=tmp_path)


def test_run_a_ros_map_world(tmp_path: Path, capsys) -> None:
    ros_map(tmp_path, room_pixels(40, 60), res=0.1, origin="[-3.0, -2.0, 0.0]")
    w = tmp_path / "w.yaml"
    w.write_text("name: ros room\nstart: {x: -2.0, y: -1.0}\ngoal: {x: 2.0, y: 1.0}\n"
                 "map: {file: building.yaml}\nlimits: {max_time: 60}\n")
    assert main(["run", str(w), "--json"]) == 0
    import json

    out = json.loads(capsys.readouterr().out)
    assert out["success"] and out["collisions"] == 0


# ------------------------------------------------------------------------------------ helpers


def test_remove_speckles() -> None:
    occ = np.zeros((7, 7), bool)
    occ[1, 1] = True  # a lone cell
    occ[3:6, 3:6] = True  # a 3 x 3 block with a pinhole
    occ[4, 4] = False
    out = remove_speckles(occ, min_cells=2)
    assert not out[1, 1] and out[4, 4] and out[3:6, 3:6].all()
    # Diagonal neighbours are one component (8-connected).
    diag = np.eye(4, dtype=bool)
    np.testing.assert_array_equal(remove_speckles(diag, min_cells=4), diag)
    # A free pocket on the map's edge is not a pinhole: it opens onto the outside.
    edge = np.ones((3, 3), bool)
    edge[0, 1] = False
    np.testing.assert_array_equal(remove_speckles(edge, min_cells=2), edge)
    np.testing.assert_array_equal(remove_speckles(occ, min_cells=1), occ)


def test_non_square_cells() -> None:
    occ = np.array([[True, False]])
    caps = occupancy_capsules(occ, cell_size_m=0.5, cell_height_m=0.25, origin_m=(1.0, 2.0),
                              radius_m=0.0)
    assert caps.bounds() == pytest.approx((1.0, 2.0, 1.5, 2.25))
    placed = PlacedMap(occ, 0.5, 0.25, (1.0, 2.0))
    assert placed.size_m == (1.0, 0.25) and placed.blocked_at(1.2, 2.1)
    assert placed.cell_of(1.7, 2.1) == (0, 1) and placed.cell_of(3.0, 2.1) is None


def test_place_map_by_size_stretches_the_cells() -> None:
    placed = place_map(MapData(np.zeros((10, 20), bool)), size_m=(4.0, 1.0), origin_m=(-2, 0))
    assert (placed.cell_w_m, placed.cell_h_m) == pytest.approx((0.2, 0.1))
    assert placed.bounds() == pytest.approx((-2.0, 0.0, 2.0, 1.0))


def test_map_data_checks_its_arrays() -> None:
    with pytest.raises(ValueError, match="both blocked and unknown"):
        MapData(np.ones((2, 2), bool), unknown=np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="non-empty 2-D"):
        MapData(np.zeros((0, 3), bool))


def test_a_stage_bitmap_as_a_ros_map(tmp_path: Path, shared_datasets: Path) -> None:
    """The shared set's hospital section (a Stage bitmap) read through a map_server YAML: the
    same pixels as Stage reads them (black walls, white floor), at 40 m / 1086 px."""
    png = shared_datasets / "stage" / "worlds" / "bitmaps" / "hospital_section.png"
    y = tmp_path / "section.yaml"
    y.write_text(YAML.format(image=png, res=40.0 / 1086, origin="[-20, -9, 0]", negate=0))
    ros = read_ros_map(y)
    grey = np.asarray(Image.open(png).convert("L"))
    np.testing.assert_array_equal(ros.blocked, grey <= 127)
    assert ros.unknown is None
