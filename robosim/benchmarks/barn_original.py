"""BARN worlds read from the BARN Challenge's own layout: Gazebo world files and path files.

Layout (the samples in ``shared/datasets/barn/original/``)::

    FOLDER/world_files/world_N.world   Gazebo SDF 1.6 (XML), BARN world number N
    FOLDER/path_files/path_N.npy       its reference path, (k, 2) integer (row, col) cells

The BARN Challenge repository keeps the world files directly in ``jackal_helper/worlds/BARN/``
beside ``path_files/``, so a folder without a ``world_files/`` subfolder is searched for
``world_N.world`` itself: that folder of the repository can be read as it is.

Pose to cell
------------
Every obstacle is a static model ``unit_cylinder_K``: one link whose collision geometry is a
cylinder of radius 0.075 m, standing where the model's ``<pose>`` (x y z roll pitch yaw; metres,
radians, Gazebo's frame) puts it. Every post of a world lies on one lattice of 0.15 m pitch::

    row r = (x + 4.425) / 0.15        col c = (y - 5.175) / 0.15

(integers to within 1e-14 in every sample world and in all 300 worlds of the BARN repository
at commit bf5a226). The posts with 0 <= r <= 29 and 0 <= c <= 29 (x from -4.425 to -0.075 m,
y from 5.175 to 9.525 m) are the field: grid cell (r, c) holds a post iff such a pose maps to
it, so grid rows run along x and columns along y, as in the npz. The other 96 posts, c < 0
(y from 0.075 to 5.025 m), are the containment U behind the start: the side walls r = 0 and
r = 29 for c = -34 ... -1 and the back wall c = -34 (y = 0.075 m). They are the same in every
BARN world and robosim adds them itself (``barn.containment_centers_barn``), so they are
checked here, not stored. A pose more than ``POSE_TOL_M`` from a lattice point, or on a
lattice point that is neither a field cell nor a containment post, is refused.

(BARN's own scorer, ``run.py``, places path cells at x = -4.575 + 0.15 r, y = 5.075 + 0.15 c:
that is its path-length bookkeeping, not where the cylinders stand.)

Enclosed pockets
----------------
The npz's grids are the posts plus every free cell that no 8-connected chain of free cells
links to column 0 or column 29 (the field's two open ends): enclosed pockets are marked as
obstacles. Those exact grids result, cell for cell, for all 250 worlds of the npz from the
repository's world files; of the samples, world 1 has one such cell, (28, 19), and world 299
has eight. A pocket that no 8-connected chain reaches is fenced by posts that are 4-neighbours,
0.15 m apart, which touch, so closing it changes nothing a robot can reach or a sonar beam can
see, only the grid (and the obstacle density reported per world). ``load_barn_folder`` closes
pockets by default, so a folder gives exactly the npz's worlds; ``fill_enclosed=False`` gives
the posts alone.

The reference paths are the files' arrays unchanged (equal to the npz's for all 250 worlds). The
start, goal and limits are not in these files: they are BARN's constants
(``robosim.benchmarks.barn``).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections import deque
from pathlib import Path

import numpy as np

# robosim.benchmarks.barn is all this module needs of the package.
from robosim.benchmarks.barn import CELL_M, GRID_SHAPE, POST_RADIUS_M, BarnSet, load_barn
from robosim.errors import BarnError

__all__ = ["POSE_TOL_M", "X0_M", "Y0_M", "enclosed_cells", "load_barn_folder", "read_barn"]

#: Gazebo-frame centre of grid cell (0, 0), metres (x along rows, y along columns).
X0_M: float = -4.425
Y0_M: float = 5.175
#: Largest distance of a post's pose from its lattice point, metres. BARN's files print poses
#: to 1e-6 m; ten times that still leaves a re-saved file's float noise on its cell.
POSE_TOL_M: float = 1e-5
#: Lattice (row, col) of the containment U's 96 posts: side walls r = 0 and r = 29 for
#: c = -34 ... -1 (y = 0.075 ... 5.025 m) and the back wall c = -34 (y = 0.075 m) between them.
_CONT_BACK_COL = -34
_CONTAINMENT: frozenset[tuple[int, int]] = frozenset(
    {(r, c) for r in (0, GRID_SHAPE[0] - 1) for c in range(_CONT_BACK_COL, 0)}
    | {(r, _CONT_BACK_COL) for r in range(GRID_SHAPE[0])}
)
_POST_MODEL = re.compile(r"unit_cylinder(_[0-9]+)?")
_IGNORED_MODELS = frozenset({"ground_plane"})


def _numbered(folder: Path, stem: str, suffix: str) -> dict[int, Path]:
    """``{N: file}`` for the files ``{stem}_N{suffix}`` in ``folder``; a file that starts and
    ends so but has no plain world number (``world_01.world``, ``world_a.world``) is refused,
    because it would otherwise be silently left out."""
    pattern = re.compile(rf"{stem}_(0|[1-9][0-9]*){re.escape(suffix)}")
    out: dict[int, Path] = {}
    for f in sorted(folder.glob(f"{stem}_*{suffix}")):
        m = pattern.fullmatch(f.name)
        if m is None:
            raise BarnError(f"{f}: not named {stem}_N{suffix} with N a world number")
        out[int(m[1])] = f
    return out


def _pose(elem: ET.Element | None, where: str) -> tuple[float, ...]:
    """The six numbers of an SDF ``<pose>`` (x y z m, roll pitch yaw rad)."""
    if elem is None:
        raise BarnError(f"{where}: no <pose>")
    text = (elem.text or "").strip()
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise BarnError(f"{where}: <pose> {text!r} is not 6 finite numbers (x y z roll pitch yaw)")
    return values


def _read_posts(file: Path) -> list[tuple[str, float, float]]:
    """``(model name, x m, y m)`` of every post of one world file (SDF)."""
    try:
        root = ET.parse(file).getroot()
    except ET.ParseError as exc:
        raise BarnError(f"{file}: not well-formed XML ({exc})") from None
    except OSError as exc:
        raise BarnError(f"{file}: cannot be read ({exc.strerror or exc})") from None
    if root.tag != "sdf":
        raise BarnError(f"{file}: not an SDF world (root element <{root.tag}>, expected <sdf>)")
    worlds = root.findall("world")
    if len(worlds) != 1:
        raise BarnError(f"{file}: expected one <world> in <sdf>, found {len(worlds)}")
    world = worlds[0]
    # Gazebo applies a saved <state> over the models' poses when it loads a world; BARN's
    # files repeat each pose there. Were they to differ, which one the npz used is unknown.
    state = {m.get("name", ""): m.find("pose") for m in world.findall("state/model")}
    posts: list[tuple[str, float, float]] = []
    for model in world.findall("model"):
        name = model.get("name", "")
        if name in _IGNORED_MODELS:
            continue
        where = f"{file}: model {name!r}"
        if _POST_MODEL.fullmatch(name) is None:
            raise BarnError(f"{where} is not a BARN post (BARN worlds hold only ground_plane and "
                            "unit_cylinder_K models)")
        x, y, _z, roll, pitch, _yaw = _pose(model.find("pose"), where)
        if name in state:
            saved = _pose(state[name], f"{where} in <state>")
            if math.dist(saved[:2], (x, y)) > POSE_TOL_M:
                raise BarnError(f"{where}: <pose> puts it at ({x:.6f}, {y:.6f}) m but <state> "
                                f"at ({saved[0]:.6f}, {saved[1]:.6f}) m")
        if max(abs(roll), abs(pitch)) > 1e-9:
            raise BarnError(f"{where}: tilted (roll {roll}, pitch {pitch} rad); BARN's posts "
                            "stand upright")
        # The post's axis is the model's pose only if neither its link nor its collision is
        # offset; BARN's models never are, so an offset one is refused rather than guessed at.
        for offset in model.findall("link/pose") + model.findall("link/collision/pose"):
            if any(v != 0.0 for v in _pose(offset, f"{where} link/collision")):
                raise BarnError(f"{where}: its link or collision has a <pose> offset; BARN's "
                                "posts have none")
        radii = model.findall("link/collision/geometry/cylinder/radius")
        if not radii:
            raise BarnError(f"{where}: no collision cylinder")
        for r in radii:
            try:
                radius = float((r.text or "").strip())
            except ValueError:
                radius = math.nan
            if not abs(radius - POST_RADIUS_M) <= 1e-9:
                raise BarnError(f"{where}: cylinder radius {(r.text or '').strip()!r}, "
                                f"expected {POST_RADIUS_M} m")
        posts.append((name, x, y))
    return posts


def _grid_of_posts(file: Path, posts: list[tuple[str, float, float]]) -> np.ndarray:
    """The ``(30, 30)`` bool grid of the field's posts; checks that every pose falls on a cell
    or on the containment U and that the U is whole."""
    grid = np.zeros(GRID_SHAPE, dtype=np.bool_)
    containment: set[tuple[int, int]] = set()
    for name, x, y in posts:
        fr, fc = (x - X0_M) / CELL_M, (y - Y0_M) / CELL_M
        r, c = round(fr), round(fc)
        off_m = math.hypot(fr - r, fc - c) * CELL_M
        where = f"{file}: model {name!r} at (x, y) = ({x:.6f}, {y:.6f}) m"
        if off_m > POSE_TOL_M:
            raise BarnError(f"{where} does not fall on a cell: {off_m * 1e3:.3f} mm from the "
                            f"nearest cell centre (row {r}, col {c}; x = -4.425 + 0.15 row, "
                            "y = 5.175 + 0.15 col)")
        if 0 <= r < GRID_SHAPE[0] and 0 <= c < GRID_SHAPE[1]:
            grid[r, c] = True
        elif (r, c) in _CONTAINMENT:
            containment.add((r, c))
        else:
            raise BarnError(f"{where} does not fall on a cell: lattice point (row {r}, col {c}) "
                            "is outside the 30 x 30 grid and not a post of the containment U")
    missing = sorted(_CONTAINMENT - containment)
    if missing:
        r, c = missing[0]
        raise BarnError(f"{file}: the containment U lacks {len(missing)} of its "
                        f"{len(_CONTAINMENT)} posts, e.g. at (x, y) = "
                        f"({X0_M + CELL_M * r:.3f}, {Y0_M + CELL_M * c:.3f}) m")
    return grid


def enclosed_cells(grid: np.ndarray) -> np.ndarray:
    """The free cells of ``grid`` (``(rows, cols)`` bool, True = post) that no 8-connected chain
    of free cells links to the first or last column (the field's open ends), as a bool mask
    of the same shape. These are the pockets the npz marks as obstacles."""
    free = ~np.asarray(grid, dtype=np.bool_)
    n_rows, n_cols = free.shape
    reached = np.zeros_like(free)
    queue: deque[tuple[int, int]] = deque()
    for r in range(n_rows):
        for c in (0, n_cols - 1):
            if free[r, c] and not reached[r, c]:
                reached[r, c] = True
                queue.append((r, c))
    while queue:
        r, c = queue.popleft()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                a, b = r + dr, c + dc
                if 0 <= a < n_rows and 0 <= b < n_cols and free[a, b] and not reached[a, b]:
                    reached[a, b] = True
                    queue.append((a, b))
    return free & ~reached


def _read_path(file: Path) -> np.ndarray:
    """A reference path file: ``(k, 2)`` integer (row, col) cells of the grid, k >= 1."""
    try:
        arr = np.load(file, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise BarnError(f"{file}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive under a .npy name
        arr.close()
        raise BarnError(f"{file}: expected a .npy array, got an .npz archive")
    # An empty path would give t_opt = 0, which no score can use.
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) == 0 \
            or not np.issubdtype(arr.dtype, np.integer):
        raise BarnError(f"{file}: a reference path must be a (k, 2) integer array of (row, col) "
                        f"cells with k >= 1, got shape {arr.shape} {arr.dtype}")
    if arr.min() < 0 or np.any(arr.max(axis=0) >= np.array(GRID_SHAPE)):
        raise BarnError(f"{file}: reference path has cells outside the 30 x 30 grid")
    return arr


def _frozen(a: np.ndarray, dtype: type) -> np.ndarray:
    # The same dtypes, layout and read-only flag as robosim.benchmarks.barn.load_barn gives.
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


def load_barn_folder(path: str | Path, *, fill_enclosed: bool = True) -> BarnSet:
    """Load the BARN worlds of a folder in BARN's own layout (``world_files/world_N.world``,
    ``path_files/path_N.npy``; see the module's docstring), ordered by world number.

    The result equals what ``robosim.benchmarks.barn.load_barn`` gives from the npz for the same
    worlds, array for array. ``fill_enclosed=False`` leaves enclosed pockets free (the posts alone).
    Raises ``BarnError`` naming the file for a missing folder, no world files, a malformed SDF,
    a post off the cells, a bad path file, or world and path files whose numbers differ."""
    folder = Path(path)
    if not folder.exists():
        raise BarnError(f"{folder}: no such folder")
    if not folder.is_dir():
        raise BarnError(f"{folder}: not a folder")
    world_dir = folder / "world_files"
    if not world_dir.is_dir():
        world_dir = folder  # the BARN repository's own jackal_helper/worlds/BARN/
    worlds = _numbered(world_dir, "world", ".world")
    if not worlds:
        raise BarnError(f"{folder}: no world_N.world files (looked in {folder / 'world_files'} "
                        f"and {folder})")
    path_dir = folder / "path_files"
    if not path_dir.is_dir():
        raise BarnError(f"{path_dir}: no such folder (the reference paths path_N.npy)")
    paths = _numbered(path_dir, "path", ".npy")
    for n in sorted(set(worlds) ^ set(paths)):
        if n in worlds:
            raise BarnError(f"{worlds[n]}: no matching path file {path_dir / f'path_{n}.npy'}")
        raise BarnError(f"{paths[n]}: no matching world file {world_dir / f'world_{n}.world'}")

    ids = sorted(worlds)
    grids = []
    for n in ids:
        grid = _grid_of_posts(worlds[n], _read_posts(worlds[n]))
        if fill_enclosed:
            grid |= enclosed_cells(grid)
        grids.append(grid)
    cells = [_read_path(paths[n]) for n in ids]
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in cells])])
    return BarnSet(
        grids=_frozen(np.stack(grids), np.bool_),
        world_ids=_frozen(np.array(ids), np.int64),
        paths=_frozen(np.concatenate(cells), np.int64),
        path_offsets=_frozen(offsets, np.int64),
    )


def read_barn(path: str | Path) -> BarnSet:
    """A BARN set from either published form: a folder in BARN's own layout
    (:func:`load_barn_folder`) or this project's npz (:func:`robosim.benchmarks.barn.load_barn`);
    the same worlds give the same set."""
    p = Path(path)
    return load_barn_folder(p) if p.is_dir() else load_barn(p)
