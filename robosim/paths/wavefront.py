"""The Dijkstra wavefront: the cost-to-go field of a grid of cell costs to a goal cell.

:func:`cost_to_go` (checked) and :func:`dijkstra` (its compiled kernel) give every cell the
cost of its cheapest path to the goal, in the units of :mod:`robosim.paths.base`; the binary
min-heap they use lives here too. Nothing is compiled at import.
"""

from __future__ import annotations

import numpy as np

from robosim._jit import njit
from robosim.paths.base import SQRT2

__all__ = ["cost_to_go", "dijkstra"]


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
                step = SQRT2 * 0.5 * (cr + cn)
            else:
                step = 0.5 * (cr + cn)
            nd = d + step
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                size = _heap_push(hd, hi, size, nd, rr * nx + cc)
    return dist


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
    c, gr, gc = _checked(cost, goal_rc)
    return dijkstra(c, gr, gc)


def _checked(cost: np.ndarray, goal_rc: tuple[int, int]) -> tuple[np.ndarray, int, int]:
    """``cost`` as a C-contiguous float64 array and the goal's (row, col), checked as
    :func:`cost_to_go` documents; ``ValueError`` naming what is wrong."""
    c = np.ascontiguousarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost: expected a 2-D array (ny, nx), got shape {c.shape}")
    if np.isnan(c).any() or (c < 0.0).any():
        raise ValueError("cost: values must be >= 0 or inf (no NaN)")
    gr, gc = (int(v) for v in goal_rc)
    ny, nx = c.shape
    if not (0 <= gr < ny and 0 <= gc < nx):
        raise ValueError(f"goal_rc: {goal_rc} lies outside the grid of shape {c.shape}")
    return c, gr, gc

