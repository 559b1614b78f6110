"""The evidence grid: DSmT masses per cell, fused from sonar readings.

``EvidenceGrid`` holds an ``(ny, nx, 3)`` array of masses ``(m_E, m_O, m_U)``, every cell starting
vacuous (0, 0, 1). A reading updates only the cells its beam covers: a cell counts when the beam
(a circular sector of angle psi) covers any part of it, not only its centre, so that a 15° beam
still reaches the 80 cm cells it crosses. The test is exact (separating axes between the cell and
the beam's wedge, then the nearest in-beam point of the cell against the reach).

The hot loop is compiled with numba; it applies the same formulas as
:func:`robosim.sonar.inverse_model` and :mod:`robosim.evidence` (tests check they agree),
fusing each covered cell in place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import evidence, kernels
from .sonar import InverseModel, validate_range

# --- compiled kernels ---------------------------------------------------------------------------


@njit(cache=True)
def _wedge_box(ox, oy, ux, uy, cos_h, sin_h, reach, x0, y0, x1, y1):
    """Whether the box [x0,x1]x[y0,y1] meets the sector at (ox, oy) with axis (ux, uy), half angle
    h (< 90°) and radius ``reach``."""
    if x0 <= ox <= x1 and y0 <= oy <= y1:
        return True
    # Edge directions of the wedge: the axis rotated by +h (left) and -h (right).
    lx, ly = ux * cos_h - uy * sin_h, ux * sin_h + uy * cos_h
    rx, ry = ux * cos_h + uy * sin_h, -ux * sin_h + uy * cos_h
    # Outward normals of the wedge's two sides.
    nlx, nly = -ly, lx  # left of the left edge
    nrx, nry = ry, -rx  # right of the right edge
    min_l = math.inf
    min_r = math.inf
    for cx in (x0, x1):
        for cy in (y0, y1):
            pl = nlx * (cx - ox) + nly * (cy - oy)
            pr = nrx * (cx - ox) + nry * (cy - oy)
            min_l = min(min_l, pl)
            min_r = min(min_r, pr)
    if min_l > 0.0 or min_r > 0.0:
        return False
    # The wedge's extent along x and y, from the signs of its edge directions.
    if (lx >= 0.0 and rx >= 0.0 and x1 < ox) or (lx <= 0.0 and rx <= 0.0 and x0 > ox):
        return False
    if (ly >= 0.0 and ry >= 0.0 and y1 < oy) or (ly <= 0.0 and ry <= 0.0 and y0 > oy):
        return False
    # Nearest point of the box; if inside the wedge it is the nearest in-beam point.
    px = min(max(ox, x0), x1)
    py = min(max(oy, y0), y1)
    if nlx * (px - ox) + nly * (py - oy) <= 0.0 and nrx * (px - ox) + nry * (py - oy) <= 0.0:
        return math.hypot(px - ox, py - oy) <= reach
    # Otherwise the nearest in-beam point lies on one of the wedge's edges (convexity).
    best = math.inf
    for ex, ey in ((lx, ly), (rx, ry)):
        t0, t1 = 0.0, math.inf
        ok = True
        for o, e, lo, hi in ((ox, ex, x0, x1), (oy, ey, y0, y1)):
            if abs(e) < 1e-300:
                if o < lo or o > hi:
                    ok = False
            else:
                ta, tb = (lo - o) / e, (hi - o) / e
                if ta > tb:
                    ta, tb = tb, ta
                t0, t1 = max(t0, ta), min(t1, tb)
        if ok and t0 <= t1:
            best = min(best, t0)
    return best <= reach


@njit(cache=True)
def _row_span(ox, oy, th, half, reach, y0, y1):
    """The x-extent (lo, hi) of the sector (apex (ox, oy), axis th, half angle < 90°, radius
    ``reach``) within the band y0 <= y <= y1; lo > hi when they do not meet. The slice of a
    convex sector by a band is convex, so every cell of the band whose x-range meets [lo, hi]
    meets the sector: the scan needs no per-cell test."""
    lo, hi = math.inf, -math.inf
    if y0 <= oy <= y1:
        lo, hi = min(lo, ox), max(hi, ox)
    for a in (th - half, th + half):  # the two straight edges, apex to arc
        ca, sa = math.cos(a), math.sin(a)
        ex, ey = ox + reach * ca, oy + reach * sa
        if y0 <= ey <= y1:
            lo, hi = min(lo, ex), max(hi, ex)
        if abs(sa) > 1e-15:
            for yb in (y0, y1):
                t = (yb - oy) / sa
                if 0.0 <= t <= reach:
                    x = ox + t * ca
                    lo, hi = min(lo, x), max(hi, x)
    for yb in (y0, y1):  # the arc meeting the band's edges
        dy = yb - oy
        if abs(dy) <= reach:
            dx = math.sqrt(reach * reach - dy * dy)
            for x in (ox - dx, ox + dx):
                rel = (math.atan2(dy, x - ox) - th + math.pi) % (2.0 * math.pi) - math.pi
                if abs(rel) <= half:
                    lo, hi = min(lo, x), max(hi, x)
    if y0 <= oy <= y1:  # the arc's own leftmost and rightmost points
        for a, x in ((0.0, ox + reach), (math.pi, ox - reach)):
            rel = (a - th + math.pi) % (2.0 * math.pi) - math.pi
            if abs(rel) <= half:
                lo, hi = min(lo, x), max(hi, x)
    return lo, hi


@njit(cache=True)
def _row_cols(ox, oy, th, half, reach, x_min, y0, cs, j0, j1):
    """Columns (ja, jb), within [j0, j1], of the row of cells from y0 that the sector meets
    (ja > jb: none)."""
    lo, hi = _row_span(ox, oy, th, half, reach, y0, y0 + cs)
    if lo > hi:
        return 1, 0
    return (max(j0, int(math.floor((lo - x_min) / cs))),
            min(j1, int(math.floor((hi - x_min) / cs))))


@njit(cache=True)
def _model(d, r, no_echo, eps, h, kappa, literal, max_range):
    """(m_E, m_O) of the inverse model; the scalar twin of ``sonar.inverse_model``."""
    me = 0.0
    mo = 0.0
    if no_echo:
        lo_free = max_range - eps
        if lo_free > 0.0 and d < lo_free:
            me = 1.0 - (d / lo_free) ** 2
    else:
        lo, hi = r - eps, r + eps
        if d < lo and lo > 0.0:
            me = 1.0 - (d / lo) ** 2
        elif lo <= d <= hi:
            mo = 1.0 - ((d - r) / eps) ** 2
        elif d > hi:
            s = d - (0.5 if literal else h)
            if s < lo:
                mo = 1.0
            elif s <= hi:
                if literal:
                    mo = 1.0 - ((d - 0.25 - lo) / eps) ** 2
                else:
                    mo = 1.0 - ((s - lo) / (2.0 * eps)) ** 2
    me = kappa * min(max(me, 0.0), 1.0)
    mo = kappa * min(max(mo, 0.0), 1.0)
    return me, mo


@njit(cache=True)
def _fuse(m, i, j, be, bo, rule):
    """Fuse the sensor masses (be, bo, 1 - be - bo) into cell (i, j) of ``m`` in place."""
    fe, fo, fu = kernels.fuse(m[0, i, j], m[1, i, j], m[2, i, j], be, bo, 1.0 - be - bo, rule)
    m[0, i, j], m[1, i, j], m[2, i, j] = fe, fo, fu
    return fe, fo, fu


@njit(cache=True)
def _beam_window(ox, oy, th, half, reach, x_min, y_min, cs, ny, nx):
    """Index ranges (i0, i1, j0, j1) of the cells under the tight bounding box of the sector."""
    xs = [ox, ox + reach * math.cos(th - half), ox + reach * math.cos(th + half)]
    ys = [oy, oy + reach * math.sin(th - half), oy + reach * math.sin(th + half)]
    for k in range(-4, 5):  # axis directions inside the arc extend the box
        a = k * 0.5 * math.pi
        rel = (a - th + math.pi) % (2.0 * math.pi) - math.pi
        if abs(rel) <= half:
            xs.append(ox + reach * math.cos(a))
            ys.append(oy + reach * math.sin(a))
    j0 = max(0, int(math.floor((min(xs) - x_min) / cs)))
    j1 = min(nx - 1, int(math.floor((max(xs) - x_min) / cs)))
    i0 = max(0, int(math.floor((min(ys) - y_min) / cs)))
    i1 = min(ny - 1, int(math.floor((max(ys) - y_min) / cs)))
    return i0, i1, j0, j1


@njit(cache=True)
def _reach(r, no_echo, eps, h, max_range):
    return max_range - eps if no_echo else min(r + eps + h, max_range)


@njit(cache=True)
def _update_beams(m, dec, x_min, y_min, cs, poses, ranges, eps, half, max_range, kappa, literal,
                  angw, rule):
    """Fuse each reading (poses[k], ranges[k]) into ``m`` (the masses as planes, ``(3, ny, nx)``)
    in order, keeping the decisions ``dec`` of the cells it changes up to date; returns the
    number of cell fusions."""
    ny, nx = m.shape[1], m.shape[2]
    h = 0.5 * cs
    count = 0
    for k in range(poses.shape[0]):
        ox, oy, th = poses[k, 0], poses[k, 1], poses[k, 2]
        r = ranges[k]
        no_echo = not (r < max_range)
        reach = _reach(r, no_echo, eps, h, max_range)
        if reach <= 0.0:
            continue
        ux, uy = math.cos(th), math.sin(th)
        i0, i1, j0, j1 = _beam_window(ox, oy, th, half, reach, x_min, y_min, cs, ny, nx)
        for i in range(i0, i1 + 1):
            y0 = y_min + i * cs
            ja, jb = _row_cols(ox, oy, th, half, reach, x_min, y0, cs, j0, j1)
            dy = y0 + h - oy
            for j in range(ja, jb + 1):
                dx = x_min + j * cs + h - ox
                d = math.sqrt(dx * dx + dy * dy)
                me, mo = _model(d, r, no_echo, eps, h, kappa, literal, max_range)
                if angw:
                    dist = max(d, 1e-12)
                    cos_t = min(1.0, max(-1.0, (dx * ux + dy * uy) / dist))
                    w = max(0.0, 1.0 - (2.0 * math.acos(cos_t) / (2.0 * half)) ** 2)
                    me, mo = me * w, mo * w
                if me == 0.0 and mo == 0.0:
                    continue  # vacuous: neutral under every rule
                fe, fo, fu = _fuse(m, i, j, me, mo, rule)
                dec[i, j] = kernels.decide(fe, fo, fu)
                count += 1
    return count


@njit(cache=True)
def _beam_cells(x_min, y_min, cs, ny, nx, ox, oy, th, half, reach):
    """Rows, cols of the cells the sector covers (any part of the cell), by the same row scan
    as the update."""
    i0, i1, j0, j1 = _beam_window(ox, oy, th, half, reach, x_min, y_min, cs, ny, nx)
    rows, cols = [], []
    for i in range(i0, i1 + 1):
        ja, jb = _row_cols(ox, oy, th, half, reach, x_min, y_min + i * cs, cs, j0, j1)
        for j in range(ja, jb + 1):
            rows.append(i)
            cols.append(j)
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


# --- the grid -----------------------------------------------------------------------------------


class EvidenceGrid:
    """DSmT masses over a rectangle ``[x_min_m, x_min_m + width_m] x [y_min_m, y_min_m + height_m]``
    cut into square cells of ``cell_size_m``; ``masses[row, col]`` with rows along +y."""

    def __init__(
        self,
        *,
        width_m: float,
        height_m: float,
        x_min_m: float = 0.0,
        y_min_m: float = 0.0,
        cell_size_m: float = 0.8,
        rule: str = "dsmh",
        model: InverseModel | None = None,
    ) -> None:
        for name, v in (("width_m", width_m), ("height_m", height_m), ("cell_size_m", cell_size_m)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v}")
        self.x_min_m, self.y_min_m = float(x_min_m), float(y_min_m)
        self.cell_size_m = float(cell_size_m)
        self.rule = evidence.canonical_rule(rule)
        self.model = model or InverseModel()
        # Dempster is undefined at total conflict: feed it committed masses below 1.
        self.kappa = self.model.kappa
        if self.rule == "dempster":
            self.kappa = min(self.kappa, evidence.DEMPSTER_KAPPA_MAX)
        nx = max(1, math.ceil(width_m / cell_size_m - 1e-9))
        ny = max(1, math.ceil(height_m / cell_size_m - 1e-9))
        # The masses as three planes (3, ny, nx): whole-grid fusion over contiguous planes
        # vectorises (evidence.plane_masses); ``masses`` shows them as (ny, nx, 3).
        self._m = np.moveaxis(evidence.plane_masses((ny, nx)), -1, 0)
        # The decisions, kept up to date cell by cell as readings are fused: a controller reads
        # them every step, and recomputing them over a large grid would cost more than the step.
        self._dec = np.full((ny, nx), evidence.UNKNOWN, dtype=np.int8)
        self.updates = 0  # cell fusions applied so far

    @classmethod
    def from_masses(cls, masses: np.ndarray, *, x_min_m: float = 0.0, y_min_m: float = 0.0,
                    cell_size_m: float = 0.8, rule: str = "dsmh",
                    model: InverseModel | None = None) -> EvidenceGrid:
        """A grid holding a copy of ``masses (ny, nx, 3)`` (validated), e.g. a hand-made map."""
        m = evidence.validate_masses(masses)
        if m.ndim != 3:
            raise ValueError(f"masses: expected shape (ny, nx, 3), got {m.shape}")
        ny, nx = m.shape[:2]
        grid = cls(width_m=nx * cell_size_m, height_m=ny * cell_size_m, x_min_m=x_min_m,
                   y_min_m=y_min_m, cell_size_m=cell_size_m, rule=rule, model=model)
        grid._m[...] = np.moveaxis(m, -1, 0)
        grid._dec[...] = evidence.decide(m)
        return grid

    # -- shape and transforms
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): rows along +y, columns along +x."""
        return self._m.shape[1], self._m.shape[2]

    @property
    def masses(self) -> np.ndarray:
        """A read-only view of the masses ``(ny, nx, 3)`` (no copy; see :meth:`copy_masses`),
        stored as planes (see :func:`robosim.evidence.plane_masses`)."""
        view = np.moveaxis(self._m, 0, -1)
        view.setflags(write=False)
        return view

    def copy_masses(self) -> np.ndarray:
        """A copy of the masses as a C-contiguous numpy array ``(ny, nx, 3)``."""
        return np.ascontiguousarray(np.moveaxis(self._m, 0, -1))

    def cell_of(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the cells holding world points (may lie outside the grid)."""
        col = np.floor((np.asarray(x_m, float) - self.x_min_m) / self.cell_size_m).astype(np.int64)
        row = np.floor((np.asarray(y_m, float) - self.y_min_m) / self.cell_size_m).astype(np.int64)
        return row, col

    def cell_center(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) in metres of the centres of cells (row, col)."""
        cs = self.cell_size_m
        return (self.x_min_m + (np.asarray(col) + 0.5) * cs,
                self.y_min_m + (np.asarray(row) + 0.5) * cs)

    def inside(self, row, col) -> np.ndarray:
        ny, nx = self.shape
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < ny) & (col >= 0) & (col < nx)

    # -- beams
    def reach_m(self, range_m: float) -> float:
        """How far from the sonar a reading of ``range_m`` can change a cell, metres."""
        mdl = self.model
        no_echo = not (range_m < mdl.max_range_m)
        return float(_reach(float(range_m), no_echo, mdl.eps_m, 0.5 * self.cell_size_m,
                            mdl.max_range_m))

    def beam_cells(self, x_m: float, y_m: float, heading_rad: float, *, reach_m: float,
                   divergence_rad: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the cells that a beam from (x_m, y_m) along ``heading_rad`` covers,
        any part of the cell counting, out to ``reach_m``."""
        half = 0.5 * (self.model.divergence_rad if divergence_rad is None else divergence_rad)
        ny, nx = self.shape
        return _beam_cells(self.x_min_m, self.y_min_m, self.cell_size_m, ny, nx,
                           float(x_m), float(y_m), float(heading_rad), half, float(reach_m))

    # -- fusion
    def update(self, poses: np.ndarray, ranges_m: np.ndarray) -> int:
        """Fuse readings into the grid, in order: ``poses (n, 3)`` sonar world poses
        (x m, y m, heading rad) and ``ranges_m (n,)`` (inf = no echo). Returns the number of cell
        fusions. NaN, zero and negative readings raise ``ValueError``."""
        poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
        ranges = np.ascontiguousarray(validate_range(ranges_m, name="ranges_m"),
                                      dtype=np.float64).reshape(-1)
        if len(poses) != len(ranges):
            raise ValueError(f"update: {len(poses)} poses but {len(ranges)} ranges")
        if not np.all(np.isfinite(poses)):
            raise ValueError("update: sonar poses must be finite")
        mdl = self.model
        n = _update_beams(self._m, self._dec, self.x_min_m, self.y_min_m, self.cell_size_m,
                          poses, ranges, mdl.eps_m, 0.5 * mdl.divergence_rad, mdl.max_range_m,
                          self.kappa, mdl.variant == "literal", mdl.angular_weighting,
                          kernels.RULE_IDS[self.rule])
        self.updates += n
        return n

    # -- reading the map
    def decisions(self) -> np.ndarray:
        """The paper's three states per cell, ``(ny, nx)`` int8 (``evidence.EMPTY`` etc.): a
        read-only view, kept up to date by :meth:`update` (no recomputation)."""
        view = self._dec.view()
        view.setflags(write=False)
        return view

    def betp_occupied(self) -> np.ndarray:
        """BetP(O) per cell, ``(ny, nx)``."""
        return evidence.betp_occupied(self.masses)
