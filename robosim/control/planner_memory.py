"""The planner's memory of cells: what the robot has learnt about them beyond the grid's masses.

The evidence grid's decisions flip under conflicting readings; the planner plans on them through
this memory (:class:`CellMemory`): cells the robot stood in and cells a beam reached past are
free, cells decided obstacles are held for a while, and obstacle cells are told apart by whether
an echo from close by confirmed them (see :class:`~robosim.control.planner.Planner`).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control.base import Observation
from robosim.evidence.base import EMPTY, OBSTACLE
from robosim.evidence.grid import EvidenceGrid, mark_clear_kernel, readings_ok

#: A cell decided an obstacle is held as one by the planner until it has been decided empty for
#: this long, seconds (see :meth:`CellMemory.step`).
HOLD_RELEASE_S = 1.0
#: Echoes confirm the cells their arc crosses this far (metres) beyond the range: a wall's
#: material lies behind the surface the echo came from, and where a wall's surface lies on a
#: cell boundary (a grid map's walls) the arc at the range itself falls in the free cell in
#: front of it. Five times the sonars' default range noise.
CONFIRM_BEYOND_M = 0.05
#: Offsets of a cell's 3 x 3 neighbourhood (rows, cols).
SQUARE3 = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 2)

# The flags of CellMemory.step (and of _memory_step's result): bits of one int.
#: The grid's decisions differ from the last step's given (``prev_raw``).
RAW_CHANGED = 1
#: A newly visited or carved cell is not decided empty.
FREED_NOT_EMPTY = 2
#: The set of unconfirmed obstacle cells changed.
SOFT_CHANGED = 4
#: The decisions planned on differ from the last step's given (``prev_plan``).
PLAN_CHANGED = 8
#: The decisions planned on differ from ``dec`` (some held or echo cell is planned an obstacle).
PLAN_NOT_DEC = 16


class MemoryCells(NamedTuple):
    """What :class:`CellMemory` keeps for :func:`_memory_step`, updated in place: its
    ``(ny, nx)`` arrays and its lists."""

    #: The grid's decisions of the last call (int8 codes).
    last_raw: np.ndarray
    #: bool: visited, carved, held; float64 s: since when each cell is decided empty.
    visited: np.ndarray
    carved: np.ndarray
    held: np.ndarray
    empty_since: np.ndarray
    #: bool: what echoes said of obstacle cells (see :meth:`CellMemory.step`).
    marked: np.ndarray
    confirmed: np.ndarray
    inspected: np.ndarray
    #: ``(ny nx,)`` int64: the held cells decided empty (flat indices), whose hold may run out.
    pending: np.ndarray
    #: ``(k, 4)`` int64: the last call's windows (row0, row1, col0, col1), replaced by this
    #: call's (room for as many as the readings and two).
    box: np.ndarray


class MemoryScratch(NamedTuple):
    """:func:`_memory_step`'s scratch space, ``(ny, nx)`` unless said."""

    #: bool, all False between calls: this call's carved cells, echo cells, sampled cells.
    fresh_carved: np.ndarray
    echo: np.ndarray
    seen: np.ndarray
    #: ``(ny nx,)`` uint8, zero between calls: the cells already listed for update.
    stamp: np.ndarray
    #: bool: each updated cell's unconfirmed-obstacle state before the update.
    before: np.ndarray
    #: ``(3, ny nx + ny)`` int64: the row segments updated (row, first and last column).
    segs: np.ndarray


class MemoryOutputs(NamedTuple):
    """What :func:`_memory_step` writes: the decisions planned on, and the cells changed."""

    #: int8 codes: the grid's decisions with the visited and carved cells empty.
    dec: np.ndarray
    #: int8 codes: ``dec`` with the held and echo cells obstacles (unless visited or carved).
    plan: np.ndarray
    #: bool: the cells echoes marked but none confirmed.
    soft: np.ndarray
    #: ``(ny nx,)`` int64: the flat indices of the cells where ``dec``, ``plan`` or ``soft``
    #: changed (:attr:`MemoryResult.nmoved` of them).
    moved: np.ndarray


class MemoryStep(NamedTuple):
    """One call of :func:`_memory_step`: the step's decisions, pose and readings."""

    #: int8 codes: the grid's decisions, the last step's given, the last step's planned.
    raw: np.ndarray
    prev_raw: np.ndarray
    prev_plan: np.ndarray
    #: ``prev_plan`` is the last call's ``plan`` (only the cells updated can differ from it).
    same_prev: bool
    #: Every cell updated, ``dec``, ``plan`` and ``soft`` written whole.
    full: bool
    #: The robot's cell (row, col) and position (m).
    r0: int
    c0: int
    x: float
    y: float
    #: ``(k, 3)`` sonar poses (m, m, rad) and ``(k,)`` ranges (m, inf: no echo).
    poses: np.ndarray
    ranges: np.ndarray
    #: The step's time, s.
    time_s: float
    #: ``(p, 2)`` remembered echo points (m), marked obstacles within ``echo_reach`` (m) of the
    #: robot (0: none).
    pts: np.ndarray
    echo_reach: float
    #: The echo samples' angles across the beams (rad) and ranges along them (m), the
    #: confirming arc last (:func:`_arc_samples`).
    across: np.ndarray
    along: np.ndarray
    #: The last call's counts (its :class:`MemoryResult`'s; 0 after a reset).
    npending: int
    ndiffer: int
    nwindows: int


class MemoryModel(NamedTuple):
    """The constants :func:`_memory_step` reads: the grid's frame, its model, the memory's."""

    #: The grid's lower-left corner and cell size, m.
    x0: float
    y0: float
    cs: float
    #: The inverse model's range error (m), half its beam's divergence (rad), its range (m).
    eps: float
    half_div: float
    max_range: float
    #: How long a held cell must be decided empty to be released, s.
    release_s: float
    #: The echoes' ranges (m) within which they confirm and inspect cells.
    confirm_m: float
    inspect_m: float
    #: The planner's ``specular_guard``: carving spares the cells decided obstacles and the
    #: confirmed ones, and confirmed cells are planned as obstacles unless visited.
    guard: bool


class MemoryResult(NamedTuple):
    """What :func:`_memory_step` returns."""

    #: The flags (:data:`RAW_CHANGED` and the rest).
    flags: int
    #: The held cells decided empty, in :attr:`MemoryCells.pending`.
    npending: int
    #: The cells where ``plan`` differs from ``dec``.
    ndiffer: int
    #: The cells updated.
    nupdated: int
    #: The windows in :attr:`MemoryCells.box`.
    nwindows: int
    #: The cells in :attr:`MemoryOutputs.moved` (-1: any may have changed).
    nmoved: int


@functools.lru_cache(maxsize=64)
def _arc_samples(div: float, n_across: int, depth: float,
                 step: float) -> tuple[np.ndarray, np.ndarray]:
    """The offsets of :meth:`CellMemory.step`'s echo samples: ``n_across`` angles
    (rad) across a beam of divergence ``div``, and ranges (m) through the occupied band of
    half-depth ``depth`` every ``step`` or less, then :data:`CONFIRM_BEYOND_M` (the confirming
    arc, last). Made once per set of values (read-only): they change only with the longest
    echo's sample count."""
    across = np.linspace(-div / 2.0, div / 2.0, n_across)
    along = np.linspace(-depth, depth, max(3, math.ceil(2.0 * depth / step) + 1) | 1)
    along = np.append(along, CONFIRM_BEYOND_M)
    across.setflags(write=False)
    along.setflags(write=False)
    return across, along


@njit(cache=True, error_model="numpy")
def _visit(visited, raw, r0, c0, x, y, x0, y0, cs):  # pragma: no cover - numba
    """The visited cells of :meth:`CellMemory.step`, compiled (numpy's cost on nine cells was
    most of it): the cells of the 3 x 3 block round (r0, c0) whose centres lie within half a
    cell of (x, y), metres, and (r0, c0) itself; whether a newly marked one is not empty."""
    ny, nx = visited.shape
    changed = False
    for r in range(r0 - 1, r0 + 2):
        for c in range(c0 - 1, c0 + 2):
            if r < 0 or r >= ny or c < 0 or c >= nx:
                continue
            # grid.cell_center's arithmetic; math.hypot compiles to the C library's hypot,
            # numpy's too (Python's own math.hypot rounds differently).
            cx = x0 + (c + 0.5) * cs
            cy = y0 + (r + 0.5) * cs
            if not (math.hypot(cx - x, cy - y) <= cs / 2.0 or (r == r0 and c == c0)):
                continue
            if not visited[r, c] and raw[r, c] != EMPTY:
                changed = True
            visited[r, c] = True
    return changed


@njit(cache=True, error_model="numpy")
def _echo_cells(out, pts, x, y, reach, x0, y0, cs):  # pragma: no cover - numba
    """:meth:`CellMemory.echo_cells`'s marking, into ``out``: the cells (grid.cell_of's
    arithmetic) of the points within ``reach`` (m, the C library's hypot, as numpy's) of
    (x, y); NaN points are never within."""
    ny, nx = out.shape
    # hypot is slow (most of this loop); a point farther than the reach along an axis, by a
    # margin far beyond hypot's rounding, is outside without it (hypot >= max(|dx|, |dy|)).
    far = reach * (1.0 + 1e-9) + 1e-300
    for k in range(pts.shape[0]):
        px, py = pts[k, 0], pts[k, 1]
        dx, dy = px - x, py - y
        # NaN (a sonar without an echo, a third of the points) fails every test below, after
        # hypot's cost: skipped first.
        if not (dx == dx and dy == dy) or abs(dx) > far or abs(dy) > far \
                or not math.hypot(dx, dy) <= reach:
            continue
        col = math.floor((px - x0) / cs)
        row = math.floor((py - y0) / cs)
        if 0 <= row < ny and 0 <= col < nx:
            out[row, col] = True


@njit(cache=True, error_model="numpy")
def _confirm_arcs(marked, confirmed, inspected, ranges, poses, across, along, confirm_m,
                  inspect_m, x0, y0, cs, seen):  # pragma: no cover - numba
    """The marked, confirmed and inspected cells of :meth:`CellMemory.step`, in place: per
    echo ``k`` (a finite ``ranges[k]``, from the sonar pose ``poses[k]``: x m, y m, heading
    rad), the points at the ranges ``ranges[k] + along[j]`` in the directions ``heading +
    across[i]``, computed in numpy's order (``x + rr * cos``; the C library's cosine and sine,
    as numpy's on float64); the last ``along`` is the confirming arc. ``seen``: scratch, as
    ``marked``, all False (and left so)."""
    ny, nx = marked.shape
    last = along.shape[0] - 1
    # The cells the samples fall in, each once: the samples lie half a cell apart, so most
    # cells hold several, and marking each one's block was most of this function's time.
    cells = np.empty(ranges.shape[0] * across.shape[0] * along.shape[0], dtype=np.int64)
    nc = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if not r < np.inf:
            continue
        px, py = poses[k, 0], poses[k, 1]
        near = r <= confirm_m
        close = r <= inspect_m
        for i in range(across.shape[0]):
            a = poses[k, 2] + across[i]
            ca, sa = math.cos(a), math.sin(a)
            for j in range(along.shape[0]):
                rr = r + along[j]
                col = math.floor((px + rr * ca - x0) / cs)
                row = math.floor((py + rr * sa - y0) / cs)
                if row < 0 or row >= ny or col < 0 or col >= nx:
                    continue
                if j == last and near:  # confirmed: only the cells of the arc beyond the echo
                    confirmed[row, col] = True
                    if close:
                        inspected[row, col] = True
                if not seen[row, col]:
                    seen[row, col] = True
                    cells[nc] = row * nx + col
                    nc += 1
    # The model credits every cell that reaches into the beam, by up to half a cell beyond the
    # sampled cone and band: a cell round each sample is marked.
    for m in range(nc):
        row, col = cells[m] // nx, cells[m] % nx
        seen[row, col] = False
        for rr2 in range(max(row - 1, 0), min(row + 2, ny)):
            for cc2 in range(max(col - 1, 0), min(col + 2, nx)):
                marked[rr2, cc2] = True


@njit(cache=True, inline="always")
def _grow_box(box, px, py, rad, x0, y0, cs, ny, nx):  # pragma: no cover - numba
    """Grow ``box`` (row0, row1, col0, col1, inclusive; row0 > row1 when empty) by the cells
    that a disc of radius ``rad`` (m) round (px, py) overlaps, clipped into the grid."""
    # In floats first: a huge radius must not overflow the conversion to int.
    c_lo = min(max((px - rad - x0) / cs, -1.0), nx + 1.0)
    c_hi = min(max((px + rad - x0) / cs, -1.0), nx + 1.0)
    r_lo = min(max((py - rad - y0) / cs, -1.0), ny + 1.0)
    r_hi = min(max((py + rad - y0) / cs, -1.0), ny + 1.0)
    i0, i1 = max(int(math.floor(r_lo)), 0), min(int(math.floor(r_hi)), ny - 1)
    j0, j1 = max(int(math.floor(c_lo)), 0), min(int(math.floor(c_hi)), nx - 1)
    if i0 > i1 or j0 > j1:
        return
    if box[0] > box[1]:
        box[0], box[1], box[2], box[3] = i0, i1, j0, j1
    else:
        box[0], box[1] = min(box[0], i0), max(box[1], i1)
        box[2], box[3] = min(box[2], j0), max(box[3], j1)


@njit(cache=True, inline="always")
def _sector_window(wins, nw, px, py, th, half, rad, back, x0, y0, cs, ny, nx):  # pragma: no cover
    """Append to ``wins`` (at ``nw``; returns the new count) the cells (row0, row1, col0,
    col1, clipped into the grid) under the bounding box of the sector of radius ``rad`` (m)
    round the heading ``th`` (rad) +- ``half`` from (px, py) and of the disc of radius
    ``back`` round (px, py), grown by two cells; nothing when that lies outside the grid."""
    xa, ya = px + rad * math.cos(th - half), py + rad * math.sin(th - half)
    xb, yb = px + rad * math.cos(th + half), py + rad * math.sin(th + half)
    x_lo, x_hi = min(px - back, xa, xb), max(px + back, xa, xb)
    y_lo, y_hi = min(py - back, ya, yb), max(py + back, ya, yb)
    for q in range(-4, 5):  # the axis directions within the arc reach farther
        a = q * 0.5 * math.pi
        if abs((a - th + math.pi) % (2.0 * math.pi) - math.pi) <= half:
            x_lo, x_hi = min(x_lo, px + rad * math.cos(a)), max(x_hi, px + rad * math.cos(a))
            y_lo, y_hi = min(y_lo, py + rad * math.sin(a)), max(y_hi, py + rad * math.sin(a))
    # In floats first: a pose far outside the grid must not overflow the conversion to int.
    j0 = max(int(math.floor(min(max((x_lo - x0) / cs, -3.0), nx + 3.0))) - 2, 0)
    j1 = min(int(math.floor(min(max((x_hi - x0) / cs, -3.0), nx + 3.0))) + 2, nx - 1)
    i0 = max(int(math.floor(min(max((y_lo - y0) / cs, -3.0), ny + 3.0))) - 2, 0)
    i1 = min(int(math.floor(min(max((y_hi - y0) / cs, -3.0), ny + 3.0))) + 2, ny - 1)
    if i0 > i1 or j0 > j1:
        return nw
    wins[nw, 0], wins[nw, 1], wins[nw, 2], wins[nw, 3] = i0, i1, j0, j1
    return nw + 1


@njit(cache=True)
def _window_segments(wins, nw, segs):  # pragma: no cover - numba
    """The union of the windows ``wins[:nw]`` (row0, row1, col0, col1, inclusive) as row
    segments, into ``segs`` (row, first and last column; disjoint, in row order); returns
    their count and the cells they cover."""
    starts = np.empty(nw, dtype=np.int64)
    ends = np.empty(nw, dtype=np.int64)
    lo = hi = -1
    for w in range(nw):
        lo = wins[w, 0] if lo < 0 else min(lo, wins[w, 0])
        hi = max(hi, wins[w, 1])
    ns = 0
    cells = 0
    for row in range(max(lo, 0), hi + 1):
        m = 0
        for w in range(nw):  # the windows on this row, by first column
            if wins[w, 0] <= row <= wins[w, 1]:
                a, b = wins[w, 2], wins[w, 3]
                t = m
                while t > 0 and starts[t - 1] > a:
                    starts[t], ends[t] = starts[t - 1], ends[t - 1]
                    t -= 1
                starts[t], ends[t] = a, b
                m += 1
        t = 0
        while t < m:  # merged where they overlap or touch
            a, b = starts[t], ends[t]
            t += 1
            while t < m and starts[t] <= b + 1:
                b = max(b, ends[t])
                t += 1
            segs[0, ns], segs[1, ns], segs[2, ns] = row, a, b
            ns += 1
            cells += b - a + 1
    return ns, cells


@njit(cache=True)
def _differ(a, b):  # pragma: no cover - numba
    """Whether the ``(ny, nx)`` arrays ``a`` and ``b`` differ in a cell."""
    for row in range(a.shape[0]):
        for col in range(a.shape[1]):
            if a[row, col] != b[row, col]:
                return True
    return False


def _memory_step(mem: MemoryCells, scratch: MemoryScratch, out: MemoryOutputs, step: MemoryStep,
                 model: MemoryModel) -> MemoryResult:
    """:meth:`CellMemory.step`'s work in one compiled call: the updates (visited, carved,
    held, confirmed) in that order, each cell's in that order (no update reads what a later one
    writes to another cell), then the decisions planned on. The records: ``mem``
    (:class:`MemoryCells`, updated in place), ``scratch`` (:class:`MemoryScratch`), ``out``
    (:class:`MemoryOutputs`, written), ``step`` (:class:`MemoryStep`, this call's) and
    ``model`` (:class:`MemoryModel`); returns a :class:`MemoryResult`, whose ``flags`` are
    those of :data:`RAW_CHANGED` and the rest. Why fused: as separate calls and passes, each
    with its own arrays, the updates cost three times as much.

    With ``step.full``, every cell is updated and ``dec``, ``plan`` and ``soft`` are written
    whole. Otherwise only the cells whose updates can change anything are (every other cell's
    would leave it as it is), and ``dec``, ``plan`` and ``soft`` come holding the last call's:
    the cells whose decision changed since the last call (``mem.last_raw``, kept here); those
    this call's readings, echo points and robot can reach (a window round each beam's sector,
    the robot's cells, the echo points' disc), and the last call's windows (whose marks of
    then this call clears; ``mem.box``, its first ``step.nwindows`` rows, replaced by this
    call's: room for as many as the readings and two); and the held cells decided empty
    (``mem.pending``, ``step.npending`` of them), whose hold may run out. ``step.ndiffer``:
    the number of cells where ``plan`` differs from ``dec`` after the last call. The result
    gives the new ``npending``, ``ndiffer`` and ``nwindows`` (the next call's), the cells
    updated, and ``nmoved``: the number of cells where ``dec``, ``plan`` or ``soft`` changed,
    their flat indices put in ``out.moved`` (-1 when the caller passes ``full``: any may have;
    an update of every cell because the windows cover a quarter of the grid lists them too).
    ``step.same_prev``: ``step.prev_plan`` is the last call's ``plan``, so only the cells
    updated can differ from it. The caller passes ``full`` after a reset and whenever the time
    ran backward (that moves back the clock of every cell decided empty); windows over a
    quarter of the grid update every cell too (the test of every cell's decision then costs
    more than it saves). Why: on a building's grid (210,000 cells) the readings reach a few
    thousand, and two passes over every cell a step were a quarter of the planner's time.

    The cells are updated row segment by row segment (``scratch.segs``: row, first and last
    column), so that the passes index the 2-D arrays directly (flat indices made them a third
    slower)."""
    return MemoryResult._make(_memory_flat(*mem, *scratch, *out, *step, *model))


@njit(cache=True, error_model="numpy")
def _memory_flat(last_raw, visited, carved, held, empty_since, marked, confirmed, inspected,
                 pending, box, fresh_carved, echo, seen, stamp, before, segs, dec, plan, soft,
                 moved, raw, prev_raw, prev_plan, same_prev, full, r0, c0, x, y, poses, ranges,
                 time_s, pts, echo_reach, across, along, npending, ndiffer, nwindows, x0, y0, cs,
                 eps, half_div, max_range, release_s, confirm_m, inspect_m,
                 guard):  # pragma: no cover
    """:func:`_memory_core` of the records made of these fields (theirs, in their order), its
    result as a plain tuple. Why flat: numba reads a record argument's type field by field
    and name by name on every call (about a microsecond a record), and boxes a record it
    returns through Python; arrays and numbers it reads from a table."""
    res = _memory_core(
        MemoryCells(last_raw, visited, carved, held, empty_since, marked, confirmed, inspected,
                    pending, box),
        MemoryScratch(fresh_carved, echo, seen, stamp, before, segs),
        MemoryOutputs(dec, plan, soft, moved),
        MemoryStep(raw, prev_raw, prev_plan, same_prev, full, r0, c0, x, y, poses, ranges,
                   time_s, pts, echo_reach, across, along, npending, ndiffer, nwindows),
        MemoryModel(x0, y0, cs, eps, half_div, max_range, release_s, confirm_m, inspect_m,
                    guard))
    return res.flags, res.npending, res.ndiffer, res.nupdated, res.nwindows, res.nmoved


@njit(cache=True, error_model="numpy")
def _memory_core(mem, scratch, out, step, model):  # pragma: no cover - numba
    """:func:`_memory_step`, compiled."""
    # The records' fields under the names the updates use (no cost: numba passes the
    # records as their fields).
    raw, prev_raw, prev_plan = step.raw, step.prev_raw, step.prev_plan
    same_prev, full, r0, c0, x, y = step.same_prev, step.full, step.r0, step.c0, step.x, step.y
    poses, ranges, time_s, pts = step.poses, step.ranges, step.time_s, step.pts
    echo_reach, across, along = step.echo_reach, step.across, step.along
    last_raw, visited, carved, held = mem.last_raw, mem.visited, mem.carved, mem.held
    empty_since, marked, confirmed = mem.empty_since, mem.marked, mem.confirmed
    inspected, pending, box = mem.inspected, mem.pending, mem.box
    fresh_carved, echo, seen = scratch.fresh_carved, scratch.echo, scratch.seen
    stamp, before, segs = scratch.stamp, scratch.before, scratch.segs
    dec, plan, soft, moved = out.dec, out.plan, out.soft, out.moved
    x0, y0, cs, eps = model.x0, model.y0, model.cs, model.eps
    half_div, max_range, release_s = model.half_div, model.max_range, model.release_s
    confirm_m, inspect_m, guard = model.confirm_m, model.inspect_m, model.guard
    ny, nx = raw.shape
    flags = 0
    if _visit(visited, raw, r0, c0, x, y, x0, y0, cs):
        flags |= FREED_NOT_EMPTY
    # This call's cells, as windows (row0, row1, col0, col1): the robot's 3 x 3 cells
    # (visited); per echo, the bounding box of its beam's sector out to the arcs' reach
    # (marked, confirmed, and carved: mark_clear's cells lie nearer than the echo), grown by
    # two cells (the 3 x 3 marks round each sample, and rounding); the echo points' disc
    # round the robot. Then the last call's (``box``, the first ``step.nwindows`` rows): the
    # cells its arcs marked while decided empty, and its echo cells (planned as obstacles
    # then), are cleared now.
    reach = 0.0
    for j in range(along.shape[0]):
        reach = max(reach, abs(along[j]))
    nlast = step.nwindows
    wins = np.empty((ranges.shape[0] + 2 + nlast, 4), dtype=np.int64)
    wins[0, 0], wins[0, 1] = max(r0 - 1, 0), min(r0 + 1, ny - 1)
    wins[0, 2], wins[0, 3] = max(c0 - 1, 0), min(c0 + 1, nx - 1)
    nw = 1
    for k in range(ranges.shape[0]):
        if ranges[k] < np.inf:
            # (An echo nearer than the band's depth puts samples behind the sonar.)
            nw = _sector_window(wins, nw, poses[k, 0], poses[k, 1], poses[k, 2], half_div,
                                ranges[k] + reach, max(reach - ranges[k], 0.0), x0, y0, cs,
                                ny, nx)
    if echo_reach > 0.0:
        wins[nw, 0], wins[nw, 1], wins[nw, 2], wins[nw, 3] = 0, -1, 0, -1
        _grow_box(wins[nw], x, y, echo_reach + 2.0 * cs, x0, y0, cs, ny, nx)
        nw += wins[nw, 0] <= wins[nw, 1]
    for w in range(nlast):
        for q in range(4):
            wins[nw + w, q] = box[w, q]
    for w in range(nw):  # this call's, for the next
        for q in range(4):
            box[w, q] = wins[w, q]
    nwindows = nw
    nw += nlast
    ns, cells = _window_segments(wins, nw, segs)
    # After a reset dec, plan and soft come unwritten: nothing to compare with. Otherwise they
    # hold the last call's, and the cells that change are listed, whole grid or not.
    listed = not full
    full = full or 4 * cells >= ny * nx
    if full:
        ns = 0
        for row in range(ny):
            segs[0, ns], segs[1, ns], segs[2, ns] = row, 0, nx - 1
            ns += 1
    else:
        for s in range(ns):  # stamped: the cells below join only where not in a window
            for col in range(segs[1, s], segs[2, s] + 1):
                stamp[segs[0, s] * nx + col] = 1
        # The decisions changed; outside the windows, a segment of their own (as the
        # pending ones'). (When full, the update itself compares them.) A row's tests
        # first, branch-free (few rows hold a change): a quarter of this kernel's time
        # on the maze of perf/profile_planner.py, testing each cell.
        for row in range(ny):
            acc_prev = 0
            acc_last = 0
            for col in range(nx):
                d = raw[row, col]
                acc_prev |= d ^ prev_raw[row, col]
                acc_last |= d ^ last_raw[row, col]
            if acc_prev != 0:
                flags |= RAW_CHANGED
            if acc_last == 0:
                continue
            for col in range(nx):
                if raw[row, col] != last_raw[row, col] and stamp[row * nx + col] == 0:
                    stamp[row * nx + col] = 1
                    segs[0, ns], segs[1, ns], segs[2, ns] = row, col, col
                    ns += 1
        for m in range(step.npending):
            i = pending[m]
            if stamp[i] == 0:
                stamp[i] = 1
                segs[0, ns], segs[1, ns], segs[2, ns] = i // nx, i % nx, i % nx
                ns += 1
    mark_clear_kernel(fresh_carved, x0, y0, cs, poses, ranges, eps, half_div, max_range)
    # Unsigned indices below: numba then omits its wraparound test of negative indices at
    # every array access (a fifth of these loops' time).
    unx = np.uint64(nx)
    for s in range(ns):
        row = np.uint64(segs[0, s])
        for col in range(np.uint64(segs[1, s]), np.uint64(segs[2, s] + 1)):
            d = raw[row, col]
            if full and d != prev_raw[row, col]:
                flags |= RAW_CHANGED
            last_raw[row, col] = d
            # The guard: a beam that passed a wall at grazing incidence says nothing of it, so
            # a close echo's arc outweighs it (and un-carves what it carved before).
            if guard and confirmed[row, col]:
                carved[row, col] = False
            if (fresh_carved[row, col] and not carved[row, col]
                    and not (guard and (d == OBSTACLE or confirmed[row, col]))):
                carved[row, col] = True
                if d != EMPTY:
                    flags |= FREED_NOT_EMPTY
            fresh_carved[row, col] = False
            # Held: released once decided empty release_s without a break.
            if d == EMPTY:
                since = min(empty_since[row, col], time_s)
                empty_since[row, col] = since
                if time_s - since >= release_s:
                    held[row, col] = False
            else:
                empty_since[row, col] = np.inf
            if d == OBSTACLE:
                held[row, col] = True
            before[row, col] = d == OBSTACLE and marked[row, col] and not confirmed[row, col]
            # Confirmation and inspection are lost only to proof of free space: a wall's cell
            # that a grazing beam turns empty for a step is still the wall seen up close.
            if carved[row, col]:
                confirmed[row, col] = False
                inspected[row, col] = False
            if d == EMPTY:
                marked[row, col] = False
    _confirm_arcs(marked, confirmed, inspected, ranges, poses, across, along, confirm_m,
                  inspect_m, x0, y0, cs, seen)
    if echo_reach > 0.0:
        _echo_cells(echo, pts, x, y, echo_reach, x0, y0, cs)
    differ = 0 if full else step.ndiffer
    check_prev = full or same_prev
    npend = 0
    nmoved = 0
    for s in range(ns):
        row = np.uint64(segs[0, s])
        for col in range(np.uint64(segs[1, s]), np.uint64(segs[2, s] + 1)):
            d = raw[row, col]
            was_d, was_p, was_s = dec[row, col], plan[row, col], soft[row, col]
            unconfirmed = marked[row, col] and not confirmed[row, col]
            soft[row, col] = unconfirmed
            if (d == OBSTACLE and unconfirmed) != before[row, col]:
                flags |= SOFT_CHANGED
            if not full and plan[row, col] != dec[row, col]:
                differ -= 1  # the last call's, replaced
            free = visited[row, col] or carved[row, col]
            if free:
                d = EMPTY
            dec[row, col] = d
            if (not free and (held[row, col] or echo[row, col] or (guard and confirmed[row, col]))
                    and d != OBSTACLE):
                d = OBSTACLE
                differ += 1
            plan[row, col] = d
            if check_prev and d != prev_plan[row, col]:
                flags |= PLAN_CHANGED
            echo[row, col] = False
            if not full:  # (no stamps are set then)
                stamp[row * unx + col] = 0
            if held[row, col] and raw[row, col] == EMPTY:
                pending[npend] = row * unx + col
                npend += 1
            if listed and (dec[row, col] != was_d or d != was_p or unconfirmed != was_s):
                moved[nmoved] = row * unx + col
                nmoved += 1
    updated = 0
    for s in range(ns):
        updated += segs[2, s] - segs[1, s] + 1
    if differ > 0:
        flags |= PLAN_NOT_DEC
    if not check_prev and _differ(plan, prev_plan):
        flags |= PLAN_CHANGED
    return MemoryResult(flags, npend, differ, updated, nwindows, nmoved if listed else -1)


def clip_cell(grid: EvidenceGrid, x: float, y: float) -> tuple[int, int]:
    """(row, col) of the cell holding (x, y), metres, clipped into the grid."""
    # grid.cell_of's arithmetic on floats (the same floor of the same quotient), without
    # numpy's cost on scalars: the planner asks for a cell several times a step.
    cs = grid.cell_size_m
    r = math.floor((float(y) - grid.y_min_m) / cs)
    c = math.floor((float(x) - grid.x_min_m) / cs)
    ny, nx = grid.shape
    return min(max(r, 0), ny - 1), min(max(c, 0), nx - 1)


class CellMemory:
    """Per-cell memory of one planner, ``(ny, nx)`` bool arrays made on first use:
    ``visited`` (the robot stood there), ``carved`` (a beam reached past it), ``held`` (held as
    an obstacle, with ``empty_since``, s, the hysteresis clock), ``marked``, ``confirmed`` and
    ``inspected`` (what echoes said of obstacle cells); see :meth:`step`.
    ``confirm_m``, ``inspect_m`` and ``echo_block_m`` are the planner's parameters (metres),
    ``specular_guard`` its switch of that name (see :meth:`step`)."""

    def __init__(self, *, confirm_m: float, inspect_m: float, echo_block_m: float,
                 specular_guard: bool = False) -> None:
        self.confirm_m, self.inspect_m, self.echo_block_m = confirm_m, inspect_m, echo_block_m
        self.specular_guard = bool(specular_guard)
        self.visited: np.ndarray | None = None
        self.carved: np.ndarray | None = None
        self.held: np.ndarray | None = None
        self.empty_since: np.ndarray | None = None
        self.confirmed: np.ndarray | None = None
        self.marked: np.ndarray | None = None
        self.inspected: np.ndarray | None = None
        # The kernel's work arrays; its lists (the pending cells, the cells whose outputs
        # changed, the last call's windows) and its counts of the last call (MemoryStep's).
        self._scratch: MemoryScratch | None = None
        self._pending = self._moved = self._box = np.zeros(0, dtype=np.int64)
        self._counts = (0, 0, 0)
        # The last call's decisions as given, its outputs (the next call's base) and time.
        self._last_raw = np.zeros(0, dtype=np.int8)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._last_time_s = -math.inf
        #: Diagnostics: the cells the last :meth:`step` updated (all, or those round the robot
        #: and those whose decision changed; see :func:`_memory_step`).
        self.updated_cells = 0
        #: The calls of :meth:`step` so far, and the flat indices of the cells where the last
        #: one's ``dec``, ``plan`` or ``soft`` differ from the call's before (None: any may,
        #: after a reset or when the time ran backward); valid until the next call.
        self.calls = 0
        self.changed: np.ndarray | None = None

    def echo_cells(self, obs: Observation) -> np.ndarray:
        """The cells, ``(ny, nx)`` bool, holding a remembered echo point within ``echo_block_m``
        of the robot: a wall the sonars see there, whatever the (coarse) cells were decided."""
        grid = obs.grid
        out = np.zeros(grid.shape, dtype=bool)
        pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        if self.echo_block_m <= 0.0 or len(pts) == 0:
            return out
        _echo_cells(out, pts, float(obs.x_m), float(obs.y_m), float(self.echo_block_m),
                    float(grid.x_min_m), float(grid.y_min_m), float(grid.cell_size_m))
        return out

    def step(self, obs: Observation, raw: np.ndarray, prev_raw: np.ndarray | None,
             prev_plan: np.ndarray | None, *, robot_rc: tuple[int, int] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """One control step's updates of the memory from the grid's decisions ``raw``, and the
        decisions the planner plans on (``robot_rc``: the robot's cell, :func:`clip_cell`'s,
        when the caller has it). Returns ``dec`` (``raw`` with the visited and carved
        cells empty), ``plan`` (``dec`` with the held cells and the :meth:`echo_cells`
        obstacles, unless visited or carved), ``soft`` (the cells echoes marked but none
        confirmed, see :meth:`unconfirmed`; the three read-only, since the next step starts from
        them) and bit flags: :data:`RAW_CHANGED` (``raw`` differs from ``prev_raw``),
        :data:`FREED_NOT_EMPTY`, :data:`SOFT_CHANGED`, :data:`PLAN_CHANGED` (``plan`` differs
        from ``prev_plan``; this and :data:`RAW_CHANGED` are set when that is None or of another
        shape) and :data:`PLAN_NOT_DEC`, as documented there. The updates, in this order
        (``tests/control/test_planner_kernels.py`` holds them as numpy code, the reference):

        *Visited*: the cells whose centres the robot's centre has come within half a cell of (the
        cell holding it at least): the robot stood there, so it fits there, whatever the sonars
        later say. In a one-metre passage every beam along it grazes its walls, and the arcs of
        those echoes close the passage behind the robot that drove through it: without this, a
        robot in a dead-end pocket finds its way in shut and the goal unreachable. (A planner's
        map clearing the robot's footprint is common practice, e.g. ROS costmaps' footprint
        clearing.)

        *Carved*: the cells lying wholly inside the empty zone of one of this step's readings
        (:meth:`robosim.evidence.grid.EvidenceGrid.mark_clear`): the sonar's nearest echo lies
        beyond them, so no wall does. The inverse model spreads an echo over its beam's whole
        arc, and DSmH turns the conflict between that arc and the beams that pass through it into
        unknown mass: the cells of a one-metre passage flip between the three states, and the
        field's route through the passage with them. A beam reaching past a cell is proof it is
        free (unless the sonar missed a wall at grazing incidence, the ring's ``specular``
        option, which the inverse model takes for free space too). With ``specular_guard``
        (for such a ring) a close echo outweighs that proof: carving spares the cells ``raw``
        decides obstacles and the confirmed ones (as the last call left them), a carved cell
        that is confirmed is carved no more, and the confirmed cells are planned as obstacles
        unless visited (in ``plan``, as the held cells are).

        *Held*: hysteresis on the decisions the field plans on: a cell decided an obstacle is
        held as one until it has been decided empty, without a break, for
        :data:`HOLD_RELEASE_S` (unknown does not release it). Under DSmH a conflicting reading
        turns an obstacle cell unknown (the conflict goes to E ∪ O), and a coarse cell that a
        wall only crosses flips between obstacle, unknown and empty from one reading to the
        next; planning on every flip would open and close a way through the wall, and the robot
        would dither at it. (``held`` is a new array each step: a caller may keep the last one.)

        *Marked, confirmed, inspected*: the cells this step's echoes can have made obstacles are
        marked (the beam's width, from the grid's model's divergence, at the echo's range, as
        deep as the model's occupied band, its range error either side plus half a cell); the
        cells the arc crosses :data:`CONFIRM_BEYOND_M` beyond the range are confirmed for the
        echoes from within ``confirm_m`` (and inspected for those from within ``inspect_m``); a
        cell decided empty loses its mark, and only a carved cell loses its confirmation and
        inspection. Only there, up close and on the arc, does a reading say where a wall is: a
        far echo's arc is wide (a beam along a narrow passage grazes its walls and marks the
        whole width at that range), and the occupied band is deep, so the obstacle cells round a
        wall's cells may be a passage smeared shut. Cells no echo marked (a grid made by hand)
        stay hard."""
        grid = obs.grid
        raw = np.ascontiguousarray(raw)
        shape = raw.shape
        if (self.visited is None or self.visited.shape != shape
                or self._last_raw.dtype != raw.dtype):
            self.visited = np.zeros(shape, dtype=bool)
            self.carved = np.zeros(shape, dtype=bool)
            self.held = raw == OBSTACLE
            self.empty_since = np.full(shape, np.inf)
            self.confirmed = np.zeros(shape, dtype=bool)
            self.marked = np.zeros(shape, dtype=bool)
            self.inspected = np.zeros(shape, dtype=bool)
            n = raw.size
            self._scratch = MemoryScratch(
                fresh_carved=np.zeros(shape, dtype=bool), echo=np.zeros(shape, dtype=bool),
                seen=np.zeros(shape, dtype=bool), stamp=np.zeros(n, dtype=np.uint8),
                before=np.empty(shape, dtype=bool),
                segs=np.empty((3, n + shape[0]), dtype=np.int64))
            self._pending = np.empty(n, dtype=np.int64)
            self._moved = np.empty(n, dtype=np.int64)
            self._box = np.empty((0, 4), dtype=np.int64)  # the last call's windows: none
            self._counts = (0, 0, 0)
            self._last_raw = np.empty(shape, dtype=raw.dtype)
            self._last = None
        self.held = self.held.copy()
        poses = np.ascontiguousarray(obs.sonar_poses, dtype=np.float64).reshape(-1, 3)
        ranges = np.ascontiguousarray(obs.ranges_m, dtype=np.float64).reshape(-1)
        if len(poses) != len(ranges) or not readings_ok(poses, ranges):
            grid.mark_clear(self.carved, poses, ranges)  # raises, naming what is wrong
        across, along = self._arcs(grid, ranges)
        pts = np.ascontiguousarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        reach = float(self.echo_block_m) if self.echo_block_m > 0.0 and len(pts) else 0.0
        flags = 0
        if prev_raw is None or prev_raw.shape != shape:
            prev_raw, flags = raw, flags | RAW_CHANGED
        if prev_plan is None or prev_plan.shape != shape:
            prev_plan, flags = raw, flags | PLAN_CHANGED
        time_s = float(obs.time_s)
        # Every cell after a reset, or when the time ran backward (see _memory_step).
        full = self._last is None or not time_s >= self._last_time_s
        if full:
            dec = np.empty(shape, dtype=raw.dtype)
            plan = np.empty(shape, dtype=raw.dtype)
            soft = np.empty(shape, dtype=bool)
            same_prev = False
        else:  # the last ones, where the kernel changes only the cells it updates
            dec, plan, soft = (a.copy() for a in self._last)
            same_prev = prev_plan is self._last[1]
        mdl = grid.model
        r0, c0 = clip_cell(grid, obs.x_m, obs.y_m) if robot_rc is None else robot_rc
        box = self._box
        if len(box) < len(ranges) + 2:  # room for this call's windows, the last call's kept
            grown = np.empty((len(ranges) + 2, 4), dtype=np.int64)
            grown[:len(box)] = box
            self._box = box = grown
        out = _memory_step(
            MemoryCells(self._last_raw, self.visited, self.carved, self.held, self.empty_since,
                        self.marked, self.confirmed, self.inspected, self._pending, box),
            self._scratch, MemoryOutputs(dec, plan, soft, self._moved),
            MemoryStep(raw, prev_raw, prev_plan, same_prev, full, int(r0), int(c0),
                       float(obs.x_m), float(obs.y_m), poses, ranges, time_s, pts, reach,
                       across, along, *self._counts),
            MemoryModel(float(grid.x_min_m), float(grid.y_min_m), float(grid.cell_size_m),
                        float(mdl.eps_m), 0.5 * float(mdl.divergence_rad),
                        float(mdl.max_range_m), HOLD_RELEASE_S - 1e-9, float(self.confirm_m),
                        float(self.inspect_m), self.specular_guard))
        flags |= out.flags
        self._counts = (out.npending, out.ndiffer, out.nwindows)
        for a in (dec, plan, soft):  # the next call's base: nobody may change them
            a.setflags(write=False)
        self._last = (dec, plan, soft)
        self._last_time_s = time_s
        self.updated_cells = out.nupdated
        self.calls += 1
        self.changed = None if out.nmoved < 0 else self._moved[:out.nmoved]
        return dec, plan, soft, flags

    @staticmethod
    def _arcs(grid: EvidenceGrid, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For :func:`_confirm_arcs`: the angles across the beams and the range offsets along
        them (:func:`_arc_samples`) for this step's echoes (``ranges``, m, inf: none); empty
        when there is no echo."""
        # The longest echo; Python floats: no numpy calls.
        top = max((v for v in ranges.tolist() if v < math.inf), default=None)
        if top is None:
            return np.zeros(0), np.zeros(0)
        model = getattr(grid, "model", None)
        div = float(getattr(model, "divergence_rad", math.radians(pioneer.SONAR_DIVERGENCE_DEG)))
        depth = float(getattr(model, "eps_m", 0.2)) + grid.cell_size_m / 2.0
        step = grid.cell_size_m / 2.0  # metres between the points, across and along
        n_across = max(3, math.ceil(div * top / step) + 1)
        return _arc_samples(div, n_across, depth, step)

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
