"""The evidence grid: DSmT masses per cell, fused from sonar readings.

``EvidenceGrid`` holds an ``(ny, nx, 3)`` array of masses ``(m_E, m_O, m_U)`` (stored as three
planes, see :func:`robosim.evidence.base.plane_masses`), every cell starting vacuous (0, 0, 1). A
reading updates only the cells its beam covers: a cell counts when the beam (a circular sector
of angle psi) covers any part of it, not only its centre, so that a 15° beam still reaches the
80 cm cells it crosses. The test is exact (separating axes between the cell and
the beam's wedge, then the nearest in-beam point of the cell against the reach).

The hot loop is compiled with numba; it applies the same formulas as
:func:`robosim.evidence.inverse_model.inverse_model` and :mod:`robosim.evidence.rules` (tests
check they agree), fusing each covered cell in place, by the rule's compiled twin (its spec's
``kernel``). A rule without one is applied beam by beam with its numpy function, to the same
cells and sensor masses.
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.evidence import adapt, kernels
from robosim.evidence.base import (
    DEFAULT_RULE,
    PAPER_CELL_M,
    RULES,
    UNKNOWN,
    betp_occupied,
    decide,
    plane_masses,
    stack_masses,
    validate_masses,
)
from robosim.evidence.fusion import combine
from robosim.evidence.inverse_model import (
    LITERAL_HALF_CELL_M,
    LITERAL_QUARTER_M,
    InverseModel,
    validate_range,
)
from robosim.evidence.laser_model import LaserModel, laser_masses, ray_cells, update_rays
from robosim.evidence.rules import DEMPSTER_KAPPA_MAX

# --- compiled kernels ---------------------------------------------------------------------------


@njit(inline="always", cache=True)
def _wedge_edges(ux, uy, cos_h, sin_h):
    """The edge directions of a wedge with axis (ux, uy) and half angle h (the axis rotated by
    +h, left, and -h, right), then the outward normals of its two sides."""
    lx, ly = ux * cos_h - uy * sin_h, ux * sin_h + uy * cos_h
    rx, ry = ux * cos_h + uy * sin_h, -ux * sin_h + uy * cos_h
    return lx, ly, rx, ry, -ly, lx, ry, -rx  # left of the left edge, right of the right one


@njit(cache=True)
def _wedge_box(ox, oy, ux, uy, cos_h, sin_h, reach, x0, y0, x1, y1):
    """Whether the box [x0,x1]x[y0,y1] meets the sector at (ox, oy) with axis (ux, uy), half angle
    h (< 90°) and radius ``reach``."""
    if x0 <= ox <= x1 and y0 <= oy <= y1:
        return True
    lx, ly, rx, ry, nlx, nly, nrx, nry = _wedge_edges(ux, uy, cos_h, sin_h)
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


_FAST = {"cache": True, "error_model": "numpy"}  # no branch per division (see kernels)


@njit(**_FAST)
def _sector(ox, oy, th, half, reach):
    """What the row scan needs of a sector (apex (ox, oy), axis th, half angle < 90°, radius
    ``reach``), computed once per beam: the apex, the radius, the axis, cos(half), the
    directions and ends of the two straight edges, and the x of the arc's rightmost and
    leftmost points (+-inf where those points are not on the arc)."""
    ux, uy = math.cos(th), math.sin(th)
    ca0, sa0 = math.cos(th - half), math.sin(th - half)
    ca1, sa1 = math.cos(th + half), math.sin(th + half)
    cos_half = math.cos(half)
    # The points at angle 0 and pi lie on the arc when those directions are within half of th.
    x_right = ox + reach if ux >= cos_half else -math.inf
    x_left = ox - reach if -ux >= cos_half else math.inf
    return (ox, oy, reach, ux, uy, cos_half, ca0, sa0, ca1, sa1, x_right, x_left)


@njit(**_FAST)
def _row_span(sec, y0, y1):
    """The x-extent (lo, hi) of the sector ``sec`` (see :func:`_sector`) within the band
    y0 <= y <= y1; lo > hi when they do not meet. The slice of a convex sector by a band is
    convex, so every cell of the band whose x-range meets [lo, hi] meets the sector: the scan
    needs no per-cell test."""
    ox, oy, reach, ux, uy, cos_half, ca0, sa0, ca1, sa1, x_right, x_left = sec
    lo, hi = math.inf, -math.inf
    if y0 <= oy <= y1:
        lo, hi = min(lo, ox, x_left), max(hi, ox, x_right)
    for ca, sa in ((ca0, sa0), (ca1, sa1)):  # the two straight edges, apex to arc
        ey = oy + reach * sa
        if y0 <= ey <= y1:
            ex = ox + reach * ca
            lo, hi = min(lo, ex), max(hi, ex)
        if abs(sa) > 1e-15:
            for yb in (y0, y1):
                t = (yb - oy) / sa
                if 0.0 <= t <= reach:
                    x = ox + t * ca
                    lo, hi = min(lo, x), max(hi, x)
    # The arc meeting the band's edges: a point of the circle is on the arc when its direction
    # is within half of the axis, i.e. its projection on the axis is at least reach cos(half).
    lim = reach * cos_half
    for yb in (y0, y1):
        dy = yb - oy
        if abs(dy) <= reach:
            dx = math.sqrt(reach * reach - dy * dy)
            along = dy * uy
            if -dx * ux + along >= lim:
                lo, hi = min(lo, ox - dx), max(hi, ox - dx)
            if dx * ux + along >= lim:
                lo, hi = min(lo, ox + dx), max(hi, ox + dx)
    return lo, hi


@njit(**_FAST)
def _row_cols(sec, x_min, y0, cs, j0, j1):
    """Columns (ja, jb), within [j0, j1], of the row of cells from y0 that the sector ``sec``
    meets (ja > jb: none)."""
    lo, hi = _row_span(sec, y0, y0 + cs)
    if lo > hi:
        return 1, 0
    return (max(j0, int(math.floor((lo - x_min) / cs))),
            min(j1, int(math.floor((hi - x_min) / cs))))


@njit(inline="always", **_FAST)
def _model_constants(r, no_echo, eps, h, literal, max_range):
    """Per-reading constants of :func:`_model`: (lo, hi, lo^2, 1/lo^2, 1/eps, the tail's
    shift, 1 if there is an echo else 0), so that the per-cell work multiplies instead of
    dividing. No echo is an empty region out to max_range - eps and nothing beyond."""
    if no_echo:
        lo, hi = max_range - eps, max_range
    else:
        lo, hi = r - eps, r + eps
    lo2 = lo * lo if lo > 0.0 else 0.0
    inv_lo2 = 1.0 / lo2 if lo2 > 0.0 else 0.0
    shift = LITERAL_HALF_CELL_M if literal else h
    return lo, hi, lo2, inv_lo2, 1.0 / eps, shift, 0.0 if no_echo else 1.0


@njit(inline="always", **_FAST)
def _model(d2, r, c, kappa, literal):
    """(m_E, m_O) of the inverse model at squared distance ``d2`` (m^2) from the sonar, with
    the reading's constants ``c`` (:func:`_model_constants`); the scalar twin of
    ``sonar.inverse_model``. Squared, because most cells of a beam lie in its empty part,
    where 1 - (d / lo)^2 needs no square root; without data-dependent branches (every region's
    value is computed and the right one selected), so that the loop over a row vectorises."""
    lo, hi, lo2, inv_lo2, inv_eps, shift, echo = c
    empty = d2 < lo2
    me = 1.0 - d2 * inv_lo2 if empty else 0.0
    d = math.sqrt(d2)
    s = d - shift
    band = 1.0 - ((d - r) * inv_eps) ** 2
    tail_lit = 1.0 - ((d - LITERAL_QUARTER_M - lo) * inv_eps) ** 2
    tail = 1.0 - ((s - lo) * (0.5 * inv_eps)) ** 2
    beyond = 1.0 if s < lo else ((tail_lit if literal else tail) if s <= hi else 0.0)
    mo = 0.0 if empty else (band if (lo <= d) & (d <= hi) else (beyond if d > hi else 0.0))
    mo = mo if echo > 0.0 else 0.0
    me = kappa * min(max(me, 0.0), 1.0)
    mo = kappa * min(max(mo, 0.0), 1.0)
    return me, mo


@njit(**_FAST)
def _beam_window(sec, th, half, x_min, y_min, cs, ny, nx):
    """Index ranges (i0, i1, j0, j1) of the cells under the tight bounding box of the sector
    ``sec`` (see :func:`_sector`; ``th``, ``half`` its axis and half angle)."""
    ox, oy, reach, _, _, _, ca0, sa0, ca1, sa1, _, _ = sec
    xa, ya = ox + reach * ca0, oy + reach * sa0
    xb, yb = ox + reach * ca1, oy + reach * sa1
    x_lo, x_hi = min(ox, xa, xb), max(ox, xa, xb)
    y_lo, y_hi = min(oy, ya, yb), max(oy, ya, yb)
    for k in range(-4, 5):  # axis directions inside the arc extend the box
        a = k * 0.5 * math.pi
        rel = (a - th + math.pi) % (2.0 * math.pi) - math.pi
        if abs(rel) <= half:
            x, y = ox + reach * math.cos(a), oy + reach * math.sin(a)
            x_lo, x_hi = min(x_lo, x), max(x_hi, x)
            y_lo, y_hi = min(y_lo, y), max(y_hi, y)
    j0 = max(0, int(math.floor((x_lo - x_min) / cs)))
    j1 = min(nx - 1, int(math.floor((x_hi - x_min) / cs)))
    i0 = max(0, int(math.floor((y_lo - y_min) / cs)))
    i1 = min(ny - 1, int(math.floor((y_hi - y_min) / cs)))
    return i0, i1, j0, j1


@njit(cache=True)
def _reach(r, no_echo, eps, h, max_range):
    return max_range - eps if no_echo else min(r + eps + h, max_range)


#: What :func:`_update_beams` calls as the rule's kernel; ``kernels.specialise`` binds it per rule.
_rule = kernels._unbound


def _update_beams(m, dec, x_min, y_min, cs, poses, ranges, eps, half, max_range, kappa, literal,
                  angw, kappa_ne, track, kbuf, kinds, k_eo, k_oe, boxed, box):
    """Fuse each reading (poses[k], ranges[k]) into ``m`` (the masses as planes, ``(3, ny, nx)``)
    in order, keeping the decisions ``dec`` of the cells it changes up to date; returns the
    number of cell fusions. A vacuous sensor mass leaves its cell untouched (it is neutral
    under every rule, and log-odds would round it). A reading with no echo has its committed
    mass capped at ``kappa_ne`` instead of ``kappa`` (the no-echo treatment; 0: skipped). With
    ``track``, the conflict aE·bO + aO·bE of each fusion is added to ``kbuf[col]`` (a sum per
    column: a straight loop that vectorises, unlike one running sum; the masses are untouched).
    With ``kinds``, the conflict layers ``k_eo``, ``k_oe`` ``(ny, nx)`` keep the larger of what
    they hold and the fusion's aE·bO, aO·bE (:mod:`robosim.evidence.adapt`). With ``boxed``,
    ``box`` (i0, i1, j0, j1) grows to hold every beam's window (what ``EvidenceGrid.age`` visits).

    Each row of a beam's cells is done in two straight loops, the sensor masses into a buffer,
    then the fusion, so that both vectorise (a template: compiled once per rule, its kernel
    ``_rule`` a constant of each, see ``kernels.specialise``)."""
    ny, nx = m.shape[1], m.shape[2]
    h = 0.5 * cs
    count = 0
    buf_e = np.empty(nx)
    buf_o = np.empty(nx)
    for k in range(poses.shape[0]):
        ox, oy, th = poses[k, 0], poses[k, 1], poses[k, 2]
        r = ranges[k]
        no_echo = not (r < max_range)
        if no_echo and kappa_ne == 0.0:
            continue  # the "ignore" treatment of a reading with no echo
        kap = kappa_ne if no_echo else kappa
        reach = _reach(r, no_echo, eps, h, max_range)
        if reach <= 0.0:
            continue
        sec = _sector(ox, oy, th, half, reach)
        ux, uy = sec[3], sec[4]
        i0, i1, j0, j1 = _beam_window(sec, th, half, x_min, y_min, cs, ny, nx)
        if boxed and i0 <= i1 and j0 <= j1:  # an empty window: a beam beside the grid
            box[0], box[1] = min(box[0], i0), max(box[1], i1)
            box[2], box[3] = min(box[2], j0), max(box[3], j1)
        consts = _model_constants(r, no_echo, eps, h, literal, max_range)
        for i in range(i0, i1 + 1):
            y0 = y_min + i * cs
            ja, jb = _row_cols(sec, x_min, y0, cs, j0, j1)
            dy = y0 + h - oy
            for j in range(ja, jb + 1):
                dx = x_min + j * cs + h - ox
                me, mo = _model(dx * dx + dy * dy, r, consts, kap, literal)
                buf_e[j], buf_o[j] = me, mo
            if angw:
                for j in range(ja, jb + 1):
                    dx = x_min + j * cs + h - ox
                    dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
                    cos_t = min(1.0, max(-1.0, (dx * ux + dy * uy) / dist))
                    w = max(0.0, 1.0 - (2.0 * math.acos(cos_t) / (2.0 * half)) ** 2)
                    buf_e[j], buf_o[j] = buf_e[j] * w, buf_o[j] * w
            if track:  # before the fusion overwrites the cell's masses; vacuous adds 0
                for j in range(ja, jb + 1):
                    kbuf[j] += m[0, i, j] * buf_o[j] + m[1, i, j] * buf_e[j]
            if kinds:  # likewise before the fusion; a vacuous reading's conflict is 0
                for j in range(ja, jb + 1):
                    k_eo[i, j] = max(k_eo[i, j], m[0, i, j] * buf_o[j])
                    k_oe[i, j] = max(k_oe[i, j], m[1, i, j] * buf_e[j])
            for j in range(ja, jb + 1):
                be, bo = buf_e[j], buf_o[j]
                ae, ao, au = m[0, i, j], m[1, i, j], m[2, i, j]
                fe, fo, fu = _rule(ae, ao, au, be, bo, 1.0 - be - bo)
                fe, fo, fu = kernels.finish(fe, fo, fu)
                vacuous = (be == 0.0) & (bo == 0.0)
                m[0, i, j] = ae if vacuous else fe
                m[1, i, j] = ao if vacuous else fo
                m[2, i, j] = au if vacuous else fu
                dec[i, j] = dec[i, j] if vacuous else kernels.decide(fe, fo, fu)
                count += 0 if vacuous else 1
    return count


@njit(**_FAST)
def beam_masses(x_min, y_min, cs, ny, nx, ox, oy, th, r, eps, half, max_range, kappa, literal,
                 angw, kappa_ne):
    """Rows, cols and sensor masses (m_E, m_O) of the cells one reading changes (the vacuous
    ones left out), in the order the compiled update visits them: the update's loop without
    the fusion, for rules that have no compiled twin."""
    h = 0.5 * cs
    no_echo = not (r < max_range)
    if no_echo:
        kappa = kappa_ne
    reach = _reach(r, no_echo, eps, h, max_range) if kappa > 0.0 else 0.0
    if reach <= 0.0:
        return (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty(0))
    sec = _sector(ox, oy, th, half, reach)
    ux, uy = sec[3], sec[4]
    i0, i1, j0, j1 = _beam_window(sec, th, half, x_min, y_min, cs, ny, nx)
    size = max(0, i1 - i0 + 1) * max(0, j1 - j0 + 1)
    rows, cols = np.empty(size, np.int64), np.empty(size, np.int64)
    mes, mos = np.empty(size), np.empty(size)
    consts = _model_constants(r, no_echo, eps, h, literal, max_range)
    n = 0
    for i in range(i0, i1 + 1):
        y0 = y_min + i * cs
        ja, jb = _row_cols(sec, x_min, y0, cs, j0, j1)
        dy = y0 + h - oy
        for j in range(ja, jb + 1):
            dx = x_min + j * cs + h - ox
            me, mo = _model(dx * dx + dy * dy, r, consts, kappa, literal)
            if angw:
                dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
                cos_t = min(1.0, max(-1.0, (dx * ux + dy * uy) / dist))
                w = max(0.0, 1.0 - (2.0 * math.acos(cos_t) / (2.0 * half)) ** 2)
                me, mo = me * w, mo * w
            if me != 0.0 or mo != 0.0:
                rows[n], cols[n], mes[n], mos[n] = i, j, me, mo
                n += 1
    return rows[:n], cols[:n], mes[:n], mos[:n]


@njit(cache=True)
def _readings_ok(poses, ranges):
    """Whether every pose is finite and every range > 0 (inf allowed, NaN not): the checks of
    ``sonar.validate_range`` and ``update``, without allocating."""
    for k in range(ranges.shape[0]):
        if not ranges[k] > 0.0:  # NaN fails too
            return False
        for c in range(3):
            if not math.isfinite(poses[k, c]):
                return False
    return True


@njit(cache=True)
def _beam_cells(x_min, y_min, cs, ny, nx, ox, oy, th, half, reach):
    """Rows, cols of the cells the sector covers (any part of the cell), by the same row scan
    as the update."""
    sec = _sector(ox, oy, th, half, reach)
    i0, i1, j0, j1 = _beam_window(sec, th, half, x_min, y_min, cs, ny, nx)
    rows, cols = [], []
    for i in range(i0, i1 + 1):
        ja, jb = _row_cols(sec, x_min, y_min + i * cs, cs, j0, j1)
        for j in range(ja, jb + 1):
            rows.append(i)
            cols.append(j)
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


@njit(cache=True)
def _mark_clear(out, x_min, y_min, cs, poses, ranges, eps, half, max_range):
    """Set ``out[i, j]`` for every cell lying wholly inside the empty zone of a reading with an
    echo: within the beam's angle and nearer the sonar than ``r - eps``. The sector is convex
    (half angle < 90°), so a cell is inside when its four corners are."""
    ny, nx = out.shape
    cos_h, sin_h = math.cos(half), math.sin(half)
    for k in range(poses.shape[0]):
        r = ranges[k]
        if not (r < max_range):
            continue  # no echo: a lost reading says nothing sure
        lo = r - eps
        if lo <= cs:
            continue
        ox, oy, th = poses[k, 0], poses[k, 1], poses[k, 2]
        sec = _sector(ox, oy, th, half, lo)
        ux, uy = sec[3], sec[4]
        nlx, nly, nrx, nry = _wedge_edges(ux, uy, cos_h, sin_h)[4:]
        i0, i1, j0, j1 = _beam_window(sec, th, half, x_min, y_min, cs, ny, nx)
        lo2 = lo * lo
        for i in range(i0, i1 + 1):
            ya, yb = y_min + i * cs - oy, y_min + (i + 1) * cs - oy
            for j in range(j0, j1 + 1):
                xa, xb = x_min + j * cs - ox, x_min + (j + 1) * cs - ox
                inside = True
                for cx in (xa, xb):
                    for cy in (ya, yb):
                        if (cx * cx + cy * cy >= lo2 or nlx * cx + nly * cy > 0.0
                                or nrx * cx + nry * cy > 0.0):
                            inside = False
                if inside:
                    out[i, j] = True


@njit(cache=True, error_model="numpy")
def _age(m, dec, k_eo, k_oe, a_e, a_o, c, forget, kinds, i0, i1, j0, j1):
    """Age the cells [i0, i1] x [j0, j1] of the grid in place (masses as planes ``(3, ny, nx)``,
    decisions ``dec``): discount the masses by (a_E, a_O) when ``forget`` (vacuous cells stay as
    they are), multiply the conflict layers by ``c`` when ``kinds``; the compiled twin of
    :func:`robosim.evidence.adapt.age_numpy`."""
    for i in range(i0, i1 + 1):
        if forget:
            for j in range(j0, j1 + 1):
                e = m[0, i, j] * a_e
                o = m[1, i, j] * a_o
                e = e if e >= kernels.TINY else 0.0
                o = o if o >= kernels.TINY else 0.0
                u = 1.0 - e - o
                m[0, i, j], m[1, i, j], m[2, i, j] = e, o, u
                dec[i, j] = kernels.decide(e, o, u)
        if kinds:
            for j in range(j0, j1 + 1):
                k_eo[i, j] *= c
                k_oe[i, j] *= c


@njit(cache=True)
def _labels(dec, k_eo, k_oe, threshold, out):
    """The compiled twin of :func:`robosim.evidence.adapt.labels_numpy`, into ``out``."""
    ny, nx = dec.shape
    for i in range(ny):
        for j in range(nx):
            moving = (k_eo[i, j] >= threshold) | (k_oe[i, j] >= threshold)
            out[i, j] = 3 if moving else dec[i, j]


#: The compiled kernels of :meth:`EvidenceGrid.mark_clear` and of its readings' check, under
#: public names for compiled code elsewhere (the planner's memory calls them from its own
#: kernel, on readings the grid has fused already).
mark_clear_kernel = _mark_clear
readings_ok = _readings_ok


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
        cell_size_m: float = PAPER_CELL_M,
        rule: str = DEFAULT_RULE,
        model: InverseModel | None = None,
        track_conflict: bool = False,
        adaptive: adapt.AdaptParams | None = None,
    ) -> None:
        for name, v in (("width_m", width_m), ("height_m", height_m), ("cell_size_m", cell_size_m)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v}")
        for name, v in (("x_min_m", x_min_m), ("y_min_m", y_min_m)):
            if not math.isfinite(v):  # NaN: no reading would ever land in a cell
                raise ValueError(f"{name}: must be a finite number, got {v}")
        self.x_min_m, self.y_min_m = float(x_min_m), float(y_min_m)
        self.cell_size_m = float(cell_size_m)
        self._spec = RULES.get(rule)
        self.rule = self._spec.name  # the canonical name
        self.model = model or InverseModel()
        # A rule that divides the conflict out (Dempster) is undefined at total conflict: feed
        # it committed masses below 1.
        self.kappa = self.model.kappa
        if self._spec.caps_committed_mass:
            self.kappa = min(self.kappa, DEMPSTER_KAPPA_MAX)
        # The cap of a reading with no echo: the model's treatment (paper: the same kappa, so the
        # paper's runs are unchanged bit for bit; discount: a fraction of it; ignore: 0).
        self.kappa_no_echo = self.kappa * self.model.no_echo_scale
        nx = max(1, math.ceil(width_m / cell_size_m - 1e-9))
        ny = max(1, math.ceil(height_m / cell_size_m - 1e-9))
        # The masses as three planes (3, ny, nx): whole-grid fusion over contiguous planes
        # vectorises (robosim.evidence.base.plane_masses); ``masses`` shows them as (ny, nx, 3).
        self._m = np.moveaxis(plane_masses((ny, nx)), -1, 0)
        self._planes = self._m.view()  # what `planes` shows: one read-only view, made once
        self._planes.setflags(write=False)
        # What `masses` shows, made once too: the controllers read it every step.
        self._masses = np.moveaxis(self._m, 0, -1)
        self._masses.setflags(write=False)
        # The decisions, kept up to date cell by cell as readings are fused: a controller reads
        # them every step, and recomputing them over a large grid would cost more than the step.
        self._dec = np.full((ny, nx), UNKNOWN, dtype=np.int8)
        self.updates = 0  # cell fusions applied so far
        #: Whether the conflict of each fusion is recorded (:attr:`conflict_sum`); off by
        #: default, when the update does not touch the per-column sums at all.
        self.track_conflict = bool(track_conflict)
        self._kbuf = np.zeros(nx)  # the conflict summed per column (see _update_beams)
        #: The options of a grid in a changing world (robosim.evidence.adapt; default: all off).
        self.adaptive = adaptive or adapt.AdaptParams()
        kinds = self.adaptive.conflict_kinds
        # The conflict layers K_EO, K_OE (1 x 1 placeholders when off: the kernel never reads
        # them), and the rectangle of cells readings have reached, which age() visits.
        self._k_eo = np.zeros((ny, nx) if kinds else (1, 1))
        self._k_oe = np.zeros((ny, nx) if kinds else (1, 1))
        self._reached = np.array([ny, -1, nx, -1], dtype=np.int64)  # i0, i1, j0, j1; empty

    @property
    def conflict_sum(self) -> float:
        """The conflict K = aE·bO + aO·bE summed over every cell fusion so far (dimensionless;
        divide by :attr:`updates` for the mean), NaN unless the grid was made with
        ``track_conflict=True``."""
        return float(self._kbuf.sum()) if self.track_conflict else math.nan

    @classmethod
    def from_masses(cls, masses: np.ndarray, *, x_min_m: float = 0.0, y_min_m: float = 0.0,
                    cell_size_m: float = PAPER_CELL_M, rule: str = DEFAULT_RULE,
                    model: InverseModel | None = None) -> EvidenceGrid:
        """A grid holding a copy of ``masses (ny, nx, 3)`` (validated), e.g. a hand-made map."""
        m = validate_masses(masses)
        if m.ndim != 3:
            raise ValueError(f"masses: expected shape (ny, nx, 3), got {m.shape}")
        ny, nx = m.shape[:2]
        grid = cls(width_m=nx * cell_size_m, height_m=ny * cell_size_m, x_min_m=x_min_m,
                   y_min_m=y_min_m, cell_size_m=cell_size_m, rule=rule, model=model)
        grid._m[...] = np.moveaxis(m, -1, 0)
        grid._dec[...] = decide(m)
        grid._reached[:] = (0, ny - 1, 0, nx - 1)
        return grid

    # -- shape and transforms
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): rows along +y, columns along +x."""
        return self._m.shape[1], self._m.shape[2]

    @property
    def masses(self) -> np.ndarray:
        """A read-only view of the masses ``(ny, nx, 3)`` (no copy; see :meth:`copy_masses`),
        stored as planes (see :func:`robosim.evidence.base.plane_masses`)."""
        return self._masses

    @property
    def planes(self) -> np.ndarray:
        """A read-only view of the masses as their three planes ``(3, ny, nx)``, m_E, m_O, m_U
        (C-contiguous, no copy): what a compiled reader of the whole grid takes as it is."""
        return self._planes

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

    def mark_clear(self, out: np.ndarray, poses: np.ndarray, ranges_m: np.ndarray) -> None:
        """Set, in ``out (ny, nx)`` bool, the cells that lie wholly inside the empty zone of one
        of the readings (``poses (n, 3)``, ``ranges_m (n,)`` as for :meth:`update`): within the
        beam's angle, nearer the sonar than the range less the model's range error. A sonar
        reports its nearest echo, so nothing the beam meets lies there; readings with no echo
        mark nothing (a lost echo is not proof of free space)."""
        mdl = self.model
        if out.shape != self.shape or out.dtype != np.bool_:
            raise ValueError(f"out: expected a {self.shape} bool array, got {out.shape} "
                             f"{out.dtype}")
        poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
        ranges = np.ascontiguousarray(ranges_m, dtype=np.float64).reshape(-1)
        if len(poses) != len(ranges):
            raise ValueError(f"mark_clear: {len(poses)} poses but {len(ranges)} ranges")
        if not _readings_ok(poses, ranges):  # as update: NaN, zero, negative are refused
            validate_range(ranges, name="ranges_m")
            raise ValueError("mark_clear: sonar poses must be finite")
        _mark_clear(out, self.x_min_m, self.y_min_m, self.cell_size_m, poses, ranges,
                    mdl.eps_m, 0.5 * mdl.divergence_rad, mdl.max_range_m)

    # -- fusion
    def update(self, poses: np.ndarray, ranges_m: np.ndarray) -> int:
        """Fuse readings into the grid, in order: ``poses (n, 3)`` sonar world poses
        (x m, y m, heading rad) and ``ranges_m (n,)`` (inf = no echo). Returns the number of cell
        fusions. NaN, zero and negative readings raise ``ValueError``."""
        poses = np.ascontiguousarray(poses, dtype=np.float64).reshape(-1, 3)
        ranges = np.ascontiguousarray(ranges_m, dtype=np.float64).reshape(-1)
        if len(poses) != len(ranges):
            raise ValueError(f"update: {len(poses)} poses but {len(ranges)} ranges")
        if not _readings_ok(poses, ranges):  # one compiled pass; numpy names the problem
            validate_range(ranges, name="ranges_m")
            raise ValueError("update: sonar poses must be finite")
        return self.update_unchecked(poses, ranges)

    def update_unchecked(self, poses: np.ndarray, ranges: np.ndarray) -> int:
        """:meth:`update` without its checks, for readings already known to pass them: ``poses
        (n, 3)`` and ``ranges (n,)`` C-contiguous float64, poses finite, ranges > 0 (what
        ``SonarRing.sense`` returns). Unchecked input could index outside the grid."""
        mdl = self.model
        if self._spec.kernel is None:
            return self._update_numpy(poses, ranges)
        run = kernels.specialise(_update_beams, self._spec, **_FAST)
        n = run(self._m, self._dec, self.x_min_m, self.y_min_m,
                               self.cell_size_m, poses, ranges, mdl.eps_m,
                               0.5 * mdl.divergence_rad, mdl.max_range_m, self.kappa,
                               mdl.variant == "literal", mdl.angular_weighting,
                               self.kappa_no_echo, self.track_conflict, self._kbuf,
                               self.adaptive.conflict_kinds, self._k_eo, self._k_oe,
                               self.adaptive.on, self._reached)
        self.updates += n
        return n

    def _update_numpy(self, poses: np.ndarray, ranges: np.ndarray) -> int:
        """The update for a rule with no compiled twin: each reading's cells and sensor masses
        from the compiled scan, fused by the rule's numpy function (readings in order; a
        reading's cells are distinct, so each reading is one vectorised fusion)."""
        mdl = self.model
        ny, nx = self.shape
        n = 0
        for k in range(len(ranges)):
            rows, cols, me, mo = beam_masses(
                self.x_min_m, self.y_min_m, self.cell_size_m, ny, nx, poses[k, 0], poses[k, 1],
                poses[k, 2], ranges[k], mdl.eps_m, 0.5 * mdl.divergence_rad, mdl.max_range_m,
                self.kappa, mdl.variant == "literal", mdl.angular_weighting, self.kappa_no_echo)
            if len(rows) == 0:
                continue
            prev = np.moveaxis(self._m[:, rows, cols], 0, -1)
            if self.track_conflict:
                np.add.at(self._kbuf, cols, prev[:, 0] * mo + prev[:, 1] * me)
            self._adapt_cells(rows, cols, prev, me, mo)
            fused = combine(prev, stack_masses(me, mo, 1.0 - me - mo), self._spec.name)
            self._m[:, rows, cols] = np.moveaxis(fused, -1, 0)
            self._dec[rows, cols] = decide(fused)
            n += len(rows)
        self.updates += n
        return n

    def _adapt_cells(self, rows: np.ndarray, cols: np.ndarray, prev: np.ndarray,
                     me: np.ndarray, mo: np.ndarray) -> None:
        """The numpy updates' bookkeeping of the adaptive options for one reading's distinct
        cells ``(rows, cols)``, before their fusion: ``prev (n, 3)`` their masses, ``me``,
        ``mo`` the reading's empty and obstacle masses; the reached box grown, the conflict
        layers kept (the compiled updates do the same in their loops)."""
        if self.adaptive.on:
            box = self._reached
            box[0], box[1] = min(box[0], rows.min()), max(box[1], rows.max())
            box[2], box[3] = min(box[2], cols.min()), max(box[3], cols.max())
        if self.adaptive.conflict_kinds:
            self._k_eo[rows, cols] = adapt.remember(self._k_eo[rows, cols], prev[:, 0] * mo)
            self._k_oe[rows, cols] = adapt.remember(self._k_oe[rows, cols], prev[:, 1] * me)

    def update_scan(self, pose_xyth: tuple[float, float, float], angles_rad: np.ndarray,
                    ranges_m: np.ndarray, *, model: LaserModel, max_range_m: float) -> int:
        """Fuse one laser scan, beam by beam, by the inverse laser model
        (:mod:`robosim.evidence.laser_model`): ``pose_xyth`` the laser's world pose (x m, y m,
        heading rad), ``angles_rad (n,)`` the beams' angles from that heading, ``ranges_m (n,)``
        their ranges (inf, or ``>= max_range_m``: no return). Returns the number of cell
        fusions. With the :attr:`adaptive` options, the scan keeps the conflict layers and
        widens what :meth:`age` visits as the sonars' update does. NaN, zero and negative ranges
        raise ``ValueError``."""
        x, y, th = (float(v) for v in pose_xyth)
        angles = np.ascontiguousarray(angles_rad, dtype=np.float64).reshape(-1)
        ranges = np.ascontiguousarray(ranges_m, dtype=np.float64).reshape(-1)
        if len(angles) != len(ranges):
            raise ValueError(f"update_scan: {len(angles)} angles but {len(ranges)} ranges")
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)
                and np.all(np.isfinite(angles))):
            raise ValueError("update_scan: the laser pose and beam angles must be finite")
        if not (math.isfinite(max_range_m) and max_range_m > 0.0):
            raise ValueError(f"max_range_m: must be a finite number > 0, got {max_range_m}")
        validate_range(ranges, name="ranges_m")
        free, occ, free_ne = self._scan_masses(model)
        if self._spec.kernel is None:
            return self._update_scan_numpy(x, y, th, angles, ranges, model, max_range_m)
        run = kernels.specialise(update_rays, self._spec, **_FAST)
        n = run(self._m, self._dec, self.x_min_m, self.y_min_m, self.cell_size_m, x, y, th,
                angles, ranges, model.eps_m, free, occ, free_ne, float(max_range_m),
                self.track_conflict, self._kbuf, self.adaptive.conflict_kinds, self._k_eo,
                self._k_oe, self.adaptive.on, self._reached)
        self.updates += n
        return n

    def _scan_masses(self, model: LaserModel) -> tuple[float, float, float]:
        """The laser's empty, obstacle and no-return empty masses, capped below 1 for a rule
        that divides the conflict out (as the sonar's kappa is)."""
        cap = DEMPSTER_KAPPA_MAX if self._spec.caps_committed_mass else 1.0
        free, occ = min(model.free_mass, cap), min(model.occupied_mass, cap)
        return free, occ, free * model.no_echo_scale

    def _update_scan_numpy(self, x: float, y: float, th: float, angles: np.ndarray,
                           ranges: np.ndarray, model: LaserModel, max_range_m: float) -> int:
        """:meth:`update_scan` in numpy, beam by beam (a beam's cells are distinct, so each
        beam is one vectorised fusion by the rule's numpy function): the reference of the
        compiled update, and the update of a rule with no compiled twin."""
        free, occ, free_ne = self._scan_masses(model)
        capped = LaserModel(eps_m=model.eps_m, free_mass=free, occupied_mass=occ,
                            no_echo="empty" if free_ne > 0.0 else "ignore")
        capped_ne = LaserModel(eps_m=model.eps_m, free_mass=free_ne, occupied_mass=occ,
                               no_echo="empty")
        n = 0
        for k in range(len(ranges)):
            r = float(ranges[k])
            no_echo = not (r < max_range_m)
            if no_echo and free_ne == 0.0:
                continue
            reach = max_range_m if no_echo else min(r + model.eps_m, max_range_m)
            rows, cols, t0, t1 = ray_cells(x, y, th + angles[k], reach_m=reach,
                                           x_min_m=self.x_min_m, y_min_m=self.y_min_m,
                                           cell_size_m=self.cell_size_m, shape=self.shape)
            sensor = laser_masses(t0, t1, r, model=capped_ne if no_echo else capped,
                                  max_range_m=max_range_m)
            keep = (sensor[:, 0] != 0.0) | (sensor[:, 1] != 0.0)
            rows, cols, sensor = rows[keep], cols[keep], sensor[keep]
            if len(rows) == 0:
                continue
            prev = np.moveaxis(self._m[:, rows, cols], 0, -1)
            if self.track_conflict:
                np.add.at(self._kbuf, cols, prev[:, 0] * sensor[:, 1] + prev[:, 1] * sensor[:, 0])
            self._adapt_cells(rows, cols, prev, sensor[:, 0], sensor[:, 1])
            fused = combine(prev, sensor, self._spec.name)
            self._m[:, rows, cols] = np.moveaxis(fused, -1, 0)
            self._dec[rows, cols] = decide(fused)
            n += len(rows)
        self.updates += n
        return n

    # -- a changing world (robosim.evidence.adapt)
    def age(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds pass: forget masses and decay the conflict layers as the grid's
        :attr:`adaptive` options say (nothing when they are off). Visits only the cells that
        readings have reached."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s: must be a finite number >= 0, got {dt_s}")
        opts = self.adaptive
        if not opts.on:
            return
        a_e, a_o, c = opts.factors(dt_s)
        i0, i1, j0, j1 = (int(v) for v in self._reached)
        _age(self._m, self._dec, self._k_eo, self._k_oe, a_e, a_o, c, opts.forgets,
                         opts.conflict_kinds, i0, i1, j0, j1)

    def _layer(self, k: np.ndarray) -> np.ndarray:
        if not self.adaptive.conflict_kinds:
            raise ValueError("the conflict layers need the grid's conflict_kinds option")
        view = k.view()
        view.setflags(write=False)
        return view

    @property
    def conflict_eo(self) -> np.ndarray:
        """K_EO per cell, ``(ny, nx)`` (read-only view): the largest recent conflict a_E b_O of
        the cell's fusions (was empty, now an echo), decayed since (``conflict_kinds`` on)."""
        return self._layer(self._k_eo)

    @property
    def conflict_oe(self) -> np.ndarray:
        """K_OE per cell, ``(ny, nx)`` (read-only view): as :attr:`conflict_eo` for a_O b_E (was
        an obstacle, now seen through)."""
        return self._layer(self._k_oe)

    def labels(self) -> np.ndarray:
        """The decisions with a fourth label, ``adapt.MOVING`` (3), for cells whose remembered
        conflict reaches the ``moving_threshold``: ``(ny, nx)`` int8, a new array. Without
        ``conflict_kinds``, a copy of :meth:`decisions`."""
        if not self.adaptive.conflict_kinds:
            return self._dec.copy()
        out = np.empty_like(self._dec)
        _labels(self._dec, self._k_eo, self._k_oe, self.adaptive.moving_threshold,
                            out)
        return out

    # -- reading the map
    def decisions(self) -> np.ndarray:
        """The paper's three states per cell, ``(ny, nx)`` int8 (``evidence.EMPTY`` etc.): a
        read-only view, kept up to date by :meth:`update` (no recomputation)."""
        view = self._dec.view()
        view.setflags(write=False)
        return view

    def betp_occupied(self) -> np.ndarray:
        """BetP(O) per cell, ``(ny, nx)``."""
        return betp_occupied(self.masses)
