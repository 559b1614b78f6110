"""An idealised explorer on an occupancy map's cells: the yardstick for robots that know nothing.

A Moving AI problem's optimal length is the path of one who knows the whole map. A robot that
starts knowing nothing cannot, in general, drive it: on a maze's deep problems the way to the goal
first leads away from it, and nothing tells an explorer so until it has seen the dead ends that
lead toward it. :func:`explorer_length` measures what an explorer of the usual kind achieves with
perfect sensing and perfect control, so that a robot's path can be judged against what knowing
nothing costs as well as against the optimum.

The explorer moves on the map's cells (8-connected, no corner cutting, as the optimal lengths
are counted), sees every cell within ``range_cells`` whose centre is in line of sight of its own
(perfect, all round, no noise), plans the shortest path on what it has seen with the cells it has
not seen taken as free (the free-space assumption of D* Lite and of robosim's planner), takes
one step along it, and repeats. Pure functions of numpy arrays; units are map cells.
"""

from __future__ import annotations

import math

import numpy as np

from robosim.limits import check
from robosim.paths.wavefront import cost_to_go

__all__ = ["explorer_length", "visible_offsets"]

#: The 8 neighbour steps (rows, cols), sides first: ties between equal steps go to the first.
_STEPS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def visible_offsets(range_cells: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells within ``range_cells`` of a cell's centre and what lies between.

    Returns ``targets (n, 2)`` (row, col offsets), ``between (n, k, 2)`` offsets of the cells the
    segment from the centre to each target's centre passes through (sampled every tenth of a
    cell, the two end cells left out, padded by repeating the first entry or the origin) and
    ``has (n, k)`` bool, which entries of ``between`` are real."""
    if not (math.isfinite(range_cells) and range_cells >= 0.0):
        raise ValueError(f"range_cells: must be a finite number >= 0, got {range_cells}")
    # The table holds ~pi r^2 targets of up to ~sqrt(2) r cells each: bounded before it is
    # built (`bench movingai --cell-size 1e-9` is a sight of 5e9 cells).
    check("the explorer's sight table of", math.pi * range_cells**2 * max(1.0, 1.5 * range_cells),
          "ROBOSIM_MAX_GRID_CELLS", unit="entries", bytes_each=17)
    r = int(math.floor(range_cells))
    d = np.arange(-r, r + 1)
    di, dj = (a.ravel() for a in np.meshgrid(d, d, indexing="ij"))
    keep = di**2 + dj**2 <= range_cells**2 + 1e-9
    targets = np.stack([di[keep], dj[keep]], axis=1)
    lists = []
    for ti, tj in targets:
        n = max(1, int(math.ceil(10 * math.hypot(ti, tj))))
        t = np.arange(1, n) / n
        cells = set(zip(np.floor(t * ti + 0.5).astype(int).tolist(),
                        np.floor(t * tj + 0.5).astype(int).tolist(), strict=True))
        cells -= {(0, 0), (int(ti), int(tj))}
        lists.append(sorted(cells))
    k = max(1, max(len(c) for c in lists))
    between = np.zeros((len(targets), k, 2), dtype=np.int64)
    has = np.zeros((len(targets), k), dtype=bool)
    for i, cells in enumerate(lists):
        if cells:
            between[i, : len(cells)] = cells
            has[i, : len(cells)] = True
    return targets.astype(np.int64), between, has


def _see(known: np.ndarray, blocked: np.ndarray, r: int, c: int,
         offsets: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    """Mark in ``known`` the cells visible from (r, c); in place. Outside the map is blocked."""
    targets, between, has = offsets
    ny, nx = blocked.shape
    tr, tc = targets[:, 0] + r, targets[:, 1] + c
    br, bc = between[..., 0] + r, between[..., 1] + c
    inside_b = (br >= 0) & (br < ny) & (bc >= 0) & (bc < nx)
    hit = np.ones(br.shape, dtype=bool)
    hit[inside_b] = blocked[br[inside_b], bc[inside_b]]
    clear = ~(hit & has).any(axis=1)
    ok = clear & (tr >= 0) & (tr < ny) & (tc >= 0) & (tc < nx)
    known[tr[ok], tc[ok]] = True


def explorer_length(blocked: np.ndarray, start_rc: tuple[int, int], goal_rc: tuple[int, int],
                    *, range_cells: float, max_steps: int | None = None) -> float:
    """The length, map cells, of the idealised explorer's path from ``start_rc`` to ``goal_rc``
    (row, col) over ``blocked (rows, cols)`` bool (True = blocked), seeing ``range_cells`` (at
    least its eight neighbours); ``inf`` if it cannot get there
    (the goal is walled off, or ``max_steps`` steps, default 8 x the map's cells, did not do).

    See the module's docstring for the explorer. Each step it moves to the neighbour of least
    cost-to-go (sides before diagonals on ties), so the result is a pure function of the map."""
    occ = np.asarray(blocked, dtype=bool)
    if occ.ndim != 2:
        raise ValueError(f"blocked: expected a 2-D array (rows, cols), got shape {occ.shape}")
    ny, nx = occ.shape
    for name, (r, c) in (("start_rc", start_rc), ("goal_rc", goal_rc)):
        if not (0 <= r < ny and 0 <= c < nx) or occ[r, c]:
            raise ValueError(f"{name}: {(r, c)} is outside the map or on a blocked cell")
    if not (math.isfinite(range_cells) and range_cells >= 0.0):
        raise ValueError(f"range_cells: must be a finite number >= 0, got {range_cells}")
    offsets = visible_offsets(max(range_cells, math.sqrt(2.0)))  # its neighbours, at least
    known = np.zeros_like(occ)
    r, c = int(start_rc[0]), int(start_rc[1])
    goal = (int(goal_rc[0]), int(goal_rc[1]))
    length = 0.0
    for _ in range(8 * occ.size if max_steps is None else max_steps):
        if (r, c) == goal:
            return length
        _see(known, occ, r, c, offsets)
        known[r, c] = True
        cost = np.where(known & occ, np.inf, 1.0)
        field = cost_to_go(cost, goal)
        if not np.isfinite(field[r, c]):
            return math.inf
        best, best_v = None, field[r, c]
        for dr, dc in _STEPS:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < ny and 0 <= cc < nx) or not np.isfinite(cost[rr, cc]):
                continue
            if dr and dc and not (np.isfinite(cost[r, cc]) and np.isfinite(cost[rr, c])):
                continue
            if field[rr, cc] < best_v - 1e-9:
                best, best_v = (rr, cc), field[rr, cc]
        if best is None:  # cannot happen on a finite field; kept as a guard against a loop
            return math.inf
        length += math.hypot(best[0] - r, best[1] - c)
        r, c = best
    return length if (r, c) == goal else math.inf
