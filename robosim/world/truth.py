"""The ground truth of a grid: which cells a wall occupies, which are free, which no sensor reaches.

For any grid (origin, cell size, shape) over a world's walls (its capsules), every cell gets one
of the codes of :mod:`robosim.evidence.metrics`:

- ``OCCUPIED``: a capsule overlaps the cell, i.e. some point of the closed cell lies strictly
  closer to a capsule's centre segment than its radius (a wall only touching the cell's edge
  does not count). Exact: the distance between a segment and a box, per capsule and cell;
- ``FREE``: not occupied, and reachable by a sensor (below);
- ``UNOBSERVABLE``: not occupied, and no sensor could reach it from anywhere the robot can stand.

Reachability is decided on a finer raster aligned with the grid, ``k x k`` pixels per cell
(pixel side ``cell_size / k`` at most ``resolution_m``, 10 cm by default):

1. a pixel is *blocked* when a capsule overlaps it (the same exact test as for cells), *free*
   otherwise;
2. the robot can *stand* at a pixel whose centre lies at least ``robot_radius_m`` from every
   capsule (by default the radius of the circle inscribed in the Pioneer's footprint, 0.18 m:
   wherever the robot stands, that circle is clear, so this over-estimates where it can be);
   the *reachable* pixels are the standable ones 4-connected to the start's pixel through
   standable pixels;
3. a free pixel is *observable* when a path of free pixels joins it to a reachable pixel whose
   length, in 8-neighbour steps (1 and sqrt 2 pixel sides, diagonal steps only between two free
   side neighbours) divided by :data:`CHAMFER_RATIO`, is at most the sensors' reach: their
   maximum range plus how far a sonar sits from the robot's centre (``sonar_offset_m``). The
   division makes that length never exceed the straight distance in open space, so a cell a
   sonar could see within its range is never called unobservable; a cell around corners may be
   called observable although no beam reaches it. ``max_range_m=None`` drops the range: then
   observable is "in the start's connected free space";
4. a free cell is ``FREE`` when one of its pixels is observable, else ``UNOBSERVABLE``.

So cells inside a closed box, inside a thick wall's outline, beyond the border, or farther from
everywhere the robot can stand than a sonar reaches, are unobservable. Gaps between walls
narrower than about two pixels count as closed. Lengths are metres.

Why here, in the world stage, and not in ``robosim.evidence``: the truth is a fact about the
world (its capsules, the robot's footprint, the sensors' reach); the evidence stage consumes only
the label array, so its metrics stay pure functions of masses and labels and never import world
geometry.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.evidence.metrics import FREE, OCCUPIED, UNOBSERVABLE
from robosim.geometry import Capsules

#: The finest pixel side of the reachability raster, metres. 10 cm: a gap between walls narrower
#: than about 20 cm counts as closed; 5 cm costs ten times longer (28 ms against 2.6 ms for a
#: paper scene, measured), the geodesic search dominating.
DEFAULT_RESOLUTION_M = 0.1
#: The raster is coarsened (fewer pixels per cell, down to one) to hold at most this many pixels.
MAX_PIXELS = 4_000_000
#: The largest ratio of an 8-neighbour (chamfer) path to the straight distance: 1 / cos(22.5°).
CHAMFER_RATIO = 1.0 / math.cos(math.pi / 8.0)


def _inscribed_radius_m(poly: np.ndarray) -> float:
    """Distance from the origin to the nearest edge of the convex polygon ``poly (k, 2)``."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.sum(-a * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * ab).T)))


#: Radius of the circle inscribed in the Pioneer's footprint about its centre, metres.
ROBOT_INSCRIBED_RADIUS_M = _inscribed_radius_m(pioneer.FOOTPRINT_M)
#: How far the farthest sonar sits from the robot's centre, metres.
SONAR_OFFSET_M = float(np.max(np.hypot(pioneer.SONAR_POSES[:, 0], pioneer.SONAR_POSES[:, 1])))


# --- compiled kernels ---------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _point_segment_d2(px, py, ax, ay, bx, by):
    """Squared distance from (px, py) to the segment a -> b."""
    dx, dy = bx - ax, by - ay
    l2 = dx * dx + dy * dy
    t = 0.0
    if l2 > 0.0:
        t = min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / l2))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return ex * ex + ey * ey


@njit(cache=True, inline="always")
def _point_box_d2(px, py, x0, y0, x1, y1):
    ex = max(x0 - px, 0.0, px - x1)
    ey = max(y0 - py, 0.0, py - y1)
    return ex * ex + ey * ey


@njit(cache=True)
def segment_box_d2(ax, ay, bx, by, x0, y0, x1, y1):
    """Squared distance (m^2) between the segment a -> b and the closed box [x0, x1] x [y0, y1]:
    0 when they meet (Liang-Barsky clipping), else the least distance from an end of the segment
    to the box or from a corner of the box to the segment (two disjoint convex polygons are
    nearest at a vertex of one)."""
    dx, dy = bx - ax, by - ay
    t0, t1 = 0.0, 1.0
    meets = True
    for p, q in ((-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)):
        if p == 0.0:
            if q < 0.0:
                meets = False
        elif p < 0.0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    if meets and t0 <= t1:
        return 0.0
    best = min(_point_box_d2(ax, ay, x0, y0, x1, y1), _point_box_d2(bx, by, x0, y0, x1, y1))
    for cx in (x0, x1):
        for cy in (y0, y1):
            best = min(best, _point_segment_d2(cx, cy, ax, ay, bx, by))
    return best


@njit(cache=True)
def _rasterise(out, a, b, rad, margin, centres, x_min, y_min, cs, ny, nx):
    """Set ``out[i, j]`` where a capsule of radius ``rad[k] + margin`` lies strictly closer than
    that radius to the cell (i, j) (``centres``: to the cell's centre). Each capsule visits the
    cells of its bounding box, one cell wider on each side against rounding."""
    h = 0.5 * cs
    for k in range(rad.shape[0]):
        r = rad[k] + margin
        if not r > 0.0:
            continue
        ax, ay, bx, by = a[k, 0], a[k, 1], b[k, 0], b[k, 1]
        j0 = max(0, int(math.floor((min(ax, bx) - r - x_min) / cs)) - 1)
        j1 = min(nx - 1, int(math.floor((max(ax, bx) + r - x_min) / cs)) + 1)
        i0 = max(0, int(math.floor((min(ay, by) - r - y_min) / cs)) - 1)
        i1 = min(ny - 1, int(math.floor((max(ay, by) + r - y_min) / cs)) + 1)
        r2 = r * r
        for i in range(i0, i1 + 1):
            y0 = y_min + i * cs
            for j in range(j0, j1 + 1):
                if out[i, j]:
                    continue
                x0 = x_min + j * cs
                if centres:
                    d2 = _point_segment_d2(x0 + h, y0 + h, ax, ay, bx, by)
                else:
                    d2 = segment_box_d2(ax, ay, bx, by, x0, y0, x0 + cs, y0 + cs)
                if d2 < r2:
                    out[i, j] = True


@njit(cache=True)
def _flood4(ok, seed_i, seed_j, out):
    """Set ``out`` on the pixels of ``ok`` 4-connected to (seed_i, seed_j) through ``ok``."""
    ny, nx = ok.shape
    stack = np.empty(ny * nx, dtype=np.int64)
    top = 0
    if ok[seed_i, seed_j]:
        out[seed_i, seed_j] = True
        stack[0] = seed_i * nx + seed_j
        top = 1
    while top > 0:
        top -= 1
        i, j = divmod(stack[top], nx)
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            u, v = i + di, j + dj
            if 0 <= u < ny and 0 <= v < nx and ok[u, v] and not out[u, v]:
                out[u, v] = True
                stack[top] = u * nx + v
                top += 1


@njit(cache=True)
def _geodesic(free, sources, limit, dist):
    """Into ``dist``: the 8-neighbour path length (pixel sides) through ``free`` pixels from the
    nearest ``sources`` pixel, where at most ``limit``; inf elsewhere (Dijkstra). A diagonal step
    needs both side neighbours free, so a path never slips between two blocked pixels."""
    ny, nx = free.shape
    dist[:] = np.inf
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for i in range(ny):
        for j in range(nx):
            if sources[i, j]:
                dist[i, j] = 0.0
                heap.append((0.0, np.int64(i * nx + j)))
    diag = math.sqrt(2.0)
    while len(heap) > 0:
        d, idx = heapq.heappop(heap)
        i, j = divmod(idx, nx)
        if d > dist[i, j]:
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if di == 0 and dj == 0:
                    continue
                u, v = i + di, j + dj
                if not (0 <= u < ny and 0 <= v < nx) or not free[u, v]:
                    continue
                step = 1.0
                if di != 0 and dj != 0:
                    if not (free[i + di, j] and free[i, j + dj]):
                        continue
                    step = diag
                nd = d + step
                if nd <= limit and nd < dist[u, v]:
                    dist[u, v] = nd
                    heapq.heappush(heap, (nd, np.int64(u * nx + v)))


# --- the truth ----------------------------------------------------------------------------------


def _caps_arrays(caps: Capsules) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if len(caps) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    return caps.a, caps.b, caps.radius


def occupied_cells(caps: Capsules, *, shape: tuple[int, int], x_min_m: float, y_min_m: float,
                   cell_size_m: float) -> np.ndarray:
    """``(ny, nx)`` bool: the cells (rows along +y from ``y_min_m``, columns along +x from
    ``x_min_m``, side ``cell_size_m``) that a capsule overlaps (see the module's docstring)."""
    ny, nx = (int(v) for v in shape)
    if not (math.isfinite(cell_size_m) and cell_size_m > 0.0):
        raise ValueError(f"cell_size_m: must be a finite number > 0, got {cell_size_m}")
    out = np.zeros((ny, nx), dtype=np.bool_)
    a, b, r = _caps_arrays(caps)
    _rasterise(out, a, b, r, 0.0, False, float(x_min_m), float(y_min_m), float(cell_size_m),
               ny, nx)
    return out


def pixels_per_cell(*, shape: tuple[int, int], cell_size_m: float,
                    resolution_m: float = DEFAULT_RESOLUTION_M, max_pixels: int = MAX_PIXELS
                    ) -> int:
    """``k``, the reachability raster's pixels along a cell's side: the fewest that make a pixel
    no wider than ``resolution_m``, fewer where the raster would hold more than ``max_pixels``
    (at least 1)."""
    k = max(1, math.ceil(cell_size_m / resolution_m - 1e-9))
    cells = max(1, shape[0] * shape[1])
    return max(1, min(k, math.isqrt(max(1, max_pixels // cells))))


def ground_truth(
    caps: Capsules,
    *,
    shape: tuple[int, int],
    x_min_m: float,
    y_min_m: float,
    cell_size_m: float,
    start_xy_m: tuple[float, float],
    max_range_m: float | None = None,
    resolution_m: float = DEFAULT_RESOLUTION_M,
    robot_radius_m: float = ROBOT_INSCRIBED_RADIUS_M,
    sonar_offset_m: float = SONAR_OFFSET_M,
    max_pixels: int = MAX_PIXELS,
) -> np.ndarray:
    """The truth ``(ny, nx)`` int8 of every cell: ``FREE``, ``OCCUPIED`` or ``UNOBSERVABLE``
    (codes of :mod:`robosim.evidence.metrics`), as the module's docstring defines them, for a
    robot starting at ``start_xy_m`` whose sonars see out to ``max_range_m`` (None: no range
    limit) from at most ``sonar_offset_m`` off its centre."""
    ny, nx = (int(v) for v in shape)
    cs = float(cell_size_m)
    occupied = occupied_cells(caps, shape=(ny, nx), x_min_m=x_min_m, y_min_m=y_min_m,
                              cell_size_m=cs)
    k = pixels_per_cell(shape=(ny, nx), cell_size_m=cs, resolution_m=resolution_m,
                        max_pixels=max_pixels)
    ps = cs / k
    py, px = ny * k, nx * k
    a, b, r = _caps_arrays(caps)
    blocked = np.zeros((py, px), dtype=np.bool_)
    _rasterise(blocked, a, b, r, 0.0, False, float(x_min_m), float(y_min_m), ps, py, px)
    free = ~blocked
    near = np.zeros((py, px), dtype=np.bool_)
    _rasterise(near, a, b, r, float(robot_radius_m), True, float(x_min_m), float(y_min_m), ps,
               py, px)
    standable = free & ~near
    si, sj = _start_pixel(standable, free, start_xy_m, x_min_m, y_min_m, ps, robot_radius_m)
    reachable = np.zeros((py, px), dtype=np.bool_)
    if si >= 0 and standable[si, sj]:
        _flood4(standable, si, sj, reachable)
    elif si >= 0:
        reachable[si, sj] = True  # the robot stands at its start, whatever the raster says
    if max_range_m is None:
        observable = np.zeros((py, px), dtype=np.bool_)
        if si >= 0:
            _flood4(free, si, sj, observable)
    else:
        limit_px = CHAMFER_RATIO * (float(max_range_m) + float(sonar_offset_m)) / ps
        dist = np.empty((py, px))
        _geodesic(free, reachable, limit_px, dist)
        observable = np.isfinite(dist)
    seen = observable.reshape(ny, k, nx, k).any(axis=(1, 3))
    truth = np.full((ny, nx), UNOBSERVABLE, dtype=np.int8)
    truth[seen] = FREE
    truth[occupied] = OCCUPIED
    return truth


def _start_pixel(standable: np.ndarray, free: np.ndarray, start_xy_m: tuple[float, float],
                 x_min_m: float, y_min_m: float, ps: float, search_m: float
                 ) -> tuple[int, int]:
    """The pixel the reachable region grows from: the start's own pixel if the robot can stand
    there, else the nearest standable pixel within ``search_m`` (the start's pixel centre may
    sit nearer a wall than the start), else the start's pixel if free; (-1, -1) if none."""
    py, px = standable.shape
    sx, sy = start_xy_m
    i = int(math.floor((sy - y_min_m) / ps))
    j = int(math.floor((sx - x_min_m) / ps))
    if not (0 <= i < py and 0 <= j < px):
        return -1, -1
    if standable[i, j]:
        return i, j
    w = max(1, math.ceil(search_m / ps))
    i0, i1, j0, j1 = max(0, i - w), min(py, i + w + 1), max(0, j - w), min(px, j + w + 1)
    ii, jj = np.nonzero(standable[i0:i1, j0:j1])
    if len(ii):
        cy = y_min_m + (ii + i0 + 0.5) * ps
        cx = x_min_m + (jj + j0 + 0.5) * ps
        best = int(np.argmin(np.hypot(cx - sx, cy - sy)))
        return int(ii[best] + i0), int(jj[best] + j0)
    return (i, j) if free[i, j] else (-1, -1)


def world_truth(world, *, shape: tuple[int, int] | None = None, x_min_m: float = 0.0,
                y_min_m: float = 0.0, cell_size_m: float | None = None,
                max_range: bool = True, **kwargs) -> np.ndarray:
    """:func:`ground_truth` of a :class:`~robosim.world.schema.World` (its capsules, its start,
    its sonars' maximum range unless ``max_range`` is false) over a grid: by default the one
    the world's run maps (the arena from the origin, its grid cell: ``grid.cell_size`` or the
    controller's default)."""
    cs = float(cell_size_m if cell_size_m is not None else world.grid_cell_m)
    if shape is None:
        shape = (max(1, math.ceil(world.arena.height / cs - 1e-9)),
                 max(1, math.ceil(world.arena.width / cs - 1e-9)))
    return ground_truth(world.capsules(), shape=shape, x_min_m=x_min_m, y_min_m=y_min_m,
                        cell_size_m=cs, start_xy_m=world.start_pose[:2],
                        max_range_m=world.sonar.max_range if max_range else None, **kwargs)


def grid_truth(world, grid) -> np.ndarray:
    """:func:`world_truth` over the cells of ``grid`` (an EvidenceGrid)."""
    return world_truth(world, shape=grid.shape, x_min_m=grid.x_min_m, y_min_m=grid.y_min_m,
                       cell_size_m=grid.cell_size_m)
