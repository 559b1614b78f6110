"""The yardstick of a recorded log's map: a reference built from the log's own (corrected) poses and
every laser return, by counting, at a resolution finer than the maps it scores.

A real log carries no ground-truth map. The reference is the counting model of occupancy
(the maximum-likelihood "reflection" map of Burgard and Hähnel): on a fine grid of
:data:`FINE_M` cells (or finer, so that it nests in the scored grid), every beam with a return
walks its ray from the laser to the return (Amanatides and Woo's traversal): each cell it
crosses before the return's cell counts one *miss*, the return's cell one *hit*. A fine cell
that was never crossed is unobserved; one with ``hits / (hits + misses) >= REFLECT_MIN`` is
occupied, any other observed cell free. Beams with no return are left out (a missing return is
glass, black or far; the reference makes no claim from it).

A cell of the scored grid is OCCUPIED if any of its fine cells is occupied, FREE if it holds
observed fine cells and none occupied, UNOBSERVABLE (left out of every rate but
``unobservable_decided_empty``) if none of its fine cells was observed: the truth codes of
:mod:`robosim.evidence.metrics`, whose metrics score any rule's map against it.

Why it is fair to every fusion rule: it uses no fusion rule and no inverse model, only counts of
what the beams crossed and where they ended, so no rule's arithmetic is built in; every rule maps
the same beams from the same poses; and it is finer than the grids it scores, so a wall is placed
to within its fine cell whatever the scored cell size. What it is not: a survey of the building.
It is built from the same data as the maps, so it rewards a rule for agreeing with the majority
of the beams (people who walked by are outvoted by the beams that later crossed their cells),
not for seeing what no beam saw.

:func:`count_rays_numpy` is the readable reference of the compiled :func:`count_rays`; a test
checks they agree.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from robosim._jit import njit
from robosim.evidence.metrics import FREE, OCCUPIED, UNOBSERVABLE
from robosim.logs.base import LASER, Record

#: The reference's cell side at most, metres: half the finest grid of the study (0.05 m).
FINE_M = 0.025
#: A fine cell is occupied when at least this share of the beams that reached it ended there.
REFLECT_MIN = 0.5


@njit(cache=True)
def _walk(hits, misses, x0, y0, cs, ox, oy, ex, ey):
    """Count one beam from (ox, oy) to its return (ex, ey) (metres, the fine grid's corner at
    (x0, y0), cells ``cs``): a miss in every cell crossed before the return's cell, a hit in
    that cell; cells outside the grid are skipped."""
    ny, nx = hits.shape
    gx, gy = (ox - x0) / cs, (oy - y0) / cs
    tx, ty = (ex - x0) / cs, (ey - y0) / cs
    i, j = int(math.floor(gy)), int(math.floor(gx))
    ti, tj = int(math.floor(ty)), int(math.floor(tx))
    dx, dy = tx - gx, ty - gy
    step_j = 1 if dx > 0 else -1
    step_i = 1 if dy > 0 else -1
    # Distance (in units of the segment) to the first vertical / horizontal cell edge, and
    # between successive ones.
    t_dx = abs(1.0 / dx) if dx != 0.0 else math.inf
    t_dy = abs(1.0 / dy) if dy != 0.0 else math.inf
    next_x = ((j + 1 - gx) if dx > 0 else (gx - j)) * t_dx
    next_y = ((i + 1 - gy) if dy > 0 else (gy - i)) * t_dy
    n_max = abs(ti - i) + abs(tj - j)
    for _ in range(n_max):
        if (i == ti) & (j == tj):
            break
        if 0 <= i < ny and 0 <= j < nx:
            misses[i, j] += 1
        if next_x < next_y:
            next_x += t_dx
            j += step_j
        else:
            next_y += t_dy
            i += step_i
    if 0 <= ti < ny and 0 <= tj < nx:
        hits[ti, tj] += 1


@njit(cache=True)
def count_rays(hits, misses, x0, y0, cs, origins, ends):
    """:func:`_walk` for each beam, ``origins (n, 2)`` to ``ends (n, 2)`` (metres)."""
    for k in range(origins.shape[0]):
        _walk(hits, misses, x0, y0, cs, origins[k, 0], origins[k, 1], ends[k, 0], ends[k, 1])


def count_rays_numpy(hits: np.ndarray, misses: np.ndarray, x0: float, y0: float, cs: float,
                     origins: np.ndarray, ends: np.ndarray) -> None:
    """The reference of :func:`count_rays`, by another method: each beam's cells are those of
    the midpoints between successive crossings of cell edges (all the parameters where the
    segment meets a vertical or horizontal edge, sorted), in order; the cells before the return's
    cell are missed once each, the return's cell hit."""
    ny, nx = hits.shape
    for (ox, oy), (ex, ey) in zip(origins, ends, strict=True):
        ts = [np.array([0.0, 1.0])]
        for o, e, base in ((ox, ex, x0), (oy, ey, y0)):
            if e != o:
                lo, hi = sorted(((o - base) / cs, (e - base) / cs))
                edges = np.arange(math.ceil(lo), math.floor(hi) + 1) * cs + base
                ts.append((edges - o) / (e - o))
        t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
        mid = 0.5 * (t[1:] + t[:-1])
        cj = np.floor((ox + mid * (ex - ox) - x0) / cs).astype(np.int64)
        ci = np.floor((oy + mid * (ey - oy) - y0) / cs).astype(np.int64)
        ti = int(math.floor((ey - y0) / cs))
        tj = int(math.floor((ex - x0) / cs))
        for i, j in zip(ci, cj, strict=True):
            if (i, j) == (ti, tj):
                break
            if 0 <= i < ny and 0 <= j < nx:
                misses[i, j] += 1
        if 0 <= ti < ny and 0 <= tj < nx:
            hits[ti, tj] += 1


@dataclass
class Yardstick:
    """The counts of a log on the fine grid (``hits``, ``misses``: int32 ``(fny, fnx)``), its
    corner (m), its cell side (m) and the factor ``k``: the scored grid's cells are ``k x k``
    fine cells."""

    hits: np.ndarray
    misses: np.ndarray
    x_min_m: float
    y_min_m: float
    fine_m: float
    k: int

    def fine_truth(self) -> np.ndarray:
        """The fine cells' truth codes (FREE, OCCUPIED, UNOBSERVABLE), int8."""
        seen = (self.hits + self.misses) > 0
        occ = self.hits >= REFLECT_MIN * (self.hits + self.misses)
        return np.where(seen, np.where(occ & seen, OCCUPIED, FREE), UNOBSERVABLE).astype(
            np.int8)

    def truth(self, shape: tuple[int, int]) -> np.ndarray:
        """The truth codes of the scored grid of ``shape`` (ny, nx), int8 (see the module's
        docstring)."""
        ny, nx = shape
        k = self.k
        f = self.fine_truth()[:ny * k, :nx * k].reshape(ny, k, nx, k)
        occ = (f == OCCUPIED).any(axis=(1, 3))
        seen = (f != UNOBSERVABLE).any(axis=(1, 3))
        return np.where(occ, OCCUPIED, np.where(seen, FREE, UNOBSERVABLE)).astype(np.int8)


def build_yardstick(records: Iterator[Record], *, x_min_m: float, y_min_m: float,
                    cell_size_m: float, shape: tuple[int, int], max_range_m: float | None = None,
                    fine_m: float = FINE_M) -> Yardstick:
    """The counts of every laser return of ``records`` on the fine grid nested in the scored
    grid (corner ``x_min_m``, ``y_min_m``, cells ``cell_size_m``, ``shape`` (ny, nx)): fine
    cells of ``cell_size_m / k``, ``k`` the least whole number that makes them at most
    ``fine_m``. Returns at or beyond ``max_range_m`` (default: each record's limit) are left
    out, as beams with no return."""
    from robosim import limits

    ny, nx = shape
    k_real = math.ceil(cell_size_m / fine_m - 1e-9)
    limits.check(f"the yardstick's fine grid ({nx} x {ny} cells of {cell_size_m} m, each cut "
                 f"{k_real} x {k_real}) of", float(ny) * nx * k_real * k_real,
                 "ROBOSIM_MAX_GRID_CELLS", unit="cells", bytes_each=8)
    k = max(1, int(k_real))
    cs = cell_size_m / k
    hits = np.zeros((ny * k, nx * k), dtype=np.int32)
    misses = np.zeros_like(hits)
    for rec in records:
        if rec.kind != LASER:
            continue
        limit = rec.max_range_m if max_range_m is None else max_range_m
        ok = rec.ranges_m < limit
        if not np.any(ok):
            continue
        poses = rec.beam_poses()[ok]
        r = rec.ranges_m[ok]
        ends = np.stack([poses[:, 0] + r * np.cos(poses[:, 2]),
                         poses[:, 1] + r * np.sin(poses[:, 2])], axis=1)
        count_rays(hits, misses, float(x_min_m), float(y_min_m), cs,
                   np.ascontiguousarray(poses[:, :2]), ends)
    return Yardstick(hits=hits, misses=misses, x_min_m=float(x_min_m), y_min_m=float(y_min_m),
                     fine_m=cs, k=k)
