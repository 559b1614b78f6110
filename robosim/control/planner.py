"""The ``planner`` controller: a cost-to-go field over the evidence grid, followed locally.

Three rooms: the planner's memory of cells (:mod:`.planner_memory`), the staging of its field
(:mod:`.planner_field`), and here the controller, which keeps the field and steers down it.

The evidence grid is the robot's only knowledge. Each control step its decisions (empty, obstacle,
unknown) become a traversal cost per cell (:func:`~robosim.paths.traversal.traversal_cost`: obstacle
cells grown by the robot's half-width are impassable and cells out to its radius cost extra, empty
cells cost 1, unknown cells ``unknown_cost`` > 1, so the robot explores but prefers what it has seen
to be free), and a Dijkstra wavefront from the goal (:func:`~robosim.paths.wavefront.cost_to_go`)
gives every cell the cost of its cheapest path to the goal. The controller then steers, with the
shared local-steering helpers of :mod:`robosim.control.steering`, toward the direction in which that
cost falls fastest. Since the field knows every wall the grid knows, a U-shaped trap is left by its
mouth instead of being pushed into, as the purely local ``reactive`` controller does.

Units: the pure functions (the stage :mod:`robosim.paths`) work in grid cells (a step to a
side neighbour through empty cells costs 1, a diagonal step sqrt 2); the controller converts
metres to cells with the grid's cell size. Nothing is compiled at import; the numba kernels
compile (or load from numba's cache) on first call.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control import steering
from robosim.control.base import Command, Observation
from robosim.control.planner_field import StageFields, clear_line, soft_field, stage_field
from robosim.control.planner_memory import (
    FREED_NOT_EMPTY,
    PLAN_CHANGED,
    PLAN_NOT_DEC,
    RAW_CHANGED,
    SOFT_CHANGED,
    CellMemory,
    clip_cell,
)
from robosim.control.planner_movers import MoverGuard, VelocityGuard
from robosim.control.planner_params import PlannerParams
from robosim.control.planner_rays import field_at, ray_fall, ray_fall_bounded
from robosim.control.planner_turn import BodyTrail, guard_turn
from robosim.control.steering import _echo_within, _grid_free, _lateral, _mean_along
from robosim.evidence.base import OBSTACLE, E
from robosim.evidence.grid import EvidenceGrid
from robosim.paths.descent import descend

__all__ = ["Planner", "PlannerParams"]

#: While the goal is unreachable on every stage, the planner reports stuck only once the first
#: obstacle cell on the soft field's way (:func:`~robosim.control.planner_field.soft_field`), the
#: cheapest breach, lies within this distance (metres; at least two cells) of the robot: a
#: passage closed by readings from afar is gone to and looked at before the run is given up.
BREACH_NEAR_M = 1.5
#: How far ahead (metres; at least one cell) the planner asks a direction's corridor to be free of
#: obstacle cells (``choose_direction``'s look-ahead): the front of the body and a margin. Echoes
#: just ahead are checked by ``choose_direction`` as well.
CHECK_M = 0.3
# --- the controller -----------------------------------------------------------------------------


def descending(fall: np.ndarray) -> np.ndarray:
    """Per candidate direction, whether it goes down the field: its ``fall``
    (:meth:`Planner.progress`) is at least half the steepest (in open space, the directions within
    60 degrees of the way down). Not merely > 0: near a wall's band the bilinear field falls by a
    hair along directions that lead away (0.005-0.1 against 1.6 beside a door)."""
    top = float(fall.max())
    return fall >= 0.5 * top if top > 0.0 else np.zeros(fall.shape, dtype=bool)


@njit(cache=True)
def _score(fall, empty, dirs, w_cost, w_empty, w_heading, keep_dir, score,
           descends):  # pragma: no cover - numba
    """Per candidate direction, into ``score`` and ``descends``: ``w_cost * fall + w_empty *
    empty + w_heading * cos(dir - keep_dir)`` (numpy's order; the C library's cosine, as
    numpy's), and :func:`descending` of ``fall``. One call for what were eight numpy calls a
    step."""
    top = -np.inf
    for i in range(fall.shape[0]):
        top = max(top, fall[i])
    for i in range(fall.shape[0]):
        score[i] = w_cost * fall[i] + w_empty * empty[i] + w_heading * math.cos(dirs[i] - keep_dir)
        descends[i] = top > 0.0 and fall[i] >= 0.5 * top


@njit(cache=True)
def _pick(blocked, among, use_among, free, score, need1, need2, ok):  # pragma: no cover
    """For :meth:`Planner._allowed`: the index of the best ``score`` (numpy's argmax: the first
    of the largest, a NaN first of all) among the directions not ``blocked``, ``among`` (if
    ``use_among``) and ``free`` for at least ``need1``, else ``need2``; ``ok`` receives the
    directions so allowed. -1 when there is none."""
    n = free.shape[0]
    for need in (need1, need2):
        best_i = -1
        best = -np.inf
        nan = False
        for i in range(n):
            ok[i] = (not blocked[i]) and (not use_among or among[i]) and free[i] >= need
            if not ok[i] or nan:
                continue
            v = score[i]
            if v != v:
                best_i, nan = i, True
            elif best_i < 0 or v > best:
                best_i, best = i, v
        if best_i >= 0:
            return best_i
    return -1


@njit(cache=True)
def _normalise(fall, length):  # pragma: no cover - numba
    """:meth:`Planner.progress`'s last step, in place: each fall per ``length``, ``-1`` where
    it is not finite (the first point impassable)."""
    for i in range(fall.shape[0]):
        v = fall[i]
        fall[i] = (v if math.isfinite(v) else -length) / length


@njit(cache=True)
def _steer(field, cost, bound, fr0, fc0, ray_step, ray_n, masses_e, empty_step, lookahead_m,
           checks, x0, y0, cs, x, y, gx, gy, dirs, c, s, w_cost, w_empty, w_heading, keep_dir,
           check_m, free_step, lateral, pts, half_w, reach, need1, need2, fall, empty, score,
           descends, free, blocked, ok):  # pragma: no cover - numba
    """The planner's steering down a reachable field in one compiled call: the calls
    :meth:`Planner.__call__` made one by one, with their arguments, in their order.
    Returns ``(index, need)``: ``need`` -1, or, when the rays read values of ``field`` not
    yet final (it is final below ``bound``, ``cost`` its traversal cost; see
    :func:`~robosim.control.planner_rays.ray_fall_bounded`), the bound to settle it to before
    calling again (the index then -2).
    :meth:`Planner.progress` (``fall``: ``ray_fall``, then ``_normalise`` by the length it
    can fall), :meth:`Planner._empty_ahead` (``empty``: ``_mean_along`` of ``masses_e``),
    :func:`_score` (``score``, ``descends``), and :meth:`Planner._allowed` at the clearance
    (``free``: ``_grid_free`` of the ``checks`` decisions for ``check_m``; ``blocked``:
    ``_echo_within``; ``ok`` and the index :func:`_pick` returns, -1 for none). ``c`` and
    ``s`` are numpy's cosines and sines of ``dirs``. Why one call: round kernels that each
    cost a few microseconds, the Python of the five calls (numpy's cosines of the directions
    three times a step, its small arrays, the observation's attributes) cost three times as
    much."""
    need = ray_fall_bounded(field, cost, fr0, fc0, dirs, ray_step, ray_n, bound, fall)
    if need >= 0.0:
        return -2, need
    f0 = field_at(field, fr0, fc0)
    # Near the goal the field cannot fall by a whole look-ahead: normalise by what it can.
    length = max(min(ray_n * ray_step, f0), 0.5)
    _normalise(fall, length)
    _mean_along(masses_e, x0, y0, cs, x, y, c, s, lookahead_m, empty_step, empty)
    _score(fall, empty, dirs, w_cost, w_empty, w_heading, keep_dir, score, descends)
    _grid_free(checks, x0, y0, cs, x, y, gx, gy, c, s, check_m, free_step, lateral, -1.0,
               free)
    blocked[:] = False
    if pts.shape[0]:
        _echo_within(x, y, pts, c, s, half_w, reach, blocked)
    return _pick(blocked, blocked, False, free, score, need1, need2, ok), -1.0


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


def _with_grid(obs: Observation, grid: object) -> Observation:
    """``obs`` with another grid: :func:`dataclasses.replace`'s result, without its cost (its
    ``__init__`` with every field; the planner does this every step)."""
    new = object.__new__(Observation)
    new.__dict__.update(obs.__dict__)
    new.__dict__["grid"] = grid
    return new


class Planner:
    """Follow the cost-to-go field of the evidence grid toward the goal.

    **The field.** Each step the grid's decisions, with the *held* cells and the echo cells as
    obstacles, become :func:`traversal_cost` and :func:`cost_to_go` from the goal cell (recomputed
    only when those changed, the goal cell changed, the unconfirmed cells changed, or the robot's
    cell matters, see below). Obstacle cells are grown into impassable cells by ``block_m`` and into
    the costly band by ``inflate_m``: a passage as wide as the robot needs to drive straight through
    stays open, at a price, and cells near walls are avoided where there is room. Obstacle cells
    that no echo from within ``confirm_m`` has put on its arc (see ``CellMemory.step``)
    cost ``unconfirmed_cost`` and are not grown: a beam along a narrow passage grazes its walls and
    its arc marks the passage's whole width at that range, and the occupied band is deeper than a
    quarter-metre cell, so a passage may look shut; the field then goes through it when the way
    round is long, and up close the sonars either empty it or confirm it; a confirmed cell stays
    confirmed (a wall seen up close stays a wall when a grazing beam turns its cell empty for a
    step) until a beam proves it free (see below). A cell decided an obstacle is held as one until
    it has been decided empty, without a break, for
    :data:`~robosim.control.planner_memory.HOLD_RELEASE_S` (see ``CellMemory.step``: under
    DSmH a coarse cell that a wall only crosses flips between the three states from one reading to
    the next). A cell holding a remembered echo within ``echo_block_m`` of the robot is an obstacle
    whatever it was decided (a wall the sonars see there, in a coarse cell decided empty). A cell
    the robot's centre has come within half a cell of (see ``CellMemory.step``) is planned
    as empty whatever the grid says: the robot stood there; in a one-metre passage the arcs of
    grazing echoes close the way behind it otherwise. So is a cell that has lain wholly inside the
    empty part of a beam, nearer than its echo (see ``CellMemory.step``): the sonar reports
    its nearest echo, so no wall lies there, whatever the arcs of other beams put on it.

    The robot's cell and the goal cell are never blocked, nor are the grown (not the decided)
    obstacle cells within the growth radius of them when they lie in a grown obstacle: the robot
    can always leave a cell that growth closed, and reach a goal beside a wall. When the goal
    cannot be reached with the full growth (``block_m``), the growth is reduced cell by cell
    down to none (a passage the sonars' wide beams narrowed is tried rather than given up);
    failing that the field is planned on the current decisions (without the held and echo
    cells), and last with the decided obstacle cells next to the robot and within
    :data:`~robosim.control.planner_field.GOAL_OPEN_M` of the goal opened (a goal in a corner, whose
    side cells hold the walls, smeared by readings from afar).

    **Steering.** Each candidate direction is scored

    ``w_cost * fall / L + w_empty * mean m_E ahead + w_heading * cos(dir - last choice)``

    where ``fall`` is the largest drop of the field (bilinearly interpolated between cell centres)
    from the robot to a point of the ray out to ``field_lookahead_m``, the ray stopping at the first
    impassable point, and ``L`` that length in cells, or the field's value at the robot when that is
    less (near the goal). The best direction :meth:`choose` allows (centre line free of obstacle
    cells just ahead, no echo just ahead of the body) is driven toward with
    :func:`robosim.control.steering.drive_toward`; :func:`~robosim.control.steering.escape_turn`
    turns in place when none is. Within 1.5 cells of the goal, with a passable straight line to it,
    the robot steers straight at it.

    **Unreachable.** When even the last stage cannot reach the goal, the robot steers on a *soft*
    field, where obstacle cells cost :data:`~robosim.control.planner_field.SOFT_OBSTACLE_COST`
    instead of being impassable (its rays stopping at obstacle cells): toward the cheapest breach of
    what closes the goal off, a passage that readings from afar may have smeared shut. Only while
    that breach (the first obstacle cell down the soft field from the robot) lies within
    :data:`BREACH_NEAR_M` (at least two cells), and has been inspected (an echo from within
    ``inspect_m`` crossed it, or no echo ever marked it: a grid made by hand), does the clock run:
    after ``stuck_after_s`` the controller reports ``stuck``. Cells echoes marked but none inspected
    cost only :data:`~robosim.control.planner_field.SOFT_UNINSPECTED_COST` on the soft field, so the
    robot goes to look at the breaches it has seen only from afar first.
    """

    name = "planner"
    params_class = PlannerParams

    def __init__(self, **params: float) -> None:
        self.p = PlannerParams(**params)
        self.dirs = steering.candidate_directions(self.p)
        self.last_choice: float | None = None
        self._dec: np.ndarray | None = None  # the decisions planned on (visited cells empty)
        self._raw: np.ndarray | None = None  # the grid's own decisions the field was made from
        self.memory = CellMemory(confirm_m=self.p.confirm_m, inspect_m=self.p.inspect_m,
                                 echo_block_m=self.p.echo_block_m,
                                 specular_guard=self.p.specular_guard)
        self._goal_rc: tuple[int, int] | None = None
        self._robot_rc = (0, 0)  # the robot's cell at the last call of field()
        self._opened_at: tuple[int, int] | None = None  # the robot cell the field depends on
        self._field: np.ndarray | None = None
        self.fields = StageFields()  # each stage's last field, repaired rather than recomputed
        # The field's stage (its key in fields), its traversal cost, and below which value it
        # is final (the steering reads only final values, settling the field where needed).
        self._stage: tuple | None = None
        self._cost: np.ndarray | None = None
        self._exact_below = math.inf
        # The decisions the local checks read: the decided obstacle cells the field goes
        # through made unknown (None: there are none).
        self._checks_dec: np.ndarray | None = None
        self._plan_dec: np.ndarray | None = None  # the decisions the field was planned on
        self._unreachable_since: float | None = None
        #: Diagnostics: fields computed, the obstacle growth (cells) of the current field,
        #: whether it was planned on the held decisions, and whether it needed the cells by the
        #: robot or the goal opened.
        self.replans = 0
        self.inflate_used = 0
        self.held_used = True
        self.last_resort = False
        self.breach_m = math.nan  # while unreachable: the distance to the cheapest breach, m
        self.breach_inspected = True  # ... and whether it was looked at up close
        #: Whether the last step's direction was allowed only at ``squeeze_m`` (see
        #: :meth:`choose`), and how many steps so far were.
        self.squeezed = False
        self.squeezes = 0
        self._blocked_since: float | None = None  # since when the clearance blocks every descent
        # The steering's parameters with the squeezed clearance, for drive_toward's corridor.
        self._p_squeeze = dataclasses.replace(
            self.p, clearance_m=min(self.p.squeeze_m, self.p.clearance_m))
        # numpy's cosines and sines of the directions (the helpers made them on every call),
        # and the steering kernel's per-direction outputs, overwritten each step.
        self._cos, self._sin = np.cos(self.dirs), np.sin(self.dirs)
        n = len(self.dirs)
        self._bufs = (np.empty(n), np.empty(n), np.empty(n), np.empty(n, dtype=bool),
                      np.empty(n), np.empty(n, dtype=bool), np.empty(n, dtype=bool))
        #: The guard against movers (``mover_guard_s`` > 0), else None.
        self.guard = (MoverGuard(horizon_s=self.p.mover_guard_s, margin_m=self.p.mover_margin_m)
                      if self.p.mover_guard_s > 0.0 else None)
        self.vo_guard = (VelocityGuard(horizon_s=self.p.mover_vo_s, margin_m=self.p.mover_margin_m)
                         if self.p.mover_vo_s > 0.0 else None)
        #: The poses the body passed through, for the turn guard (``turn_guard_m`` > 0).
        self.trail = BodyTrail() if self.p.turn_guard_m > 0.0 else None

    # -- the field
    def field(self, obs: Observation) -> np.ndarray:
        """The cost-to-go field (cells) for this observation, ``(ny, nx)``, all of it final;
        the caller's copy."""
        self._step_field(obs)
        return self._settled(math.inf).copy()

    def full_field(self) -> np.ndarray | None:
        """The last step's cost-to-go field, all of it final (None before the first step);
        the caller's copy."""
        return None if self._field is None else self._settled(math.inf).copy()

    def descent_path(self, grid: EvidenceGrid, *, x_m: float, y_m: float) -> np.ndarray:
        """The path ``(k, 2)`` (x m, y m) down the last step's field from (``x_m``, ``y_m``) on
        ``grid``'s cells: that point, then the centres of the cells
        :func:`~robosim.paths.descent.descend` goes through, to the goal's cell when the field
        reaches it. Reads the field as kept (only its final values; nothing is settled, the
        planner is left as it was). Empty ``(0, 2)`` before the first step, or where the point's
        value is not final or infinite (the goal unreachable)."""
        if self._field is None or self._cost is None:
            return np.zeros((0, 2))
        cells = descend(self._field, self._cost, start_rc=clip_cell(grid, x_m, y_m),
                        below=self._exact_below)
        if not len(cells):
            return np.zeros((0, 2))
        cs = grid.cell_size_m
        xy = np.column_stack([grid.x_min_m + (cells[:, 1] + 0.5) * cs,
                              grid.y_min_m + (cells[:, 0] + 0.5) * cs])
        xy[0] = (x_m, y_m)
        return xy

    def _settled(self, bound: float) -> np.ndarray:
        """The field kept, with every value below ``bound`` (inf: every value) final."""
        below = self._exact_below
        if self._stage is not None and below < math.inf and below <= bound:
            self._field = self.fields.settle(self._stage, bound)
            self._exact_below = self.fields.exact_below(self._stage)
        return self._field

    def _step_field(self, obs: Observation) -> np.ndarray:
        """The cost-to-go field for this observation, final where the robot's cell's value
        plus :meth:`_margin` lies at least (``_exact_below`` says how far): D* Lite's
        economy, the cells farther from the goal than the robot and what it reads left for
        later; the steering settles it where it reads beyond (:meth:`_steer_down`)."""
        grid = obs.grid
        raw = grid.decisions()
        robot_rc = self._robot_rc = clip_cell(grid, obs.x_m, obs.y_m)
        goal_rc = clip_cell(grid, *obs.goal_xy)
        mem = self.memory
        dec, plan_dec, soft, flags = mem.step(obs, raw, self._raw, self._plan_dec,
                                              robot_rc=robot_rc)
        f = self._field
        if f is not None and not f[robot_rc] < self._exact_below:
            # The robot has moved to a cell whose value is not final yet: the staleness of
            # the field, and the steering, read it.
            f = self._settled(f[robot_rc])
        stale = (
            f is None
            or flags & (RAW_CHANGED | FREED_NOT_EMPTY | SOFT_CHANGED | PLAN_CHANGED)
            or goal_rc != self._goal_rc
            or not f[robot_rc] < math.inf
            or (self._opened_at is not None and self._opened_at != robot_rc)
        )
        if not stale:
            # The same decisions (flag 8 unset), as the memory's own last ones: it then
            # compares only the cells it updated.
            self._plan_dec = plan_dec
        else:
            self._raw = raw.copy()
            staged = stage_field(dec=dec, plan_dec=plan_dec, robot_rc=robot_rc, goal_rc=goal_rc,
                                 grid=grid, goal_xy=obs.goal_xy,
                                 soft=soft, p=self.p, fields=self.fields,
                                 plan_is_dec=not flags & PLAN_NOT_DEC, checked=dec.dtype == np.int8,
                                 margin=self._margin(grid.cell_size_m),
                                 moved=(mem.calls, mem.changed))
            self.replans += staged.replans
            self.inflate_used, self.last_resort = staged.inflate_used, staged.last_resort
            self.held_used = staged.held_used
            self._checks_dec = staged.checks_dec
            self._dec = dec
            self._plan_dec = plan_dec
            self._goal_rc = goal_rc
            self._opened_at = staged.opened_at
            self._field = staged.field
            self._stage, self._cost = staged.stage, staged.cost
            self._exact_below = staged.exact_below
        return self._field

    def _margin(self, cell_size_m: float) -> float:
        """How far above the robot's value (cost units) the field is made final: the cost of
        a straight path through empty cells in the band out to the cells the steering's rays
        read (their reach and a cell of interpolation). Only the work depends on it: the
        steering settles whatever it reads beyond (with this margin, 24 at 0.2 m cells, on
        0.7% of the steps in the room of ``perf/profile_planner.py`` and 1.5% in its maze;
        with 10, reads went past it on 13-29% of the steps)."""
        step, n = self._ray_samples(cell_size_m)
        return (n * step + 1.0) * (1.0 + self.p.near_cost)

    # -- steering
    def __call__(self, obs: Observation) -> Command:
        p = self.p
        grid = obs.grid
        cs = grid.cell_size_m
        field = self._step_field(obs)
        robot_rc = self._robot_rc  # the field's, of this observation
        gx, gy = obs.goal_xy
        dist_goal = math.hypot(gx - obs.x_m, gy - obs.y_m)
        goal_dir = math.atan2(gy - obs.y_m, gx - obs.x_m)
        if self._checks_dec is not None:  # the local checks go where the field goes
            obs = _with_grid(obs, _GridView(grid, self._checks_dec))
        keep_dir = steering.keep_direction(obs, self.last_choice)

        if not field[robot_rc] < math.inf:
            # Unreachable on every stage: head for the cheapest breach of what closes the goal
            # off; only once the robot stands at it (and it still holds) does the clock run.
            soft, breach_m, self.breach_inspected = soft_field(
                obs=obs, robot_rc=robot_rc, dec=self._dec,
                uninspected=self.memory.uninspected(self._dec), unknown_cost=p.unknown_cost,
                fields=self.fields)
            self.replans += 1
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
            fall = self.progress(obs, soft, self._dec == OBSTACLE)
        else:
            self._unreachable_since = None
            if dist_goal <= 1.5 * cs and clear_line(self._settled(math.inf), grid, obs.x_m,
                                                     obs.y_m, gx, gy):
                fall = None
            else:
                best = self._steer_down(obs, grid, field, keep_dir, dist_goal)
                return self._command(obs, best)
        if fall is None:
            keep = p.w_heading * np.cos(self.dirs - keep_dir)
            score, descends = np.cos(self.dirs - goal_dir) + keep, None
        else:
            score, descends = np.empty(len(fall)), np.empty(len(fall), dtype=bool)
            _score(fall, self._empty_ahead(obs), self.dirs, float(p.w_cost), float(p.w_empty),
                   float(p.w_heading), float(keep_dir), score, descends)
        return self._command(obs, self.choose(obs, score, descends))

    def _command(self, obs: Observation, best: float | None) -> Command:
        """The command toward the chosen direction ``best`` (rad; None: turn in place), or the
        guard's instead (:attr:`guard`)."""
        if self.guard is not None:
            best = self.guard.steer(obs, best, self.dirs)
        self.last_choice = best
        self.squeezes += self.squeezed
        if best is None:
            cmd = steering.escape_turn(obs)
        else:
            cmd = steering.drive_toward(obs, best, self._p_squeeze if self.squeezed else self.p)
        if self.vo_guard is not None:  # the command kept off the movers' paths
            cmd = self.vo_guard.command(obs, cmd, lambda: self._settled(math.inf))
        if self.trail is not None:  # the turn on the spot kept off the echoes
            self.trail.add(obs.x_m, obs.y_m, obs.heading_rad)
            cmd = guard_turn(obs, cmd, margin_m=self.p.turn_guard_m, trail=self.trail)
        return cmd

    def _steer_down(self, obs: Observation, grid: EvidenceGrid, field: np.ndarray,
                    keep_dir: float, dist_goal: float) -> float | None:
        """The direction :meth:`choose` picks over the scores of :meth:`progress` down
        ``field`` and :meth:`_empty_ahead`, with these computed by one compiled call
        (:func:`_steer`, the same functions of the same values); ``obs`` is the observation
        the checks read."""
        p = self.p
        cs = grid.cell_size_m
        step, n = self._ray_samples(cs)
        check = min(p.lookahead_m, max(cs, CHECK_M))
        half_w = pioneer.HALF_WIDTH_M + p.clearance_m
        gx, gy = obs.goal_xy
        fall, empty, score, descends, free, blocked, ok = self._bufs
        x0, y0 = float(grid.x_min_m), float(grid.y_min_m)
        x, y = float(obs.x_m), float(obs.y_m)
        fr0, fc0 = (y - y0) / cs - 0.5, (x - x0) / cs - 0.5
        args = (fr0, fc0, step, n,
                grid.masses[..., E], min(cs / 2.0, 0.2), float(p.lookahead_m),
                obs.grid.decisions(), x0, y0, float(cs), x, y, float(gx), float(gy),
                self.dirs, self._cos, self._sin, float(p.w_cost), float(p.w_empty),
                float(p.w_heading), float(keep_dir), float(check), min(cs / 2.0, 0.1),
                _lateral(0.0, float(cs)), steering._points(obs), float(half_w),
                float(pioneer.FRONT_M + p.clearance_m + 0.1), min(check, dist_goal) - 1e-9,
                min(check / 2.0, dist_goal) - 1e-9, fall, empty, score, descends, free,
                blocked, ok)
        # The rays must read final values only: where they read past what is, the field is
        # settled that far and read again (one or two steps in a hundred, see _margin).
        i, need = _steer(field, self._cost, float(self._exact_below), *args)
        while i == -2:
            field = self._settled(need)
            i, need = _steer(field, self._cost, float(self._exact_below), *args)
        self.squeezed = False
        return self._squeeze_or(obs, score, descends, None if i < 0 else (i, ok), free, check,
                                dist_goal)

    def choose(self, obs: Observation, score: np.ndarray,
               descends: np.ndarray | None = None) -> float | None:
        """The best-scoring candidate direction whose centre line is free of obstacle cells for
        the next :data:`CHECK_M` (at least a cell; half that if none is) and whose body-wide
        corridor (half the robot's width plus ``clearance_m``) holds no remembered echo within
        the front of the body plus ``clearance_m`` + 0.1 m; ``None`` when there is none.

        With ``descends`` (per direction, whether it goes down the field, :func:`descending`):
        when none of the directions allowed so goes down the field (or none is allowed), the
        best-scoring descending direction the same checks allow with ``squeeze_m`` in place of
        ``clearance_m``, if there is one (sets :attr:`squeezed`; the robot then drives with that
        clearance too), once that has lasted ``squeeze_after_s`` without a break; else the choice
        the checks with ``clearance_m`` gave: the squeeze never takes the robot nearer echoes
        except down the field, and not in a corner it turns within that time.

        Why: the clearance is a margin kept where there is room, and the echoes narrow a door.
        A 15-degree beam's echo is placed on its axis at the range of the nearest surface in the
        beam, so the echoes of a door's jambs from beams that only graze them lie up to
        ``range * sin 7.5°`` inside the opening: in the UoA lab's 0.745 m door they lay up to
        0.09 m inside, the echo-free gap was 0.57-0.63 m, and 0.38 m of body with 0.12 m of
        clearance a side needs 0.62 m. Every direction keeping the clearance led away from the
        door, and the robot turned on the spot until the run stalled.

        This is :func:`robosim.control.steering.choose_direction` with two differences, both
        because the field already routes round every obstacle cell: only the next stretch is checked
        (a direction free for the whole look-ahead must not win over the field's direction merely
        for being long and free), and the grid is checked along the centre line, the body being
        kept clear by the echoes (a coarse cell holding a wall is far wider than the wall: a
        body-wide check against it blocks every direction along a maze's corridor)."""
        p = self.p
        self.squeezed = False
        check = min(p.lookahead_m, max(obs.grid.cell_size_m, CHECK_M))
        free = steering.grid_free_length(obs, self.dirs, check, 0.0)
        dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
        best = self._allowed(obs, score, p.clearance_m, free, check, dist_goal)
        return self._squeeze_or(obs, score, descends, best, free, check, dist_goal)

    def _squeeze_or(self, obs: Observation, score: np.ndarray, descends: np.ndarray | None,
                    best: tuple[int, np.ndarray] | None, free: np.ndarray, check: float,
                    dist_goal: float) -> float | None:
        """The rest of :meth:`choose`, from the choice at the clearance ``best``
        (:meth:`_allowed`'s): the squeeze when that has gone down the field for none of
        ``squeeze_after_s``, else ``best``'s direction."""
        p = self.p
        blocked = (descends is not None and p.squeeze_m < p.clearance_m
                   and (best is None or not best[1][descends].any()))
        if not blocked:
            self._blocked_since = None
        elif self._blocked_since is None:
            self._blocked_since = obs.time_s
        if blocked and obs.time_s - self._blocked_since >= p.squeeze_after_s - 1e-9:
            # Nothing keeping the clearance has gone down the field for squeeze_after_s:
            # squeeze, if that does.
            squeezed = self._allowed(obs, score, p.squeeze_m, free, check, dist_goal, descends)
            if squeezed is not None:
                self.squeezed = True
                return float(self.dirs[squeezed[0]])
        return None if best is None else float(self.dirs[best[0]])

    def _allowed(self, obs: Observation, score: np.ndarray, clearance_m: float, free: np.ndarray,
                 check: float, dist_goal: float, among: np.ndarray | None = None
                 ) -> tuple[int, np.ndarray] | None:
        """For :meth:`choose`: the index of the best-scoring direction (among those where
        ``among``) whose corridor holds no echo for ``clearance_m`` and whose centre line is
        ``free`` for ``check`` m (or half that when none is), and the directions so allowed;
        ``None`` when there is none."""
        half_w = pioneer.HALF_WIDTH_M + clearance_m
        blocked = steering.echo_blocked(obs, self.dirs, half_w,
                                        pioneer.FRONT_M + clearance_m + 0.1)
        ok = np.empty(len(free), dtype=bool)
        best = _pick(blocked, blocked if among is None else among, among is not None, free,
                     score, min(check, dist_goal) - 1e-9, min(check / 2.0, dist_goal) - 1e-9, ok)
        return None if best < 0 else (best, ok)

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
            robot_rc = clip_cell(grid, obs.x_m, obs.y_m)
            f0 = field[robot_rc]
            field = np.where(blocked, np.inf, field)
            field[robot_rc] = f0
        cs = grid.cell_size_m
        step, n = self._ray_samples(cs)
        fr0 = (obs.y_m - grid.y_min_m) / cs - 0.5
        fc0 = (obs.x_m - grid.x_min_m) / cs - 0.5
        fall = ray_fall(field, fr0, fc0, self.dirs, step, n)
        f0 = float(field_at(field, fr0, fc0))
        # Near the goal the field cannot fall by a whole look-ahead: normalise by what it can.
        length = max(min(n * step, f0), 0.5)
        _normalise(fall, length)
        return fall

    def _ray_samples(self, cell_size_m: float) -> tuple[float, int]:
        """:meth:`progress`'s rays: the step between their points (cells: half a cell, at most
        0.1 m) and the number of points out to ``field_lookahead_m``."""
        step = min(0.5, 0.1 / cell_size_m)
        return step, max(1, int(self.p.field_lookahead_m / cell_size_m / step + 1e-9))

    def _empty_ahead(self, obs: Observation) -> np.ndarray:
        """Per candidate direction, the mean empty mass ahead (not yet weighted)."""
        return steering.mean_along(obs, obs.grid.masses[..., E], self.dirs, self.p.lookahead_m)


