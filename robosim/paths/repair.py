"""The cost-to-go field repaired where the costs changed: :class:`CostToGo`.

:func:`repair_field` (compiled) gives bit for bit the field of
:func:`~robosim.paths.wavefront.dijkstra` by repairing the last one where the costs changed,
wholly or only below a bound (D* Lite's economy); :class:`CostToGo` keeps its arrays from call
to call. Units as :mod:`robosim.paths.base` states. Nothing is compiled at import.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from robosim._jit import njit
from robosim.paths.base import (
    REPAIR_BAD_CELL,
    REPAIR_BAD_COST,
    REPAIR_GOAL_BLOCKED,
    REPAIR_GOAL_FLIPPED,
    REPAIR_USE_DIJKSTRA,
    SQRT2,
    RepairArrays,
    RepairRequest,
    RepairResult,
    RepairScratch,
)
from robosim.paths.wavefront import cost_to_go

__all__ = ["NO_CELLS", "RATIO_MIN", "CostToGo", "repair_field"]

#: The repair (:func:`repair_field`) works only on costs whose every finite value lies within
#: this factor of the largest: then every step is long enough that ``fl(d + step) > d`` for every
#: distance ``d`` on the grid (the field is the one fixed point, see :func:`repair_field`), and its
#: bucket queue needs at most ``sqrt 2 / RATIO_MIN + 2`` buckets. Other costs (zeros, a cell a
#: million times dearer than another) are computed afresh by :func:`dijkstra`.
RATIO_MIN = 1e-4
#: No cells, for :class:`CostToGo`'s ``changed`` (nothing changed). Writable (it has no
#: element to write): a read-only array would be another type to numba, and the repair
#: compiled once more for it.
NO_CELLS = np.zeros(0, dtype=np.int64)


def repair_field(arrays: RepairArrays, scratch: RepairScratch,
                 request: RepairRequest) -> RepairResult:
    """The cost-to-go of ``request.cost (ny, nx)`` to the cell ``request.goal``, by repairing
    the field kept in ``arrays`` (``request.fresh`` False) or afresh: bit for bit
    :func:`dijkstra`'s field, wholly or below a bound (D* Lite's economy, see below). Used
    through :class:`CostToGo`. The records (:class:`~robosim.paths.base.RepairArrays`,
    :class:`~robosim.paths.base.RepairScratch`, :class:`~robosim.paths.base.RepairRequest`)
    and the padded arrays are described in :mod:`robosim.paths.base`; returns a
    :class:`~robosim.paths.base.RepairResult`.

    ``arrays.costs`` receives the costs, and ``arrays.field`` and ``arrays.parents`` are
    repaired in place; the scratch space's marks are zero, and left zero.

    The bound: the wavefront stops once every cell whose value is below ``request.limit`` is
    final (``request.robot`` < 0) or, with ``robot``, below the robot cell's value plus
    ``request.margin``, as D* Lite stops once the start is settled: what lies farther from the
    goal than the robot and the cells it reads is left for a later call. The cells then
    waiting in the queue are kept in ``arrays.carry_cells``/``carry_keys`` (of which
    ``request.ncarry`` hold the last call's) and go back into the next call's wavefront.
    Every cell whose value lies below the bound returned is final (equal to the full
    computation's); every other cell's final value is at least the bound, and the field holds
    the length of a real path from it (at least its final value). ``limit`` = inf and
    ``robot`` < 0: the whole field.

    The changed costs: with ``request.nchanged`` < 0 (and always with ``fresh``) every cell's
    cost is compared with ``arrays.old_costs``' and copied into ``arrays.costs``, and
    ``arrays.span`` receives the least and the greatest finite cost. Otherwise ``costs`` must
    equal ``old_costs``, and only the cells ``request.changed[:nchanged]`` are compared and
    copied, both into ``costs`` and, once the repair is done, into ``old_costs`` (so that the
    two are equal again); the costs' range is then ``span`` widened by the changed cells'.
    Why: on the maze of ``perf/profile_planner.py`` the pass over every cell to find the few
    dozen the sonars changed was 15-30% of a repair.

    The status (:attr:`~robosim.paths.base.RepairResult.status`): the cells set again, or
    :data:`~robosim.paths.base.REPAIR_BAD_COST`, :data:`~robosim.paths.base.REPAIR_USE_DIJKSTRA`,
    :data:`~robosim.paths.base.REPAIR_GOAL_FLIPPED` or
    :data:`~robosim.paths.base.REPAIR_BAD_CELL` (see there).

    The repair: only cells whose step to their parent became dearer (or impassable) lose their
    value, with every cell whose parent chain runs through them (their values may rise); those
    cells, and every cell within one step of a cell whose cost changed (its steps may have
    become cheaper), take the best value their neighbours offer, and a wavefront spreads the
    lowered values from there. Why that is exactly the full computation: :func:`dijkstra`'s
    field is the one solution of ``D[goal] = 0, D[v] = min over v's allowed steps of
    fl(D[u] + step(u, v))`` (float addition is monotone and every step is long enough that
    ``fl(d + step) > d``, so the least cell where two solutions differ would prove itself
    wrong); the cells kept hold sums along real paths under the new costs, never below the
    solution; and every cell whose value must fall is either seeded from a neighbour that holds
    its final value or reached by the wavefront from one. The same argument frees the order of
    the wavefront: it is a bucket queue (Dial's, buckets as wide as the least cost, or
    the bound on it kept, so no wider than the cheapest step), two to three times faster
    than a binary heap, with the same result. ``tests/paths/test_repair.py``
    checks it against :func:`dijkstra` on random sequences of changes."""
    return RepairResult._make(_repair_flat(*arrays, *scratch, *request))


@njit(cache=True, error_model="numpy")
def _repair_flat(old_costs, costs, field, parents, carry_cells, carry_keys, span, marks, cells,
                 seed_cells, seed_keys, links, keys, cost, goal, fresh, ncarry, robot, margin,
                 limit, changed, nchanged):  # pragma: no cover - numba
    """:func:`_repair` of the records made of these fields (theirs, in their order), its
    result as a plain tuple. Why flat: numba reads a record argument's type field by field
    and name by name on every call (about a microsecond a record), and boxes a record it
    returns through Python; arrays and numbers it reads from a table. On a small repair the
    records cost as much again as the repair."""
    out = _repair(RepairArrays(old_costs, costs, field, parents, carry_cells, carry_keys, span),
                  RepairScratch(marks, cells, seed_cells, seed_keys, links, keys),
                  RepairRequest(cost, goal, fresh, ncarry, robot, margin, limit, changed,
                                nchanged))
    return out.status, out.ncarry, out.bound


@njit(cache=True, error_model="numpy")
def _repair(arrays, scratch, request):  # pragma: no cover - numba
    """:func:`repair_field`, compiled."""
    out = _repair_core(arrays, scratch, request)
    cost, changed, nchanged = request.cost, request.changed, request.nchanged
    if out.status >= 0 and nchanged >= 0 and not request.fresh:
        old_pc, pc = arrays.old_costs, arrays.costs
        W = cost.shape[1] + 2
        for t in range(nchanged):
            i = (changed[t] // cost.shape[1] + 1) * W + 1 + changed[t] % cost.shape[1]
            old_pc[i] = pc[i]
    return out


@njit(cache=True, inline="always")
def _near(near, seeds, ns, i, W):  # pragma: no cover - numba
    """The padded cell ``i``'s 3 x 3 block marked ``near`` and appended to ``seeds`` (those
    not marked already); the new count."""
    for j in (i - W - 1, i - W, i - W + 1, i - 1, i, i + 1, i + W - 1, i + W, i + W + 1):
        if near[j] == 0:
            near[j] = 1
            seeds[ns] = j
            ns += 1
    return ns


@njit(cache=True, error_model="numpy")
def _repair_core(arrays, scratch, request):  # pragma: no cover - numba
    """:func:`repair_field` but for the copy of the changed costs into ``old_costs``: a
    :class:`~robosim.paths.base.RepairResult`, whose status may be
    :data:`~robosim.paths.base.REPAIR_GOAL_BLOCKED` too."""
    cost, goal, fresh = request.cost, request.goal, request.fresh
    ncarry, robot, margin, limit = request.ncarry, request.robot, request.margin, request.limit
    changed, nchanged = request.changed, request.nchanged
    old_pc, pc, pd, pp = arrays.old_costs, arrays.costs, arrays.field, arrays.parents
    carry_i, carry_k, span = arrays.carry_cells, arrays.carry_keys, arrays.span
    marks, idx, links, keys = scratch.marks, scratch.cells, scratch.links, scratch.keys
    sidx, skey = scratch.seed_cells, scratch.seed_keys
    ny, nx = cost.shape
    W = nx + 2
    n = (ny + 2) * W
    # No array is reassigned below: numba then keeps them in registers (growing the queue's
    # arrays on demand made the wavefront five times slower).
    near = marks[0]
    invalid = marks[1]
    seeds = idx[0]
    stack = idx[1]
    e_next = links[0]
    e_cell = links[1]
    cap = keys.shape[0]
    # 1. The new costs in; their range; the cells within one step of a changed cost ("near").
    ns = 0
    listed = nchanged >= 0 and not fresh
    if listed:
        lo = span[0]
        hi = span[1]
        for t in range(nchanged):
            if not 0 <= changed[t] < ny * nx:
                for s in range(ns):
                    near[seeds[s]] = 0
                return RepairResult(REPAIR_BAD_CELL, 0, np.inf)
            r = changed[t] // nx
            c = changed[t] % nx
            v = cost[r, c]
            if not v >= 0.0:
                for s in range(ns):
                    near[seeds[s]] = 0
                return RepairResult(REPAIR_BAD_COST, 0, np.inf)
            i = (r + 1) * W + 1 + c
            pc[i] = v
            if v < np.inf:
                lo = min(lo, v)
                hi = max(hi, v)
            if v == old_pc[i]:
                continue
            ns = _near(near, seeds, ns, i, W)
    else:
        lo = np.inf
        hi = 0.0
        for r in range(ny):
            base = (r + 1) * W + 1
            for c in range(nx):
                v = cost[r, c]
                if not v >= 0.0:
                    for s in range(ns):
                        near[seeds[s]] = 0
                    return RepairResult(REPAIR_BAD_COST, 0, np.inf)
                i = base + c
                pc[i] = v
                if v < np.inf:
                    lo = min(lo, v)
                    hi = max(hi, v)
                if fresh or v == old_pc[i]:
                    continue
                ns = _near(near, seeds, ns, i, W)
    span[0] = lo
    span[1] = hi
    status = 0
    if not (pc[goal] < np.inf):
        if fresh:
            pd[:] = np.inf
            pp[:] = -1
        elif old_pc[goal] < np.inf:
            status = REPAIR_GOAL_FLIPPED
        # else: impassable before and now, the field is inf everywhere already
        if status == 0:  # done: nothing reaches an impassable goal
            status = REPAIR_GOAL_BLOCKED
    elif not fresh and not (old_pc[goal] < np.inf):
        status = REPAIR_GOAL_FLIPPED
    # Every step at least lo: the distances stay below n * hi * 2, whose spacing must be finer
    # than half the shortest step for fl(d + step) > d.
    elif not (lo > 0.0 and lo >= RATIO_MIN * hi) or n * hi * 2.0 * 2.0 ** -50 >= lo:
        status = REPAIR_USE_DIJKSTRA
    if status != 0:
        for s in range(ns):
            near[seeds[s]] = 0
        return RepairResult(0 if status == REPAIR_GOAL_BLOCKED else status, 0, np.inf)
    D = (1, -1, W, -W, W + 1, W - 1, -W + 1, -W - 1)
    sq = SQRT2 * 0.5
    # 2.-4. The cells whose values may rise lose them; the seeds of the wavefront.
    m = 0
    work = 0
    if fresh:
        pd[:] = np.inf
        pp[:] = -1
        pd[goal] = 0.0
        skey[0] = 0.0
        sidx[0] = goal
        m = 1
    else:
        top = 0
        for s in range(ns):
            v = seeds[s]
            if v == goal or not pd[v] < np.inf:
                continue
            u = pp[v]
            if _padded_step(pc, u, v - u, W, sq) > _padded_step(old_pc, u, v - u, W, sq):
                invalid[v] = 1
                stack[top] = v
                top += 1
        while top > 0:  # the subtrees of the roots
            top -= 1
            u = stack[top]
            pd[u] = np.inf
            pp[u] = -1
            work += 1
            for q in range(8):
                j = u + D[q]
                if pp[j] == u and invalid[j] == 0:
                    invalid[j] = 1
                    stack[top] = j
                    top += 1
                    if near[j] == 0:  # a seed too
                        near[j] = 1
                        seeds[ns] = j
                        ns += 1
        for s in range(ns):
            v = seeds[s]
            near[v] = 0  # the marks left zero for the next call
            invalid[v] = 0
            if v == goal:
                continue
            if not pc[v] < np.inf:
                pd[v] = np.inf
                pp[v] = -1
                continue
            best = pd[v]
            best_u = -1
            for q in range(8):
                u = v + D[q]
                if not pd[u] < np.inf:
                    continue
                nd = pd[u] + _padded_step(pc, u, v - u, W, sq)
                if nd < best:
                    best = nd
                    best_u = u
            if best_u >= 0:
                pd[v] = best
                pp[v] = best_u
                skey[m] = best
                sidx[m] = v
                m += 1
    m1 = m  # the new seeds, unsorted; then the last call's queue, sorted (see _carry)
    for t in range(ncarry):  # where it still holds the cell's value
        v = carry_i[t]
        if pd[v] == carry_k[t]:
            skey[m] = carry_k[t]
            sidx[m] = v
            m += 1
    if m == 0:
        return RepairResult(work, 0, np.inf)
    # 5. The wavefront: a circular bucket queue, buckets lo wide (no step is shorter, so a cell
    # popped from the current bucket pushes its neighbours into later ones); the seeds, sorted,
    # go in as the queue comes within one lap of them.
    inv = 1.0 / lo
    nb = int(math.ceil(SQRT2 * hi * inv)) + 3
    head = np.full(nb, -1, dtype=np.int64)
    ne = 0
    live = 0
    order = _merged_order(skey, m1, m)
    sp = 0
    cur = int(math.floor(skey[order[0]] * inv))
    while True:
        # Where the wavefront stops (see below): the robot's value only falls while it runs.
        target = limit if robot < 0 else pd[robot] + margin
        while sp < m:  # the seeds within one lap of the current bucket
            k = order[sp]
            b = int(math.floor(skey[k] * inv))
            # Not those the wavefront stops before (most of the last call's queue): they
            # stay in order for the next call, not put in and taken out of the buckets.
            if b >= cur + nb - 1 or (b - 1) * lo > target:
                break
            if ne == cap:
                return RepairResult(REPAIR_USE_DIJKSTRA, 0, np.inf)
            e_cell[ne] = sidx[k]
            keys[ne] = skey[k]
            e_next[ne] = head[b % nb]
            head[b % nb] = ne
            ne += 1
            live += 1
            sp += 1
        if live == 0:
            if sp == m:
                break
            cur = int(math.floor(skey[order[sp]] * inv))
            if (cur - 1) * lo <= target:
                continue
        # Every bucket below cur is empty: every value below (cur - 1) * lo is final (a value
        # in a bucket below cur, with margin for the rounding of its bucket's index).
        bound = (cur - 1) * lo
        if bound > target:
            return RepairResult(work, _carry(head, cur, e_next, e_cell, keys, order, sidx, skey,
                                             sp, m, pd, near, carry_i, carry_k), bound)
        slot = cur % nb
        e = head[slot]
        if e < 0:
            cur += 1
            continue
        head[slot] = e_next[e]
        live -= 1
        u = e_cell[e]
        d = keys[e]
        if d > pd[u]:
            continue  # lowered again since
        work += 1
        cu = pc[u]
        for q in range(8):
            v = u + D[q]
            cv = pc[v]
            if not cv < np.inf:
                continue
            if q >= 4:  # diagonal: both side cells must be passable (no corner cutting)
                dr = W if q < 6 else -W
                if not (pc[u + D[q] - dr] < np.inf and pc[u + dr] < np.inf):
                    continue
                nd = d + sq * (cu + cv)
            else:
                nd = d + 0.5 * (cu + cv)
            if nd < pd[v]:
                pd[v] = nd
                pp[v] = u
                if ne == cap:
                    return RepairResult(REPAIR_USE_DIJKSTRA, 0, np.inf)
                b = int(math.floor(nd * inv)) % nb
                e_cell[ne] = v
                keys[ne] = nd
                e_next[ne] = head[b]
                head[b] = ne
                ne += 1
                live += 1
    return RepairResult(work, 0, np.inf)


@njit(cache=True, inline="always")
def _keep(u, key, pd, mark, carry_i, carry_k, nc):  # pragma: no cover - numba
    """:func:`_carry`'s entry ``(u, key)`` appended at ``nc`` if it still holds the cell's
    value and the cell is not kept already (``mark``); the new count."""
    if key == pd[u] and mark[u] == 0:
        mark[u] = 1
        carry_i[nc] = u
        carry_k[nc] = key
        nc += 1
    return nc


@njit(cache=True)
def _carry(head, cur, e_next, e_cell, keys, order, sidx, skey, sp, m, pd, mark, carry_i,
           carry_k):  # pragma: no cover - numba
    """The entries left in :func:`repair_field`'s queue (its buckets, and the seeds from
    ``sp`` on) that still hold their cell's value, each cell once (``mark``, zero, is left
    zero), into ``carry_i``/``carry_k``, sorted by key; returns their count. The buckets are
    walked from the current one, so the entries come out sorted but within a bucket, and
    the sort that follows has little to do (sorting the next call's seeds afresh cost a
    fifth of a repair)."""
    nc = 0
    nb = head.shape[0]
    for j in range(nb):
        e = head[(cur + j) % nb]
        while e >= 0:
            nc = _keep(e_cell[e], keys[e], pd, mark, carry_i, carry_k, nc)
            e = e_next[e]
    for t in range(sp, m):
        k = order[t]
        nc = _keep(sidx[k], skey[k], pd, mark, carry_i, carry_k, nc)
    for t in range(nc):
        mark[carry_i[t]] = 0
    for t in range(1, nc):  # insertion sort: nearly sorted already
        k = carry_k[t]
        u = carry_i[t]
        j = t - 1
        while j >= 0 and carry_k[j] > k:
            carry_k[j + 1] = carry_k[j]
            carry_i[j + 1] = carry_i[j]
            j -= 1
        carry_k[j + 1] = k
        carry_i[j + 1] = u
    return nc


@njit(cache=True)
def _merged_order(skey, m1, m):  # pragma: no cover - numba
    """The indices of ``skey[:m]`` in ascending order (ties: any), where ``skey[m1:m]`` is
    sorted already: the first part sorted, then the two merged."""
    first = np.argsort(skey[:m1])
    order = np.empty(m, dtype=np.int64)
    a = 0
    b = m1
    t = 0
    while a < m1 and b < m:
        if skey[first[a]] <= skey[b]:
            order[t] = first[a]
            a += 1
        else:
            order[t] = b
            b += 1
        t += 1
    while a < m1:
        order[t] = first[a]
        a += 1
        t += 1
    while b < m:
        order[t] = b
        b += 1
        t += 1
    return order


@njit(cache=True, inline="always")
def _padded_step(pc, u, d, W, sq):  # pragma: no cover - numba
    """The cost of the step from the padded cell ``u`` to ``u + d`` (a neighbour), in
    :func:`dijkstra`'s arithmetic (``sq`` is sqrt 2 / 2), ``inf`` where it is not allowed."""
    cu = pc[u]
    cv = pc[u + d]
    if not (cu < np.inf and cv < np.inf):
        return np.inf
    if d == 1 or d == -1 or d == W or d == -W:
        return 0.5 * (cu + cv)
    dr = W if d > 1 else -W  # the row step of a diagonal (W + 1, W - 1, -W + 1, -W - 1)
    if not (pc[u + d - dr] < np.inf and pc[u + dr] < np.inf):
        return np.inf
    return sq * (cu + cv)


@functools.lru_cache(maxsize=1)
def _scratch(n: int) -> RepairScratch:
    """:func:`repair_field`'s scratch space for padded grids of ``n`` cells, shared by every
    :class:`CostToGo` (a call uses it only while it runs, and leaves the marks zero): about 150
    bytes a cell, once per process rather than once per stage of every planner. The queue holds
    ``4 n + 1024`` entries; a wavefront that needs more (none seen: a fresh field pushes about
    1.5 entries a cell) is computed by :func:`dijkstra` instead."""
    q = 4 * n + 1024
    return RepairScratch(marks=np.zeros((2, n), dtype=np.uint8),
                         cells=np.empty((2, n), dtype=np.int64),
                         seed_cells=np.empty(2 * n, dtype=np.int64), seed_keys=np.empty(2 * n),
                         links=np.empty((2, q), dtype=np.int64), keys=np.empty(q))


def _read_only(a: np.ndarray, read_only: bool) -> np.ndarray:
    """``a``, made read-only if ``read_only`` (a field computed afresh where a view was asked
    for: the same contract)."""
    if read_only:
        a.setflags(write=False)
    return a


class CostToGo:
    """:func:`cost_to_go` kept between calls and repaired where the costs changed.

    Each call with a cost array and a goal gives the field :func:`cost_to_go` would, bit for
    bit; when the goal and the grid's shape are those of the last call, the last field is
    repaired (:func:`repair_field`: only the cells a change can reach are computed again)
    instead of computed over the whole grid. Why: the planner's costs change each step only
    round the robot, where the sonars see, and the wavefront over the whole grid was most of
    its step. The field returned is the caller's (a copy; with ``copy=False`` a read-only view
    of the one kept, which the next call or :meth:`settle` changes in place); the costs are
    copied too, so the caller may change its array afterwards.

    With ``near_rc``, only the values below that cell's own plus ``margin`` are sure to be
    final (:attr:`exact_below` says where the final values begin to be uncertain): D* Lite's
    economy, for a robot that reads the field only round itself. :meth:`settle` makes more of
    the same field final.

    Diagnostics: ``full`` (fields computed afresh), ``repairs`` (fields repaired) and
    ``repaired_cells`` (cells set again by the repairs, in all).
    """

    def __init__(self) -> None:
        self._pc: np.ndarray | None = None  # padded costs, flat, of the field kept
        self._spare: np.ndarray | None = None  # the other padded cost buffer
        self._pd: np.ndarray | None = None  # padded field, flat
        self._pp: np.ndarray | None = None  # padded parents, flat
        self._carry: tuple[np.ndarray, np.ndarray] | None = None  # the queue left, (cells, keys)
        self._ncarry = 0
        self._key: tuple[int, int, int, int] | None = None  # (ny, nx, goal row, goal col)
        # Bounds on the kept costs' finite range (least, greatest), and whether the spare
        # buffer equals the kept costs (a repair given the changed cells then needs it so).
        self._span = np.array([np.inf, 0.0])
        self._synced = False
        #: Every value of the last field below this is final, every other cell's final value
        #: is at least this (inf: the whole field is final).
        self.exact_below = math.inf
        self.full = 0
        self.repairs = 0
        self.repaired_cells = 0

    def __call__(self, cost: np.ndarray, goal_rc: tuple[int, int], *,
                 near_rc: tuple[int, int] | None = None, margin: float = 0.0,
                 changed: np.ndarray | None = None, copy: bool = True) -> np.ndarray:
        """The cost-to-go field of ``cost (ny, nx)`` to ``goal_rc`` (see :func:`cost_to_go`):
        the whole of it, or with ``near_rc`` (row, col) final below that cell's value plus
        ``margin`` (cost units) at least, as :attr:`exact_below` then says. ``changed``: the
        flat indices (int64, into ``cost``) of every cell whose cost may differ from the last
        call's (more are harmless; the caller vouches for it), so that only those are compared
        (None: every cell is). ``copy``: see the class's docstring."""
        c = np.ascontiguousarray(cost, dtype=np.float64)
        if c.ndim != 2:
            raise ValueError(f"cost: expected a 2-D array (ny, nx), got shape {c.shape}")
        ny, nx = c.shape
        gr, gc = int(goal_rc[0]), int(goal_rc[1])
        if not (0 <= gr < ny and 0 <= gc < nx):
            raise ValueError(f"goal_rc: {goal_rc} lies outside the grid of shape {c.shape}")
        if changed is not None:
            changed = np.ascontiguousarray(changed, dtype=np.int64).reshape(-1)
        robot = -1
        if near_rc is not None:
            rr, rc = int(near_rc[0]), int(near_rc[1])
            if not (0 <= rr < ny and 0 <= rc < nx):
                raise ValueError(f"near_rc: {near_rc} lies outside the grid of shape {c.shape}")
            if not margin >= 0.0:
                raise ValueError(f"margin: must be >= 0, got {margin}")
            robot = (rr + 1) * (nx + 2) + rc + 1
        key = (ny, nx, gr, gc)
        fresh = key != self._key
        if fresh:
            size = (ny + 2) * (nx + 2)
            self._pc = np.full(size, np.inf)
            self._spare = np.full(size, np.inf)
            self._pd = np.full(size, np.inf)
            self._pp = np.full(size, -1, dtype=np.int64)
            self._carry = (np.empty(size, dtype=np.int64), np.empty(size))
            self._key = None  # until a field is made for it
        goal = (gr + 1) * (nx + 2) + gc + 1
        status = self._repair(c, goal, fresh, robot, float(margin), math.inf, changed)
        if status == REPAIR_GOAL_FLIPPED:
            fresh = True
            status = self._repair(c, goal, True, robot, float(margin), math.inf, None)
        if status == REPAIR_BAD_CELL:
            self._key = None
            raise ValueError(f"changed: cell indices must lie in 0..{ny * nx - 1}")
        if status < 0:  # REPAIR_BAD_COST (dijkstra's checks say so) or REPAIR_USE_DIJKSTRA
            self._key = None
            self.full += 1
            self.exact_below = math.inf
            return _read_only(cost_to_go(c, (gr, gc)), not copy)
        self._key = key
        if fresh:
            self.full += 1
        else:
            self.repairs += 1
            self.repaired_cells += status
        return self._field(copy)

    def settle(self, bound: float, *, copy: bool = True) -> np.ndarray:
        """The last call's field with every value below ``bound`` final at least (the whole
        field for ``inf``); :attr:`exact_below` says how far it is. The values already final
        do not change. ``copy``: as for a call."""
        if self._key is None:
            raise ValueError("settle: no field to settle (call with costs first)")
        if bound < self.exact_below:
            return self._field(copy)
        ny, nx, gr, gc = self._key
        # The same costs again (the kept ones, unpadded): nothing changed, nothing to undo.
        cost = np.ascontiguousarray(self._pc.reshape(ny + 2, nx + 2)[1:-1, 1:-1])
        status = self._repair(cost, (gr + 1) * (nx + 2) + gc + 1, False, -1, 0.0,
                              float(bound), NO_CELLS)
        if status < 0:  # the queue's space ran out: the whole field afresh, next call too
            self._key = None
            self.exact_below = math.inf
            return _read_only(cost_to_go(cost, (gr, gc)), not copy)
        self.repaired_cells += status
        return self._field(copy)

    def _repair(self, c: np.ndarray, goal: int, fresh: bool, robot: int, margin: float,
                limit: float, changed: np.ndarray | None) -> int:
        scratch = _scratch(self._pd.shape[0])
        listed = changed is not None and not fresh
        if listed and not self._synced:  # the spare buffer made the kept costs again
            self._spare[:] = self._pc
        # The kept costs and the spare swap roles each repair: the record is made each call.
        arrays = RepairArrays(self._pc, self._spare, self._pd, self._pp, *self._carry,
                              self._span)
        request = RepairRequest(c, goal, fresh, 0 if fresh else self._ncarry, robot, margin,
                                limit, NO_CELLS if changed is None else changed,
                                len(changed) if listed else -1)
        status, self._ncarry, self.exact_below = repair_field(arrays, scratch, request)
        if status >= 0:
            self._pc, self._spare = self._spare, self._pc
        # Listed, the repair leaves the two buffers equal; otherwise the spare holds the
        # costs before (or, failed, part of the new ones).
        self._synced = listed and status >= 0
        return status

    def _field(self, copy: bool) -> np.ndarray:
        ny, nx = self._key[:2]
        field = self._pd.reshape(ny + 2, nx + 2)[1:-1, 1:-1]
        if copy:
            return field.copy()
        # Why a view: on Stage's hospital (300 x 700 cells) the copy was a tenth of the
        # planner's step (61 us of CPU timed alone); read-only, so that no holder writes it.
        field = field.view()
        field.setflags(write=False)
        return field
