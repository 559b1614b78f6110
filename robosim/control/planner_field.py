"""The planner's field staging: the cost-to-go field planned in stages of less obstacle growth,
then on the raw decisions, then with cells by the robot and the goal opened; and the soft field
the robot steers on when none reaches the goal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim._jit import njit
from robosim.control.base import Observation
from robosim.control.planner_memory import SQUARE3, clip_cell
from robosim.control.planner_params import PlannerParams
from robosim.control.planner_rays import first_blocked
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN
from robosim.evidence.grid import EvidenceGrid
from robosim.paths.repair import NO_CELLS, CostToGo
from robosim.paths.traversal import (
    TraversalCost,
    block_cells_for,
    disc_offsets_shared,
    inflate_cells_for,
    traversal_cost,
    traversal_cost_unchecked,
)
from robosim.paths.wavefront import cost_to_go

#: The last resort of the planner opens the decided obstacle cells whose centres lie within this
#: distance (metres) of the goal, and the goal cell's 3 x 3 neighbourhood: far sonar readings smear
#: the walls of a corner over about that much (the arc of a 15° beam at 4.5 m is 1.2 m wide) until
#: the robot comes closer, and a goal in a corner must not look walled off from afar.
GOAL_OPEN_M = 1.2
#: When the goal is unreachable on every stage, the planner steers on a field where obstacle cells
#: cost this much (cells of empty travel each) and reports stuck only once the first obstacle
#: cell on that field's way, the cheapest breach, lies within ``BREACH_NEAR_M`` of the robot
#: (:mod:`robosim.control.planner`): a passage closed by readings from afar is gone to and
#: looked at before the run is given up.
SOFT_OBSTACLE_COST = 50.0
#: On that field, an obstacle cell that echoes marked but none from within ``inspect_m``
#: crossed with its arc (a cell not yet looked at up close) costs this much instead: the
#: breaches that are only readings from afar are tried first, and the clock does not run at one.
#: A one-metre gap beside a maze's border is smeared shut by every beam that grazes it from a
#: distance; the walls round the robot, which it has driven along, have been looked at.
SOFT_UNINSPECTED_COST = 10.0


class StageFields:
    """The planner's cost-to-go fields kept from step to step, one :class:`CostToGo` per stage
    (obstacle growth, held decisions or not, last resort) and one for the soft field: each
    step's field is a repair of the same stage's last one, equal to it computed afresh (see
    :func:`~robosim.paths.repair.repair_field`). Why per stage: a stage's costs change from
    one step to the next only where the sonars saw, while two stages' costs differ
    everywhere near an obstacle."""

    def __init__(self) -> None:
        self._by_stage: dict[tuple, CostToGo] = {}
        self._costs: dict[tuple, TraversalCost] = {}
        # Per stage, the TraversalCost's call whose array (not an opened copy) the field was
        # last made for: the next field, of its next call's array, needs compare only the
        # cells that call changed.
        self._made_for: dict[tuple, int] = {}
        # Per stage, the memory's call whose decisions its TraversalCost was last given.
        self._cost_for: dict[tuple, int] = {}
        # The checks' decisions (see through()): the array, the cells it makes unknown and
        # their number, and what it was made of: (stage, its TraversalCost's call, the
        # memory's call; None where not those), or None.
        self._checks: tuple[np.ndarray, np.ndarray, int] | None = None
        self._checks_of: tuple | None = None

    def cost(self, stage: tuple, decisions: np.ndarray, *,
             moved: tuple[int, np.ndarray | None] | None = None, **params) -> np.ndarray:
        """``stage``'s traversal cost of ``decisions`` (C-contiguous int8 codes), updated
        from its last (:class:`~robosim.paths.traversal.TraversalCost`: read-only, held until
        the stage's next cost); ``params`` as :func:`~robosim.paths.traversal.traversal_cost`
        takes them. ``moved``: the number of the memory's call that made ``decisions`` and
        ``params['soft']``, and the cells where they differ from its call before
        (:attr:`~robosim.control.planner_memory.CellMemory.changed`): when the stage's last
        cost was of that call's, only those cells are compared."""
        costs = self._costs.get(stage)
        if costs is None:
            costs = self._costs[stage] = TraversalCost()
        cells = None
        if moved is not None:
            if self._cost_for.get(stage) == moved[0] - 1:
                cells = moved[1]
            self._cost_for[stage] = moved[0]
        else:
            self._cost_for.pop(stage, None)
        return costs(decisions, moved=cells, **params)

    def __call__(self, stage: tuple, cost: np.ndarray, goal_rc: tuple[int, int], *,
                 near_rc: tuple[int, int] | None = None, margin: float = 0.0) -> np.ndarray:
        """The cost-to-go of ``cost`` to ``goal_rc`` (:func:`cost_to_go`), for ``stage``:
        the whole field, or with ``near_rc`` final below that cell's value plus ``margin``
        (see :class:`~robosim.paths.repair.CostToGo`). Read-only, and the stage's own: the
        stage's next call or :meth:`settle` changes it in place (copy it to keep it)."""
        field = self._by_stage.get(stage)
        if field is None:
            field = self._by_stage[stage] = CostToGo()
        costs = self._costs.get(stage)
        changed = None
        if costs is not None and cost is costs.kept:
            last = self._made_for.get(stage)
            if last == costs.calls - 1:
                changed = costs.changed
            elif last == costs.calls:
                changed = NO_CELLS
            self._made_for[stage] = costs.calls
        else:
            self._made_for.pop(stage, None)
        return field(cost, goal_rc, near_rc=near_rc, margin=margin, changed=changed,
                     copy=False)

    def through(self, stage: tuple, dec: np.ndarray, cost: np.ndarray,
                moved: tuple[int, np.ndarray | None] | None) -> np.ndarray | None:
        """:func:`checks_decisions` of ``dec`` (the memory's, of its call ``moved[0]``) and
        ``stage``'s ``cost``, updated from the last call's where both are one call on from
        it: only the cells ``moved[1]`` (the memory's changed cells) and the cost's
        ``changed`` list name are computed again (an opened copy of the cost, another stage
        or a break in either chain: every cell). The array is this object's own, read-only,
        changed in place by the next call."""
        costs = self._costs.get(stage)
        kept = costs is not None and cost is costs.kept
        made = (stage, costs.calls if kept else None,
                None if moved is None else moved[0], dec.shape, dec.dtype)
        last, self._checks_of = self._checks_of, made
        checks = self._checks
        if (checks is not None and last is not None and kept and moved is not None
                and moved[1] is not None and costs.changed is not None
                and last[0] == stage and last[1] == made[1] - 1 and last[2] == made[2] - 1
                and last[3:] == made[3:]):
            out, thru, count = checks
            out.setflags(write=True)
            count = _through_at(dec, cost, out, thru, moved[1], count)
            if count >= 0:
                count = _through_at(dec, cost, out, thru, costs.changed, count)
            if count < 0:  # the next call starts afresh
                self._checks = self._checks_of = None
                raise ValueError(f"through: cell indices must lie in 0..{dec.size - 1}")
        else:
            out, thru = np.empty_like(dec), np.empty(dec.shape, dtype=np.bool_)
            count = _through(dec, cost, out, thru)
        out.setflags(write=False)
        self._checks = (out, thru, count)
        return out if count else None

    def exact_below(self, stage: tuple) -> float:
        """Below which value ``stage``'s last field is final (inf: all of it)."""
        return self._by_stage[stage].exact_below

    def settle(self, stage: tuple, bound: float) -> np.ndarray:
        """``stage``'s last field with every value below ``bound`` final (inf: all), as
        :meth:`__call__` gives it (read-only, changed in place by the stage's next call)."""
        return self._by_stage[stage].settle(bound, copy=False)

    @property
    def full(self) -> int:
        """Fields computed afresh so far, over the stages."""
        return sum(f.full for f in self._by_stage.values())

    @property
    def repairs(self) -> int:
        """Fields repaired so far, over the stages."""
        return sum(f.repairs for f in self._by_stage.values())

    @property
    def repaired_cells(self) -> int:
        """Cells the repairs set again, over the stages."""
        return sum(f.repaired_cells for f in self._by_stage.values())


@dataclass(frozen=True)
class StagedField:
    """A planned field, ``(ny, nx)`` cells of cost to the goal (inf: unreachable; with
    :class:`StageFields`, read-only and its stage's own, see :meth:`StageFields.__call__`),
    and how it was made: ``checks_dec``, the decisions with the decided obstacle cells it
    goes through made unknown, for the planner's local checks (None: it goes through none);
    ``inflate_used``, the obstacle growth of its stage (cells); ``last_resort``, whether
    cells by the robot and the goal were opened; ``held_used``, whether it was planned on the
    held decisions; ``opened_at``, the robot cell it depends on (None: none); ``replans``,
    the fields computed to find it; ``cost``, its stage's traversal cost (read-only, held
    until that stage's next cost); ``stage``, the key of its stage's field in the
    :class:`StageFields` (None: none was given); ``exact_below``, below which value the field
    is final (inf: all of it; see :class:`~robosim.paths.repair.CostToGo`)."""

    field: np.ndarray
    checks_dec: np.ndarray | None
    inflate_used: int
    last_resort: bool
    held_used: bool
    opened_at: tuple[int, int] | None
    replans: int
    cost: np.ndarray
    stage: tuple | None = None
    exact_below: float = math.inf


def stage_field(*, dec: np.ndarray, plan_dec: np.ndarray, robot_rc: tuple[int, int],
            goal_rc: tuple[int, int], grid: EvidenceGrid, goal_xy: tuple[float, float],
            soft: np.ndarray, p: PlannerParams,
            fields: StageFields | None = None, plan_is_dec: bool | None = None,
            checked: bool = False, margin: float | None = None,
            moved: tuple[int, np.ndarray | None] | None = None) -> StagedField:
    """Compute the field on ``plan_dec`` (the decisions with the held and the echo cells as
    obstacles; the band and the unconfirmed cells' cost on every stage) with the full
    obstacle growth (``p.block_m``), then less growth cell by cell down to none,
    until the robot's cell reaches the goal; failing that on the current decisions ``dec``
    with no growth, and last with the decided obstacle cells next to the robot and near the
    goal opened. With ``fields``, each stage's field is repaired from that stage's last one
    (:class:`StageFields`: the same field, faster) instead of computed afresh. ``plan_is_dec``:
    whether ``plan_dec`` equals ``dec``, when the caller knows (None: compared here);
    ``checked``: both are C-contiguous int8 decision codes (the grid's own, through
    :meth:`~robosim.control.planner_memory.CellMemory.step`), so the costs are made without
    checking them again (the checks' numpy calls cost more than the kernel on a small grid).
    ``margin`` (with ``fields``): the field need be final only below the robot cell's value
    plus this much (cost units), as :attr:`StagedField.exact_below` then says (None: all of
    it); whether the robot's cell reaches the goal is decided all the same. ``moved`` (with
    ``fields``): which of the memory's calls made ``dec``, ``plan_dec`` and ``soft``, and
    the cells where they changed (see :meth:`StageFields.cost`)."""
    band = inflate_cells_for(p.inflate_m, grid.cell_size_m)
    full = min(band, block_cells_for(p.block_m, grid.cell_size_m))
    stages = [(plan_dec, k, False) for k in range(full, -1, -1)]
    if not (np.array_equal(plan_dec, dec) if plan_is_dec is None else plan_is_dec):
        stages.append((dec, 0, False))
    stages.append((dec, 0, True))
    replans = 0
    cost_of = traversal_cost_unchecked if checked else traversal_cost
    for stage_dec, k, last_resort in stages:
        stage = (k, stage_dec is plan_dec, last_resort)
        params = dict(inflate_cells=k, unknown_cost=p.unknown_cost, band_cells=band,
                      band_cost=p.near_cost, soft=soft, soft_cost=p.unconfirmed_cost)
        if fields is not None and checked:  # updated where the decisions changed
            cost = fields.cost(stage, stage_dec, moved=moved, **params)
        else:
            cost = cost_of(stage_dec, **params)
        robot_dependent = False
        # Made only when a cell is opened (most steps open none): whole-grid arrays.
        base = obstacle = None
        for rc in (robot_rc, goal_rc):
            opened = False
            blocked_rc = not cost[rc] < math.inf
            if (blocked_rc or last_resort) and base is None:
                cost = cost.copy()  # opened for this step only (the kept one is read-only)
                obstacle = stage_dec == OBSTACLE
                # The cost of an opened cell: its own, or an unknown cell's for an obstacle cell.
                base = np.where(stage_dec == EMPTY, 1.0, p.unknown_cost)
            if blocked_rc:
                open_cells(cost, base, ~obstacle, rc, disc_offsets_shared(k))
                opened = True
            if last_resort:
                near = SQUARE3 if rc == robot_rc else near_goal(grid, goal_rc, goal_xy)
                open_cells(cost, base, np.ones_like(obstacle), rc, near)
                opened = True
            robot_dependent |= opened and rc == robot_rc
        if fields is None:
            field = cost_to_go(cost, goal_rc)
        else:
            # Bounded by the robot's value: where the robot cannot reach the goal, the
            # wavefront runs to its end, so that is decided as in the whole field.
            field = fields(stage, cost, goal_rc, near_rc=None if margin is None else robot_rc,
                           margin=0.0 if margin is None else margin)
        replans += 1
        if field[robot_rc] < math.inf:
            break
    if fields is not None and checked:
        checks_dec = fields.through(stage, dec, cost, moved)
    else:
        checks_dec = checks_decisions(dec, cost)
    return StagedField(field=field, checks_dec=checks_dec,
                       inflate_used=k, last_resort=last_resort,
                       held_used=stage_dec is plan_dec,
                       opened_at=robot_rc if robot_dependent else None, replans=replans,
                       cost=cost, stage=None if fields is None else stage,
                       exact_below=math.inf if fields is None else fields.exact_below(stage))


@njit(cache=True)
def _through(dec, cost, out, thru):  # pragma: no cover - numba
    """:func:`checks_decisions` into ``out``, and into ``thru`` the cells it made unknown;
    returns their number."""
    ny, nx = dec.shape
    count = 0
    for r in range(ny):
        for c in range(nx):
            d = dec[r, c]
            t = d == OBSTACLE and cost[r, c] < np.inf
            thru[r, c] = t
            if t:
                d = UNKNOWN
                count += 1
            out[r, c] = d
    return count


@njit(cache=True)
def _through_at(dec, cost, out, thru, cells, count):  # pragma: no cover - numba
    """:func:`_through` for the cells ``cells`` (flat indices) only, the others known to be
    as ``out`` and ``thru`` hold them from the last call, ``count`` that call's number;
    returns the new number (-1 for an index outside the grid; nothing is changed then)."""
    nx = dec.shape[1]
    for t in range(cells.shape[0]):
        if not 0 <= cells[t] < dec.size:
            return -1
    for t in range(cells.shape[0]):
        r = cells[t] // nx
        c = cells[t] % nx
        d = dec[r, c]
        now = d == OBSTACLE and cost[r, c] < np.inf
        if now != thru[r, c]:
            count += 1 if now else -1
            thru[r, c] = now
        out[r, c] = UNKNOWN if now else d
    return count


def checks_decisions(dec: np.ndarray, cost: np.ndarray) -> np.ndarray | None:
    """The decisions the planner's local checks read: ``dec`` (int8 codes) with its obstacle
    cells of finite ``cost`` (those the field goes through) made unknown, read-only; None
    when there is none (the checks then read ``dec`` itself)."""
    out = np.empty_like(dec)
    count = _through(dec, cost, out, np.empty(dec.shape, dtype=np.bool_))
    out.setflags(write=False)  # read by every step's checks until the next field
    return out if count else None


def soft_field(*, obs: Observation, robot_rc: tuple[int, int], dec: np.ndarray,
           uninspected: np.ndarray, unknown_cost: float,
           fields: StageFields | None = None) -> tuple[np.ndarray, float, bool]:
    """The field with every obstacle cell passable at :data:`SOFT_OBSTACLE_COST` (no growth),
    and the distance, metres, from the robot to the first obstacle cell on its steepest
    descent: the cheapest breach of what closes the goal off (0 if there is none). With
    ``fields``, the field is repaired from the last soft field (see :func:`stage_field`)."""
    grid = obs.grid
    cost = traversal_cost(dec, inflate_cells=0, unknown_cost=unknown_cost)
    cost[~np.isfinite(cost)] = SOFT_OBSTACLE_COST
    far = uninspected
    cost[far] = SOFT_UNINSPECTED_COST
    goal_rc = clip_cell(grid, *obs.goal_xy)
    soft = cost_to_go(cost, goal_rc) if fields is None else fields(("soft",), cost, goal_rc)
    r, c = first_blocked(soft, dec == OBSTACLE, robot_rc[0], robot_rc[1])
    inspected = bool(r < 0 or not far[r, c])
    if r < 0:
        return soft, 0.0, inspected
    bx, by = grid.cell_center(r, c)
    return soft, float(math.hypot(float(bx) - obs.x_m, float(by) - obs.y_m)), inspected


def near_goal(grid: EvidenceGrid, goal_rc: tuple[int, int],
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


def open_cells(cost: np.ndarray, base: np.ndarray, may_open: np.ndarray, rc: tuple[int, int],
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


def clear_line(field: np.ndarray, grid: EvidenceGrid, x: float, y: float, gx: float,
                gy: float) -> bool:
    """Whether the straight segment from (x, y) to (gx, gy), metres, crosses only cells where
    the field is finite (sampled every quarter cell)."""
    n = max(2, math.ceil(math.hypot(gx - x, gy - y) / (grid.cell_size_m / 4)))
    t = np.linspace(0.0, 1.0, n + 1)
    row, col = grid.cell_of(x + t * (gx - x), y + t * (gy - y))
    ny, nx = grid.shape
    return bool(np.isfinite(field[np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1)]).all())
