"""The planner's pure functions: obstacle growth, traversal cost, and the cost-to-go wavefront.

The evidence grid's decisions (empty, obstacle, unknown) become a traversal cost per cell
(:func:`traversal_cost`), and a Dijkstra wavefront from the goal (:func:`cost_to_go`) gives every
cell the cost of its cheapest path to the goal; :mod:`robosim.plan` steers on that field. The
compiled kernels that read the field along rays live here too.

Units: grid cells throughout (a step to a side neighbour through empty cells costs 1, a diagonal
step sqrt 2); the helpers ``*_cells_for`` turn metres into cells. Nothing here is compiled at
import; the numba kernels compile (or load from numba's cache) on first call.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN

__all__ = [
    "block_cells_for",
    "dijkstra",
    "field_at",
    "first_blocked",
    "inflate_blocked",
    "ray_fall",
    "cost_to_go",
    "disc_offsets",
    "inflate_cells_for",
    "traversal_cost",
]

_SQRT2 = math.sqrt(2.0)


# --- compiled kernels ---------------------------------------------------------------------------


@njit(cache=True)
def inflate_blocked(blocked, offsets):  # pragma: no cover - numba
    """``blocked (ny, nx)`` bool grown by the cell offsets ``(k, 2)`` (rows, cols)."""
    ny, nx = blocked.shape
    out = np.zeros((ny, nx), dtype=np.bool_)
    for r in range(ny):
        for c in range(nx):
            if not blocked[r, c]:
                continue
            for k in range(offsets.shape[0]):
                rr = r + offsets[k, 0]
                cc = c + offsets[k, 1]
                if 0 <= rr < ny and 0 <= cc < nx:
                    out[rr, cc] = True
    return out


@njit(cache=True)
def _heap_push(hd, hi, size, d, i):  # pragma: no cover - numba
    """Push (d, i) on the binary min-heap ``hd``/``hi`` of ``size`` items; returns the new size."""
    k = size
    hd[k] = d
    hi[k] = i
    while k > 0:
        parent = (k - 1) >> 1
        if hd[parent] <= hd[k]:
            break
        hd[parent], hd[k] = hd[k], hd[parent]
        hi[parent], hi[k] = hi[k], hi[parent]
        k = parent
    return size + 1


@njit(cache=True)
def _heap_pop(hd, hi, size):  # pragma: no cover - numba
    """Pop the smallest item of the heap; returns (d, i, new size)."""
    d, i = hd[0], hi[0]
    size -= 1
    hd[0] = hd[size]
    hi[0] = hi[size]
    k = 0
    while True:
        left = 2 * k + 1
        if left >= size:
            break
        small = left
        if left + 1 < size and hd[left + 1] < hd[left]:
            small = left + 1
        if hd[k] <= hd[small]:
            break
        hd[small], hd[k] = hd[k], hd[small]
        hi[small], hi[k] = hi[k], hi[small]
        k = small
    return d, i, size


@njit(cache=True)
def dijkstra(cost, gr, gc):  # pragma: no cover - numba
    """Cost-to-go to cell (gr, gc) over ``cost (ny, nx)``: see :func:`cost_to_go`."""
    ny, nx = cost.shape
    dist = np.full((ny, nx), np.inf)
    if not cost[gr, gc] < np.inf:
        return dist
    done = np.zeros((ny, nx), dtype=np.bool_)
    cap = 8 * ny * nx + 1  # a cell is pushed at most once per neighbour, plus the goal
    hd = np.empty(cap)
    hi = np.empty(cap, dtype=np.int64)
    dr = (0, 0, 1, -1, 1, 1, -1, -1)
    dc = (1, -1, 0, 0, 1, -1, 1, -1)
    dist[gr, gc] = 0.0
    size = _heap_push(hd, hi, 0, 0.0, gr * nx + gc)
    while size > 0:
        d, idx, size = _heap_pop(hd, hi, size)
        r = idx // nx
        c = idx - r * nx
        if done[r, c]:
            continue
        done[r, c] = True
        cr = cost[r, c]
        for k in range(8):
            rr = r + dr[k]
            cc = c + dc[k]
            if rr < 0 or rr >= ny or cc < 0 or cc >= nx or done[rr, cc]:
                continue
            cn = cost[rr, cc]
            if not cn < np.inf:
                continue
            if k >= 4:  # diagonal: both side cells must be passable (no corner cutting)
                if not (cost[r, cc] < np.inf and cost[rr, c] < np.inf):
                    continue
                step = _SQRT2 * 0.5 * (cr + cn)
            else:
                step = 0.5 * (cr + cn)
            nd = d + step
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                size = _heap_push(hd, hi, size, nd, rr * nx + cc)
    return dist


@njit(cache=True)
def field_at(field, fr, fc):  # pragma: no cover - numba
    """The field at fractional cell coordinates (row, col; cell centres at integers): ``inf`` when
    the point's own cell is ``inf`` or outside the grid, else the bilinear interpolation over the
    finite ones of the four nearest cell centres (weights renormalised)."""
    ny, nx = field.shape
    r = int(math.floor(fr + 0.5))
    c = int(math.floor(fc + 0.5))
    if r < 0 or r >= ny or c < 0 or c >= nx or not field[r, c] < np.inf:
        return np.inf
    r0 = int(math.floor(fr))
    c0 = int(math.floor(fc))
    tr = fr - r0
    tc = fc - c0
    num = 0.0
    den = 0.0
    for dr in range(2):
        wr = tr if dr == 1 else 1.0 - tr
        rr = r0 + dr
        if rr < 0 or rr >= ny:
            continue
        for dc in range(2):
            wc = tc if dc == 1 else 1.0 - tc
            cc = c0 + dc
            if cc < 0 or cc >= nx:
                continue
            v = field[rr, cc]
            if v < np.inf:
                num += wr * wc * v
                den += wr * wc
    return num / den if den > 1e-12 else field[r, c]


@njit(cache=True)
def ray_fall(field, fr0, fc0, dirs, step, n):  # pragma: no cover - numba
    """Per direction, the largest fall of the field from (fr0, fc0) over the points at
    ``step, 2 step, ... n step`` (cells) along the ray, up to the first impassable point;
    ``-inf`` when the first point is impassable."""
    f0 = field_at(field, fr0, fc0)
    out = np.full(dirs.shape[0], -np.inf)
    for k in range(dirs.shape[0]):
        dr = math.sin(dirs[k]) * step
        dc = math.cos(dirs[k]) * step
        best = -np.inf
        for i in range(1, n + 1):
            v = field_at(field, fr0 + i * dr, fc0 + i * dc)
            if not v < np.inf:
                break
            best = max(best, f0 - v)
        out[k] = best
    return out


@njit(cache=True)
def first_blocked(field, blocked, r, c):  # pragma: no cover - numba
    """The first ``blocked`` cell met walking the steepest descent of ``field`` (8-connected, no
    corner cutting past blocked cells) from (r, c) to its minimum; (-1, -1) if none."""
    ny, nx = field.shape
    while True:
        if blocked[r, c]:
            return r, c
        best_r, best_c, best_v = -1, -1, field[r, c]
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                rr, cc = r + dr, c + dc
                if (dr == 0 and dc == 0) or rr < 0 or rr >= ny or cc < 0 or cc >= nx:
                    continue
                if field[rr, cc] < best_v:
                    best_r, best_c, best_v = rr, cc, field[rr, cc]
        if best_r < 0:
            return -1, -1
        r, c = best_r, best_c


# --- the pure functions -------------------------------------------------------------------------


def disc_offsets(radius_cells: int) -> np.ndarray:
    """Offsets ``(k, 2)`` (rows, cols) of the cells whose centres lie within ``radius_cells``
    cell widths of a cell's centre, the cell itself included."""
    r = int(radius_cells)
    d = np.arange(-r, r + 1)
    di, dj = np.meshgrid(d, d, indexing="ij")
    keep = di**2 + dj**2 <= r * r
    return np.ascontiguousarray(np.stack([di[keep], dj[keep]], axis=1).astype(np.int64))


def inflate_cells_for(inflate_m: float, cell_size_m: float) -> int:
    """Obstacle growth in cells for a robot radius ``inflate_m`` (metres) on cells of
    ``cell_size_m``: ``ceil(inflate_m / cell_size_m - 0.5)``, at least 0.

    A cell is blocked when its centre lies within k cell widths of an obstacle cell's centre,
    k = this value. The obstacle may lie anywhere in its cell, so the worst case is its near
    edge, (k - 1/2) cells from the neighbour's centre: a robot of radius R at the centre of a
    cell k cells away keeps clear of the whole obstacle cell iff (k - 1/2) cs >= R. This rounding
    therefore blocks exactly the cells whose centre is closer than R to some point of an obstacle
    cell, and no more: on the paper's 0.8 m cells a 0.28 m robot gives 0 (a neighbour's centre is
    0.4 m from the shared edge), so no real passage of one free cell is closed; on 0.15 m cells
    it gives 2, on 0.1 m cells 3."""
    if not (math.isfinite(inflate_m) and inflate_m >= 0.0):
        raise ValueError(f"inflate_m: must be a finite number >= 0, got {inflate_m}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0.0):
        raise ValueError(f"cell_size_m: must be a finite number > 0, got {cell_size_m}")
    return max(0, math.ceil(inflate_m / cell_size_m - 0.5 - 1e-9))


def block_cells_for(block_m: float, cell_size_m: float) -> int:
    """Obstacle growth in cells that makes a cell impassable for a robot of half-width
    ``block_m`` (metres) on cells of ``cell_size_m``: every cell whose centre lies within
    ``block_m`` of an obstacle cell's centre, ``ceil(block_m / cell_size_m) - 1``, at least 0.

    Unlike :func:`inflate_cells_for` this takes the wall at the middle of its cell, not at its
    near edge: that is what a straight passage needs (its two walls' cells n free cells apart
    leave a clear width of about n cells, and the robot passes if that exceeds twice its
    half-width), and the worst case of :func:`inflate_cells_for` would close passages that are
    open. On 0.25 m cells a 0.19 m half-width gives 0 (a one-metre passage, whose walls' cells
    leave two free cells, stays open; :func:`inflate_cells_for` of the radius gives 1 and closes
    it), on 0.15 m and 0.1 m cells 1, on 0.8 m cells 0."""
    if not (math.isfinite(block_m) and block_m >= 0.0):
        raise ValueError(f"block_m: must be a finite number >= 0, got {block_m}")
    if not (math.isfinite(cell_size_m) and cell_size_m > 0.0):
        raise ValueError(f"cell_size_m: must be a finite number > 0, got {cell_size_m}")
    return max(0, math.ceil(block_m / cell_size_m - 1e-9) - 1)


def traversal_cost(decisions: np.ndarray, *, inflate_cells: int, unknown_cost: float,
                   band_cells: int = 0, band_cost: float = 0.0, soft: np.ndarray | None = None,
                   soft_cost: float = math.inf) -> np.ndarray:
    """Cost of entering each cell, ``(ny, nx)`` float64, in units of one empty cell.

    ``decisions (ny, nx)`` int8 holds ``EMPTY``, ``OBSTACLE`` or ``UNKNOWN`` per cell.
    The cells cost 1.0 when empty and ``unknown_cost`` (>= 1) when unknown, plus ``band_cost``
    (>= 0) within ``band_cells`` of an obstacle cell (the *band*: room the robot passes through
    only when it must); obstacle cells grown by a disc of ``inflate_cells`` (>= 0) cells (every
    cell whose centre lies within that many cell widths of an obstacle cell's centre) are ``inf``.
    Obstacle cells where ``soft (ny, nx)`` bool holds are not grown (they give the band only) and
    cost ``soft_cost`` (default ``inf``): evidence too weak to close a passage for good. See
    :func:`block_cells_for` and :func:`inflate_cells_for` for the cells that fit a robot."""
    dec = np.asarray(decisions)
    if dec.ndim != 2:
        raise ValueError(f"decisions: expected a 2-D array (ny, nx), got shape {dec.shape}")
    if not np.isin(dec, (EMPTY, OBSTACLE, UNKNOWN)).all():
        raise ValueError("decisions: values must be evidence.EMPTY, OBSTACLE or UNKNOWN")
    k = int(inflate_cells)
    if k != inflate_cells or k < 0:
        raise ValueError(f"inflate_cells: must be an integer >= 0, got {inflate_cells}")
    if not (math.isfinite(unknown_cost) and unknown_cost >= 1.0):
        raise ValueError(f"unknown_cost: must be a finite number >= 1, got {unknown_cost}")
    if int(band_cells) != band_cells or band_cells < 0:
        raise ValueError(f"band_cells: must be an integer >= 0, got {band_cells}")
    if not (math.isfinite(band_cost) and band_cost >= 0.0):
        raise ValueError(f"band_cost: must be a finite number >= 0, got {band_cost}")
    if not soft_cost >= 1.0:
        raise ValueError(f"soft_cost: must be >= 1 (inf allowed), got {soft_cost}")
    if soft is not None and np.shape(soft) != dec.shape:
        raise ValueError(f"soft: expected shape {dec.shape}, got {np.shape(soft)}")
    cost = np.where(dec == UNKNOWN, float(unknown_cost), 1.0)
    obstacle = np.ascontiguousarray(dec == OBSTACLE)
    hard = obstacle if soft is None else np.ascontiguousarray(obstacle & ~np.asarray(soft))
    blocked = inflate_blocked(hard, disc_offsets(k)) if k > 0 else hard
    if band_cells > 0 and band_cost > 0.0:
        cost[inflate_blocked(obstacle, disc_offsets(int(band_cells)))] += band_cost
    if soft is not None:
        cost[obstacle & ~hard] = soft_cost
    cost[blocked] = np.inf
    return cost


def cost_to_go(cost: np.ndarray, goal_rc: tuple[int, int]) -> np.ndarray:
    """Cost of the cheapest 8-connected path from each cell to the goal cell, ``(ny, nx)``
    float64, in units of ``cost`` (a side step through empty cells costs 1).

    ``cost (ny, nx)`` is the cost of each cell (>= 0, ``inf`` = impassable), as
    :func:`traversal_cost` makes it. A step between side neighbours costs the mean of the two
    cells' costs, a diagonal step sqrt 2 times that mean (so on a uniform grid of cost 1 the field
    is the octile distance, and the cost is symmetric: from a to b as from b to a). A diagonal step
    is allowed only when both cells beside it are passable (no cutting past a blocked corner).
    The goal cell is 0 when passable; cells that cannot reach it, impassable cells, and every
    cell when the goal cell itself is impassable, are ``inf``. A Dijkstra wavefront with a binary
    heap, compiled with numba: O(n log n) in the number of cells."""
    c = np.ascontiguousarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost: expected a 2-D array (ny, nx), got shape {c.shape}")
    if np.isnan(c).any() or (c < 0.0).any():
        raise ValueError("cost: values must be >= 0 or inf (no NaN)")
    gr, gc = (int(v) for v in goal_rc)
    ny, nx = c.shape
    if not (0 <= gr < ny and 0 <= gc < nx):
        raise ValueError(f"goal_rc: {goal_rc} lies outside the grid of shape {c.shape}")
    return dijkstra(c, gr, gc)
