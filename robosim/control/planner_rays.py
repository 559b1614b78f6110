"""The planner's rays: compiled kernels that read a cost-to-go field for the steering.

:func:`field_at` interpolates the field between cell centres, :func:`ray_fall` (and
:func:`ray_fall_bounded`, which also says where a field final only below a bound,
:class:`~robosim.paths.repair.CostToGo`'s, must be settled) the largest fall along each
candidate direction, and :func:`first_blocked` walks the steepest descent to its first blocked
cell (the breach of :func:`~robosim.control.planner_field.soft_field`). Units: fractional cell
coordinates (row, col; cell centres at integers) and the field's cost units. Nothing is
compiled at import.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit

__all__ = ["field_at", "first_blocked", "ray_fall", "ray_fall_bounded", "ray_unsettled"]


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
    be final on a field final below ``bound`` (:class:`~robosim.paths.repair.CostToGo`): a
    value at least ``bound`` in a cell of finite ``cost``; inf when one such is inf (the cell
    may be reachable), -1 when every value read is final (always for ``bound`` = inf).
    Settling the field to it makes every value ray_fall reads final: the cells read are the
    same, since only an inf stops a ray. The reference for :func:`ray_fall_bounded`, which the
    planner calls."""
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
