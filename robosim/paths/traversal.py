"""The traversal cost: what entering each cell of a grid of decisions costs, and obstacle growth.

The evidence grid's decisions (empty, obstacle, unknown) become a cost per cell
(:func:`traversal_cost`; :class:`TraversalCost` keeps it from call to call and updates it
where the decisions changed), in the units of :mod:`robosim.paths.base`; obstacle cells are
grown by discs of cells (:func:`disc_offsets`, :func:`inflate_blocked`), whose radii
:func:`inflate_cells_for` and :func:`block_cells_for` make of metres. Nothing is compiled at
import.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from robosim._jit import njit
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN

__all__ = [
    "TraversalCost",
    "block_cells_for",
    "disc_offsets",
    "disc_offsets_shared",
    "inflate_blocked",
    "inflate_cells_for",
    "traversal_cost",
    "traversal_cost_unchecked",
]

#: The lowest and highest decision code: they are consecutive integers, so a range holds them.
_CODES_RUN = (min(EMPTY, OBSTACLE, UNKNOWN), max(EMPTY, OBSTACLE, UNKNOWN))
assert sorted((EMPTY, OBSTACLE, UNKNOWN)) == list(range(_CODES_RUN[0], _CODES_RUN[1] + 1))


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


def disc_offsets_shared(radius_cells: int) -> np.ndarray:
    """:func:`disc_offsets`, read-only and shared by every caller (no copy): for callers that
    ask for the same few discs every step."""
    return _disc_offsets(int(radius_cells))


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
    it made the whole array afresh), ``calls`` the calls so far: a
    :class:`~robosim.paths.repair.CostToGo` given each call's array in turn can be given these
    instead of comparing every cell."""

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

