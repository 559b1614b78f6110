"""BARN worlds: loading, world dicts (posts where the grid says), reference paths, the score."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from robosim.benchmarks.barn import (
    BARN_TOP_SPEED_M_S,
    BarnError,
    BarnSet,
    barn_score,
    barn_world_dict,
    containment_centers_barn,
    load_barn,
)

BARN_NPZ = (
    Path(__file__).resolve().parents[2].parent / "shared" / "datasets" / "barn" / "barn_dev_250.npz"
)
needs_barn = pytest.mark.skipif(
    not BARN_NPZ.is_file(), reason="needs ../shared/datasets/barn (absent in a fresh clone)"
)

#: The reference path of BARN world 1, (row, col), copied from the data set by hand.
WORLD_1_PATH = [
    (26, 0), (26, 0), (25, 0), (24, 0), (23, 1), (23, 2), (22, 3), (21, 4), (20, 5), (20, 6),
    (19, 7), (19, 8), (19, 9), (19, 10), (19, 11), (18, 12), (18, 13), (18, 14), (18, 15),
    (18, 16), (17, 17), (16, 18), (15, 19), (14, 20), (13, 20), (12, 20), (11, 21), (10, 22),
    (10, 23), (9, 24), (9, 25), (10, 26), (10, 27), (11, 28), (12, 29), (13, 29), (14, 29),
]  # fmt: skip


@pytest.fixture(scope="module")
def barn() -> BarnSet:
    if not BARN_NPZ.is_file():
        pytest.skip("needs ../shared/datasets/barn (absent in a fresh clone)")
    return load_barn(BARN_NPZ)


def centres(world: dict) -> list[tuple[float, float]]:
    return [(w["circle"]["center"][0], w["circle"]["center"][1]) for w in world["walls"]]


def key(x: float, y: float) -> tuple[float, float]:
    return (round(x, 6), round(y, 6))


# ------------------------------------------------------------------------------------------
# Loading


@needs_barn
def test_load(barn: BarnSet) -> None:
    assert len(barn) == 250
    assert barn.grids.shape == (250, 30, 30) and barn.grids.dtype == np.bool_
    assert barn.world_ids.shape == (250,)
    assert barn.index_of(1) == 0 and barn.world_id(0) == 1
    i = barn.index_of(268)
    assert barn.world_ids[i] == 268
    # Rows 0 and 29 are the side walls.
    assert barn.grids[:, 0, :].all() and barn.grids[:, 29, :].all()
    # Every reference path lies in free space and runs from column 0 to column 29.
    for k in range(len(barn)):
        p = barn.path(k)
        assert not barn.grid(k)[p[:, 0], p[:, 1]].any()
        assert p[0, 1] == 0 and p[-1, 1] == 29


@needs_barn
def test_index_of_absent_world(barn: BarnSet) -> None:
    with pytest.raises(BarnError, match="BARN world 6 is not in this set"):
        barn.index_of(6)
    with pytest.raises(IndexError):
        barn.path(250)


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(BarnError, match=r"nope\.npz: no such file"):
        load_barn(tmp_path / "nope.npz")


def _fake(n: int = 2) -> dict[str, np.ndarray]:
    grids = np.zeros((n, 30, 30), dtype=np.uint8)
    grids[:, [0, 29], :] = 1
    paths = np.array([[5, c] for c in range(30)] * n, dtype=np.int64)
    return {
        "grids": grids,
        "world_ids": np.arange(n, dtype=np.int64) + 10,
        "paths": paths,
        "path_offsets": np.arange(n + 1, dtype=np.int64) * 30,
    }


def test_load_fake_set(tmp_path: Path) -> None:
    p = tmp_path / "fake.npz"
    np.savez(p, **_fake())
    b = load_barn(p)
    assert len(b) == 2 and b.index_of(11) == 1
    assert b.reference_path_length_m(1) == pytest.approx(29 * 0.15)


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"paths": None}, r"missing key\(s\) paths"),
        ({"grids": np.zeros((2, 30, 29), np.uint8)}, r"grids must have shape \(n, 30, 30\)"),
        ({"world_ids": np.array([1, 1])}, r"world_ids has duplicates"),
        ({"world_ids": np.array([1, 2, 3])}, r"world_ids must be \(2,\) integers"),
        ({"paths": np.zeros((60, 3), np.int64)}, r"paths must be \(p, 2\) integers"),
        ({"path_offsets": np.array([0, 30])}, r"path_offsets must be \(3,\) integers"),
        ({"path_offsets": np.array([0, 40, 30])}, r"path_offsets must rise from 0"),
        ({"paths": np.full((60, 2), 30, np.int64)}, r"outside the 30 x 30 grid"),
    ],
)
def test_load_bad_contents(tmp_path: Path, change: dict, pattern: str) -> None:
    arrays = _fake()
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    with pytest.raises(BarnError, match=pattern) as err:
        load_barn(p)
    assert str(err.value).startswith(str(p))


def test_load_not_an_npz(tmp_path: Path) -> None:
    p = tmp_path / "one.npy"
    np.save(p, np.zeros(3))
    with pytest.raises(BarnError, match="expected an .npz archive"):
        load_barn(p)
    q = tmp_path / "junk.npz"
    q.write_text("junk")
    with pytest.raises(BarnError, match="not a readable .npz"):
        load_barn(q)


# ------------------------------------------------------------------------------------------
# World dicts


@needs_barn
@pytest.mark.parametrize("world_id", [1, 97, 268, 299])
def test_posts_where_the_grid_says(barn: BarnSet, world_id: int) -> None:
    i = barn.index_of(world_id)
    world = barn_world_dict(barn, i)
    got = [key(x, y) for x, y in centres(world)]
    assert len(got) == len(set(got)), "duplicate posts"
    rows, cols = np.nonzero(barn.grid(i))
    field = {
        key(-4.425 + 0.15 * r + 5.5, 5.175 + 0.15 * c) for r, c in zip(rows, cols, strict=True)
    }
    assert field <= set(got)
    # Everything else is the containment (field y >= 5.1, containment y <= 5.1).
    rest = set(got) - field
    assert all(y < 5.1 for _, y in rest) and all(y > 5.1 for _, y in field)
    assert len(rest) == 34 + 34 + 28
    assert {w["circle"]["radius"] for w in world["walls"]} == {0.075}
    # Spot checks: cell (r, c) -> circle centre, for the grid's first and last obstacle cell.
    r, c = rows[0], cols[0]
    assert key(1.075 + 0.15 * r, 5.175 + 0.15 * c) in got
    r, c = rows[-1], cols[-1]
    assert key(1.075 + 0.15 * r, 5.175 + 0.15 * c) in got


@needs_barn
def test_containment(barn: BarnSet) -> None:
    got = set(key(x, y) for x, y in centres(barn_world_dict(barn, 0)))
    ys = [0.075 + 0.15 * k for k in range(34)]
    assert ys[-1] == pytest.approx(5.025)
    for y in ys:
        assert key(-4.425 + 5.5, y) in got and key(-0.075 + 5.5, y) in got
    for k in range(30):
        assert key(-4.425 + 5.5 + 0.15 * k, 0.075) in got
    pts = containment_centers_barn()
    assert len(pts) == len({key(x, y) for x, y in pts}) == 96


@needs_barn
def test_world_dict_contents(barn: BarnSet) -> None:
    world = barn_world_dict(barn, barn.index_of(97))
    assert set(world) == {"name", "arena", "start", "goal", "walls", "seed", "limits", "grid"}
    assert world["name"] == "BARN world 97"
    assert world["arena"] == {"width": 6.5, "height": 15.0, "border": False}
    assert world["start"] == {"x": 3.25, "y": 3.0, "heading": 90.0}
    assert world["goal"] == {"x": 3.25, "y": 13.0}
    assert world["seed"] == 0
    assert world["limits"] == {"max_time": 100.0, "dt": 0.1, "goal_tolerance": 1.0}
    assert world["grid"] == {"cell_size": 0.15}
    xs, ys = zip(*centres(world), strict=True)
    assert 1.0 <= min(xs) - 0.075 + 1e-9 and max(xs) + 0.075 <= 5.5 + 1e-9
    assert 0.0 <= min(ys) - 0.075 + 1e-9 and max(ys) + 0.075 <= 15.0
    json.dumps(world)  # plain Python types only (no numpy scalars)
    assert all(type(v) is float for w in world["walls"] for v in w["circle"]["center"])


@needs_barn
def test_shift_is_applied_to_x_only(barn: BarnSet) -> None:
    a = barn_world_dict(barn, 3)
    b = barn_world_dict(barn, 3, shift_x_m=0.0)
    assert b["start"]["x"] == -2.25 and b["goal"]["x"] == -2.25
    for (xa, ya), (xb, yb) in zip(centres(a), centres(b), strict=True):
        assert xa == pytest.approx(xb + 5.5) and ya == yb


@needs_barn
def test_start_is_clear_of_every_post(barn: BarnSet) -> None:
    for i in range(len(barn)):
        world = barn_world_dict(barn, i)
        start = (world["start"]["x"], world["start"]["y"])
        d = min(math.dist(start, c) for c in centres(world)) - 0.075
        assert d >= 0.3, (barn.world_id(i), d)


@needs_barn
def test_world_dict_validates_if_the_schema_exists(barn: BarnSet) -> None:
    try:
        world_mod = importlib.import_module("robosim.world")
    except ImportError:
        pytest.skip("robosim.world is not written yet")
    if not hasattr(world_mod, "world_from_dict"):
        pytest.skip("robosim.world has no world_from_dict yet")
    for i in (0, len(barn) - 1):
        world_mod.world_from_dict(barn_world_dict(barn, i))


# ------------------------------------------------------------------------------------------
# Reference paths and the score


@needs_barn
def test_reference_path_length_by_hand(barn: BarnSet) -> None:
    i = barn.index_of(1)
    assert [tuple(p) for p in barn.path(i).tolist()] == WORLD_1_PATH
    # 36 steps: 1 repeated cell, 19 straight, 16 diagonal.
    expected = 0.15 * (19 + 16 * math.sqrt(2.0))
    assert barn.reference_path_length_m(i) == pytest.approx(expected, abs=1e-12)
    assert barn.optimal_time_s(i, BARN_TOP_SPEED_M_S) == pytest.approx(expected / 2.0)
    assert barn.optimal_time_s(i, 0.5) == pytest.approx(expected / 0.5)
    # With BARN's start and goal legs: start (-2.25, 3) -> cell (26, 0) at (-0.525, 5.175);
    # cell (14, 29) at (-2.325, 9.525) -> goal (-2.25, 13).
    legs = math.dist((-2.25, 3.0), (-0.525, 5.175)) + math.dist((-2.325, 9.525), (-2.25, 13.0))
    assert barn.reference_path_length_m(i, include_start_goal=True) == pytest.approx(
        expected + legs
    )


def test_score() -> None:
    t_opt = 7.0
    assert barn_score(True, t_opt, t_opt) == pytest.approx(0.5)
    assert barn_score(True, 0.0, t_opt) == pytest.approx(0.5)
    assert barn_score(True, 2 * t_opt, t_opt) == pytest.approx(0.5)
    assert barn_score(True, 4 * t_opt, t_opt) == pytest.approx(0.25)
    assert barn_score(True, 8 * t_opt, t_opt) == pytest.approx(0.125)
    assert barn_score(True, 1e6, t_opt) == pytest.approx(0.125)
    assert barn_score(False, t_opt, t_opt) == 0.0
    assert barn_score(False, math.inf, t_opt) == 0.0
    with pytest.raises(ValueError, match="t_opt_s"):
        barn_score(True, 1.0, 0.0)
    with pytest.raises(ValueError, match="time_s"):
        barn_score(True, math.nan, 1.0)


def _cli(*args: str, capsys) -> tuple[int, str]:
    """``robosim ARGS`` in this process: the status and stderr."""
    from robosim import cli

    try:
        code = cli.main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def test_runaway_counts_are_refused_at_once(tmp_path: Path, capsys, monkeypatch) -> None:
    from robosim.benchmarks.barn_bench import parse_worlds

    p = tmp_path / "fake.npz"
    np.savez(p, **_fake())
    code, err = _cli("bench", "barn", p, "--worlds", "0-99999999999", capsys=capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert ("--worlds: '0-99999999999': a range of 1e+11 world numbers; the limit is "
            "1,000,000, raise it with ROBOSIM_MAX_JOBS=N") in err
    # Counted before the file is read: a file that is not there is not the first complaint.
    code, err = _cli("bench", "barn", tmp_path / "none.npz", "--runs", "100000000",
                     capsys=capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "--runs: 1e+08 jobs; the limit is 1,000,000" in err
    # Within the bound, a range takes the numbers the file holds; the variable raises it.
    barn = load_barn(p)
    assert parse_worlds("0-999999", barn) == [0, 1]
    monkeypatch.setenv("ROBOSIM_MAX_JOBS", str(10**12))
    assert parse_worlds("0-99999999999", barn) == [0, 1]
