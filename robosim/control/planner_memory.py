"""The planner's memory of cells: what the robot has learnt about them beyond the grid's masses.

The evidence grid's decisions flip under conflicting readings; the planner plans on them through
this memory (:class:`CellMemory`): cells the robot stood in and cells a beam reached past are
free, cells decided obstacles are held for a while, and obstacle cells are told apart by whether
an echo from close by confirmed them (see :class:`~robosim.control.planner.Planner`).
"""

from __future__ import annotations

import math

import numpy as np

from robosim import pioneer
from robosim.control.base import Observation
from robosim.control.field import inflate_blocked
from robosim.evidence.base import EMPTY, OBSTACLE
from robosim.evidence.grid import EvidenceGrid

#: A cell decided an obstacle is held as one by the planner until it has been decided empty for
#: this long, seconds (see :meth:`CellMemory.update_held`).
HOLD_RELEASE_S = 1.0
#: Echoes confirm the cells their arc crosses this far (metres) beyond the range: a wall's
#: material lies behind the surface the echo came from, and where a wall's surface lies on a
#: cell boundary (a grid map's walls) the arc at the range itself falls in the free cell in
#: front of it. Five times the sonars' default range noise.
CONFIRM_BEYOND_M = 0.05
#: Offsets of a cell's 3 x 3 neighbourhood (rows, cols).
SQUARE3 = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 2)



def clip_cell(grid: EvidenceGrid, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the cell holding (x, y), metres, clipped into the grid."""
    r, c = grid.cell_of(x, y)
    ny, nx = grid.shape
    return int(np.clip(r, 0, ny - 1)), int(np.clip(c, 0, nx - 1))


class CellMemory:
    """Per-cell memory of one planner, ``(ny, nx)`` bool arrays made on first use:
    ``visited`` (the robot stood there), ``carved`` (a beam reached past it), ``held`` (held as
    an obstacle, with ``empty_since``, s, the hysteresis clock), ``marked``, ``confirmed`` and
    ``inspected`` (what echoes said of obstacle cells; see :meth:`update_confirmed`).
    ``confirm_m``, ``inspect_m`` and ``echo_block_m`` are the planner's parameters (metres)."""

    def __init__(self, *, confirm_m: float, inspect_m: float, echo_block_m: float) -> None:
        self.confirm_m, self.inspect_m, self.echo_block_m = confirm_m, inspect_m, echo_block_m
        self.visited: np.ndarray | None = None
        self.carved: np.ndarray | None = None
        self.held: np.ndarray | None = None
        self.empty_since: np.ndarray | None = None
        self.confirmed: np.ndarray | None = None
        self.marked: np.ndarray | None = None
        self.inspected: np.ndarray | None = None

    def update_visited(self, obs: Observation, raw: np.ndarray) -> bool:
        """Mark the cells whose centres the robot's centre has come within half a cell of (the
        cell holding it at least): the robot stood there, so it fits there, whatever the sonars
        later say. Returns whether a newly marked cell is not decided empty (the field changes).

        In a one-metre passage every beam along it grazes its walls, and the arcs of those
        echoes close the passage behind the robot that drove through it: without this, a robot
        in a dead-end pocket finds its way in shut and the goal unreachable. (A planner's map
        clearing the robot's footprint is common practice, e.g. ROS costmaps' footprint
        clearing.)"""
        grid = obs.grid
        if self.visited is None or self.visited.shape != raw.shape:
            self.visited = np.zeros(raw.shape, dtype=bool)
        r0, c0 = clip_cell(grid, obs.x_m, obs.y_m)
        rows, cols = r0 + SQUARE3[:, 0], c0 + SQUARE3[:, 1]
        ok = grid.inside(rows, cols)
        rows, cols = rows[ok], cols[ok]
        x, y = grid.cell_center(rows, cols)
        near = np.hypot(x - obs.x_m, y - obs.y_m) <= grid.cell_size_m / 2.0
        near |= (rows == r0) & (cols == c0)
        rows, cols = rows[near], cols[near]
        new = ~self.visited[rows, cols]
        self.visited[rows, cols] = True
        return bool((new & (raw[rows, cols] != EMPTY)).any())

    def update_carved(self, obs: Observation, raw: np.ndarray) -> bool:
        """Mark the cells lying wholly inside the empty zone of one of this step's readings
        (:meth:`robosim.evidence.grid.EvidenceGrid.mark_clear`): the sonar's nearest echo lies
        beyond them, so no wall does. Returns whether a newly marked cell is not decided empty
        (the field changes).

        The inverse model spreads an echo over its beam's whole arc, and DSmH turns the
        conflict between that arc and the beams that pass through it into unknown mass: the
        cells of a one-metre passage flip between the three states, and the field's route
        through the passage with them. A beam reaching past a cell is proof it is free (unless
        the sonar missed a wall at grazing incidence, the ring's ``specular`` option, which the
        inverse model takes for free space too)."""
        if self.carved is None or self.carved.shape != raw.shape:
            self.carved = np.zeros(raw.shape, dtype=bool)
        before = self.carved.copy()
        obs.grid.mark_clear(self.carved, obs.sonar_poses, obs.ranges_m)
        new = self.carved & ~before
        return bool((new & (raw != EMPTY)).any())

    def echo_cells(self, obs: Observation) -> np.ndarray:
        """The cells, ``(ny, nx)`` bool, holding a remembered echo point within ``echo_block_m``
        of the robot: a wall the sonars see there, whatever the (coarse) cells were decided."""
        grid = obs.grid
        out = np.zeros(grid.shape, dtype=bool)
        pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        if self.echo_block_m <= 0.0 or len(pts) == 0:
            return out
        near = np.hypot(pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m) <= self.echo_block_m
        rows, cols = grid.cell_of(pts[near, 0], pts[near, 1])
        ok = grid.inside(rows, cols)
        out[rows[ok], cols[ok]] = True
        return out

    def update_confirmed(self, obs: Observation, dec: np.ndarray) -> bool:
        """Mark the cells this step's echoes can have made obstacles (*marked*: the beam's width,
        from the grid's model's divergence, at the echo's range, as deep as the model's occupied
        band, its range error either side plus half a cell), and *confirm* the cells the arc
        crosses :data:`CONFIRM_BEYOND_M` beyond the range for the echoes from within
        ``confirm_m`` (and *inspect* those of them from within ``inspect_m``); a cell decided
        empty loses its mark, and only a cell marked clear (see ``update_carved``) loses its
        confirmation and inspection. Returns whether the set of unconfirmed cells (see
        :meth:`unconfirmed`) changed.

        Only there, up close and on the arc, does a reading say where a wall is: a far echo's
        arc is wide (a beam along a narrow passage grazes its walls and marks the whole width at
        that range), and the occupied band is deep, so the obstacle cells round a wall's cells
        may be a passage smeared shut. Cells no echo marked (a grid made by hand) stay hard."""
        grid = obs.grid
        if self.confirmed is None or self.confirmed.shape != dec.shape:
            self.confirmed = np.zeros(dec.shape, dtype=bool)
            self.marked = np.zeros(dec.shape, dtype=bool)
            self.inspected = np.zeros(dec.shape, dtype=bool)
        obstacle = dec == OBSTACLE
        before = obstacle & self.marked & ~self.confirmed
        empty = dec == EMPTY
        # Confirmation and inspection are lost only to proof of free space: a wall's cell that
        # a grazing beam turns empty for a step is still the wall seen up close.
        self.confirmed &= ~self.carved
        self.marked &= ~empty
        self.inspected &= ~self.carved
        r = np.asarray(obs.ranges_m, dtype=np.float64)
        poses = np.asarray(obs.sonar_poses, dtype=np.float64).reshape(-1, 3)
        ok = np.isfinite(r)
        if ok.any():
            model = getattr(grid, "model", None)
            div = float(getattr(model, "divergence_rad",
                                math.radians(pioneer.SONAR_DIVERGENCE_DEG)))
            depth = float(getattr(model, "eps_m", 0.2)) + grid.cell_size_m / 2.0
            step = grid.cell_size_m / 2.0  # metres between the points, across and along
            r_max = float(r[ok].max())
            n_across = max(3, math.ceil(div * r_max / step) + 1)
            across = np.linspace(-div / 2.0, div / 2.0, n_across)
            along = np.linspace(-depth, depth, max(3, math.ceil(2.0 * depth / step) + 1) | 1)
            along = np.append(along, CONFIRM_BEYOND_M)  # the confirming arc, last
            rr = r[ok][:, None, None] + along[None, None, :]
            a = poses[ok, 2][:, None, None] + across[None, :, None]
            x = poses[ok, 0][:, None, None] + rr * np.cos(a)
            y = poses[ok, 1][:, None, None] + rr * np.sin(a)
            near = np.broadcast_to((r[ok] <= self.confirm_m)[:, None, None], x.shape)
            # Confirmed: only the cells the arc just beyond the echo's range crosses.
            mid = np.zeros(x.shape, dtype=bool)
            mid[:, :, -1] = True
            rows, cols = grid.cell_of(x.ravel(), y.ravel())
            inside = grid.inside(rows, cols)
            near = near.ravel()
            sel = inside & near & mid.ravel()
            self.confirmed[rows[sel], cols[sel]] = True
            close = np.broadcast_to((r[ok] <= self.inspect_m)[:, None, None], x.shape)
            sel &= close.ravel()
            self.inspected[rows[sel], cols[sel]] = True
            # The model credits every cell that reaches into the beam, by up to half a cell
            # beyond the sampled cone and band: a cell round each sample is marked too.
            step_marks = np.zeros(dec.shape, dtype=bool)
            step_marks[rows[inside], cols[inside]] = True
            self.marked |= inflate_blocked(step_marks, SQUARE3)
        return not np.array_equal(before, obstacle & self.marked & ~self.confirmed)

    def unconfirmed(self, decisions: np.ndarray) -> np.ndarray:
        """The obstacle cells of ``decisions`` that echoes marked but none confirmed,
        ``(ny, nx)`` bool: the cells the field passes at ``unconfirmed_cost``."""
        if self.marked is None or self.marked.shape != decisions.shape:
            return np.zeros(decisions.shape, dtype=bool)
        return (decisions == OBSTACLE) & self.marked & ~self.confirmed

    def uninspected(self, decisions: np.ndarray) -> np.ndarray:
        """The obstacle cells of ``decisions`` that echoes marked but none from within
        ``inspect_m`` crossed with its arc, ``(ny, nx)`` bool: readings from afar, which the
        unreachable robot goes to look at before it gives up."""
        if self.marked is None or self.marked.shape != decisions.shape:
            return np.zeros(decisions.shape, dtype=bool)
        return (decisions == OBSTACLE) & self.marked & ~self.inspected

    def update_held(self, dec: np.ndarray, time_s: float) -> None:
        """Hysteresis on the decisions the field plans on: a cell decided an obstacle is held as
        one until it has been decided empty, without a break, for :data:`HOLD_RELEASE_S`
        (unknown does not release it). Under DSmH a conflicting reading turns an obstacle cell
        unknown (the conflict goes to E ∪ O), and a coarse cell that a wall only crosses flips
        between obstacle, unknown and empty from one reading to the next; planning on every flip
        would open and close a way through the wall, and the robot would dither at it."""
        obstacle = dec == OBSTACLE
        empty = dec == EMPTY
        if self.held is None or self.held.shape != dec.shape:
            self.held = obstacle
            self.empty_since = np.full(dec.shape, np.inf)
        self.empty_since = np.where(empty, np.minimum(self.empty_since, time_s), np.inf)
        released = empty & (time_s - self.empty_since >= HOLD_RELEASE_S - 1e-9)
        self.held = obstacle | (self.held & ~released)
