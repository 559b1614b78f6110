"""Where the robot can drive on a placed map: path lengths from a start, the farthest free point.

Used by the Stage loader for its default goal (the free point farthest by path from the start)
and its time limit, and by the measurements of docs/buildings.md (the shortest path beside the
robot's). The map is rasterised into square cells of ``step_m`` (0.1 m) in its own frame: a
cell is blocked when any blocked map cell overlaps it, as is everything beyond the map's edge.
Blocked cells are grown by the robot's half-width (:func:`robosim.paths.traversal.
inflate_cells_for`: a cell left open keeps its centre at least that far from every blocked
cell), and a Dijkstra wavefront (:func:`robosim.paths.wavefront.cost_to_go`, octile steps) from
the start gives each open cell its path length, metres. The farthest point is the centre of the
farthest open cell with room to turn (the footprint's radius plus 0.1 m clear all round).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim.limits import check_raster
from robosim.paths.traversal import disc_offsets, inflate_blocked, inflate_cells_for
from robosim.paths.wavefront import cost_to_go
from robosim.world.maps import PlacedMap

__all__ = ["REACH_STEP_M", "Reach", "blocked_raster", "closed_raster", "reach_from"]

#: The raster's cell, metres: a tenth of a metre is finer than a door's margin (a 0.9 m door
#: leaves 0.52 m for the 0.38 m robot) and coarse enough for a 140 x 60 m hospital (0.84 M cells).
REACH_STEP_M = 0.1
#: Room to turn that a default goal must have: the footprint's radius plus this, metres.
TURN_MARGIN_M = 0.1


@dataclass(frozen=True)
class Reach:
    """Path lengths (metres; ``inf``: out of reach) from a start over the raster of a placed
    map: ``length_m (ny, nx)``, row 0 at the map's top, cells ``step_m`` square, and ``roomy``:
    the open cells with room to turn."""

    placed: PlacedMap
    step_m: float
    length_m: np.ndarray
    roomy: np.ndarray

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """(row, col) of the raster cell holding world point (x, y), or ``None`` outside."""
        u, v = self.placed.to_map(x_m, y_m)
        h = self.placed.size_m[1]
        r, c = math.floor((h - float(v)) / self.step_m), math.floor(float(u) / self.step_m)
        ny, nx = self.length_m.shape
        return (r, c) if 0 <= r < ny and 0 <= c < nx else None

    def length_to(self, x_m: float, y_m: float) -> float:
        """The path length from the start to world point (x, y), metres (``inf``: no path)."""
        rc = self.cell_of(x_m, y_m)
        return math.inf if rc is None else float(self.length_m[rc])

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of a raster cell's centre, metres."""
        h = self.placed.size_m[1]
        x, y = self.placed.to_world((col + 0.5) * self.step_m, h - (row + 0.5) * self.step_m)
        return float(x), float(y)

    def farthest(self) -> tuple[tuple[float, float], float]:
        """The centre (x, y) of the open cell with room to turn that lies farthest by path from
        the start (any open cell, if none has room), and its path length, metres; raises
        ``ValueError`` when no cell but the start's is in reach."""
        finite = np.isfinite(self.length_m)
        for pool in (finite & self.roomy, finite):
            if pool.any() and self.length_m[pool].max() > 0.0:
                k = int(np.argmax(np.where(pool, self.length_m, -1.0)))
                r, c = divmod(k, self.length_m.shape[1])
                return self.cell_center(r, c), float(self.length_m[r, c])
        raise ValueError("no free cell can be reached from the start")


def _raster(placed: PlacedMap, step_m: float) -> np.ndarray:
    """``(ny, nx)`` bool: cells of ``step_m`` that a blocked map cell overlaps, or that reach
    beyond the map's edge."""
    rows, cols = placed.blocked.shape
    w_m, h_m = placed.size_m
    check_raster("the reach raster", width_m=w_m, height_m=h_m, cell_m=step_m)
    ny, nx = math.ceil(h_m / step_m - 1e-9), math.ceil(w_m / step_m - 1e-9)
    integral = np.zeros((rows + 1, cols + 1), np.int64)
    np.cumsum(np.cumsum(placed.blocked, axis=0), axis=1, out=integral[1:, 1:])
    # The map cells (half-open index ranges) each raster cell overlaps by more than rounding.
    r = np.arange(ny)
    i0 = np.clip(np.floor(r * step_m / placed.cell_h_m + 1e-9), 0, rows).astype(np.int64)
    i1 = np.clip(np.ceil((r + 1) * step_m / placed.cell_h_m - 1e-9), 0, rows).astype(np.int64)
    c = np.arange(nx)
    j0 = np.clip(np.floor(c * step_m / placed.cell_w_m + 1e-9), 0, cols).astype(np.int64)
    j1 = np.clip(np.ceil((c + 1) * step_m / placed.cell_w_m - 1e-9), 0, cols).astype(np.int64)
    count = (integral[i1[:, None], j1[None, :]] - integral[i0[:, None], j1[None, :]]
             - integral[i1[:, None], j0[None, :]] + integral[i0[:, None], j0[None, :]])
    out = count > 0
    out[(r + 1) * step_m > h_m + 1e-9, :] = True  # the last row or column may stick out
    out[:, (c + 1) * step_m > w_m + 1e-9] = True
    return out


def blocked_raster(placed: PlacedMap, *, step_m: float = REACH_STEP_M) -> np.ndarray:
    """``(ny, nx)`` bool, row 0 at the map's top: the raster's cells of ``step_m`` (metres)
    that a blocked map cell overlaps or that reach beyond the map's edge, not grown by any
    robot's width (:func:`closed_raster` grows them)."""
    return _raster(placed, step_m)


def closed_raster(placed: PlacedMap, *, step_m: float = REACH_STEP_M,
                  half_width_m: float = pioneer.HALF_WIDTH_M,
                  blocked: np.ndarray | None = None) -> np.ndarray:
    """``(ny, nx)`` bool, row 0 at the map's top: the raster's cells of ``step_m`` that the
    centre of a robot of half-width ``half_width_m`` cannot occupy (the blocked cells, and the
    map's edge, grown by the half-width; see the module's docstring). ``blocked``: the raster
    itself, if already made."""
    blocked = _raster(placed, step_m) if blocked is None else blocked
    ny, nx = blocked.shape
    # A ring of blocked cells round the map: its edge is a wall (the arena's border, or the
    # end of what is known of the building).
    ring = np.ones((ny + 2, nx + 2), dtype=bool)
    ring[1:-1, 1:-1] = blocked
    return inflate_blocked(ring, disc_offsets(inflate_cells_for(half_width_m, step_m)))[1:-1, 1:-1]


def reach_from(placed: PlacedMap, start_xy: tuple[float, float], *,
               step_m: float = REACH_STEP_M,
               half_width_m: float = pioneer.HALF_WIDTH_M) -> Reach:
    """Path lengths from ``start_xy`` (world, metres) over ``placed`` for a robot of half-width
    ``half_width_m``, on a raster of ``step_m`` (see the module's docstring). The start's cell,
    and the open cells round it within the growth, are opened if the growth closed them."""
    blocked = _raster(placed, step_m)
    ny, nx = blocked.shape
    ring = np.ones((ny + 2, nx + 2), dtype=bool)
    ring[1:-1, 1:-1] = blocked
    grow = disc_offsets(inflate_cells_for(half_width_m, step_m))
    closed = closed_raster(placed, step_m=step_m, half_width_m=half_width_m, blocked=blocked)
    turn = disc_offsets(inflate_cells_for(pioneer.FOOTPRINT_RADIUS_M + TURN_MARGIN_M, step_m))
    roomy = ~inflate_blocked(ring, turn)[1:-1, 1:-1]
    cost = np.where(closed, np.inf, 1.0)
    probe = Reach(placed, step_m, cost, roomy)
    rc = probe.cell_of(*start_xy)
    if rc is None:
        return Reach(placed, step_m, np.full((ny, nx), np.inf), roomy)
    rr, cc = grow[:, 0] + rc[0], grow[:, 1] + rc[1]
    ok = (rr >= 0) & (rr < ny) & (cc >= 0) & (cc < nx)
    rr, cc = rr[ok], cc[ok]
    free = ~blocked[rr, cc]
    cost[rr[free], cc[free]] = 1.0
    cost[rc] = 1.0
    length = cost_to_go(cost, rc) * step_m
    return Reach(placed, step_m, length, roomy)
