"""The planner's pure functions: obstacle growth, traversal cost, and the cost-to-go wavefront.

The evidence grid's decisions (empty, obstacle, unknown) become a traversal cost per cell
(:func:`traversal_cost`), and a Dijkstra wavefront from the goal (:func:`cost_to_go`) gives every
cell the cost of its cheapest path to the goal; :mod:`robosim.control.planner` steers on that
field. The compiled kernels that read the field along rays live here too.

Units: grid cells throughout (a step to a side neighbour through empty cells costs 1, a diagonal
step sqrt 2); the helpers ``*_cells_for`` turn metres into cells. Nothing here is compiled at
import; the numba kernels compile (or load from numba's cache) on first call.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from robosim._jit import njit
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN

__all__ = [
    "block_cells_for",
    "CostToGo",
    "RATIO_MIN",
    "dijkstra",
    "field_at",
    "first_blocked",
    "inflate_blocked",
    "ray_fall",
    "ray_fall_bounded",
    "ray_unsettled",
    "repair_field",
    "cost_to_go",
    "disc_offsets",
    "inflate_cells_for",
    "TraversalCost",
    "traversal_cost",
    "traversal_cost_unchecked",
]

_SQRT2 = math.sqrt(2.0)
#: The lowest and highest decision code: they are consecutive integers, so a range holds them.
_CODES_RUN = (min(EMPTY, OBSTACLE, UNKNOWN), max(EMPTY, OBSTACLE, UNKNOWN))
assert sorted((EMPTY, OBSTACLE, UNKNOWN)) == list(range(_CODES_RUN[0], _CODES_RUN[1] + 1))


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


#: The repair (:func:`repair_field`) works only on costs whose every finite value lies within
#: this factor of the largest: then every step is long enough that ``fl(d + step) > d`` for every
#: distance ``d`` on the grid (the field is the one fixed point, see :func:`repair_field`), and its
#: bucket queue needs at most ``sqrt 2 / RATIO_MIN + 2`` buckets. Other costs (zeros, a cell a
#: million times dearer than another) are computed afresh by :func:`dijkstra`.
RATIO_MIN = 1e-4


@njit(cache=True, error_model="numpy")
def repair_field(cost, old_pc, pc, pd, pp, goal, fresh, marks, idx, sidx, skey, links,
                 keys, carry_i, carry_k, ncarry, robot, margin, limit, changed, nchanged,
                 span):  # pragma: no cover
    """The cost-to-go of ``cost (ny, nx)`` to the cell ``goal`` (a flat index into the padded
    arrays), by repairing the last one (``fresh`` False) or afresh: bit for bit
    :func:`dijkstra`'s field, wholly or below a bound (D* Lite's economy, see below). Used
    through :class:`CostToGo`.

    The arrays are flat and padded by one impassable cell on every side (``n = (ny + 2) * (nx
    + 2)``, so that no neighbour needs a bounds check): ``old_pc`` the costs the field ``pd`` and
    the parents ``pp`` (the padded index of the neighbour whose step gave each cell its value,
    -1 for none) were made for; ``pc`` receives ``cost``, and ``pd`` and ``pp`` are repaired in
    place. Scratch space, kept by the caller (allocating it for each call cost more than a
    small repair): ``marks (2, n)`` uint8, zero (and left zero), ``idx (2, n)`` int64,
    ``sidx (2 n,)`` int64 and ``skey (2 n,)`` float64 (the wavefront's seeds), ``links (2,
    q)`` int64 and ``keys (q,)`` float64, the queue's ``q`` entries.

    The bound: the wavefront stops once every cell whose value is below ``limit`` is final
    (``robot`` < 0) or, with ``robot`` (a padded index), below the robot cell's value plus
    ``margin``, as D* Lite stops once the start is settled: what lies farther from the goal
    than the robot and the cells it reads is left for a later call. The cells then waiting in
    the queue are kept in ``carry_i``/``carry_k`` (cells and keys sorted by key, ``(n,)``
    each, of which ``ncarry`` hold the last call's) and go back into the next call's
    wavefront. Every cell
    whose value in ``pd`` lies below the bound returned is final (equal to the full
    computation's); every other cell's final value is at least the bound, and ``pd`` holds
    the length of a real path from it (at least its final value). ``limit`` = inf and
    ``robot`` < 0: the whole field.

    The changed costs: with ``nchanged`` < 0 (and always with ``fresh``) every cell's cost is
    compared with ``old_pc``'s and copied into ``pc``, and ``span`` receives the least and the
    greatest finite cost. Otherwise ``pc`` must equal ``old_pc``, and only the cells
    ``changed[:nchanged]`` (flat indices into ``cost``; every cell whose cost may differ
    from ``old_pc``'s, a cell more is harmless) are compared and copied, both into ``pc``
    and, once the repair is done, into ``old_pc`` (so that the two are equal again); the
    costs' range is then ``span`` (bounds the caller kept: at most the least finite cost,
    at least the greatest), widened by the changed cells' and returned in it. Why: on the maze
    of ``perf/profile_planner.py`` the pass over every cell to find the few dozen the sonars
    changed was 15-30% of a repair.

    Returns ``(status, ncarry, bound)``: ``status`` the cells set again (the work), or -1 (a
    NaN or negative cost), -2 (costs this cannot repair, see :data:`RATIO_MIN`, or the
    queue's space ran out: compute with :func:`dijkstra`), -3 (the goal's passability
    changed: call again with ``fresh``) or -5 (a changed cell outside the grid); ``ncarry``
    the entries now in ``carry_i``/``carry_k``; ``bound`` the bound (inf: the whole field is
    final).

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
    than a binary heap, with the same result. ``tests/test_field_repair.py``
    checks it against :func:`dijkstra` on random sequences of changes."""
    status, nc, bound = _repair_core(cost, old_pc, pc, pd, pp, goal, fresh, marks, idx, sidx,
                                     skey, links, keys, carry_i, carry_k, ncarry, robot,
                                     margin, limit, changed, nchanged, span)
    if status >= 0 and nchanged >= 0 and not fresh:
        W = cost.shape[1] + 2
        for t in range(nchanged):
            i = (changed[t] // cost.shape[1] + 1) * W + 1 + changed[t] % cost.shape[1]
            old_pc[i] = pc[i]
    return status, nc, bound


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
def _repair_core(cost, old_pc, pc, pd, pp, goal, fresh, marks, idx, sidx, skey, links, keys,
                 carry_i, carry_k, ncarry, robot, margin, limit, changed, nchanged,
                 span):  # pragma: no cover - numba
    """:func:`repair_field` but for the copy of the changed costs into ``old_pc``."""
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
                return -5, 0, np.inf
            r = changed[t] // nx
            c = changed[t] % nx
            v = cost[r, c]
            if not v >= 0.0:
                for s in range(ns):
                    near[seeds[s]] = 0
                return -1, 0, np.inf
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
                    return -1, 0, np.inf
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
            status = -3
        # else: impassable before and now, the field is inf everywhere already
        status = -4 if status == 0 else status  # done: nothing reaches an impassable goal
    elif not fresh and not (old_pc[goal] < np.inf):
        status = -3
    # Every step at least lo: the distances stay below n * hi * 2, whose spacing must be finer
    # than half the shortest step for fl(d + step) > d.
    elif not (lo > 0.0 and lo >= RATIO_MIN * hi) or n * hi * 2.0 * 2.0 ** -50 >= lo:
        status = -2
    if status != 0:
        for s in range(ns):
            near[seeds[s]] = 0
        return (0 if status == -4 else status), 0, np.inf
    D = (1, -1, W, -W, W + 1, W - 1, -W + 1, -W - 1)
    sq = _SQRT2 * 0.5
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
        return work, 0, np.inf
    # 5. The wavefront: a circular bucket queue, buckets lo wide (no step is shorter, so a cell
    # popped from the current bucket pushes its neighbours into later ones); the seeds, sorted,
    # go in as the queue comes within one lap of them.
    inv = 1.0 / lo
    nb = int(math.ceil(_SQRT2 * hi * inv)) + 3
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
                return -2, 0, np.inf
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
            return work, _carry(head, cur, e_next, e_cell, keys, order, sidx, skey, sp, m, pd,
                                near, carry_i, carry_k), bound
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
                    return -2, 0, np.inf
                b = int(math.floor(nd * inv)) % nb
                e_cell[ne] = v
                keys[ne] = nd
                e_next[ne] = head[b]
                head[b] = ne
                ne += 1
                live += 1
    return work, 0, np.inf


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


@njit(cache=True, inline="always")
def _field_at_need(field, cost, fr, fc, bound, need):  # pragma: no cover - numba
    """:func:`field_at` at (fr, fc), and ``need`` raised as :func:`_unsettled_at` raises it,
    in one reading of the cells: ``(value, need)``."""
    ny, nx = field.shape
    r = int(math.floor(fr + 0.5))
    c = int(math.floor(fc + 0.5))
    if r < 0 or r >= ny or c < 0 or c >= nx:
        return np.inf, need
    v = field[r, c]
    if v >= bound and cost[r, c] < np.inf:
        need = max(need, v)
    if not v < np.inf:
        return np.inf, need
    own = v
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
            if v >= bound and cost[rr, cc] < np.inf:
                need = max(need, v)
            if v < np.inf:
                num += wr * wc * v
                den += wr * wc
    return (num / den if den > 1e-12 else own), need


@njit(cache=True)
def field_at(field, fr, fc):  # pragma: no cover - numba
    """The field at fractional cell coordinates (row, col; cell centres at integers): ``inf`` when
    the point's own cell is ``inf`` or outside the grid, else the bilinear interpolation over the
    finite ones of the four nearest cell centres (weights renormalised)."""
    # No bound to check: no value is >= NaN, and the cost (the field here) is never read.
    return _field_at_need(field, field, fr, fc, np.nan, -1.0)[0]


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
def _unsettled_at(field, cost, fr, fc, bound, need):  # pragma: no cover - numba
    """``need`` raised to the largest value :func:`field_at` reads at (fr, fc) that is not
    sure to be final (at least ``bound``, the cell's ``cost`` finite)."""
    ny, nx = field.shape
    r = int(math.floor(fr + 0.5))
    c = int(math.floor(fc + 0.5))
    if r < 0 or r >= ny or c < 0 or c >= nx:
        return need
    v = field[r, c]
    if v >= bound and cost[r, c] < np.inf:
        need = max(need, v)
    if not v < np.inf:
        return need
    r0 = int(math.floor(fr))
    c0 = int(math.floor(fc))
    for rr in range(max(r0, 0), min(r0 + 2, ny)):
        for cc in range(max(c0, 0), min(c0 + 2, nx)):
            v = field[rr, cc]
            if v >= bound and cost[rr, cc] < np.inf:
                need = max(need, v)
    return need


@njit(cache=True)
def ray_unsettled(field, cost, fr0, fc0, dirs, step, n, bound):  # pragma: no cover - numba
    """The largest of the values ``ray_fall(field, fr0, fc0, dirs, step, n)`` reads (its
    points' cells and their bilinear neighbours, up to each ray's stop) that is not sure to
    be final on a field final below ``bound`` (:class:`CostToGo`): a value at least
    ``bound`` in a cell of finite ``cost``; inf when one such is inf (the cell may be
    reachable), -1 when every value read is final (always for ``bound`` = inf). Settling the
    field to it makes every value ray_fall reads final: the cells read are the same, since
    only an inf stops a ray. The reference for :func:`ray_fall_bounded`, which the planner
    calls."""
    if not bound < np.inf:  # the whole field is final
        return -1.0
    need = _unsettled_at(field, cost, fr0, fc0, bound, -1.0)
    for k in range(dirs.shape[0]):
        dr = math.sin(dirs[k]) * step
        dc = math.cos(dirs[k]) * step
        for i in range(1, n + 1):
            need = _unsettled_at(field, cost, fr0 + i * dr, fc0 + i * dc, bound, need)
            if not field_at(field, fr0 + i * dr, fc0 + i * dc) < np.inf:
                break
    return need


@njit(cache=True)
def ray_fall_bounded(field, cost, fr0, fc0, dirs, step, n, bound, out):  # pragma: no cover
    """:func:`ray_fall` into ``out`` and :func:`ray_unsettled`'s answer, returned, in one walk
    of the rays (the check costs a comparison a cell read, where a walk of its own cost as
    much as ray_fall). When the answer is not -1, ``out`` holds the falls of a field not yet
    final there: settle it to the answer and call again."""
    lim = bound if bound < np.inf else np.nan  # the whole field final: no value is >= NaN
    f0, need = _field_at_need(field, cost, fr0, fc0, lim, -1.0)
    for k in range(dirs.shape[0]):
        dr = math.sin(dirs[k]) * step
        dc = math.cos(dirs[k]) * step
        best = -np.inf
        for i in range(1, n + 1):
            v, need = _field_at_need(field, cost, fr0 + i * dr, fc0 + i * dc, lim, need)
            if not v < np.inf:
                break
            best = max(best, f0 - v)
        out[k] = best
    return need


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
    return _disc_offsets(int(radius_cells)).copy()


@functools.lru_cache(maxsize=32)
def _disc_offsets(r: int) -> np.ndarray:
    """:func:`disc_offsets`, made once per radius and read-only: the planner asks for the same
    few discs every step (two to four times), and making one cost more than using it."""
    d = np.arange(-r, r + 1)
    di, dj = np.meshgrid(d, d, indexing="ij")
    keep = di**2 + dj**2 <= r * r
    out = np.ascontiguousarray(np.stack([di[keep], dj[keep]], axis=1).astype(np.int64))
    out.setflags(write=False)
    return out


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
    if dec.dtype == np.int8:
        # The grid's own decisions: two reductions instead of np.isin's sort (a tenth of the
        # cost); the codes are the integers 0, 1, 2 (_CODES_RUN), so a range check suffices.
        bad = dec.size > 0 and (dec.min() < _CODES_RUN[0] or dec.max() > _CODES_RUN[1])
    else:
        bad = not np.isin(dec, (EMPTY, OBSTACLE, UNKNOWN)).all()
    if bad:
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
    return traversal_cost_unchecked(np.ascontiguousarray(dec, dtype=np.int8), inflate_cells=k,
                                    unknown_cost=unknown_cost, band_cells=int(band_cells),
                                    band_cost=band_cost, soft=soft, soft_cost=soft_cost)


_NO_SOFT = np.zeros((1, 1), dtype=np.bool_)
#: No cells, for :class:`CostToGo`'s ``changed`` (nothing changed). Writable (it has no
#: element to write): a read-only array would be another type to numba, and the repair
#: compiled once more for it.
_NO_CELLS = np.zeros(0, dtype=np.int64)


def traversal_cost_unchecked(decisions: np.ndarray, *, inflate_cells: int, unknown_cost: float,
                             band_cells: int = 0, band_cost: float = 0.0,
                             soft: np.ndarray | None = None,
                             soft_cost: float = math.inf) -> np.ndarray:
    """:func:`traversal_cost` of values it has checked already: ``decisions`` C-contiguous
    int8 codes, the rest as it documents. For the planner, whose decisions come from the
    grid: the checks' numpy calls cost more than the kernel on a small grid."""
    # One compiled pass (what were ten whole-grid numpy operations): the same values.
    band = band_cells if band_cells > 0 and band_cost > 0.0 else 0
    cost = np.empty(decisions.shape)
    _traversal_cost(decisions, float(unknown_cost), _disc_offsets(inflate_cells),
                    _disc_offsets(band), band > 0, float(band_cost),
                    _NO_SOFT if soft is None else np.ascontiguousarray(soft, dtype=np.bool_),
                    soft is not None, float(soft_cost), cost)
    return cost


@njit(cache=True)
def _traversal_cost(dec, unknown_cost, grow, band_offsets, use_band, band_cost, soft, use_soft,
                    soft_cost, out):  # pragma: no cover - numba
    """:func:`traversal_cost`'s arithmetic, into ``out``: 1 or ``unknown_cost``, plus
    ``band_cost`` within ``band_offsets`` of an obstacle cell (if ``use_band``), ``soft_cost``
    on the obstacle cells where ``soft`` holds (if ``use_soft``), ``inf`` within ``grow`` of
    the other obstacle cells, in that order of precedence (numpy's order of assignment)."""
    ny, nx = dec.shape
    banded = np.zeros((ny, nx), dtype=np.bool_)
    blocked = np.zeros((ny, nx), dtype=np.bool_)
    for r in range(ny):
        for c in range(nx):
            if dec[r, c] != OBSTACLE:
                continue
            if use_band:
                for k in range(band_offsets.shape[0]):
                    rr = r + band_offsets[k, 0]
                    cc = c + band_offsets[k, 1]
                    if 0 <= rr < ny and 0 <= cc < nx:
                        banded[rr, cc] = True
            if use_soft and soft[r, c]:
                continue
            for k in range(grow.shape[0]):
                rr = r + grow[k, 0]
                cc = c + grow[k, 1]
                if 0 <= rr < ny and 0 <= cc < nx:
                    blocked[rr, cc] = True
    for r in range(ny):
        for c in range(nx):
            d = dec[r, c]
            v = unknown_cost if d == UNKNOWN else 1.0
            if banded[r, c]:
                v = v + band_cost
            if use_soft and d == OBSTACLE and soft[r, c]:
                v = soft_cost
            if blocked[r, c]:
                v = np.inf
            out[r, c] = v


@njit(cache=True)
def _changed_cells(dec, last, soft, last_soft, use_soft, out):  # pragma: no cover - numba
    """The cells (flat indices, into ``out``) where ``dec`` differs from ``last`` or (if
    ``use_soft``) ``soft`` from ``last_soft``; returns their count. ``last`` and
    ``last_soft`` are brought up to date."""
    ny, nx = dec.shape
    n = 0
    for r in range(ny):
        # A row's test first, branch-free (most rows have no change): 7 us a 128 x 128 grid
        # against 19 testing each cell.
        acc = 0
        for c in range(nx):
            acc |= dec[r, c] ^ last[r, c]
        if use_soft:
            for c in range(nx):
                acc |= np.uint8(soft[r, c]) ^ np.uint8(last_soft[r, c])
        if acc == 0:
            continue
        for c in range(nx):
            n = _note_change(dec, last, soft, last_soft, use_soft, r, c, out, n)
    return n


@njit(cache=True, inline="always")
def _note_change(dec, last, soft, last_soft, use_soft, r, c, out, n):  # pragma: no cover
    """For :func:`_changed_cells`: the cell (r, c) appended to ``out`` at ``n`` and brought
    up to date in ``last`` and ``last_soft`` if it changed; the new count."""
    if dec[r, c] != last[r, c] or (use_soft and soft[r, c] != last_soft[r, c]):
        last[r, c] = dec[r, c]
        if use_soft:
            last_soft[r, c] = soft[r, c]
        out[n] = r * dec.shape[1] + c
        n += 1
    return n


@njit(cache=True)
def _changed_cells_at(dec, last, soft, last_soft, use_soft, cells, out):  # pragma: no cover
    """:func:`_changed_cells` for the cells ``cells`` (flat indices) only: the others are
    known not to have changed. -1 (nothing changed) for an index outside the grid."""
    nx = dec.shape[1]
    for t in range(cells.shape[0]):
        if not 0 <= cells[t] < dec.size:
            return -1
    n = 0
    for t in range(cells.shape[0]):
        n = _note_change(dec, last, soft, last_soft, use_soft, cells[t] // nx, cells[t] % nx,
                         out, n)
    return n


@njit(cache=True)
def _traversal_cost_at(dec, unknown_cost, grow, band_offsets, use_band, band_cost, soft,
                       use_soft, soft_cost, out, cells, ncells, reach, mark,
                       changed):  # pragma: no cover - numba
    """:func:`_traversal_cost` into ``out`` for the cells within ``reach`` (rows and
    columns) of the first ``ncells`` of ``cells`` (flat indices), the rest of ``out`` left
    alone: the same values, since a cell's cost depends only on its own decision and the
    obstacle cells within the discs (symmetric: what stamps a cell from an obstacle is an
    obstacle found from the cell). ``mark`` (``(ny, nx)`` bool, False) is left False.
    Returns how many cells' costs changed, their flat indices put in ``changed``."""
    ny, nx = dec.shape
    nch = 0
    for t in range(ncells):
        r0 = cells[t] // nx
        c0 = cells[t] % nx
        for r in range(max(r0 - reach, 0), min(r0 + reach + 1, ny)):
            for c in range(max(c0 - reach, 0), min(c0 + reach + 1, nx)):
                if mark[r, c]:
                    continue
                mark[r, c] = True
                banded = False
                if use_band:
                    for k in range(band_offsets.shape[0]):
                        rr = r + band_offsets[k, 0]
                        cc = c + band_offsets[k, 1]
                        if 0 <= rr < ny and 0 <= cc < nx and dec[rr, cc] == OBSTACLE:
                            banded = True
                            break
                blocked = False
                for k in range(grow.shape[0]):
                    rr = r + grow[k, 0]
                    cc = c + grow[k, 1]
                    if (0 <= rr < ny and 0 <= cc < nx and dec[rr, cc] == OBSTACLE
                            and not (use_soft and soft[rr, cc])):
                        blocked = True
                        break
                d = dec[r, c]
                v = unknown_cost if d == UNKNOWN else 1.0
                if banded:
                    v = v + band_cost
                if use_soft and d == OBSTACLE and soft[r, c]:
                    v = soft_cost
                if blocked:
                    v = np.inf
                if out[r, c] != v:
                    changed[nch] = r * nx + c
                    nch += 1
                    out[r, c] = v
    for t in range(ncells):
        r0 = cells[t] // nx
        c0 = cells[t] % nx
        for r in range(max(r0 - reach, 0), min(r0 + reach + 1, ny)):
            for c in range(max(c0 - reach, 0), min(c0 + reach + 1, nx)):
                mark[r, c] = False
    return nch


class TraversalCost:
    """:func:`traversal_cost_unchecked` kept from call to call: each call recomputes the cost
    only round the cells whose decision or ``soft`` mark changed since the last (within the
    discs' reach of each), bit for bit the whole computation's values. For the planner, whose
    decisions and soft marks change each step in a few cells where the sonars saw (40-60 a
    step on ``perf/profile_planner.py``'s maze and room, scattered along the beams), while the
    whole grid's cost took a tenth of its step on the maze.
    The array returned is read-only and this object's own: it holds until the next call.

    ``changed``: the flat indices of the cells whose cost the last call changed (None when
    it made the whole array afresh), ``calls`` the calls so far: a :class:`CostToGo` given
    each call's array in turn can be given these instead of comparing every cell."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._dec = self._soft = self._cost = self._cells = self._mark = None
        self._changed = np.zeros(0, dtype=np.int64)
        self.changed: np.ndarray | None = None
        self.calls = 0

    def __call__(self, decisions: np.ndarray, *, inflate_cells: int, unknown_cost: float,
                 band_cells: int = 0, band_cost: float = 0.0, soft: np.ndarray | None = None,
                 soft_cost: float = math.inf, moved: np.ndarray | None = None) -> np.ndarray:
        """The cost of ``decisions`` (C-contiguous int8 codes), as
        :func:`traversal_cost_unchecked` gives it (the same arguments, checked already).
        ``moved``: the flat indices (int64) of every cell whose decision or ``soft`` mark may
        differ from the last call's (more are harmless; the caller vouches for it; None:
        every cell is compared); ``ValueError`` for one outside the grid."""
        band = band_cells if band_cells > 0 and band_cost > 0.0 else 0
        key = (decisions.shape, inflate_cells, float(unknown_cost), band, float(band_cost),
               soft is None, float(soft_cost))
        use_soft = soft is not None
        sf = _NO_SOFT if soft is None else np.ascontiguousarray(soft, dtype=np.bool_)
        self.calls += 1
        if key != self._key:
            self._key = key
            self._dec = decisions.copy()
            self._soft = sf.copy()
            self._cells = np.empty(decisions.size, dtype=np.int64)
            self._changed = np.empty(decisions.size, dtype=np.int64)
            self._mark = np.zeros(decisions.shape, dtype=np.bool_)
            self._cost = traversal_cost_unchecked(
                decisions, inflate_cells=inflate_cells, unknown_cost=unknown_cost,
                band_cells=band, band_cost=band_cost, soft=soft, soft_cost=soft_cost)
            self._cost.setflags(write=False)
            self.changed = None
            return self._cost
        if moved is None:
            n = _changed_cells(decisions, self._dec, sf, self._soft, use_soft, self._cells)
        else:
            n = _changed_cells_at(decisions, self._dec, sf, self._soft, use_soft,
                                  np.ascontiguousarray(moved, dtype=np.int64), self._cells)
            if n < 0:
                raise ValueError(f"moved: cell indices must lie in 0..{decisions.size - 1}")
        nch = 0
        if n:
            cost = self._cost
            cost.setflags(write=True)
            nch = _traversal_cost_at(decisions, float(unknown_cost), _disc_offsets(inflate_cells),
                                     _disc_offsets(band), band > 0, float(band_cost), sf,
                                     use_soft, float(soft_cost), cost, self._cells, n,
                                     max(inflate_cells, band), self._mark, self._changed)
            cost.setflags(write=False)
        self.changed = self._changed[:nch]
        return self._cost

    @property
    def kept(self) -> np.ndarray | None:
        """The last call's array (None before the first call)."""
        return self._cost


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


@functools.lru_cache(maxsize=1)
def _scratch(n: int) -> tuple[np.ndarray, ...]:
    """:func:`repair_field`'s scratch space for padded grids of ``n`` cells, shared by every
    :class:`CostToGo` (a call uses it only while it runs, and leaves the marks zero): about 150
    bytes a cell, once per process rather than once per stage of every planner. The queue holds
    ``4 n + 1024`` entries; a wavefront that needs more (none seen: a fresh field pushes about
    1.5 entries a cell) is computed by :func:`dijkstra` instead."""
    q = 4 * n + 1024
    return (np.zeros((2, n), dtype=np.uint8), np.empty((2, n), dtype=np.int64),
            np.empty(2 * n, dtype=np.int64), np.empty(2 * n),
            np.empty((2, q), dtype=np.int64), np.empty(q))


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
        if status == -3:  # the goal's passability changed
            fresh = True
            status = self._repair(c, goal, True, robot, float(margin), math.inf, None)
        if status == -5:
            self._key = None
            raise ValueError(f"changed: cell indices must lie in 0..{ny * nx - 1}")
        if status < 0:  # NaN or negative costs (the message), or costs only dijkstra takes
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
                              float(bound), _NO_CELLS)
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
        status, self._ncarry, self.exact_below = repair_field(
            c, self._pc, self._spare, self._pd, self._pp, goal, fresh, *scratch, *self._carry,
            0 if fresh else self._ncarry, robot, margin, limit,
            _NO_CELLS if changed is None else changed,
            len(changed) if listed else -1, self._span)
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
