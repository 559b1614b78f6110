"""Plane geometry of walls: capsules (a segment with a radius), distances and ray casting.

A wall segment of thickness t is the capsule of its centre line with radius t/2 (what pymunk's
``Segment`` shape is); a round post of radius r is a capsule whose two ends coincide.
All functions are pure and vectorised over numpy arrays; lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from robosim._jit import njit


@dataclass(frozen=True)
class Capsules:
    """``m`` capsules: centre segments ``a -> b`` (each ``(m, 2)``, metres) and radii ``(m,)``."""

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray

    def __post_init__(self) -> None:
        a = np.ascontiguousarray(self.a, dtype=np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(self.b, dtype=np.float64).reshape(-1, 2)
        r = np.ascontiguousarray(self.radius, dtype=np.float64).reshape(-1)
        if not (len(a) == len(b) == len(r)):
            raise ValueError("capsules: a, b and radius must have the same length")
        for arr in (a, b, r):
            arr.setflags(write=False)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "radius", r)

    def __len__(self) -> int:
        return len(self.radius)

    @staticmethod
    def empty() -> Capsules:
        return Capsules(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))

    @staticmethod
    def concat(parts: list[Capsules]) -> Capsules:
        if not parts:
            return Capsules.empty()
        return Capsules(
            np.concatenate([p.a for p in parts]),
            np.concatenate([p.b for p in parts]),
            np.concatenate([p.radius for p in parts]),
        )

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of all capsules, radius included."""
        if len(self) == 0:
            return (0.0, 0.0, 0.0, 0.0)
        lo = np.minimum(self.a, self.b) - self.radius[:, None]
        hi = np.maximum(self.a, self.b) + self.radius[:, None]
        return (*lo.min(axis=0), *hi.max(axis=0))


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p (..., 2)`` to segments ``a -> b`` (broadcast), metres."""
    p, a, b = np.asarray(p, float), np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    ap = p - a
    den = np.sum(ab * ab, axis=-1)
    t = np.where(den > 0.0, np.sum(ap * ab, axis=-1) / np.where(den > 0.0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.hypot(*np.moveaxis(p - closest, -1, 0))


def clearance(points: np.ndarray, caps: Capsules) -> np.ndarray:
    """Signed clearance of each point ``(n, 2)`` to the nearest capsule surface, metres
    (negative inside a capsule); ``inf`` when there are no capsules."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(caps) == 0:
        return np.full(len(pts), np.inf)
    d = point_segment_distance(pts[:, None, :], caps.a[None], caps.b[None]) - caps.radius[None]
    return d.min(axis=1)


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Distance between segments ``p0 -> p1`` and ``a -> b`` (broadcast over leading axes)."""
    p0, p1, a, b = (np.asarray(v, float) for v in (p0, p1, a, b))
    d = np.minimum.reduce(
        [
            point_segment_distance(p0, a, b),
            point_segment_distance(p1, a, b),
            point_segment_distance(a, p0, p1),
            point_segment_distance(b, p0, p1),
        ]
    )
    # Proper crossings have distance 0 although no endpoint is near the other segment.
    def cross(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (
            v[..., 0] - o[..., 0]
        )

    d1, d2 = cross(a, b, p0), cross(a, b, p1)
    d3, d4 = cross(p0, p1, a), cross(p0, p1, b)
    crosses = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
    return np.where(crosses, 0.0, d)


def polygon_clearance(poly: np.ndarray, caps: Capsules) -> float:
    """Clearance of a closed polygon outline ``(k, 2)`` to the nearest capsule surface, metres
    (negative when they overlap). A capsule wholly inside the polygon is not detected; the
    footprints this is used for are far smaller than any wall."""
    if len(caps) == 0:
        return float("inf")
    return polygon_nearest(poly, caps)[0]


def polygon_nearest(poly: np.ndarray, caps: Capsules) -> tuple[float, int]:
    """:func:`polygon_clearance` of ``poly (k, 2)`` (metres) and the index of the capsule that
    gives it (the first such). ``caps`` must not be empty.

    Only the capsules that can be the nearest are measured exactly: a capsule's distance is at
    least the gap between its bounding box and the polygon's, so every capsule whose gap exceeds
    one measured clearance is skipped. Each capsule's distance is computed by the same
    element-wise expression as over all of them, so the result is the same float; a map of a
    million capsules costs a few box gaps per capsule instead of 4 k segment distances."""
    poly = np.asarray(poly, float)
    lo = np.minimum(caps.a, caps.b)
    hi = np.maximum(caps.a, caps.b)
    plo, phi = poly.min(axis=0), poly.max(axis=0)
    gap = np.maximum(np.maximum(lo - phi, plo - hi), 0.0)
    bound = np.hypot(gap[:, 0], gap[:, 1]) - caps.radius  # <= the exact clearance
    first = int(np.argmin(bound))
    p0 = poly[:, None, :]
    p1 = np.roll(poly, -1, axis=0)[:, None, :]
    ub = float((segment_segment_distance(p0, p1, caps.a[first], caps.b[first])
                - caps.radius[first]).min())
    # The slack covers rounding in the bound (a few ulps of the coordinates).
    slack = 1e-9 * (1.0 + float(np.abs(poly).max()) + float(np.abs(hi).max()))
    cand = np.flatnonzero(bound <= ub + slack)
    d = (segment_segment_distance(p0, p1, caps.a[cand][None], caps.b[cand][None])
         - caps.radius[cand][None]).min(axis=0)
    k = int(np.argmin(d))
    return float(d[k]), int(cand[k])


def point_in_polygon(p: np.ndarray, poly: np.ndarray) -> bool:
    """Whether point ``p (2,)`` lies inside the polygon ``(k, 2)`` (even-odd rule)."""
    x, y = float(p[0]), float(p[1])
    xs, ys = poly[:, 0], poly[:, 1]
    xj, yj = np.roll(xs, 1), np.roll(ys, 1)
    cond = (ys > y) != (yj > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = (xj - xs) * (y - ys) / (yj - ys) + xs
    return bool(np.count_nonzero(cond & (x < xint)) % 2)


# --------------------------------------------------------------------------------------------
# Ray casting
# --------------------------------------------------------------------------------------------
#
# The exact geometry of one ray against one capsule lives in ``_capsule_hit``; the brute-force
# kernel and the indexed (uniform grid + Amanatides-Woo DDA) kernel both call it with the same
# arguments and reduce with the same tie-break (smallest distance, then smallest capsule id), so
# the two paths agree bit for bit; so does ``cast_fans`` (the sonars' fans on small worlds),
# through ``_capsule_hit_pre``, the same computation with the capsule's part done once. The
# kernels are compiled lazily by numba on first call (``cache=True`` keeps the machine code
# between processes); nothing compiles at import.


@njit(cache=True, inline="always")
def to_world(x, y, c, s, lx, ly):
    """The world point of ``(lx, ly)`` in the frame of a robot at ``(x, y)`` whose heading has
    cosine ``c`` and sine ``s`` (metres): the one robot-to-world transform, compiled."""
    return x + c * lx - s * ly, y + s * lx + c * ly


@njit(cache=True)
def poses_to_world(x, y, th, local_xy, local_heading, out):
    """Into ``out (n, 3)``: the world poses ``(x m, y m, heading rad)`` of ``n`` mounts at
    ``local_xy (n, 2)`` (metres) and ``local_heading (n,)`` (radians) on a robot at
    ``(x, y, th)``."""
    c, s = math.cos(th), math.sin(th)
    for i in range(local_xy.shape[0]):
        out[i, 0], out[i, 1] = to_world(x, y, c, s, local_xy[i, 0], local_xy[i, 1])
        out[i, 2] = th + local_heading[i]
    return out


class RayHits(NamedTuple):
    """The first hit of each of ``n`` rays.

    ``dist_m (n,)`` float64, metres from the ray origin to the hit, ``inf`` when nothing lies
    within the maximum range; ``capsule (n,)`` int64, index of the capsule hit, ``-1`` for no hit;
    ``cos_incidence (n,)`` float64, ``|cos|`` of the angle between the ray and the surface normal
    at the hit point (1 head-on, 0 grazing), ``nan`` for no hit.
    """

    dist_m: np.ndarray
    capsule: np.ndarray
    cos_incidence: np.ndarray


@njit(cache=True, error_model="numpy")
def _capsule_hit(ox, oy, ux, uy, ax, ay, bx, by, r):
    """Distance along the unit ray ``o + t u`` (t >= 0) to where it first enters the capsule
    ``a -> b`` of radius ``r``, and ``|cos|`` of the incidence there; ``(inf, nan)`` on a miss.

    An origin inside the capsule or on its surface is a hit at ``t = 0`` (as pymunk/Chipmunk's
    ``cpShapeSegmentQuery`` reports it); its normal is taken along the radius through the origin
    (the segment normal when the origin lies on the centre line; 1 for a zero-radius post).
    """
    dx = bx - ax
    dy = by - ay
    l2 = dx * dx + dy * dy
    # Cheap rejection first (most tests miss): the circle about the segment's midpoint holding
    # the capsule lies wholly off the ray's line, or wholly behind its origin. An origin inside
    # the capsule is inside that circle, so it is never rejected here.
    reach = 0.5 * math.sqrt(l2) + r
    mx = 0.5 * (ax + bx) - ox
    my = 0.5 * (ay + by) - oy
    if abs(ux * my - uy * mx) > reach or ux * mx + uy * my < -reach:
        return math.inf, math.nan
    ln = math.sqrt(l2)
    tx = 0.0
    ty = 0.0
    if ln > 0.0:
        tx = dx / ln
        ty = dy / ln
    return _capsule_tail(ox, oy, ux, uy, ax, ay, bx, by, r, dx, dy, l2, ln, tx, ty)


@njit(cache=True, error_model="numpy")
def _capsule_hit_pre(ox, oy, ux, uy, ax, ay, bx, by, r, cap):
    """:func:`_capsule_hit` with the capsule's own quantities computed before
    (:func:`_capsule_pre`, ``cap``): the same expressions of the same values, tested in the
    same order, so the same result; what a caller asking about one capsule for many rays
    saves is two square roots and two divisions per ray."""
    reach = cap[3]
    mx = cap[4] - ox
    my = cap[5] - oy
    if abs(ux * my - uy * mx) > reach or ux * mx + uy * my < -reach:
        return math.inf, math.nan
    return _capsule_tail(ox, oy, ux, uy, ax, ay, bx, by, r, cap[0], cap[1], cap[2], cap[6],
                         cap[7], cap[8])


@njit(cache=True, inline="always")
def _capsule_pre(ax, ay, bx, by, r, cap):
    """Into ``cap (9,)``: the quantities of the capsule ``a -> b``, radius ``r``, that
    :func:`_capsule_hit` computes whatever the ray (as it computes them): ``dx, dy, l2, reach,
    mid x, mid y, ln, tx, ty``."""
    dx = bx - ax
    dy = by - ay
    l2 = dx * dx + dy * dy
    cap[0], cap[1], cap[2] = dx, dy, l2
    cap[3] = 0.5 * math.sqrt(l2) + r
    cap[4] = 0.5 * (ax + bx)
    cap[5] = 0.5 * (ay + by)
    ln = math.sqrt(l2)
    cap[6] = ln
    cap[7] = 0.0
    cap[8] = 0.0
    if ln > 0.0:
        cap[7] = dx / ln
        cap[8] = dy / ln


@njit(cache=True, inline="always", error_model="numpy")
def _capsule_tail(ox, oy, ux, uy, ax, ay, bx, by, r, dx, dy, l2, ln, tx, ty):
    """The part of :func:`_capsule_hit` after its cheap rejection, given the capsule's
    ``dx, dy = b - a``, ``l2 = |b - a|^2``, ``ln = sqrt(l2)`` and the unit ``(tx, ty)`` along
    it (0 for a post)."""
    wx = ox - ax
    wy = oy - ay
    # Closest point of the centre segment to the origin: inside test.
    s = 0.0
    if l2 > 0.0:
        s = (wx * dx + wy * dy) / l2
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
    qx = wx - s * dx
    qy = wy - s * dy
    q = math.sqrt(qx * qx + qy * qy)
    un = 0.0
    if ln > 0.0:
        un = -ux * ty + uy * tx  # u . n with n = (-ty, tx)
    if q - r <= 0.0:
        if q > 0.0:
            return 0.0, abs(ux * qx + uy * qy) / q
        if ln > 0.0:
            return 0.0, abs(un)
        return 0.0, 1.0

    best = math.inf
    best_cos = math.nan
    # The two side lines at +-r from the centre line, within the segment's extent.
    if ln > 0.0 and un != 0.0:
        e = -wx * ty + wy * tx  # signed distance of the origin from the centre line
        along0 = wx * tx + wy * ty
        ut = ux * tx + uy * ty
        for side in (-1.0, 1.0):
            t = (side * r - e) / un
            if t >= 0.0 and t < best:
                along = along0 + t * ut
                if along >= 0.0 and along <= ln:
                    best = t
                    best_cos = abs(un)
    # The end-cap discs (one for a post). The origin is outside every disc here, so a disc is
    # ahead only if its centre projects ahead (tc > 0); the chord half-length comes from the
    # perpendicular distance h (a cross product: no cancellation near tangency).
    n_caps = 2 if ln > 0.0 else 1
    for k in range(n_caps):
        if k == 0:
            cx = ax - ox
            cy = ay - oy
        else:
            cx = bx - ox
            cy = by - oy
        tc = cx * ux + cy * uy
        if tc <= 0.0:
            continue
        h = abs(ux * cy - uy * cx)
        if h > r:
            continue
        half = math.sqrt((r - h) * (r + h))
        t = tc - half
        if t < 0.0:
            t = 0.0
        if t < best:
            best = t
            if r > 0.0:
                best_cos = half / r
            elif ln > 0.0:
                best_cos = abs(un)
            else:
                best_cos = 1.0
    return best, best_cos


@njit(cache=True)
def _finite_rays(o, ang):
    for i in range(ang.shape[0]):
        if not (math.isfinite(o[i, 0]) and math.isfinite(o[i, 1]) and math.isfinite(ang[i])):
            return False
    return True


@njit(cache=True, error_model="numpy")
def _cast_brute(o, ang, a, b, rad, max_range):
    n = ang.shape[0]
    m = rad.shape[0]
    out_d = np.full(n, math.inf)
    out_id = np.full(n, -1, dtype=np.int64)
    out_cos = np.full(n, math.nan)
    for i in range(n):
        pox = o[i, 0]
        poy = o[i, 1]
        dx = math.cos(ang[i])
        dy = math.sin(ang[i])
        best = math.inf
        best_id = -1
        best_cos = math.nan
        for j in range(m):
            t, c = _capsule_hit(pox, poy, dx, dy, a[j, 0], a[j, 1], b[j, 0], b[j, 1], rad[j])
            if t < best:  # j ascends: ties keep the smallest id
                best = t
                best_id = j
                best_cos = c
        if best <= max_range:
            out_d[i] = best
            out_id[i] = best_id
            out_cos[i] = best_cos
    return out_d, out_id, out_cos


@njit(cache=True, error_model="numpy")
def cast_indexed(o, ang, a, b, rad, max_range, x0, y0, h, nx, ny, starts, items):
    n = ang.shape[0]
    m = rad.shape[0]
    out_d = np.full(n, math.inf)
    out_id = np.full(n, -1, dtype=np.int64)
    out_cos = np.full(n, math.nan)
    stamp = np.full(m, -1, dtype=np.int64)  # last ray that tested each capsule (dedup)
    x1 = x0 + nx * h
    y1 = y0 + ny * h
    for i in range(n):
        pox = o[i, 0]
        poy = o[i, 1]
        dx = math.cos(ang[i])
        dy = math.sin(ang[i])
        # Clip the ray [0, max_range] to the grid's box (slab method).
        t0 = 0.0
        t1 = max_range
        if dx != 0.0:
            ta = (x0 - pox) / dx
            tb = (x1 - pox) / dx
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif pox < x0 or pox > x1:
            continue
        if dy != 0.0:
            ta = (y0 - poy) / dy
            tb = (y1 - poy) / dy
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif poy < y0 or poy > y1:
            continue
        if t0 > t1:
            continue
        px = pox + t0 * dx
        py = poy + t0 * dy
        ix = int(math.floor((px - x0) / h))
        iy = int(math.floor((py - y0) / h))
        ix = min(max(ix, 0), nx - 1)
        iy = min(max(iy, 0), ny - 1)
        sx = 1 if dx > 0.0 else -1
        sy = 1 if dy > 0.0 else -1
        # The far boundary of the bucket along each axis is ix + bx (bx = 1 moving up, 0
        # moving down); tmx, tmy are the ray parameters where it leaves through them. A step
        # changes one index, so only that axis's parameter is computed again (the other, the
        # same expression of the same values, would come out the same).
        bx = 1 if dx > 0.0 else 0
        by = 1 if dy > 0.0 else 0
        tmx = (x0 + (ix + bx) * h - pox) / dx if dx != 0.0 else math.inf
        tmy = (y0 + (iy + by) * h - poy) / dy if dy != 0.0 else math.inf
        best = math.inf
        best_id = -1
        best_cos = math.nan
        while True:
            cell = iy * nx + ix
            for k in range(starts[cell], starts[cell + 1]):
                j = items[k]
                if stamp[j] == i:
                    continue
                stamp[j] = i
                t, c = _capsule_hit(pox, poy, dx, dy, a[j, 0], a[j, 1], b[j, 0], b[j, 1],
                                    rad[j])
                if t < best or (t == best and j < best_id):
                    best = t
                    best_id = j
                    best_cos = c
            t_next = min(tmx, tmy)
            # Every point before t_next lies in a visited bucket: a hit before it is final.
            if best < t_next or t_next > t1:
                break
            if tmx < tmy:
                ix += sx
                if ix < 0 or ix >= nx:
                    break
                tmx = (x0 + (ix + bx) * h - pox) / dx
            else:
                iy += sy
                if iy < 0 or iy >= ny:
                    break
                tmy = (y0 + (iy + by) * h - poy) / dy
        if best <= max_range:
            out_d[i] = best
            out_id[i] = best_id
            out_cos[i] = best_cos
    return out_d, out_id, out_cos


@njit(cache=True, error_model="numpy")
def cast_fans(o, ang, k, a, b, rad, max_range, out_d, out_cos):
    """The first hits of fans of ``k`` rays that share an origin (a sonar's rays: rays
    ``f k .. f k + k - 1`` of ``o``, ``ang``), into ``out_d`` and ``out_cos`` as
    :func:`cast_indexed` returns them (distance, ``|cos|`` of the incidence): bit for bit
    theirs, as the same :func:`_capsule_hit` is asked about the same capsules in ascending order
    with the same tie-break, less those no ray of the fan can meet within ``max_range``.

    Why: on a world of a few dozen capsules (the paper's scenes have 5-23) the index's buckets
    cost as much as testing every capsule, and most capsules (the far walls of the arena) lie
    beyond the sonars' range; one distance test per fan and capsule drops them for all ``k``
    rays. A capsule is dropped when its surface lies farther from the fan's origin than
    ``max_range`` plus a margin far above the rounding of a hit's distance (a hit at ``t`` is a
    point of the surface ``t`` from the origin). A ray whose origin differs from its fan's
    first (never, for the ring) is tested against every capsule."""
    n = ang.shape[0]
    m = rad.shape[0]
    lim = max_range * (1.0 + 1e-9) + 1e-9
    finite = math.isfinite(max_range)
    pre = np.empty((m, 9))
    for j in range(m):
        _capsule_pre(a[j, 0], a[j, 1], b[j, 0], b[j, 1], rad[j], pre[j])
    near = np.empty(m, dtype=np.int64)
    # Per capsule within range: its ends from the fan's origin, and the reach beyond which a
    # ray's line misses it (its radius plus a margin far above the rounding of the tests).
    rel = np.empty((m, 5))
    for f in range(n // k):
        ox = o[f * k, 0]
        oy = o[f * k, 1]
        cnt = 0
        for j in range(m):
            # Within range: the origin's squared distance from the centre segment against
            # (lim + r)^2 (no square root; the margin of lim dwarfs the squares' rounding).
            dx, dy, l2 = pre[j, 0], pre[j, 1], pre[j, 2]
            s = 0.0
            if l2 > 0.0:
                s = min(1.0, max(0.0, ((ox - a[j, 0]) * dx + (oy - a[j, 1]) * dy) / l2))
            ex = ox - a[j, 0] - s * dx
            ey = oy - a[j, 1] - s * dy
            if not ex * ex + ey * ey <= (lim + rad[j]) * (lim + rad[j]):
                continue
            near[cnt] = j
            cax, cay = a[j, 0] - ox, a[j, 1] - oy
            cbx, cby = b[j, 0] - ox, b[j, 1] - oy
            rel[cnt, 0], rel[cnt, 1], rel[cnt, 2], rel[cnt, 3] = cax, cay, cbx, cby
            rel[cnt, 4] = rad[j] + 1e-9 * (1.0 + rad[j] + abs(cax) + abs(cay) + abs(cbx)
                                           + abs(cby))
            cnt += 1
        for i in range(f * k, f * k + k):
            pox = o[i, 0]
            poy = o[i, 1]
            same = pox == ox and poy == oy
            dx = math.cos(ang[i])
            dy = math.sin(ang[i])
            best = math.inf
            best_cos = math.nan
            for q in range(cnt if same else m):
                j = near[q] if same else q
                if same and finite:
                    # A sure miss within range, skipped (_capsule_hit would find no hit
                    # nearer than max_range): both ends of the centre segment on one side of
                    # the ray's line and farther from it than the reach, or both behind the
                    # origin by more than it (a capsule is the hull of its end discs).
                    reach = rel[q, 4]
                    pa = dx * rel[q, 1] - dy * rel[q, 0]
                    pb = dx * rel[q, 3] - dy * rel[q, 2]
                    if (pa > reach and pb > reach) or (pa < -reach and pb < -reach):
                        continue
                    if (dx * rel[q, 0] + dy * rel[q, 1] < -reach
                            and dx * rel[q, 2] + dy * rel[q, 3] < -reach):
                        continue
                t, c = _capsule_hit_pre(pox, poy, dx, dy, a[j, 0], a[j, 1], b[j, 0], b[j, 1],
                                        rad[j], pre[j])
                if t < best:  # j ascends: ties keep the smallest id
                    best = t
                    best_cos = c
            if best <= max_range:
                out_d[i] = best
                out_cos[i] = best_cos
            else:
                out_d[i] = math.inf
                out_cos[i] = math.nan



@njit(cache=True, error_model="numpy")
def cast_among(o, ang, k, a, b, rad, max_range, x0, y0, h, nx, ny, starts, items, dyn):
    """The first hits ``(distance, |cos| of the incidence)`` of the rays ``o``, ``ang`` among
    the capsules ``a``, ``b``, ``rad``: by :func:`cast_fans` (fans of ``k`` rays) when
    ``starts`` and ``items`` are None, else through the index (:func:`cast_indexed`: the same
    hits), and ``dyn`` (None, or the ``(a, b, radius)`` of capsules that hold for this cast
    only: movers, other robots) cast by :func:`cast_fans` beside them, the nearer hit kept per
    ray (a tie keeps the first). None is a type to numba: the branch not taken is pruned before
    typing, so a caller compiled for the fans and no ``dyn`` holds neither the index caster nor
    a second cast. What the ring and the laser both cast."""
    m = ang.shape[0]
    if starts is None:
        d = np.empty(m)
        cos_inc = np.empty(m)
        cast_fans(o, ang, k, a, b, rad, max_range, d, cos_inc)
    else:
        d, _, cos_inc = cast_indexed(o, ang, a, b, rad, max_range, x0, y0, h, nx, ny, starts,
                                     items)
    if dyn is not None:
        dd = np.empty(m)
        dcos = np.empty(m)
        cast_fans(o, ang, k, dyn[0], dyn[1], dyn[2], max_range, dd, dcos)
        for j in range(m):
            if dd[j] < d[j]:  # NaN or inf (no hit) compares False
                d[j] = dd[j]
                cos_inc[j] = dcos[j]
    return d, cos_inc

@njit(cache=True)
def _index_cells(a, b, rad, x0, y0, h, nx, ny, eps, counts_only, starts, items):
    """Count (``counts_only``) or fill the bucket lists: capsule ``j`` goes into every bucket its
    bbox (inflated by ``eps``) touches whose centre is within ``r + half-diagonal + eps`` of its
    centre segment (a conservative test: no bucket the capsule touches is left out)."""
    m = rad.shape[0]
    half_diag = 0.5 * math.sqrt(2.0) * h
    fill = starts.copy()
    for j in range(m):
        ax = a[j, 0]
        ay = a[j, 1]
        bx = b[j, 0]
        by = b[j, 1]
        r = rad[j]
        lox = min(ax, bx) - r - eps
        hix = max(ax, bx) + r + eps
        loy = min(ay, by) - r - eps
        hiy = max(ay, by) + r + eps
        i0 = min(max(int(math.floor((lox - x0) / h)), 0), nx - 1)
        i1 = min(max(int(math.floor((hix - x0) / h)), 0), nx - 1)
        j0 = min(max(int(math.floor((loy - y0) / h)), 0), ny - 1)
        j1 = min(max(int(math.floor((hiy - y0) / h)), 0), ny - 1)
        dx = bx - ax
        dy = by - ay
        l2 = dx * dx + dy * dy
        for iy in range(j0, j1 + 1):
            cy = y0 + (iy + 0.5) * h
            for ix in range(i0, i1 + 1):
                cx = x0 + (ix + 0.5) * h
                s = 0.0
                if l2 > 0.0:
                    s = ((cx - ax) * dx + (cy - ay) * dy) / l2
                    s = min(max(s, 0.0), 1.0)
                ex = cx - (ax + s * dx)
                ey = cy - (ay + s * dy)
                if math.sqrt(ex * ex + ey * ey) > r + half_diag + eps:
                    continue
                cell = iy * nx + ix
                if counts_only:
                    starts[cell + 1] += 1
                else:
                    items[fill[cell]] = j
                    fill[cell] += 1


@dataclass(frozen=True)
class CapsuleIndex:
    """A uniform grid of square buckets over a set of capsules, in CSR form.

    Bucket ``(ix, iy)`` covers ``[x0 + ix h, x0 + (ix+1) h] x [y0 + iy h, y0 + (iy+1) h]``
    (``h = bucket_m``, metres) and has flat number ``iy * nx + ix``; its capsule ids are
    ``items[starts[c]:starts[c+1]]`` (ascending). A capsule is listed in every bucket it may
    touch (conservatively), so a capsule appears in several buckets. Build it once per world
    with :meth:`build`; it is only valid for the capsules it was built from.
    """

    x0_m: float
    y0_m: float
    bucket_m: float
    nx: int
    ny: int
    starts: np.ndarray
    items: np.ndarray
    n_capsules: int

    #: The bucket size used when none is given, metres.
    DEFAULT_BUCKET_M: ClassVar[float] = 0.5
    #: The most buckets an index may have; the bucket size grows to respect it.
    MAX_BUCKETS: ClassVar[int] = 1 << 22

    @staticmethod
    def build(caps: Capsules, *, bucket_m: float | None = None) -> CapsuleIndex:
        """Index ``caps`` in buckets of ``bucket_m`` metres (default :attr:`DEFAULT_BUCKET_M`;
        enlarged if the world would need more than :attr:`MAX_BUCKETS` buckets)."""
        h = float(CapsuleIndex.DEFAULT_BUCKET_M if bucket_m is None else bucket_m)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"bucket_m must be a positive finite number, got {bucket_m!r}")
        m = len(caps)
        if m == 0:
            return CapsuleIndex(0.0, 0.0, h, 1, 1, np.zeros(2, np.int64), np.zeros(0, np.int64),
                                0)
        x_lo, y_lo, x_hi, y_hi = (float(v) for v in caps.bounds())
        if not all(math.isfinite(v) for v in (x_lo, y_lo, x_hi, y_hi)):
            raise ValueError("capsules must have finite coordinates and radii")
        scale = max(1.0, abs(x_lo), abs(y_lo), abs(x_hi), abs(y_hi))
        eps = 1e-9 * scale
        x0, y0 = x_lo - 2 * eps, y_lo - 2 * eps
        w, hgt = x_hi - x0 + 2 * eps, y_hi - y0 + 2 * eps
        while True:
            nx = max(1, math.ceil(w / h))
            ny = max(1, math.ceil(hgt / h))
            if nx * ny <= CapsuleIndex.MAX_BUCKETS:
                break
            h *= 1.5
        starts = np.zeros(nx * ny + 1, np.int64)
        dummy = np.zeros(0, np.int64)
        _index_cells(caps.a, caps.b, caps.radius, x0, y0, h, nx, ny, eps, True, starts, dummy)
        np.cumsum(starts, out=starts)
        items = np.empty(int(starts[-1]), np.int64)
        _index_cells(caps.a, caps.b, caps.radius, x0, y0, h, nx, ny, eps, False, starts, items)
        starts.setflags(write=False)
        items.setflags(write=False)
        return CapsuleIndex(x0, y0, h, nx, ny, starts, items, m)


def ray_cast(
    caps: Capsules,
    origins: np.ndarray,
    angles_rad: np.ndarray,
    *,
    max_range_m: float,
    index: CapsuleIndex | None = None,
) -> RayHits:
    """Cast ``n`` rays from ``origins (n, 2)`` (metres) along ``angles_rad (n,)`` (world frame,
    radians) against the capsules and return the first hit of each within ``max_range_m``.

    The hit is the first point where the ray enters a capsule (side faces or end caps), exact to
    rounding; a ray whose origin is inside or on a capsule hits it at distance 0. Ties between
    capsules hit at the same distance go to the smallest capsule index. With ``index`` (built by
    :meth:`CapsuleIndex.build` from these same capsules) only the buckets along each ray are
    searched; the result is identical to the brute-force search over all capsules.
    """
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    ang = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    if len(o) != len(ang):
        raise ValueError(f"ray_cast: {len(o)} origins but {len(ang)} angles")
    max_range = float(max_range_m)
    if math.isnan(max_range) or max_range < 0.0:
        raise ValueError(f"ray_cast: max_range_m must be >= 0, got {max_range_m!r}")
    if not _finite_rays(o, ang):
        raise ValueError("ray_cast: origins and angles must be finite")
    if index is None:
        d, j, c = _cast_brute(o, ang, caps.a, caps.b, caps.radius, max_range)
    else:
        if index.n_capsules != len(caps):
            raise ValueError(
                f"ray_cast: index built for {index.n_capsules} capsules, given {len(caps)}"
            )
        d, j, c = cast_indexed(
            o, ang, caps.a, caps.b, caps.radius, max_range, index.x0_m, index.y0_m,
            index.bucket_m, index.nx, index.ny, index.starts, index.items,
        )  # fmt: skip
    return RayHits(d, j, c)
