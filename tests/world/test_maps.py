"""Occupancy maps: readers, their error messages, outlines as capsules, Moving AI scenarios."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from robosim.geometry import Capsules
from robosim.world.maps import (
    MAP_FORMATS,
    MapError,
    MovingAIProblem,
    cell_center_world,
    occupancy_capsules,
    read_map,
    read_scen,
)

DATASETS = Path(__file__).resolve().parents[2].parent / "shared" / "datasets"
MOVINGAI = DATASETS / "movingai"
needs_datasets = pytest.mark.skipif(
    not MOVINGAI.is_dir(), reason="needs ../shared/datasets (absent in a fresh clone)"
)
SHARED_MAPS = ["empty-32-32", "maze-32-32-4", "random-32-32-10", "room-32-32-4"]


def write_map(
    tmp_path: Path,
    rows: list[str],
    *,
    height: int | None = None,
    width: int | None = None,
    name: str = "m.map",
) -> Path:
    h = len(rows) if height is None else height
    w = (len(rows[0]) if rows else 0) if width is None else width
    p = tmp_path / name
    p.write_text(f"type octile\nheight {h}\nwidth {w}\nmap\n" + "".join(r + "\n" for r in rows))
    return p


def segments(caps: Capsules) -> set[frozenset[tuple[float, float]]]:
    """Capsules as a set of undirected segments with rounded endpoints."""
    return {
        frozenset({tuple(np.round(a, 9).tolist()), tuple(np.round(b, 9).tolist())})
        for a, b in zip(caps.a, caps.b, strict=True)
    }


def seg(p: tuple[float, float], q: tuple[float, float]) -> frozenset[tuple[float, float]]:
    return frozenset({(float(p[0]), float(p[1])), (float(q[0]), float(q[1]))})


# ------------------------------------------------------------------------------------------
# Readers


def test_registry_has_every_format() -> None:
    assert set(MAP_FORMATS) == {"movingai", "npy", "ros", "stage"}


def test_read_movingai(tmp_path: Path) -> None:
    p = write_map(tmp_path, ["..@", "GTS", "OW."])
    occ = read_map(p)
    assert occ.dtype == np.bool_
    np.testing.assert_array_equal(
        occ, [[False, False, True], [False, True, False], [True, True, False]]
    )
    np.testing.assert_array_equal(read_map(p, fmt="movingai"), occ)


def test_read_movingai_tolerates_crlf_and_trailing_blank_lines(tmp_path: Path) -> None:
    p = tmp_path / "crlf.map"
    p.write_bytes(b"type octile\r\nheight 2\r\nwidth 2\r\nmap\r\n@.\r\n.@\r\n\r\n")
    np.testing.assert_array_equal(read_map(p), [[True, False], [False, True]])


def test_read_npy(tmp_path: Path) -> None:
    p = tmp_path / "m.npy"
    np.save(p, np.array([[0, 2], [1, 0]], dtype=np.int16))
    np.testing.assert_array_equal(read_map(p), [[False, True], [True, False]])
    np.save(p, np.array([[True, False]]))
    np.testing.assert_array_equal(read_map(p, fmt="npy"), [[True, False]])


def test_unknown_format_lists_known_ones(tmp_path: Path) -> None:
    p = write_map(tmp_path, ["."])
    with pytest.raises(MapError,
                       match=r"unknown map format 'png'; known formats: movingai, npy, ros, stage"):
        read_map(p, fmt="png")
    q = tmp_path / "m.tif"
    q.write_text("x")
    with pytest.raises(MapError, match=r"m\.tif.*extension '\.tif'.*movingai, npy, ros, stage"):
        read_map(q)


def test_missing_file(tmp_path: Path) -> None:
    for name in ("nope.map", "nope.npy"):
        with pytest.raises(MapError, match=rf"{name}: no such file"):
            read_map(tmp_path / name)


def test_ragged_rows_message(tmp_path: Path) -> None:
    rows = ["." * 32] * 32
    rows[2] = "." * 31
    p = write_map(tmp_path, rows)
    with pytest.raises(MapError) as err:
        read_map(p)
    assert str(err.value) == f"{p}: line 7: row 3 has 31 cells, expected 32"


def test_unknown_character_names_line_and_column(tmp_path: Path) -> None:
    p = write_map(tmp_path, ["....", "..x.", "...."])
    with pytest.raises(MapError) as err:
        read_map(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: line 6, column 3: unknown character 'x'")
    assert "free: . G S" in msg and "blocked: @ O T W" in msg


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"empty file"),
        ("type octile\nheight 2\nwidth 2\n@@\n@@\n", r"line 4: bad header line '@@'"),
        ("type octile\nheight 2\nwidth 2\n", r"no 'map' line"),
        ("type octile\nwidth 2\nmap\n@@\n@@\n", r"header is missing 'height'"),
        ("type octile\nheight two\nwidth 2\nmap\n@@\n@@\n", r"line 2: height must be an integer"),
        ("type quad\nheight 2\nwidth 2\nmap\n@@\n@@\n", r"type 'quad' is not supported"),
        ("type octile\nheight 2\nheight 2\nwidth 2\nmap\n", r"line 3: header key 'height' given"),
        ("type octile\nheight 3\nwidth 2\nmap\n@@\n@@\n", r"height 3 but the map has 2 rows"),
        ("type octile\nheight 1\nwidth 2\nmap\n@@\n@@\n", r"height 1 but the map has 2 rows"),
        ("type octile\nheight 0\nwidth 0\nmap\n", r"empty map"),
    ],
)
def test_bad_header(tmp_path: Path, text: str, pattern: str) -> None:
    p = tmp_path / "bad.map"
    p.write_text(text)
    with pytest.raises(MapError, match=pattern) as err:
        read_map(p)
    assert str(err.value).startswith(str(p))


def test_npy_errors(tmp_path: Path) -> None:
    p = tmp_path / "m.npy"
    np.save(p, np.zeros((2, 3, 4), dtype=np.uint8))
    with pytest.raises(MapError, match=r"m\.npy: expected a 2-D array, got shape \(2, 3, 4\)"):
        read_map(p)
    np.save(p, np.zeros(5, dtype=bool))
    with pytest.raises(MapError, match=r"expected a 2-D array, got shape \(5,\)"):
        read_map(p)
    np.save(p, np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(MapError, match=r"bool or integer array, got dtype float32"):
        read_map(p)
    np.save(p, np.zeros((0, 4), dtype=bool))
    with pytest.raises(MapError, match=r"empty map"):
        read_map(p)
    np.save(p, np.array([[{"a": 1}]], dtype=object), allow_pickle=True)
    with pytest.raises(MapError, match=r"not a readable \.npy"):
        read_map(p)
    p.write_text("not numpy at all")
    with pytest.raises(MapError, match=r"not a readable \.npy"):
        read_map(p)


# ------------------------------------------------------------------------------------------
# Outlines


def test_single_cell_is_its_square() -> None:
    caps = occupancy_capsules(np.array([[True]]), cell_size_m=2.0, origin_m=(1.0, 1.0))
    assert len(caps) == 4
    assert segments(caps) == {
        seg((1, 1), (3, 1)),
        seg((3, 1), (3, 3)),
        seg((3, 3), (1, 3)),
        seg((1, 3), (1, 1)),
    }
    np.testing.assert_array_equal(caps.radius, 0.01)


def test_single_cell_inside_a_map_world_coordinates() -> None:
    occ = np.zeros((3, 4), dtype=bool)
    occ[0, 2] = True  # top row, third column
    caps = occupancy_capsules(occ, cell_size_m=0.5, origin_m=(10.0, -1.0), radius_m=0.02)
    # x in [10 + 2*0.5, 10 + 3*0.5] = [11, 11.5]; y in [-1 + 2*0.5, -1 + 3*0.5] = [0, 0.5]
    assert segments(caps) == {
        seg((11, 0), (11.5, 0)),
        seg((11.5, 0), (11.5, 0.5)),
        seg((11.5, 0.5), (11, 0.5)),
        seg((11, 0.5), (11, 0)),
    }
    np.testing.assert_array_equal(caps.radius, 0.02)
    x, y = cell_center_world(0, 2, height=3, cell_size_m=0.5, origin_m=(10.0, -1.0))
    assert (x, y) == (11.25, 0.25)


def test_two_adjacent_cells_merge_top_and_bottom() -> None:
    caps = occupancy_capsules(np.array([[True, True]]), cell_size_m=1.0)
    assert segments(caps) == {
        seg((0, 0), (2, 0)),
        seg((0, 1), (2, 1)),
        seg((0, 0), (0, 1)),
        seg((2, 0), (2, 1)),
    }


def test_l_shape_gives_six_segments() -> None:
    occ = np.array([[1, 0], [1, 1]], dtype=bool)  # top-left, bottom-left, bottom-right
    caps = occupancy_capsules(occ, cell_size_m=1.0)
    assert segments(caps) == {
        seg((0, 0), (2, 0)),  # bottom
        seg((2, 0), (2, 1)),  # right of the foot
        seg((2, 1), (1, 1)),  # top of the foot
        seg((1, 1), (1, 2)),  # right of the upright
        seg((1, 2), (0, 2)),  # top
        seg((0, 2), (0, 0)),  # left
    }


def test_long_wall_is_one_segment_per_face() -> None:
    occ = np.zeros((5, 14), dtype=bool)
    occ[2, 2:12] = True
    assert len(occupancy_capsules(occ, cell_size_m=1.0)) == 4
    occ[:, :] = False
    occ[:, 3] = True  # a full-height column touching the map's top and bottom
    assert len(occupancy_capsules(occ, cell_size_m=1.0)) == 4


def test_empty_and_full_maps() -> None:
    assert len(occupancy_capsules(np.zeros((4, 6), dtype=bool), cell_size_m=1.0)) == 0
    caps = occupancy_capsules(np.ones((4, 6), dtype=bool), cell_size_m=1.0)
    assert segments(caps) == {
        seg((0, 0), (6, 0)),
        seg((6, 0), (6, 4)),
        seg((6, 4), (0, 4)),
        seg((0, 4), (0, 0)),
    }


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="2-D"):
        occupancy_capsules(np.zeros(3, dtype=bool), cell_size_m=1.0)
    with pytest.raises(ValueError, match="cell_size_m"):
        occupancy_capsules(np.zeros((2, 2), dtype=bool), cell_size_m=0.0)
    with pytest.raises(ValueError, match="radius_m"):
        occupancy_capsules(np.zeros((2, 2), dtype=bool), cell_size_m=1.0, radius_m=-1.0)


def _blocked(occ: np.ndarray, row: int, col: int) -> bool:
    h, w = occ.shape
    return 0 <= row < h and 0 <= col < w and bool(occ[row, col])


def check_outline(occ: np.ndarray, caps: Capsules, c: float, origin: tuple[float, float]) -> None:
    """Every unit edge of every capsule borders exactly one blocked cell (on the capsule's left);
    no unit edge is covered twice; all blocked/free edges are covered; runs are maximal."""
    h, w = occ.shape
    ox, oy = origin
    covered: set[tuple[str, int, int]] = set()
    for a, b in zip(caps.a, caps.b, strict=True):
        d = b - a
        length = float(np.hypot(*d))
        n = round(length / c)
        assert n >= 1 and abs(n * c - length) < 1e-9
        assert d[0] == 0.0 or d[1] == 0.0, "segments are axis-aligned"
        u = d / length
        left = np.array([-u[1], u[0]])
        for k in range(n):
            mid = a + (k + 0.5) * c * u
            sides = []
            for p in (mid + 0.5 * c * left, mid - 0.5 * c * left):
                col = int(np.floor((p[0] - ox) / c))
                row = h - 1 - int(np.floor((p[1] - oy) / c))
                sides.append(_blocked(occ, row, col))
            assert sides == [True, False], f"edge at {mid} borders {sides} (left, right)"
            if d[1] == 0.0:  # horizontal: line index from the top, column
                key = ("h", h - round((mid[1] - oy) / c), int(np.floor((mid[0] - ox) / c)))
            else:
                key = ("v", round((mid[0] - ox) / c), h - 1 - int(np.floor((mid[1] - oy) / c)))
            assert key not in covered, f"unit edge {key} covered twice"
            covered.add(key)
    pad = np.pad(occ, 1)
    n_edges = int(np.count_nonzero(pad[1:, 1:-1] != pad[:-1, 1:-1])) + int(
        np.count_nonzero(pad[1:-1, 1:] != pad[1:-1, :-1])
    )
    assert len(covered) == n_edges
    # Maximal: no capsule ends where another with the same direction begins.
    starts = {
        (tuple(np.round(a, 9)), tuple(np.sign(b - a))) for a, b in zip(caps.a, caps.b, strict=True)
    }
    for a, b in zip(caps.a, caps.b, strict=True):
        assert (tuple(np.round(b, 9)), tuple(np.sign(b - a))) not in starts


def test_outline_property_on_random_maps() -> None:
    rng = np.random.default_rng(20240601)
    for shape, p in [((17, 23), 0.3), ((9, 9), 0.6), ((1, 12), 0.5), ((12, 1), 0.5)]:
        occ = rng.random(shape) < p
        origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
        c = 0.25
        caps = occupancy_capsules(occ, cell_size_m=c, origin_m=origin)
        check_outline(occ, caps, c, origin)


def test_large_map_is_fast() -> None:
    occ = np.random.default_rng(7).random((512, 512)) < 0.3
    occupancy_capsules(occ, cell_size_m=1.0)  # warm up
    t0 = time.process_time()  # CPU seconds, not wall: the machine may be shared
    caps = occupancy_capsules(occ, cell_size_m=1.0)
    assert time.process_time() - t0 < 0.5
    assert len(caps) > 0


# ------------------------------------------------------------------------------------------
# The shared Moving AI maps


@needs_datasets
@pytest.mark.parametrize("name", SHARED_MAPS)
def test_shared_maps_load(name: str) -> None:
    occ = read_map(MOVINGAI / "maps" / f"{name}.map")
    assert occ.shape == (32, 32)
    t0 = time.process_time()  # CPU seconds, not wall: the machine may be shared
    caps = occupancy_capsules(occ, cell_size_m=1.0)
    assert time.process_time() - t0 < 0.05
    check_outline(occ, caps, 1.0, (0.0, 0.0))
    if name == "empty-32-32":
        assert not occ.any() and len(caps) == 0
    else:
        assert occ.any()


@needs_datasets
def test_maze_outline_is_merged() -> None:
    occ = read_map(MOVINGAI / "maps" / "maze-32-32-4.map")
    caps = occupancy_capsules(occ, cell_size_m=1.0)
    blocked_cell_edges = 4 * int(occ.sum())
    assert len(caps) < blocked_cell_edges / 5, (len(caps), blocked_cell_edges)


@needs_datasets
def test_shared_scenarios() -> None:
    scen = sorted((MOVINGAI / "scen").glob("*.scen"))
    assert scen
    for path in scen:
        problems = read_scen(path)
        assert problems
        maps = {p.map_name for p in problems}
        assert len(maps) == 1
        occ = read_map(MOVINGAI / "maps" / maps.pop())
        for p in problems:
            assert (p.height, p.width) == occ.shape
            assert not occ[p.start_row, p.start_col], (path.name, p)
            assert not occ[p.goal_row, p.goal_col], (path.name, p)
            assert p.optimal_length >= 0.0
    deep = read_scen(MOVINGAI / "scen" / "maze-32-32-4-deep.scen")
    assert len(deep) == 90
    assert deep[0] == MovingAIProblem(14, "maze-32-32-4.map", 32, 32, 25, 8, 31, 18, 57.3137085)


# ------------------------------------------------------------------------------------------
# Scenarios


def write_scen(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.scen"
    p.write_text(text)
    return p


def test_read_scen(tmp_path: Path) -> None:
    p = write_scen(
        tmp_path,
        "version 1\n3\tm.map\t8\t6\t1\t2\t7\t5\t9.5\n\n0 m.map 8 6 0 0 0 0 0\n",
    )
    assert read_scen(p) == [
        MovingAIProblem(3, "m.map", 8, 6, 1, 2, 7, 5, 9.5),
        MovingAIProblem(0, "m.map", 8, 6, 0, 0, 0, 0, 0.0),
    ]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"empty file, expected 'version 1'"),
        ("version 2\n", r"line 1: bad version line 'version 2'"),
        ("1\tm.map\t8\t6\t1\t2\t7\t5\t9.5\n", r"line 1: bad version line"),
        ("version 1\n3\tm.map\t8\t6\t1\t2\t7\t5\n", r"line 2: expected 9 tab-separated .*got 8"),
        ("version 1\n\n3\tm.map\t8\t6\tx\t2\t7\t5\t1\n", r"line 3: start_x must be an integer"),
        ("version 1\n3\tm.map\t8\t6\t1\t2\t7\t5\tfar\n", r"line 2: optimal_length must be a"),
        ("version 1\n3\tm.map\t8\t6\t8\t2\t7\t5\t1\n", r"line 2: start \(8, 2\) lies outside"),
    ],
)
def test_read_scen_errors(tmp_path: Path, text: str, pattern: str) -> None:
    p = write_scen(tmp_path, text)
    with pytest.raises(MapError, match=pattern) as err:
        read_scen(p)
    assert str(err.value).startswith(str(p))


def test_read_scen_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MapError, match=r"x\.scen: no such file"):
        read_scen(tmp_path / "x.scen")


def test_cell_center_world_matches_outline() -> None:
    occ = np.zeros((5, 7), dtype=bool)
    occ[4, 6] = True  # bottom-right cell
    caps = occupancy_capsules(occ, cell_size_m=0.8, origin_m=(-2.0, 3.0))
    x, y = cell_center_world(4, 6, height=5, cell_size_m=0.8, origin_m=(-2.0, 3.0))
    x0, y0, x1, y1 = caps.bounds()
    r = 0.01
    assert x == pytest.approx((x0 + x1) / 2) and y == pytest.approx((y0 + y1) / 2)
    assert x1 - r == pytest.approx(-2.0 + 7 * 0.8) and y0 + r == pytest.approx(3.0)
