"""BARN (Benchmark for Autonomous Robot Navigation) static worlds as robosim world dicts.

The data set (``shared/datasets/barn/barn_dev_250.npz``, see its README) holds 30 x 30 occupancy
grids of 0.15 m cells, 1 = a cylinder of radius 0.075 m at the cell centre, and a reference path
per world. In BARN's (Gazebo) frame obstacle cell (r, c) is at x = -4.425 + 0.15 r,
y = 5.175 + 0.15 c; rows 0 and 29 are the side walls. Behind the field a containment U of
cylinders (x = -4.425 and x = -0.075 for y in [0.075, 5.025], and a back wall along y = 0.075)
closes the start area. The robot starts at (-2.25, 3.0) heading +y (90 deg) and must reach
(-2.25, 13.0) within 1 m, without collision, in under 100 s.

robosim's frame has its origin at the lower left, so ``barn_world_dict`` shifts BARN x by
``shift_x_m`` (+5.5 m by default: BARN x in [-4.5, 0] -> [1.0, 5.5]); y is unchanged.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robosim.errors import BarnError

__all__ = [
    "BARN_TOP_SPEED_M_S",
    "CELL_M",
    "GOAL_TOLERANCE_M",
    "GOAL_XY_M",
    "GRID_SHAPE",
    "MAX_TIME_S",
    "POST_RADIUS_M",
    "START_POSE",
    "BarnSet",
    "barn_score",
    "barn_world_dict",
    "cell_center_barn",
    "containment_centers_barn",
    "load_barn",
]

#: Side of a grid cell, metres.
CELL_M: float = 0.15
#: Radius of every cylinder (obstacle and containment), metres.
POST_RADIUS_M: float = 0.075
#: (rows, cols) of each BARN grid.
GRID_SHAPE: tuple[int, int] = (30, 30)
#: BARN-frame centre of cell (0, 0), metres: x along rows, y along columns.
_X0_M: float = -4.425
_Y0_M: float = 5.175
#: Containment U in the BARN frame, metres: side walls at these x, y from _CONT_Y0 to _CONT_Y1.
_CONT_X_M: tuple[float, float] = (-4.425, -0.075)
_CONT_Y0_M: float = 0.075
_CONT_Y1_M: float = 5.025
#: Start (x m, y m, heading deg) and goal (x m, y m) in the BARN frame.
START_POSE: tuple[float, float, float] = (-2.25, 3.0, 90.0)
GOAL_XY_M: tuple[float, float] = (-2.25, 13.0)
GOAL_TOLERANCE_M: float = 1.0
MAX_TIME_S: float = 100.0
#: BARN's top speed for the optimal time (its Jackal), m/s. A run of another robot may use
#: that robot's own top speed instead; say which in the results.
BARN_TOP_SPEED_M_S: float = 2.0

_ROUND = 9  # decimals kept in world-dict coordinates (removes 0.15 * r float noise)


@dataclass(frozen=True)
class BarnSet:
    """The BARN worlds of one ``.npz``.

    ``grids (n, 30, 30)`` bool (True = cylinder), ``world_ids (n,)`` the worlds' BARN numbers,
    ``paths (p, 2)`` (row, col) cells and ``path_offsets (n + 1,)``: world i's reference path is
    ``paths[path_offsets[i]:path_offsets[i + 1]]``."""

    grids: np.ndarray
    world_ids: np.ndarray
    paths: np.ndarray
    path_offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.world_ids)

    def _check(self, i: int) -> int:
        n = len(self)
        if not isinstance(i, (int, np.integer)) or isinstance(i, bool):
            raise TypeError(f"BARN set index must be an int, got {type(i).__name__}")
        if not -n <= i < n:
            raise IndexError(f"BARN set index {i} out of range for {n} worlds")
        return int(i) % n

    def index_of(self, world_id: int) -> int:
        """Index in this set of the BARN world numbered ``world_id``; ``BarnError`` if absent."""
        hits = np.flatnonzero(self.world_ids == int(world_id))
        if len(hits) == 0:
            raise BarnError(
                f"BARN world {world_id} is not in this set ({len(self)} worlds, ids "
                f"{int(self.world_ids.min())}..{int(self.world_ids.max())} with gaps)"
            )
        return int(hits[0])

    def world_id(self, i: int) -> int:
        """BARN number of the i-th world."""
        return int(self.world_ids[self._check(i)])

    def grid(self, i: int) -> np.ndarray:
        """Occupancy of the i-th world, ``(30, 30)`` bool, ``[r, c]`` as in the data set."""
        return self.grids[self._check(i)]

    def path(self, i: int) -> np.ndarray:
        """Reference path of the i-th world, ``(n, 2)`` (row, col) cells."""
        i = self._check(i)
        return self.paths[self.path_offsets[i] : self.path_offsets[i + 1]]

    def reference_path_length_m(self, i: int, *, include_start_goal: bool = False) -> float:
        """Length of the i-th world's reference path, metres: the sum of the straight steps
        between its consecutive cells (diagonal = 0.15 sqrt 2 m, a repeated cell = 0).

        With ``include_start_goal`` the legs from the start to the first cell's centre and from
        the last cell's centre to the goal are added, as BARN's own scorer does. (That scorer
        places path cells at x = -4.575 + 0.15 r, y = 5.075 + 0.15 c, not at the cylinder
        centres used here, so its two legs, and only they, come out slightly different.)"""
        cells = self.path(i).astype(np.float64)
        length = float(np.sum(np.hypot(*np.diff(cells, axis=0).T))) * CELL_M
        if include_start_goal and len(cells):
            first = cell_center_barn(int(cells[0, 0]), int(cells[0, 1]))
            last = cell_center_barn(int(cells[-1, 0]), int(cells[-1, 1]))
            length += math.dist(START_POSE[:2], first) + math.dist(last, GOAL_XY_M)
        return length

    def optimal_time_s(self, i: int, top_speed_m_s: float) -> float:
        """``t_opt`` of the i-th world, seconds: reference path length / ``top_speed_m_s``
        (m/s; BARN uses ``BARN_TOP_SPEED_M_S``)."""
        if not (math.isfinite(top_speed_m_s) and top_speed_m_s > 0.0):
            raise ValueError(f"top_speed_m_s must be > 0, got {top_speed_m_s}")
        return self.reference_path_length_m(i) / top_speed_m_s


def load_barn(path: str | Path) -> BarnSet:
    """Load a BARN ``.npz`` (keys ``grids``, ``world_ids``, ``paths``, ``path_offsets``).
    Raises ``BarnError`` naming the file for a missing file, missing keys or bad shapes."""
    path = Path(path)
    if not path.exists():
        raise BarnError(f"{path}: no such file")
    from robosim.limits import LimitError, check_input_file, check_npz_unpacked

    try:
        check_input_file(path, "BARN npz")
        check_npz_unpacked(path, "BARN npz")
    except LimitError as exc:
        raise BarnError(str(exc)) from None
    try:
        data = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise BarnError(f"{path}: not a readable .npz archive ({exc})") from None
    if not hasattr(data, "files"):
        raise BarnError(f"{path}: expected an .npz archive, got a single array")
    with data:
        keys = ("grids", "world_ids", "paths", "path_offsets")
        missing = [k for k in keys if k not in data.files]
        if missing:
            raise BarnError(
                f"{path}: missing key(s) {', '.join(missing)} (has: {', '.join(data.files)})"
            )
        try:
            grids, ids, paths, offsets = (data[k] for k in keys)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise BarnError(f"{path}: not a readable .npz archive ({exc})") from None

    def bad(msg: str) -> BarnError:
        return BarnError(f"{path}: {msg}")

    if grids.ndim != 3 or grids.shape[1:] != GRID_SHAPE:
        raise bad(f"grids must have shape (n, 30, 30), got {grids.shape}")
    n = grids.shape[0]
    if n == 0:
        raise bad("no worlds (grids has shape (0, 30, 30))")
    if not (grids.dtype == np.bool_ or np.issubdtype(grids.dtype, np.number)):
        raise bad(f"grids must be numbers (0 free, else a post), got dtype {grids.dtype}")
    if np.issubdtype(grids.dtype, np.inexact) and not np.isfinite(grids).all():
        # NaN != 0 would turn every such cell into a post
        raise bad("grids holds NaN or infinite values (0 is free, any other number a post)")
    if ids.shape != (n,) or not np.issubdtype(ids.dtype, np.integer):
        raise bad(f"world_ids must be ({n},) integers, got {ids.shape} {ids.dtype}")
    if len(np.unique(ids)) != n:
        raise bad("world_ids has duplicates")
    if paths.ndim != 2 or paths.shape[1] != 2 or not np.issubdtype(paths.dtype, np.integer):
        raise bad(f"paths must be (p, 2) integers, got {paths.shape} {paths.dtype}")
    if offsets.shape != (n + 1,) or not np.issubdtype(offsets.dtype, np.integer):
        raise bad(f"path_offsets must be ({n + 1},) integers, got {offsets.shape}")
    if offsets[0] != 0 or offsets[-1] != len(paths) or np.any(np.diff(offsets) < 0):
        raise bad(f"path_offsets must rise from 0 to len(paths) = {len(paths)}")
    if len(paths) and (paths.min() < 0 or np.any(paths.max(axis=0) >= np.array(GRID_SHAPE))):
        raise bad("paths has cells outside the 30 x 30 grid")

    def frozen(a: np.ndarray, dtype: type) -> np.ndarray:
        a = np.ascontiguousarray(a, dtype=dtype)
        a.setflags(write=False)
        return a

    return BarnSet(
        grids=frozen(grids != 0, np.bool_),
        world_ids=frozen(ids, np.int64),
        paths=frozen(paths, np.int64),
        path_offsets=frozen(offsets, np.int64),
    )


def cell_center_barn(row: int, col: int) -> tuple[float, float]:
    """BARN-frame centre (x, y) of grid cell (row, col), metres."""
    return (_X0_M + CELL_M * row, _Y0_M + CELL_M * col)


def containment_centers_barn() -> np.ndarray:
    """BARN-frame centres ``(k, 2)`` of the containment U's cylinders, metres: two side walls
    (x = -4.425 and -0.075, y = 0.075 ... 5.025) and the back wall (y = 0.075), every 0.15 m,
    each cylinder once."""
    n_side = round((_CONT_Y1_M - _CONT_Y0_M) / CELL_M) + 1
    n_back = round((_CONT_X_M[1] - _CONT_X_M[0]) / CELL_M) + 1
    ys = _CONT_Y0_M + CELL_M * np.arange(n_side)
    xs = _CONT_X_M[0] + CELL_M * np.arange(n_back)
    pts = np.concatenate(
        [
            np.column_stack([np.full(n_side, _CONT_X_M[0]), ys]),
            np.column_stack([np.full(n_side, _CONT_X_M[1]), ys]),
            np.column_stack([xs[1:-1], np.full(n_back - 2, _CONT_Y0_M)]),  # corners are sides'
        ]
    )
    return pts


def barn_world_dict(barn: BarnSet, i: int, *, shift_x_m: float = 5.5) -> dict[str, Any]:
    """The i-th world of ``barn`` as a robosim world dict (the world-file schema).

    Every obstacle cell and containment cylinder becomes a ``circle`` wall of radius 0.075 m
    (coinciding centres once); BARN x is shifted by ``shift_x_m`` metres, y unchanged. Only
    the sections BARN defines are set (name, arena, start, goal, walls, seed, limits, grid);
    sensors and controllers keep robosim's defaults."""
    idx = barn._check(i)
    rows, cols = np.nonzero(barn.grids[idx])
    obstacles = np.column_stack([_X0_M + CELL_M * rows, _Y0_M + CELL_M * cols])
    centers = np.concatenate([obstacles.reshape(-1, 2), containment_centers_barn()])
    centers = np.round(centers + np.array([shift_x_m, 0.0]), _ROUND)
    walls: list[dict[str, Any]] = []
    seen: set[tuple[float, float]] = set()
    for x, y in centers.tolist():
        key = (round(x, 6), round(y, 6))
        if key in seen:
            continue
        seen.add(key)
        walls.append({"circle": {"center": [x, y], "radius": POST_RADIUS_M}})

    def sx(x: float) -> float:
        return round(x + shift_x_m, _ROUND)

    return {
        "name": f"BARN world {int(barn.world_ids[idx])}",
        "arena": {"width": 6.5, "height": 15.0, "border": False},
        "start": {"x": sx(START_POSE[0]), "y": START_POSE[1], "heading": START_POSE[2]},
        "goal": {"x": sx(GOAL_XY_M[0]), "y": GOAL_XY_M[1]},
        "walls": walls,
        "seed": 0,
        "limits": {"max_time": MAX_TIME_S, "dt": 0.1, "goal_tolerance": GOAL_TOLERANCE_M},
        "grid": {"cell_size": CELL_M},
    }


def barn_score(success: bool, time_s: float, t_opt_s: float) -> float:
    """BARN's score of one run: ``success * t_opt / clip(t, 2 t_opt, 8 t_opt)`` (times in
    seconds), in [0, 0.5]. A failed run scores 0 whatever its time."""
    if not (math.isfinite(t_opt_s) and t_opt_s > 0.0):
        raise ValueError(f"barn_score: t_opt_s must be > 0, got {t_opt_s}")
    if not success:
        return 0.0
    if not (math.isfinite(time_s) and time_s >= 0.0):
        raise ValueError(f"barn_score: time_s of a successful run must be >= 0, got {time_s}")
    return t_opt_s / min(max(time_s, 2.0 * t_opt_s), 8.0 * t_opt_s)
