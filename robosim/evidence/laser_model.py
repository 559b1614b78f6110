"""The inverse laser model: what one laser beam says about the cells it crosses.

A laser beam is narrow (a SICK LMS200's spot is about 1 cm per metre of range, below a cell),
so a beam is modelled as its ray: it touches exactly the cells the ray crosses, each over an
interval ``[t0, t1]`` of distance along the ray from the beam's origin (metres). With a return
at range ``r`` and the model's range error ``eps``:

- ``t1 < r - eps``: the cell lies wholly before the return, the ray passed through it:
  ``m_E = free_mass``;
- ``[t0, t1]`` meets ``[r - eps, r + eps]``: the return may lie in the cell:
  ``m_O = occupied_mass``;
- ``t0 > r + eps``: beyond the return, the beam says nothing (the cell is not visited).

A beam with no return (``inf``, or ``r >= max_range_m``) empties the cells it crosses out to
``max_range_m`` with ``free_mass`` scaled by the no-return treatment (:data:`NO_ECHO_MODES`):
a laser misses black, glass and far surfaces, so the empty it implies is weaker than a return's.

Why constant masses, unlike the sonar's: the laser's range error (1-2 cm) is far below a cell, so
the band of the sonar model would be all or nothing at any useful cell size. The empty mass is
the weaker of the two because a ray crossing a cell clears only the strip it crossed: part of
the cell may still hold an obstacle beside it (a wall's corner), while a return is nearly
certain to lie in the cell it is in.

:func:`ray_cells` and :func:`laser_masses` are the numpy reference; :func:`update_rays` is the
compiled update the grid runs (:meth:`robosim.evidence.grid.EvidenceGrid.update_scan`), the same
crossings by the same arithmetic, fused by the rule's compiled twin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim.evidence import kernels

#: Treatments of a beam with no return: ``empty`` clears its cells out to max range with the
#: full ``free_mass``; ``discount`` with ``free_mass * no_echo_discount``; ``ignore`` fuses
#: nothing.
NO_ECHO_MODES = ("empty", "discount", "ignore")


@dataclass(frozen=True)
class LaserModel:
    """Parameters of the inverse laser model (metres; masses in [0, 1]).

    ``eps_m``: the range error, the half width of the band around a return whose cells are
    marked occupied; ``free_mass``: the empty mass of a cell a ray crosses before the band;
    ``occupied_mass``: the obstacle mass of a cell in the band; ``no_echo``: the treatment of a
    beam with no return (:data:`NO_ECHO_MODES`), with ``no_echo_discount`` the factor on
    ``free_mass`` under ``discount``.
    """

    eps_m: float = 0.05
    free_mass: float = 0.5
    occupied_mass: float = 0.9
    no_echo: str = "discount"
    no_echo_discount: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.eps_m) and self.eps_m >= 0.0):
            raise ValueError(f"eps_m: must be a finite number >= 0, got {self.eps_m}")
        for name in ("free_mass", "occupied_mass"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"{name}: must lie in [0, 1], got {v}")
        if self.no_echo not in NO_ECHO_MODES:
            raise ValueError(f"no_echo: expected one of {NO_ECHO_MODES}, got {self.no_echo!r}")
        if not (0.0 <= self.no_echo_discount <= 1.0):
            raise ValueError(f"no_echo_discount: must lie in [0, 1], got {self.no_echo_discount}")

    @property
    def no_echo_scale(self) -> float:
        """The factor on ``free_mass`` of a beam with no return: 1, the discount, or 0."""
        return {"empty": 1.0, "discount": float(self.no_echo_discount), "ignore": 0.0}[
            self.no_echo]


def laser_masses(t0_m: np.ndarray, t1_m: np.ndarray, r_m: float | np.ndarray, *,
                 model: LaserModel, max_range_m: float) -> np.ndarray:
    """Masses ``(..., 3)`` = (m_E, m_O, m_U) of cells a ray crosses over ``[t0_m, t1_m]``
    (metres from the beam's origin) given its range ``r_m`` (``inf`` or ``>= max_range_m``: no
    return), by the rules of the module's docstring; cells beyond the return get (0, 0, 1)."""
    t0 = np.asarray(t0_m, dtype=np.float64)
    t1 = np.asarray(t1_m, dtype=np.float64)
    r = np.asarray(r_m, dtype=np.float64)
    if np.any(np.isnan(r)) or np.any(r <= 0.0):
        raise ValueError("r_m: a laser range must be > 0 m; use inf for 'no return'")
    t0, t1, r = np.broadcast_arrays(t0, t1, r)
    no_echo = ~(r < max_range_m)
    eps = model.eps_m
    me = np.where(no_echo, np.where(t0 < max_range_m, model.free_mass * model.no_echo_scale, 0.0),
                  np.where(t1 < r - eps, model.free_mass, 0.0))
    band = ~no_echo & (t1 >= r - eps) & (t0 <= r + eps)
    mo = np.where(band, model.occupied_mass, 0.0)
    return np.stack([me, mo, 1.0 - me - mo], axis=-1)


def ray_cells(ox_m: float, oy_m: float, angle_rad: float, *, reach_m: float, x_min_m: float,
              y_min_m: float, cell_size_m: float, shape: tuple[int, int]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, t0, t1) of the grid cells that the ray from (ox_m, oy_m) along
    ``angle_rad`` crosses out to ``reach_m``, in order along the ray, each with the interval of
    distance (metres) it spends in the cell; cells outside the grid are left out. The numpy
    reference of the compiled traversal: every crossing of a grid line as
    ``(line - origin) / direction``, sorted, and each piece's cell from its midpoint."""
    ny, nx = shape
    cs = cell_size_m
    dx, dy = math.cos(angle_rad), math.sin(angle_rad)
    ts = [np.array([0.0, reach_m])]
    for o, d, lo in ((ox_m, dx, x_min_m), (oy_m, dy, y_min_m)):
        if d == 0.0:
            continue
        end = o + reach_m * d
        k_a = math.floor((min(o, end) - lo) / cs)
        k_b = math.floor((max(o, end) - lo) / cs) + 1
        lines = lo + np.arange(k_a, k_b + 1) * cs
        t = (lines - o) / d
        ts.append(t[(t > 0.0) & (t < reach_m)])
    t = np.unique(np.concatenate(ts))
    t0, t1 = t[:-1], t[1:]
    tm = 0.5 * (t0 + t1)
    cols = np.floor((ox_m + tm * dx - x_min_m) / cs).astype(np.int64)
    rows = np.floor((oy_m + tm * dy - y_min_m) / cs).astype(np.int64)
    keep = (rows >= 0) & (rows < ny) & (cols >= 0) & (cols < nx)
    return rows[keep], cols[keep], t0[keep], t1[keep]


# --- the compiled update ------------------------------------------------------------------------

#: What :func:`update_rays` calls as the rule's kernel; ``kernels.specialise`` binds it per rule.
_rule = kernels._unbound


def update_rays(m, dec, x_min, y_min, cs, ox, oy, th, angles, ranges, eps, free, occ,
                free_ne, max_range, track, kbuf, kinds, k_eo, k_oe, boxed, box):
    """Fuse each beam (``angles[k]`` from the heading ``th``, ``ranges[k]``) from the origin
    (ox, oy) into ``m`` (the masses as planes, ``(3, ny, nx)``), beam by beam in order, the
    cells of a beam along it, keeping the decisions ``dec`` up to date; returns the number of
    cell fusions. ``free``, ``occ``: the empty and obstacle masses of a beam with a return;
    ``free_ne``: the empty mass of one without (0: the beam is skipped). With ``track``, each
    fusion's conflict is added to ``kbuf[col]``. With ``kinds``, the conflict layers ``k_eo``,
    ``k_oe`` ``(ny, nx)`` keep the larger of what they hold and each fusion's aE·bO, aO·bE
    (:mod:`robosim.evidence.adapt`); with ``boxed``, ``box`` (i0, i1, j0, j1) grows to hold
    every cell fused (what ``EvidenceGrid.age`` visits). The crossings are those of
    :func:`ray_cells`, computed by the same arithmetic (a template: compiled once per rule by
    ``kernels.specialise``)."""
    ny, nx = m.shape[1], m.shape[2]
    count = 0
    for k in range(angles.shape[0]):
        r = ranges[k]
        no_echo = not (r < max_range)
        if no_echo and free_ne == 0.0:
            continue
        reach = max_range if no_echo else min(r + eps, max_range)
        a = th + angles[k]
        dx, dy = math.cos(a), math.sin(a)
        # The next grid line crossed along x and along y, and the step to the one after.
        sx = 1 if dx > 0.0 else -1
        sy = 1 if dy > 0.0 else -1
        if dx != 0.0:
            end = ox + reach * dx
            kx = math.floor((min(ox, end) - x_min) / cs) if dx > 0.0 else \
                math.floor((max(ox, end) - x_min) / cs) + 1
        else:
            kx = 0
        if dy != 0.0:
            end = oy + reach * dy
            ky = math.floor((min(oy, end) - y_min) / cs) if dy > 0.0 else \
                math.floor((max(oy, end) - y_min) / cs) + 1
        else:
            ky = 0
        tx = math.inf if dx == 0.0 else (x_min + kx * cs - ox) / dx
        ty = math.inf if dy == 0.0 else (y_min + ky * cs - oy) / dy
        while tx <= 0.0:
            kx += sx
            tx = (x_min + kx * cs - ox) / dx
        while ty <= 0.0:
            ky += sy
            ty = (y_min + ky * cs - oy) / dy
        t = 0.0
        while t < reach:
            t_next = min(tx, ty, reach)
            if t_next > t:
                tm = 0.5 * (t + t_next)
                j = int(math.floor((ox + tm * dx - x_min) / cs))
                i = int(math.floor((oy + tm * dy - y_min) / cs))
                if 0 <= i < ny and 0 <= j < nx:
                    if no_echo:
                        be, bo = free_ne, 0.0
                    elif t_next < r - eps:
                        be, bo = free, 0.0
                    else:
                        be, bo = 0.0, occ
                    if be != 0.0 or bo != 0.0:
                        ae, ao, au = m[0, i, j], m[1, i, j], m[2, i, j]
                        if track:
                            kbuf[j] += ae * bo + ao * be
                        if kinds:  # before the fusion overwrites the cell's masses
                            k_eo[i, j] = max(k_eo[i, j], ae * bo)
                            k_oe[i, j] = max(k_oe[i, j], ao * be)
                        if boxed:
                            box[0], box[1] = min(box[0], i), max(box[1], i)
                            box[2], box[3] = min(box[2], j), max(box[3], j)
                        fe, fo, fu = _rule(ae, ao, au, be, bo, 1.0 - be - bo)
                        fe, fo, fu = kernels.finish(fe, fo, fu)
                        m[0, i, j], m[1, i, j], m[2, i, j] = fe, fo, fu
                        dec[i, j] = kernels.decide(fe, fo, fu)
                        count += 1
            if t_next == tx:
                kx += sx
                tx = (x_min + kx * cs - ox) / dx
            if t_next == ty:
                ky += sy
                ty = (y_min + ky * cs - oy) / dy
            t = t_next
    return count
