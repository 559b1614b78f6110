"""The ``planner`` controller: a cost-to-go field over the evidence grid, followed locally.

The evidence grid is the robot's only knowledge. Each control step its decisions (empty, obstacle,
unknown) become a traversal cost per cell (:func:`~robosim.control.field.traversal_cost`:
obstacle cells grown by the robot's half-width are impassable and cells out to its radius cost
extra, empty cells cost 1, unknown cells ``unknown_cost`` > 1, so the robot explores but prefers
what it has seen to
be free), and a Dijkstra wavefront from the goal (:func:`~robosim.control.field.cost_to_go`)
gives every cell the cost of its cheapest path to the goal. The controller
then steers, with the shared local-steering helpers of :mod:`robosim.control.steering`, toward the
direction in which that cost falls fastest. Since the field knows every wall the grid knows, a
U-shaped trap is left by its mouth instead of being pushed into, as the purely local ``reactive``
controller does.

Units: the pure functions (:mod:`robosim.control.field`) work in grid cells (a step to a
side neighbour through empty cells costs 1, a diagonal step sqrt 2); the controller converts
metres to cells with the grid's cell size. Nothing is compiled at import; the numba kernels
compile (or load from numba's cache) on first call.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim.control import steering
from robosim.control.base import Command, Observation
from robosim.control.field import (
    block_cells_for,
    cost_to_go,
    disc_offsets,
    field_at,
    first_blocked,
    inflate_blocked,
    inflate_cells_for,
    ray_fall,
    traversal_cost,
)
from robosim.control.steering import SteeringParams
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN, E
from robosim.evidence.grid import EvidenceGrid

__all__ = ["Planner", "PlannerParams"]

#: The last resort of the planner opens the decided obstacle cells whose centres lie within this
#: distance (metres) of the goal, and the goal cell's 3 x 3 neighbourhood: far sonar readings smear
#: the walls of a corner over about that much (the arc of a 15° beam at 4.5 m is 1.2 m wide) until
#: the robot comes closer, and a goal in a corner must not look walled off from afar.
GOAL_OPEN_M = 1.2
#: When the goal is unreachable on every stage, the planner steers on a field where obstacle cells
#: cost this much (cells of empty travel each) and reports stuck only once the first obstacle
#: cell on that field's way, the cheapest breach, lies within this distance (metres; at least
#: two cells) of the robot: a passage closed by readings from afar is gone to and looked at
#: before the run is given up.
SOFT_OBSTACLE_COST = 50.0
BREACH_NEAR_M = 1.5
#: On that field, an obstacle cell that echoes marked but none from within ``inspect_m``
#: crossed with its arc (a cell not yet looked at up close) costs this much instead: the
#: breaches that are only readings from afar are tried first, and the clock does not run at one.
#: A one-metre gap beside a maze's border is smeared shut by every beam that grazes it from a
#: distance; the walls round the robot, which it has driven along, have been looked at.
SOFT_UNINSPECTED_COST = 10.0
#: A cell decided an obstacle is held as one by the planner until it has been decided empty for
#: this long, seconds (see ``Planner._update_held``).
HOLD_RELEASE_S = 1.0
#: How far ahead (metres; at least one cell) the planner asks a direction's corridor to be free of
#: obstacle cells (``choose_direction``'s look-ahead): the front of the body and a margin. Echoes
#: just ahead are checked by ``choose_direction`` as well.
CHECK_M = 0.3
#: Echoes confirm the cells their arc crosses this far (metres) beyond the range: a wall's
#: material lies behind the surface the echo came from, and where a wall's surface lies on a
#: cell boundary (a grid map's walls) the arc at the range itself falls in the free cell in
#: front of it. Five times the sonars' default range noise.
CONFIRM_BEYOND_M = 0.05
#: Offsets of a cell's 3 x 3 neighbourhood (rows, cols).
_SQUARE3 = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 2)


# --- the controller -----------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerParams(SteeringParams):
    """The local steering's parameters (:class:`robosim.control.steering.SteeringParams`, all
    accepted so a shared params dict works) plus the planner's own:

    ``unknown_cost``: traversal cost of an unknown cell relative to an empty one (>= 1: the
    robot explores, but prefers what it has seen to be free); ``block_m``: how far obstacle
    cells are grown into impassable cells, metres (default the footprint's half-width, what a
    straight passage needs), rounded to cells by :func:`block_cells_for`; ``inflate_m``: how far
    they are grown into the costly band, metres (default the footprint's radius, what turning in
    place needs), rounded by :func:`inflate_cells_for`; ``near_cost``: what a band cell costs on
    top of its own cost (a tight passage is taken when the way round is longer by more than that
    many cells per cell of it); ``confirm_m``: an obstacle cell is *confirmed* once the arc of
    an echo from within this range, metres, has crossed it, :data:`CONFIRM_BEYOND_M` beyond the
    echo's range (the arc of a 15° beam is then at most 0.52 m wide), and unconfirmed obstacle
    cells cost ``unconfirmed_cost`` cells of empty travel instead of being impassable (see
    :class:`Planner`); ``inspect_m``: an obstacle cell is *inspected* once the arc of an echo
    from within this range, metres, has crossed it (the arc of a 15° beam at 1 m is 0.26 m wide,
    about a cell of a maze's grid; only cells confirmed as well count, so a value above
    ``confirm_m`` acts as ``confirm_m``): while the goal is unreachable, breaches not yet
    inspected are gone to first, and the run is reported stuck only at an inspected one (see
    :class:`Planner`); ``w_cost``: weight of the fall of the cost-to-go along a direction, per
    look-ahead length (following the field through empty cells scores 1); ``stuck_after_s``: how
    long, seconds, the goal must stay unreachable with the robot at the cheapest breach (see
    :class:`Planner`) before the run is reported stuck, so that one noisy step cannot end a run;
    ``echo_block_m``: cells holding a remembered echo within this distance of the robot, metres,
    are planned as obstacles whatever they were decided (0 turns this off);
    ``field_lookahead_m``: how far along each candidate direction the field is read, metres
    (short, so that the robot follows the field's slope, which keeps it off walls and at speed,
    rather than the longest straight run).

    ``brake_mps2`` (0.5 m/s², half the Pioneer's acceleration limit, where ``reactive`` keeps
    the paper-era linear ``slow_m`` ramp): the robot drives near an echo ahead no faster than
    it can stop from (:func:`robosim.steering.drive_toward`); the ramp kept it below top speed
    within 1.1 m of every wall ahead: 48% of the steps of one deep maze problem (number 3).

    ``w_empty`` and ``w_heading`` weigh the same terms as for ``reactive`` (mean m_E out to
    ``lookahead_m``; keeping the direction chosen last step); ``lookahead_m`` also caps the
    corridor check of :meth:`Planner.choose`. ``w_goal`` is not used: the field replaces the
    cosine to the goal.
    """

    unknown_cost: float = 2.0
    brake_mps2: float = 0.5
    inflate_m: float = pioneer.FOOTPRINT_RADIUS_M
    w_cost: float = 1.0
    stuck_after_s: float = 2.0
    echo_block_m: float = 1.0
    field_lookahead_m: float = 1.0
    block_m: float = pioneer.HALF_WIDTH_M
    near_cost: float = 3.0
    confirm_m: float = 2.0
    unconfirmed_cost: float = 20.0
    inspect_m: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.unknown_cost < 1.0:
            raise ValueError(
                f"controller.params.unknown_cost: must be >= 1, got {self.unknown_cost}")
        if not (math.isfinite(self.inspect_m) and self.inspect_m >= 0.0):
            raise ValueError("controller.params.inspect_m: must be a finite number >= 0, "
                             f"got {self.inspect_m}")
        if not self.unconfirmed_cost >= 1.0:
            raise ValueError("controller.params.unconfirmed_cost: must be >= 1 (inf allowed), "
                             f"got {self.unconfirmed_cost}")


class _GridView:
    """An :class:`EvidenceGrid` read through other decisions (everything else delegated), so that
    the shared helpers of :mod:`robosim.control.steering` can be told to ignore some cells."""

    def __init__(self, grid: EvidenceGrid, decisions: np.ndarray) -> None:
        self._grid = grid
        self._decisions = decisions

    def decisions(self) -> np.ndarray:
        return self._decisions

    def __getattr__(self, name: str):
        return getattr(self._grid, name)


class Planner:
    """Follow the cost-to-go field of the evidence grid toward the goal.

    **The field.** Each step the grid's decisions, with the *held* cells and the echo cells as
    obstacles, become :func:`traversal_cost` and :func:`cost_to_go` from the goal cell
    (recomputed only when those changed, the goal cell changed, the unconfirmed cells changed,
    or the robot's cell matters, see below). Obstacle cells are grown into impassable cells by
    ``block_m`` and into the costly band by ``inflate_m``: a passage as wide as the robot needs
    to drive straight through stays open, at a price, and cells near walls are avoided where
    there is room. Obstacle cells that no echo from within ``confirm_m`` has put on its arc
    (see ``_update_confirmed``) cost ``unconfirmed_cost`` and are not grown: a beam along a
    narrow passage grazes its walls and its arc marks the passage's whole width at that range,
    and the occupied band is deeper than a quarter-metre cell, so a passage may look shut; the
    field then goes through it when the way round is long, and up close the sonars either
    empty it or confirm it; a confirmed cell stays confirmed (a wall seen up close stays a
    wall when a grazing beam turns its cell empty for a step) until a beam proves it free (see
    below). A cell decided an obstacle is held as one until it has been
    decided empty, without a break, for :data:`HOLD_RELEASE_S` (see ``_update_held``: under DSmH
    a coarse cell that a wall only crosses flips between the three states from one reading to
    the next). A cell holding a remembered echo within ``echo_block_m`` of the robot is an
    obstacle whatever it was decided (a wall the sonars see there, in a coarse cell decided empty).
    A cell the robot's centre has come within half a cell of (see ``_update_visited``) is
    planned as empty whatever the grid says: the robot stood there; in a one-metre passage the
    arcs of grazing echoes close the way behind it otherwise. So is a cell that has lain wholly
    inside the empty part of a beam, nearer than its echo (see ``_update_carved``): the sonar
    reports its nearest echo, so no wall lies there, whatever the arcs of other beams put on it.

    The robot's cell and the goal cell are never blocked, nor are the grown (not the decided)
    obstacle cells within the growth radius of them when they lie in a grown obstacle: the robot
    can always leave a cell that growth closed, and reach a goal beside a wall. When the goal
    cannot be reached with the full growth (``block_m``), the growth is reduced cell by cell
    down to none (a passage the sonars' wide beams narrowed is tried rather than given up);
    failing that the field is planned on the current decisions (without the held and echo
    cells), and last with the decided obstacle cells next to the robot and within
    :data:`GOAL_OPEN_M` of the goal opened (a goal in a corner, whose side cells hold the walls,
    smeared by readings from afar).

    **Steering.** Each candidate direction is scored

    ``w_cost * fall / L + w_empty * mean m_E ahead + w_heading * cos(dir - last choice)``

    where ``fall`` is the largest drop of the field (bilinearly interpolated between cell
    centres) from the robot to a point of the ray out to ``field_lookahead_m``, the ray stopping
    at the first impassable point, and ``L`` that length in cells, or the field's value at the
    robot when that is less (near the goal). The best direction :meth:`choose` allows (centre
    line free of obstacle cells just ahead, no echo just ahead of the body) is driven toward
    with :func:`robosim.steering.drive_toward`; :func:`~robosim.steering.escape_turn` turns in
    place when none is. Within 1.5 cells of the goal, with a passable straight line to it, the
    robot steers straight at it.

    **Unreachable.** When even the last stage cannot reach the goal, the robot steers on a *soft*
    field, where obstacle cells cost :data:`SOFT_OBSTACLE_COST` instead of being impassable (its
    rays stopping at obstacle cells): toward the cheapest breach of what closes the goal off, a
    passage that readings from afar may have smeared shut. Only while that breach (the first
    obstacle cell down the soft field from the robot) lies within :data:`BREACH_NEAR_M` (at
    least two cells), and has been inspected (an echo from within ``inspect_m`` crossed it, or
    no echo ever marked it: a grid made by hand), does the clock run: after ``stuck_after_s``
    the controller reports ``stuck``. Cells echoes marked but none inspected cost only
    :data:`SOFT_UNINSPECTED_COST` on the soft field, so the robot goes to look at the breaches
    it has seen only from afar first.
    """

    name = "planner"
    params_class = PlannerParams

    def __init__(self, **params: float) -> None:
        self.p = PlannerParams(**params)
        self.dirs = steering.candidate_directions(self.p)
        self.last_choice: float | None = None
        self._dec: np.ndarray | None = None  # the decisions planned on (visited cells empty)
        self._raw: np.ndarray | None = None  # the grid's own decisions the field was made from
        self._visited: np.ndarray | None = None  # cells the robot stood in (_update_visited)
        self._carved: np.ndarray | None = None  # cells a beam reached past (_update_carved)
        self._goal_rc: tuple[int, int] | None = None
        self._opened_at: tuple[int, int] | None = None  # the robot cell the field depends on
        self._field: np.ndarray | None = None
        self._clear: np.ndarray | None = None  # decided obstacle cells the field goes through
        self._held: np.ndarray | None = None  # cells the field holds as obstacles (hysteresis)
        self._empty_since: np.ndarray | None = None  # since when each cell is decided empty, s
        self._plan_dec: np.ndarray | None = None  # the decisions the field was planned on
        self._unreachable_since: float | None = None
        #: Cells the arc of an echo from within ``confirm_m`` crossed, and cells any echo's
        #: occupied band covered (see ``_update_confirmed``).
        self._confirmed: np.ndarray | None = None
        self._marked: np.ndarray | None = None
        #: Cells the arc of an echo from within ``inspect_m`` crossed.
        self._inspected: np.ndarray | None = None
        #: Diagnostics: fields computed, the obstacle growth (cells) of the current field,
        #: whether it was planned on the held decisions, and whether it needed the cells by the
        #: robot or the goal opened.
        self.replans = 0
        self.inflate_used = 0
        self.held_used = True
        self.last_resort = False
        self.breach_m = math.nan  # while unreachable: the distance to the cheapest breach, m
        self.breach_inspected = True  # ... and whether it was looked at up close

    # -- the field
    def field(self, obs: Observation) -> np.ndarray:
        """The cost-to-go field (cells) for this observation, ``(ny, nx)``; cached."""
        grid = obs.grid
        raw = grid.decisions()
        robot_rc = _clip_cell(grid, obs.x_m, obs.y_m)
        goal_rc = _clip_cell(grid, *obs.goal_xy)
        changed = self._raw is None or self._raw.shape != raw.shape or not np.array_equal(
            self._raw, raw)
        free_changed = self._update_visited(obs, raw)
        free_changed |= self._update_carved(obs, raw)
        self._update_held(raw, obs.time_s)
        conf_changed = self._update_confirmed(obs, raw)
        free = self._visited | self._carved
        dec = raw.copy()
        dec[free] = EMPTY
        plan_dec = dec.copy()
        plan_dec[(self._held | self._echo_cells(obs)) & ~free] = OBSTACLE
        f = self._field
        stale = (
            f is None
            or changed
            or free_changed
            or goal_rc != self._goal_rc
            or not np.array_equal(plan_dec, self._plan_dec)
            or not np.isfinite(f[robot_rc])
            or (self._opened_at is not None and self._opened_at != robot_rc)
            or conf_changed
        )
        if stale:
            self._raw = raw.copy()
            self._compute(dec, plan_dec, robot_rc, goal_rc, grid, obs.goal_xy)
        return self._field

    def _update_visited(self, obs: Observation, raw: np.ndarray) -> bool:
        """Mark the cells whose centres the robot's centre has come within half a cell of (the
        cell holding it at least): the robot stood there, so it fits there, whatever the sonars
        later say. Returns whether a newly marked cell is not decided empty (the field changes).

        In a one-metre passage every beam along it grazes its walls, and the arcs of those
        echoes close the passage behind the robot that drove through it: without this, a robot
        in a dead-end pocket finds its way in shut and the goal unreachable. (A planner's map
        clearing the robot's footprint is common practice, e.g. ROS costmaps' footprint
        clearing.)"""
        grid = obs.grid
        if self._visited is None or self._visited.shape != raw.shape:
            self._visited = np.zeros(raw.shape, dtype=bool)
        r0, c0 = _clip_cell(grid, obs.x_m, obs.y_m)
        rows, cols = r0 + _SQUARE3[:, 0], c0 + _SQUARE3[:, 1]
        ok = grid.inside(rows, cols)
        rows, cols = rows[ok], cols[ok]
        x, y = grid.cell_center(rows, cols)
        near = np.hypot(x - obs.x_m, y - obs.y_m) <= grid.cell_size_m / 2.0
        near |= (rows == r0) & (cols == c0)
        rows, cols = rows[near], cols[near]
        new = ~self._visited[rows, cols]
        self._visited[rows, cols] = True
        return bool((new & (raw[rows, cols] != EMPTY)).any())

    def _update_carved(self, obs: Observation, raw: np.ndarray) -> bool:
        """Mark the cells lying wholly inside the empty zone of one of this step's readings
        (:meth:`EvidenceGrid.mark_clear`): the sonar's nearest echo lies beyond them, so no wall
        does. Returns whether a newly marked cell is not decided empty (the field changes).

        The inverse model spreads an echo over its beam's whole arc, and DSmH turns the
        conflict between that arc and the beams that pass through it into unknown mass: the
        cells of a one-metre passage flip between the three states, and the field's route
        through the passage with them. A beam reaching past a cell is proof it is free (unless
        the sonar missed a wall at grazing incidence, the ring's ``specular`` option, which the
        inverse model takes for free space too)."""
        if self._carved is None or self._carved.shape != raw.shape:
            self._carved = np.zeros(raw.shape, dtype=bool)
        before = self._carved.copy()
        obs.grid.mark_clear(self._carved, obs.sonar_poses, obs.ranges_m)
        new = self._carved & ~before
        return bool((new & (raw != EMPTY)).any())

    def _echo_cells(self, obs: Observation) -> np.ndarray:
        """The cells, ``(ny, nx)`` bool, holding a remembered echo point within ``echo_block_m``
        of the robot: a wall the sonars see there, whatever the (coarse) cells were decided."""
        grid = obs.grid
        out = np.zeros(grid.shape, dtype=bool)
        pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        if self.p.echo_block_m <= 0.0 or len(pts) == 0:
            return out
        near = np.hypot(pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m) <= self.p.echo_block_m
        rows, cols = grid.cell_of(pts[near, 0], pts[near, 1])
        ok = grid.inside(rows, cols)
        out[rows[ok], cols[ok]] = True
        return out

    def _update_confirmed(self, obs: Observation, dec: np.ndarray) -> bool:
        """Mark the cells this step's echoes can have made obstacles (*marked*: the beam's width,
        from the grid's model's divergence, at the echo's range, as deep as the model's occupied
        band, its range error either side plus half a cell), and *confirm* the cells the arc
        crosses :data:`CONFIRM_BEYOND_M` beyond the range for the echoes from within
        ``confirm_m`` (and *inspect* those of them from within ``inspect_m``); a cell decided
        empty loses its mark, and only a cell marked clear (see ``_update_carved``) loses its
        confirmation and inspection. Returns whether the set of unconfirmed cells (see
        :meth:`unconfirmed`) changed.

        Only there, up close and on the arc, does a reading say where a wall is: a far echo's
        arc is wide (a beam along a narrow passage grazes its walls and marks the whole width at
        that range), and the occupied band is deep, so the obstacle cells round a wall's cells
        may be a passage smeared shut. Cells no echo marked (a grid made by hand) stay hard."""
        grid = obs.grid
        if self._confirmed is None or self._confirmed.shape != dec.shape:
            self._confirmed = np.zeros(dec.shape, dtype=bool)
            self._marked = np.zeros(dec.shape, dtype=bool)
            self._inspected = np.zeros(dec.shape, dtype=bool)
        obstacle = dec == OBSTACLE
        before = obstacle & self._marked & ~self._confirmed
        empty = dec == EMPTY
        # Confirmation and inspection are lost only to proof of free space: a wall's cell that
        # a grazing beam turns empty for a step is still the wall seen up close.
        self._confirmed &= ~self._carved
        self._marked &= ~empty
        self._inspected &= ~self._carved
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
            near = np.broadcast_to((r[ok] <= self.p.confirm_m)[:, None, None], x.shape)
            # Confirmed: only the cells the arc just beyond the echo's range crosses.
            mid = np.zeros(x.shape, dtype=bool)
            mid[:, :, -1] = True
            rows, cols = grid.cell_of(x.ravel(), y.ravel())
            inside = grid.inside(rows, cols)
            near = near.ravel()
            sel = inside & near & mid.ravel()
            self._confirmed[rows[sel], cols[sel]] = True
            close = np.broadcast_to((r[ok] <= self.p.inspect_m)[:, None, None], x.shape)
            sel &= close.ravel()
            self._inspected[rows[sel], cols[sel]] = True
            # The model credits every cell that reaches into the beam, by up to half a cell
            # beyond the sampled cone and band: a cell round each sample is marked too.
            step_marks = np.zeros(dec.shape, dtype=bool)
            step_marks[rows[inside], cols[inside]] = True
            self._marked |= inflate_blocked(step_marks, _SQUARE3)
        return not np.array_equal(before, obstacle & self._marked & ~self._confirmed)

    def unconfirmed(self, decisions: np.ndarray) -> np.ndarray:
        """The obstacle cells of ``decisions`` that echoes marked but none confirmed,
        ``(ny, nx)`` bool: the cells the field passes at ``unconfirmed_cost``."""
        if self._marked is None or self._marked.shape != decisions.shape:
            return np.zeros(decisions.shape, dtype=bool)
        return (decisions == OBSTACLE) & self._marked & ~self._confirmed

    def _update_held(self, dec: np.ndarray, time_s: float) -> None:
        """Hysteresis on the decisions the field plans on: a cell decided an obstacle is held as
        one until it has been decided empty, without a break, for :data:`HOLD_RELEASE_S`
        (unknown does not release it). Under DSmH a conflicting reading turns an obstacle cell
        unknown (the conflict goes to E ∪ O), and a coarse cell that a wall only crosses flips
        between obstacle, unknown and empty from one reading to the next; planning on every flip
        would open and close a way through the wall, and the robot would dither at it."""
        obstacle = dec == OBSTACLE
        empty = dec == EMPTY
        if self._held is None or self._held.shape != dec.shape:
            self._held = obstacle
            self._empty_since = np.full(dec.shape, np.inf)
        self._empty_since = np.where(empty, np.minimum(self._empty_since, time_s), np.inf)
        released = empty & (time_s - self._empty_since >= HOLD_RELEASE_S - 1e-9)
        self._held = obstacle | (self._held & ~released)

    def _compute(self, dec: np.ndarray, plan_dec: np.ndarray, robot_rc: tuple[int, int],
                 goal_rc: tuple[int, int], grid: EvidenceGrid,
                 goal_xy: tuple[float, float]) -> None:
        """Compute the field on ``plan_dec`` (the decisions with the held and the echo cells as
        obstacles; the band and the unconfirmed cells' cost on every stage) with the full
        obstacle growth (``block_m``), then less growth cell by cell down to none,
        until the robot's cell reaches the goal; failing that on the current decisions ``dec``
        with no growth, and last with the decided obstacle cells next to the robot and near the
        goal opened."""
        p = self.p
        band = inflate_cells_for(p.inflate_m, grid.cell_size_m)
        full = min(band, block_cells_for(p.block_m, grid.cell_size_m))
        stages = [(plan_dec, k, False) for k in range(full, -1, -1)]
        if not np.array_equal(plan_dec, dec):
            stages.append((dec, 0, False))
        stages.append((dec, 0, True))
        goal_near = _near_goal(grid, goal_rc, goal_xy)
        for stage_dec, k, last_resort in stages:
            obstacle = stage_dec == OBSTACLE
            # The cost of an opened cell: its own, or an unknown cell's for an obstacle cell.
            base = np.where(stage_dec == EMPTY, 1.0, p.unknown_cost)
            cost = traversal_cost(stage_dec, inflate_cells=k, unknown_cost=p.unknown_cost,
                                  band_cells=band, band_cost=p.near_cost,
                                  soft=self._marked & ~self._confirmed,
                                  soft_cost=p.unconfirmed_cost)
            robot_dependent = False
            for rc in (robot_rc, goal_rc):
                opened = False
                if not np.isfinite(cost[rc]):
                    _open(cost, base, ~obstacle, rc, disc_offsets(k))
                    opened = True
                if last_resort:
                    near = _SQUARE3 if rc == robot_rc else goal_near
                    _open(cost, base, np.ones_like(obstacle), rc, near)
                    opened = True
                robot_dependent |= opened and rc == robot_rc
            field = cost_to_go(cost, goal_rc)
            self.replans += 1
            if np.isfinite(field[robot_rc]):
                break
        self.inflate_used, self.last_resort = k, last_resort
        self.held_used = stage_dec is plan_dec
        self._clear = (dec == OBSTACLE) & np.isfinite(cost)
        self._dec = dec.copy()
        self._plan_dec = plan_dec
        self._goal_rc = goal_rc
        self._opened_at = robot_rc if robot_dependent else None
        self._field = field

    # -- steering
    def __call__(self, obs: Observation) -> Command:
        p = self.p
        grid = obs.grid
        cs = grid.cell_size_m
        field = self.field(obs)
        robot_rc = _clip_cell(grid, obs.x_m, obs.y_m)
        gx, gy = obs.goal_xy
        dist_goal = math.hypot(gx - obs.x_m, gy - obs.y_m)
        goal_dir = math.atan2(gy - obs.y_m, gx - obs.x_m)
        if self._clear.any():  # the local checks go through the cells the field goes through
            dec = self._dec.copy()
            dec[self._clear] = UNKNOWN
            obs = dataclasses.replace(obs, grid=_GridView(grid, dec))
        keep = p.w_heading * np.cos(self.dirs - steering.keep_direction(obs, self.last_choice))

        if not np.isfinite(field[robot_rc]):
            # Unreachable on every stage: head for the cheapest breach of what closes the goal
            # off; only once the robot stands at it (and it still holds) does the clock run.
            soft, breach_m = self._soft_field(obs, robot_rc)
            self.breach_m = breach_m
            if breach_m <= max(BREACH_NEAR_M, 2.0 * cs) and self.breach_inspected:
                if self._unreachable_since is None:
                    self._unreachable_since = obs.time_s
                if obs.time_s - self._unreachable_since >= p.stuck_after_s - 1e-9:
                    return Command(0.0, 0.0, stuck=True,
                                   reason="goal unreachable on the evidence grid")
            else:
                self._unreachable_since = None
            # Rays stop at obstacle cells: on the soft field they would cross a wall for free
            # and see the low values beyond it.
            score = (p.w_cost * self.progress(obs, soft, self._dec == OBSTACLE)
                     + self._empty_ahead(obs) + keep)
        else:
            self._unreachable_since = None
            if dist_goal <= 1.5 * cs and _clear_line(field, grid, obs.x_m, obs.y_m, gx, gy):
                score = np.cos(self.dirs - goal_dir) + keep
            else:
                score = p.w_cost * self.progress(obs, field) + self._empty_ahead(obs) + keep
        best = self.choose(obs, score)
        self.last_choice = best
        if best is None:
            return steering.escape_turn(obs)
        return steering.drive_toward(obs, best, p)

    def _soft_field(self, obs: Observation, robot_rc: tuple[int, int]) -> tuple[np.ndarray, float]:
        """The field with every obstacle cell passable at :data:`SOFT_OBSTACLE_COST` (no growth),
        and the distance, metres, from the robot to the first obstacle cell on its steepest
        descent: the cheapest breach of what closes the goal off (0 if there is none)."""
        grid = obs.grid
        dec = self._dec
        cost = traversal_cost(dec, inflate_cells=0, unknown_cost=self.p.unknown_cost)
        cost[~np.isfinite(cost)] = SOFT_OBSTACLE_COST
        far = self.uninspected(dec)
        cost[far] = SOFT_UNINSPECTED_COST
        goal_rc = _clip_cell(grid, *obs.goal_xy)
        soft = cost_to_go(cost, goal_rc)
        self.replans += 1
        r, c = first_blocked(soft, dec == OBSTACLE, robot_rc[0], robot_rc[1])
        self.breach_inspected = r < 0 or not far[r, c]
        if r < 0:
            return soft, 0.0
        bx, by = grid.cell_center(r, c)
        return soft, float(math.hypot(float(bx) - obs.x_m, float(by) - obs.y_m))

    def uninspected(self, decisions: np.ndarray) -> np.ndarray:
        """The obstacle cells of ``decisions`` that echoes marked but none from within
        ``inspect_m`` crossed with its arc, ``(ny, nx)`` bool: readings from afar, which the
        unreachable robot goes to look at before it gives up."""
        if self._marked is None or self._marked.shape != decisions.shape:
            return np.zeros(decisions.shape, dtype=bool)
        return (decisions == OBSTACLE) & self._marked & ~self._inspected

    def choose(self, obs: Observation, score: np.ndarray) -> float | None:
        """The best-scoring candidate direction whose centre line is free of obstacle cells for
        the next :data:`CHECK_M` (at least a cell; half that if none is) and whose body-wide
        corridor (half the robot's width plus ``clearance_m``) holds no remembered echo within
        the front of the body plus ``clearance_m`` + 0.1 m; ``None`` when there is none.

        This is :func:`robosim.control.steering.choose_direction` with two differences, both
        because the field already routes round every obstacle cell: only the next stretch is checked
        (a direction free for the whole look-ahead must not win over the field's direction merely
        for being long and free), and the grid is checked along the centre line, the body being
        kept clear by the echoes (a coarse cell holding a wall is far wider than the wall: a
        body-wide check against it blocks every direction along a maze's corridor)."""
        p = self.p
        half_w = pioneer.HALF_WIDTH_M + p.clearance_m
        echo_ok = steering.echo_free_distance(obs, self.dirs, half_w) > (
            pioneer.FRONT_M + p.clearance_m + 0.1)
        check = min(p.lookahead_m, max(obs.grid.cell_size_m, CHECK_M))
        free = steering.grid_free_length(obs, self.dirs, check, 0.0)
        dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
        for need in (check, check / 2.0):
            ok = echo_ok & (free >= min(need, dist_goal) - 1e-9)
            if ok.any():
                return float(self.dirs[np.argmax(np.where(ok, score, -np.inf))])
        return None

    def progress(self, obs: Observation, field: np.ndarray | None = None,
                 blocked: np.ndarray | None = None) -> np.ndarray:
        """Per candidate direction, the largest fall of ``field`` (default: the planner's) along
        its ray, out to ``field_lookahead_m`` and up to the first impassable point (or cell where
        ``blocked``), per that length in cells (or per the field's value at the robot when that
        is less): 1 when following the field through empty cells, negative for a direction in
        which it only rises, -1 for one whose first point is impassable."""
        grid = obs.grid
        field = self.field(obs) if field is None else field
        if blocked is not None:  # rays stop at these cells (not at the robot's own)
            robot_rc = _clip_cell(grid, obs.x_m, obs.y_m)
            f0 = field[robot_rc]
            field = np.where(blocked, np.inf, field)
            field[robot_rc] = f0
        cs = grid.cell_size_m
        step = min(0.5, 0.1 / cs)  # cells: half a cell, at most 0.1 m
        n = max(1, int(self.p.field_lookahead_m / cs / step + 1e-9))
        fr0 = (obs.y_m - grid.y_min_m) / cs - 0.5
        fc0 = (obs.x_m - grid.x_min_m) / cs - 0.5
        fall = ray_fall(field, fr0, fc0, self.dirs, step, n)
        f0 = float(field_at(field, fr0, fc0))
        # Near the goal the field cannot fall by a whole look-ahead: normalise by what it can.
        length = max(min(n * step, f0), 0.5)
        return np.where(np.isfinite(fall), fall, -length) / length

    def _empty_ahead(self, obs: Observation) -> np.ndarray:
        return self.p.w_empty * steering.mean_along(obs, obs.grid.masses[..., E],
                                                   self.dirs, self.p.lookahead_m)


def _clip_cell(grid: EvidenceGrid, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the cell holding (x, y), metres, clipped into the grid."""
    r, c = grid.cell_of(x, y)
    ny, nx = grid.shape
    return int(np.clip(r, 0, ny - 1)), int(np.clip(c, 0, nx - 1))


def _near_goal(grid: EvidenceGrid, goal_rc: tuple[int, int],
               goal_xy: tuple[float, float]) -> np.ndarray:
    """Offsets ``(k, 2)`` from the goal cell of the cells the last resort opens: the 3 x 3 block
    round it and every cell whose centre lies within :data:`GOAL_OPEN_M` of the goal point."""
    reach = math.ceil(GOAL_OPEN_M / grid.cell_size_m) + 1
    d = np.arange(-reach, reach + 1)
    di, dj = (a.ravel() for a in np.meshgrid(d, d, indexing="ij"))
    x, y = grid.cell_center(goal_rc[0] + di, goal_rc[1] + dj)
    keep = np.hypot(x - goal_xy[0], y - goal_xy[1]) <= GOAL_OPEN_M
    keep |= (np.abs(di) <= 1) & (np.abs(dj) <= 1)
    return np.stack([di[keep], dj[keep]], axis=1).astype(np.int64)


def _open(cost: np.ndarray, base: np.ndarray, may_open: np.ndarray, rc: tuple[int, int],
          offsets: np.ndarray) -> None:
    """Make the cell ``rc`` passable, and the impassable cells at ``offsets (k, 2)`` from it
    where ``may_open``, at their ``base`` cost; in place."""
    ny, nx = cost.shape
    rr, cc = offsets[:, 0] + rc[0], offsets[:, 1] + rc[1]
    ok = (rr >= 0) & (rr < ny) & (cc >= 0) & (cc < nx)
    rr, cc = rr[ok], cc[ok]
    sel = ~np.isfinite(cost[rr, cc]) & may_open[rr, cc]
    cost[rr[sel], cc[sel]] = base[rr[sel], cc[sel]]
    cost[rc] = base[rc]


def _clear_line(field: np.ndarray, grid: EvidenceGrid, x: float, y: float, gx: float,
                gy: float) -> bool:
    """Whether the straight segment from (x, y) to (gx, gy), metres, crosses only cells where
    the field is finite (sampled every quarter cell)."""
    n = max(2, math.ceil(math.hypot(gx - x, gy - y) / (grid.cell_size_m / 4)))
    t = np.linspace(0.0, 1.0, n + 1)
    row, col = grid.cell_of(x + t * (gx - x), y + t * (gy - y))
    ny, nx = grid.shape
    return bool(np.isfinite(field[np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1)]).all())

