"""``dwa``: the Dynamic Window Approach (Fox, Burgard and Thrun, IEEE RAM 1997) on the sonars
(and a laser beside them or alone).

Each control step, in the space of velocities ``(v, ω)``:

1. the *dynamic window*: the velocities the drive can reach within the next interval ``dt_s``
   from its present ones under its acceleration limits (``Observation.max_accel_mps2``,
   ``max_turn_accel_radps2``, the Pioneer's in :mod:`robosim.pioneer`), within its speed limits,
   forward only, sampled on a ``v_samples x w_samples`` lattice;
2. the *admissible* velocities: ``dist(v, ω)``, the length of the circular arc ``(v, ω)`` before
   the robot's disc (its radius plus ``safety_m``) touches an obstacle point, from the last
   ring's echoes (and the last laser scan's returns, with a ``laser:``: :func:`echo_beams`)
   and the centres of the grid's obstacle cells within ``horizon_m`` (a point
   already inside the disc blocks only the arcs that start toward it);
   ``(v, ω)`` is admissible when ``v <= sqrt(2 dist v̇_b)`` and ``|ω| <= sqrt(2 dist ω̇_b)``
   (the robot can stop before the obstacle braking at the drive's limits);
3. the objective ``G = σ(α heading + β dist + γ velocity)``: heading ``1 - |θ_goal| / π`` at the
   pose after the interval, dist ``min(dist, horizon_m) / horizon_m``, velocity ``v / v_max``,
   each normalised to [0, 1] over the window, and ``σ`` the paper's smoothing (here a [1, 2, 1]
   kernel along each axis of the lattice, which favours velocities whose neighbours score well:
   more side clearance).

The arcs' distances are compiled: :func:`_arcs_pruned` in the step (one compiled call with the
window and the objective, :func:`_dwa_step`), which passes over the points that cannot shorten
an arc, and :func:`_arc_kernel`, every point's arc, which ``tests/control/test_dwa.py`` holds it
to bit for bit; :func:`arc_distances_numpy` is the numpy twin it checks both against.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control.base import Command, Observation
from robosim.control.wrap import mod_turn
from robosim.evidence.base import OBSTACLE

__all__ = ["DWA", "DWAParams", "arc_distances", "arc_distances_numpy"]


@dataclass(frozen=True)
class DWAParams:
    """Parameters of DWA (the world file's ``controller.params``), with their sources.

    ``alpha``, ``beta``, ``gamma``: the objective's weights of heading, clearance and velocity
    (2, 0.2, 0.2: Fox, Burgard and Thrun 1997, their experiments with RHINO); ``v_samples``,
    ``w_samples``: the lattice over the dynamic window; ``horizon_m``: how far along an arc
    obstacles are looked for, and the clearance term's cap (chosen here: the sonars' useful
    reach on fine cells); ``safety_m``: the gap added to the robot's radius (the footprint's,
    0.275 m; 0.1 m, the other controllers' margin); ``brake_fraction``: the share of the
    drive's decelerations the admissibility test assumes (1: the drive's; below 1, a margin);
    ``smooth``: whether σ smooths the objective (the paper's), ``min_speed_mps``: the slowest
    forward sample above 0 when the window reaches 0 (0: the lattice alone).
    """

    alpha: float = 2.0
    beta: float = 0.2
    gamma: float = 0.2
    v_samples: int = 7
    w_samples: int = 21
    horizon_m: float = 2.0
    safety_m: float = 0.1
    brake_fraction: float = 1.0
    smooth: bool = True
    min_speed_mps: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "smooth":
                continue
            v = getattr(self, f.name)
            positive = f.name in ("v_samples", "w_samples", "horizon_m", "brake_fraction")
            if v < 0 or (positive and v <= 0):
                raise ValueError(f"controller.params.{f.name}: must be "
                                 f"{'> 0' if positive else '>= 0'}, got {v}")
        if self.v_samples < 2 or self.w_samples < 2:
            raise ValueError("controller.params.v_samples, w_samples: must be at least 2")


def robot_radius_m(p: DWAParams) -> float:
    """The disc (m) DWA keeps clear of obstacles: the footprint's radius and ``safety_m``."""
    return pioneer.FOOTPRINT_RADIUS_M + p.safety_m


@njit(cache=True, error_model="numpy")
def _arc_min(lx, ly, m, v, w, r, cap):  # pragma: no cover - numba
    """The arc length (m, at most ``cap``) the centre travels on ``(v, ω)`` before the disc of
    radius ``r`` about it touches one of the points ``(lx[q], ly[q])``, ``q < m`` (robot frame,
    x ahead); ``cap`` for a turn on the spot or points never met. A point already inside the
    disc blocks the arc (0) only if it lies ahead: the move closes in on it."""
    best = cap
    r2 = r * r
    if v <= 0.0:
        return cap
    k = w / v
    if abs(k) < 1e-6:
        for q in range(m):
            px, py = lx[q], ly[q]
            if px * px + py * py <= r2:
                if px > 0.0:
                    return 0.0
                continue
            if px > 0.0 and abs(py) < r:
                best = min(best, max(px - math.sqrt(r2 - py * py), 0.0))
        return best
    rs = 1.0 / k
    ra = abs(rs)
    sign = 1.0 if k > 0.0 else -1.0
    lo, hi = r2 - 2.0 * ra * r, r2 + 2.0 * ra * r
    for q in range(m):
        px, py = lx[q], ly[q]
        rho2 = px * px + py * py
        if rho2 <= r2:
            if px > 0.0:
                return 0.0
            continue
        # Whether the point lies within r of the centre's circle (|dc - |R|| < r), without a
        # root: dc² - R² = ρ² - 2 py R. Most points fail it, for a few products.
        e = rho2 - 2.0 * py * rs
        if not (lo < e < hi):
            continue
        qx, qy = px, sign * py - ra
        dc = math.sqrt(qx * qx + qy * qy)
        cosd = (ra * ra + dc * dc - r2) / (2.0 * ra * dc)
        delta = math.acos(min(1.0, max(-1.0, cosd)))
        phi = (math.atan2(qy, qx) + 0.5 * math.pi) % (2.0 * math.pi)
        best = min(best, max(ra * (phi - delta), 0.0))
    return best


#: How far (rad) under half a turn an arc's reach round its circle must stay for the wedge
#: test of :func:`_arcs_pruned` (the points short of the reach a convex wedge).
_WEDGE_MARGIN_RAD = 1e-6


#: A point is passed over when its distance beyond the disc, ``ρ - r``, a lower bound of its
#: arc length on any arc (the centre travels at least the chord, and the point lies within
#: ``r`` of where it touches), exceeds the shortest length found so far by this margin (m) and
#: :data:`_RADIUS_MARGIN` times the arc's radius: far above the rounding of a length (at a graze
#: the ``acos`` of a cosine near 1 is off by up to 5e-8 rad, times the radius), so a point
#: passed over could not have shortened the arc.
_NEAR_MARGIN_M = 1e-6
#: The part of an arc's radius added to :data:`_NEAR_MARGIN_M` (see there).
_RADIUS_MARGIN = 1e-6
#: The buckets of distance beyond the disc the points are ordered into, nearest first, so that
#: an arc meets its nearest obstacles early and stops at the first bucket past the bound.
_BUCKETS = 32


@njit(cache=True, error_model="numpy")
def _bucket_points(lx, ly, lr2, m, r, cap, bx, by, br2, starts):  # pragma: no cover - numba
    """The points ``q < m`` copied into ``bx``, ``by``, ``br2`` ordered by bucket of ``ρ - r``
    (:data:`_BUCKETS` of ``cap / _BUCKETS`` each, the last open-ended), bucket ``b`` at
    ``starts[b]:starts[b + 1]``, the file's order within a bucket. The bucket width (m)."""
    width = cap / _BUCKETS
    counts = np.zeros(_BUCKETS + 1, dtype=np.int64)
    key = np.empty(m, dtype=np.int64)
    for q in range(m):
        b = int((math.sqrt(lr2[q]) - r) / width)
        b = min(max(b, 0), _BUCKETS - 1)
        key[q] = b
        counts[b + 1] += 1
    for b in range(_BUCKETS):
        counts[b + 1] += counts[b]
        starts[b] = counts[b]
    starts[_BUCKETS] = m
    for q in range(m):
        b = key[q]
        k = counts[b]
        bx[k], by[k], br2[k] = lx[q], ly[q], lr2[q]
        counts[b] = k + 1
    return width


@njit(cache=True, error_model="numpy")
def _last_bucket(best, margin, width):  # pragma: no cover - numba
    """The last bucket of :func:`_bucket_points` whose points (``ρ - r`` from ``b * width``
    on, ``1e-9`` m allowed for the rounding of the root) can lie within ``best + margin``."""
    return min(int(math.floor((best + margin + 1e-9) / width)), _BUCKETS - 1)


@njit(cache=True, error_model="numpy")
def _arcs_pruned(lx, ly, lr2, m, ahead_inside, vs, ws, r, cap, out):  # pragma: no cover - numba
    """``out[i, j]``: :func:`_arc_min` of the points ``q < m`` for ``(vs[i], ws[j])``, bit for
    bit, with less work. The points are those outside the disc (``lr2``: their squared
    distances, as :func:`_arc_min` computes them); ``ahead_inside``: whether a point inside the
    disc lies ahead (then every forward arc is 0, :func:`_arc_min`'s answer).

    Each pair a point and an arc is passed over when it cannot shorten the arc, leaving the
    minimum as it is: (1) the point's distance beyond the disc, ``ρ - r``, a lower bound of
    its length on any arc, exceeds the shortest length the arc has so far
    (:data:`_NEAR_MARGIN_M`; the points are taken nearest bucket first, :func:`_bucket_points`,
    and a row of arcs stops at the first bucket past every arc's bound); (2) on a curved arc,
    the point lies farther than ``r`` from the arc's circle (:func:`_arc_min`'s first test,
    ``|k (ρ² - r²) - 2 p_y| < 2 r`` for the curvature ``k = ω / v``, so that in a row of one
    speed the turn rates that pass it are an interval, found from the lattice's step and
    widened only by the rounding, each tested as :func:`_arc_min` tests it); (3) on a curved
    arc, it lies outside the wedge round the circle from the start to an angle ``β'`` no
    less than ``best / R`` (``β'`` under half a turn, made without a sine: see the code) and
    farther than ``r`` and the margin from both ends of the arc that far: then its disc
    meets the arc only past ``β'``, and its length exceeds the best by more than the margin;
    (4) the point lies behind the disc (``p_x < -r``) and the arc is curved with a radius of
    ``cap / π`` or more (and the margins): its centre comes within ``r`` of the point only
    past half a turn, longer than the cap. Every pair passed over would leave the minimum as
    it is: the same distances, bit for bit (``tests/control/test_dwa.py``)."""
    r2 = r * r
    nv, nw = vs.shape[0], ws.shape[0]
    bx, by, br2 = np.empty(m), np.empty(m), np.empty(m)
    starts = np.empty(_BUCKETS + 1, dtype=np.int64)
    width = _bucket_points(lx, ly, lr2, m, r, cap, bx, by, br2, starts)
    best = np.empty(nw)
    rs_, ra_, sign_, lo_, hi_, margin_ = (np.empty(nw), np.empty(nw), np.empty(nw),
                                          np.empty(nw), np.empty(nw), np.empty(nw))
    # Per arc: whether the reach below is worked out for its present best length, whether it
    # is under half a turn, its direction about the circle's centre and its end (robot frame).
    ready, wedge_ = np.empty(nw, dtype=np.bool_), np.empty(nw, dtype=np.bool_)
    ct_, st_, ex_, ey_ = np.empty(nw), np.empty(nw), np.empty(nw), np.empty(nw)
    straight = np.empty(nw, dtype=np.bool_)
    last, reach2_ = np.empty(nw, dtype=np.int64), np.empty(nw)
    # The lattice's turn rates as an even grid (numpy's linspace: each within rounding of it).
    w0 = ws[0]
    step = (ws[nw - 1] - w0) / (nw - 1)
    inv_step = 1.0 / step if step != 0.0 else 0.0
    # The radius from which a point behind the disc cannot shorten an arc: its length there,
    # over π R (less the acos's 5e-8 rad at a graze, times R), exceeds the cap by more than
    # the margins.
    ra_far = (cap + 2.0 * _NEAR_MARGIN_M) / (math.pi - 2.0 * _RADIUS_MARGIN)
    # Per point, the curvatures k = w / v whose circles pass within r of it (see above), its
    # turn rates at a speed v being v times these: the divisions once per point, not per
    # speed (a product for a quotient moves a bound by an ulp, far inside the slack below).
    k_lo, k_hi = np.empty(m), np.empty(m)
    for q in range(m):
        den = br2[q] - r2
        k_lo[q] = (2.0 * by[q] - 2.0 * r) / den
        k_hi[q] = (2.0 * by[q] + 2.0 * r) / den
    for i in range(nv):
        v = vs[i]
        if v <= 0.0:
            for j in range(nw):
                out[i, j] = cap
            continue
        if ahead_inside:
            for j in range(nw):
                out[i, j] = 0.0
            continue
        n_straight = 0
        for j in range(nw):
            best[j] = cap
            k = ws[j] / v
            straight[j] = abs(k) < 1e-6
            if straight[j]:
                n_straight += 1
                margin_[j] = _NEAR_MARGIN_M
                continue
            rs = 1.0 / k
            ra = abs(rs)
            rs_[j], ra_[j] = rs, ra
            sign_[j] = 1.0 if k > 0.0 else -1.0
            lo_[j], hi_[j] = r2 - 2.0 * ra * r, r2 + 2.0 * ra * r
            margin_[j] = _NEAR_MARGIN_M + _RADIUS_MARGIN * ra
            ready[j] = False
        # The arcs a point behind the disc (px < -r) can shorten: its centre reaches x < 0 only
        # past half a turn, a length over π R, so an arc of radius ra_far or more cannot (see
        # ra_far). Only the tight arcs can, which the radii's order puts in a run at each end
        # of the lattice (0..p_hi, s_lo..nw-1); any other order: no arc set aside.
        p_hi, s_lo = -1, nw
        while p_hi + 1 < nw and not straight[p_hi + 1] and ra_[p_hi + 1] < ra_far:
            p_hi += 1
        while s_lo - 1 > p_hi and not straight[s_lo - 1] and ra_[s_lo - 1] < ra_far:
            s_lo -= 1
        for j in range(p_hi + 1, s_lo):
            if not straight[j] and ra_[j] < ra_far:
                p_hi, s_lo = nw - 1, nw
                break
        no_tight = p_hi < 0 and s_lo >= nw
        even = step > 1e-9 * (1.0 + abs(w0) + abs(ws[nw - 1]))
        # Arc j takes the points up to bucket last[j], the last whose distances beyond the
        # disc can be within its best length and margin; a_lo..a_hi spans the arcs still
        # taking points (a best length only shrinks, so the span does too).
        for j in range(nw):
            last[j] = _last_bucket(best[j], margin_[j], width)
            reach = best[j] + r + margin_[j]
            reach2_[j] = reach * reach
        a_lo, a_hi = 0, nw - 1
        for b in range(_BUCKETS):
            while a_lo <= a_hi and last[a_lo] < b:
                a_lo += 1
            while a_hi >= a_lo and last[a_hi] < b:
                a_hi -= 1
            if a_lo > a_hi:
                break
            for q in range(starts[b], starts[b + 1]):
                px, py, rho2 = bx[q], by[q], br2[q]
                if n_straight > 0 and px > 0.0 and abs(py) < r:
                    for j in range(nw):
                        if straight[j] and last[j] >= b:
                            d = max(px - math.sqrt(r2 - py * py), 0.0)
                            if d < best[j]:
                                best[j] = d
                                last[j] = _last_bucket(d, margin_[j], width)
                behind = px < -r
                if behind and no_tight:
                    continue
                # The turn rates whose circles pass within r of the point (see above).
                j_lo, j_hi = 0, nw - 1
                if even:
                    w_lo = v * k_lo[q]
                    w_hi = v * k_hi[q]
                    slack = 1e-9 * (abs(w_lo) + abs(w_hi)) + 1e-12
                    f_lo = (w_lo - slack - w0) * inv_step - 1e-6
                    f_hi = (w_hi + slack - w0) * inv_step + 1e-6
                    if f_hi < 0.0 or f_lo > nw - 1.0:
                        continue
                    j_lo = max(a_lo, int(math.floor(f_lo)))
                    j_hi = min(a_hi, int(math.ceil(f_hi)))
                for j in range(j_lo, j_hi + 1):
                    if straight[j] or rho2 > reach2_[j] or (behind and p_hi < j < s_lo):
                        continue
                    rs = rs_[j]
                    e = rho2 - 2.0 * py * rs
                    if not (lo_[j] < e < hi_[j]):
                        continue
                    ra = ra_[j]
                    if not ready[j]:
                        # The reach: an angle round the circle no less than the best length
                        # so far, β = best / R, without a sine: 2 atan(t) for t no less than
                        # tan(β / 2) (Becker and Stark's tan x <= π² x / (π² - 4 x²) on
                        # [0, π/2)), its cosine and sine from t.
                        beta = best[j] / ra
                        wedge_[j] = beta < math.pi - _WEDGE_MARGIN_RAD
                        if wedge_[j]:
                            h = 0.5 * beta
                            t = math.pi * math.pi * h / (math.pi * math.pi - 4.0 * h * h)
                            u = 1.0 / (1.0 + t * t)
                            st_[j], ct_[j] = 2.0 * t * u, (1.0 - t * t) * u
                            ex_[j], ey_[j] = ra * st_[j], sign_[j] * 2.0 * ra * t * t * u
                        ready[j] = True
                    qx, qy = px, sign_[j] * py - ra
                    # Round the circle from the start (the direction (0, -1) about its
                    # centre): px < 0 is past half a turn, the product below past the reach.
                    # Outside that wedge, a point farther than r from both ends of the arc
                    # so far is farther from all of it: the disc meets it past the reach.
                    if wedge_[j] and (qx < 0.0 or -qx * ct_[j] - qy * st_[j] < 0.0):
                        lim = r + margin_[j]
                        ex, ey = px - ex_[j], py - ey_[j]
                        if ex * ex + ey * ey > lim * lim and rho2 > lim * lim:
                            continue
                    dc = math.sqrt(qx * qx + qy * qy)
                    cosd = (ra * ra + dc * dc - r2) / (2.0 * ra * dc)
                    delta = math.acos(min(1.0, max(-1.0, cosd)))
                    phi = mod_turn(math.atan2(qy, qx) + 0.5 * math.pi)
                    d = max(ra * (phi - delta), 0.0)
                    if d < best[j]:
                        best[j] = d
                        last[j] = _last_bucket(d, margin_[j], width)
                        reach = d + r + margin_[j]
                        reach2_[j] = reach * reach
                        ready[j] = False
        for j in range(nw):
            out[i, j] = best[j]


@njit(cache=True, error_model="numpy", inline="always")
def _take_point(wx, wy, x, y, c, s, gx, gy, reach2, a2, r2, lx, ly, lr2, m):  # pragma: no cover
    """One obstacle point ``(wx, wy)`` (world) for :func:`_arc_points`: -1 when it is past
    ``reach2`` or in the arrival disc, 1 (2) when inside the robot's disc ahead (not ahead),
    else 0, its robot-frame coordinates and squared distance put at ``m``."""
    dx, dy = wx - x, wy - y
    if dx * dx + dy * dy > reach2:
        return -1
    if (wx - gx) * (wx - gx) + (wy - gy) * (wy - gy) < a2:
        return -1
    px = c * dx + s * dy
    py = -s * dx + c * dy
    rho2 = px * px + py * py
    if rho2 <= r2:
        return 1 if px > 0.0 else 2
    lx[m] = px
    ly[m] = py
    lr2[m] = rho2
    return 0


@njit(cache=True, error_model="numpy")
def _arc_points(ranges, poses, dec, x0, y0, cs, x, y, th, gx, gy, arrive, r, cap, lx, ly,
                lr2):  # pragma: no cover - numba
    """The obstacle points of :func:`_arc_kernel` in the robot frame into ``lx``, ``ly``
    (their squared distances into ``lr2``), those outside the disc of radius ``r`` first:
    ``(m, ahead_inside)``, ``m`` the number outside and ``ahead_inside`` whether one inside
    lies ahead (``x > 0``). The echoes from ``ranges`` and the sonars' world ``poses`` as
    :func:`ring_echoes` makes them (libm's ``cos`` and ``sin``, numpy's for float64)."""
    reach2 = (cap + r) * (cap + r)
    c, s = math.cos(th), math.sin(th)
    ny, nx = dec.shape
    r_lo = max(0, int(math.floor((y - cap - r - y0) / cs)))
    r_hi = min(ny - 1, int(math.floor((y + cap + r - y0) / cs)))
    c_lo = max(0, int(math.floor((x - cap - r - x0) / cs)))
    c_hi = min(nx - 1, int(math.floor((x + cap + r - x0) / cs)))
    a2 = arrive * arrive
    r2 = r * r
    m = 0
    ahead_inside = False
    for k in range(ranges.shape[0]):
        rk = ranges[k]
        if not (rk < np.inf):
            continue  # no echo
        wx = poses[k, 0] + rk * math.cos(poses[k, 2])
        wy = poses[k, 1] + rk * math.sin(poses[k, 2])
        got = _take_point(wx, wy, x, y, c, s, gx, gy, reach2, a2, r2, lx, ly, lr2, m)
        m += got == 0
        ahead_inside = ahead_inside or got == 1
    # The cells row by row (a division and a remainder per cell cost more than the rest).
    for row in range(r_lo, r_hi + 1):
        wy = y0 + (row + 0.5) * cs
        for col in range(c_lo, c_hi + 1):
            if dec[row, col] != OBSTACLE:
                continue
            wx = x0 + (col + 0.5) * cs
            got = _take_point(wx, wy, x, y, c, s, gx, gy, reach2, a2, r2, lx, ly, lr2, m)
            m += got == 0
            ahead_inside = ahead_inside or got == 1
    return m, ahead_inside


@njit(cache=True, error_model="numpy")
def _linspace_into(lo, hi, out):  # pragma: no cover - numba
    """``numpy.linspace(lo, hi, len(out))`` into ``out``, by numpy's own steps (``i * step +
    lo``, ``(i / div) * delta + lo`` when the step is 0, the last set to ``hi``): the same
    values."""
    n = out.shape[0]
    div = n - 1
    delta = hi - lo
    step = delta / div
    for i in range(n):
        out[i] = (i / div) * delta + lo if step == 0.0 else i * step + lo
    out[n - 1] = hi


@njit(cache=True, error_model="numpy")
def _window_into(v, w, dt, v_max, w_max, acc, w_acc, min_speed, vs, ws):  # pragma: no cover
    """:func:`dynamic_window` into ``vs`` and ``ws``, by its expressions."""
    dv = acc * dt
    dw = w_acc * dt
    v_lo, v_hi = max(0.0, v - dv), min(v_max, v + dv)
    w_lo = max(-w_max, w - dw)
    w_hi = min(w_max, w + dw)
    _linspace_into(v_lo, max(v_hi, v_lo), vs)
    if min_speed > 0.0 and v_lo == 0.0:
        floor = min(min_speed, v_hi)
        for i in range(1, vs.shape[0]):
            vs[i] = max(vs[i], floor)
    _linspace_into(w_lo, max(w_hi, w_lo), ws)


@njit(cache=True, error_model="numpy")
def _arc_kernel(pts, dec, x0, y0, cs, x, y, th, gx, gy, arrive, vs, ws, r, cap,
                out):  # pragma: no cover - numba
    """``out[i, j]``: :func:`_arc_min` over the obstacle points for ``(vs[i],
    ws[j])``: the echo points ``pts (k, 2)`` (NaN rows skipped) and the centres of the obstacle
    cells of ``dec``, those within ``cap + r`` (m) of the robot at ``(x, y, th)`` and outside
    the arrival disc ``arrive`` (m) round the goal."""
    reach2 = (cap + r) * (cap + r)
    c, s = math.cos(th), math.sin(th)
    ny, nx = dec.shape
    r_lo = max(0, int(math.floor((y - cap - r - y0) / cs)))
    r_hi = min(ny - 1, int(math.floor((y + cap + r - y0) / cs)))
    c_lo = max(0, int(math.floor((x - cap - r - x0) / cs)))
    c_hi = min(nx - 1, int(math.floor((x + cap + r - x0) / cs)))
    n_cells = max(0, (r_hi - r_lo + 1) * (c_hi - c_lo + 1))
    lx = np.empty(pts.shape[0] + n_cells)
    ly = np.empty(pts.shape[0] + n_cells)
    m = 0
    a2 = arrive * arrive
    for k in range(pts.shape[0] + n_cells):
        if k < pts.shape[0]:
            wx, wy = pts[k, 0], pts[k, 1]
            if not (wx == wx and wy == wy):
                continue
        else:
            cell = k - pts.shape[0]
            row = r_lo + cell // (c_hi - c_lo + 1)
            col = c_lo + cell % (c_hi - c_lo + 1)
            if dec[row, col] != OBSTACLE:
                continue
            wx, wy = x0 + (col + 0.5) * cs, y0 + (row + 0.5) * cs
        dx, dy = wx - x, wy - y
        if dx * dx + dy * dy > reach2:
            continue
        if (wx - gx) * (wx - gx) + (wy - gy) * (wy - gy) < a2:
            continue
        lx[m] = c * dx + s * dy
        ly[m] = -s * dx + c * dy
        m += 1
    for i in range(vs.shape[0]):
        for j in range(ws.shape[0]):
            out[i, j] = _arc_min(lx, ly, m, vs[i], ws[j], r, cap)


def echo_beams(obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """The ranges ``(k,)`` (m, inf: no echo) and world poses ``(k, 3)`` of the beams whose echoes
    DWA reads besides the grid's obstacle cells: the last ring's, then the last laser scan's
    (none without a laser: the ring's own arrays), as Fox et al. read their last scan."""
    if len(obs.laser_ranges_m) == 0:
        return obs.ranges_m, obs.sonar_poses
    return (np.concatenate([obs.ranges_m, obs.laser_ranges_m]),
            np.concatenate([np.reshape(obs.sonar_poses, (-1, 3)), obs.laser_poses]))


def ring_echoes(obs: Observation) -> np.ndarray:
    """The echoes of :func:`echo_beams` as world points ``(k, 2)`` (NaN where a beam has
    none)."""
    ranges, poses = echo_beams(obs)
    r = np.where(np.isfinite(ranges), ranges, np.nan)
    return np.stack([poses[:, 0] + r * np.cos(poses[:, 2]),
                     poses[:, 1] + r * np.sin(poses[:, 2])], axis=1)


def _arc_numpy(px: np.ndarray, py: np.ndarray, v: float, w: float, r: float,
               cap: float) -> np.ndarray:
    """The arc length of :func:`_arc_min` for each of arrays of points, in numpy."""
    out = np.full(px.shape, cap)
    inside = (px * px + py * py <= r * r) & (px > 0.0)
    if v <= 0.0:
        return out
    k = w / v
    if abs(k) < 1e-6:
        hit = (px > 0.0) & (np.abs(py) < r)
        with np.errstate(invalid="ignore"):
            d = px - np.sqrt(r * r - py * py)
        out = np.where(hit, np.clip(d, 0.0, cap), out)
    else:
        if k < 0.0:
            py, k = -py, -k
        rr = 1.0 / k
        qx, qy = px, py - rr
        dc = np.sqrt(qx * qx + qy * qy)
        hit = np.abs(dc - rr) < r
        with np.errstate(invalid="ignore", divide="ignore"):
            cosd = (rr * rr + dc * dc - r * r) / (2.0 * rr * dc)
            delta = np.arccos(np.clip(cosd, -1.0, 1.0))
        phi = (np.arctan2(qy, qx) + 0.5 * math.pi) % (2.0 * math.pi)
        out = np.where(hit, np.clip(rr * (phi - delta), 0.0, cap), out)
    near = px * px + py * py <= r * r
    return np.where(inside, 0.0, np.where(near, cap, out))


def obstacle_points_numpy(obs: Observation, *, reach_m: float) -> np.ndarray:
    """The obstacle points :func:`_arc_kernel` uses, world frame ``(m, 2)``: echoes and the
    obstacle cells' centres within ``reach_m`` of the robot, outside the arrival disc."""
    grid = obs.grid
    pts = ring_echoes(obs)
    pts = pts[~np.isnan(pts).any(axis=1)]
    rows, cols = np.nonzero(grid.decisions() == OBSTACLE)
    cells = np.stack([grid.x_min_m + (cols + 0.5) * grid.cell_size_m,
                      grid.y_min_m + (rows + 0.5) * grid.cell_size_m], axis=1)
    allp = np.concatenate([pts, cells])
    d2 = (allp[:, 0] - obs.x_m) ** 2 + (allp[:, 1] - obs.y_m) ** 2
    g2 = (allp[:, 0] - obs.goal_xy[0]) ** 2 + (allp[:, 1] - obs.goal_xy[1]) ** 2
    return allp[(d2 <= reach_m ** 2) & (g2 >= obs.goal_tolerance_m ** 2)]


def arc_distances_numpy(obs: Observation, vs: np.ndarray, ws: np.ndarray, *, radius_m: float,
                        cap_m: float) -> np.ndarray:
    """The numpy twin of :func:`arc_distances`."""
    pts = obstacle_points_numpy(obs, reach_m=cap_m + radius_m)
    dx, dy = pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m
    c, s = math.cos(obs.heading_rad), math.sin(obs.heading_rad)
    px, py = c * dx + s * dy, -s * dx + c * dy
    out = np.full((len(vs), len(ws)), cap_m)
    for i, v in enumerate(vs):
        for j, w in enumerate(ws):
            if len(px):
                out[i, j] = min(cap_m, float(_arc_numpy(px, py, float(v), float(w), radius_m,
                                                        cap_m).min()))
    return out


def arc_distances(obs: Observation, vs: np.ndarray, ws: np.ndarray, *, radius_m: float,
                  cap_m: float) -> np.ndarray:
    """``(len(vs), len(ws))``: per velocity pair, the distance (m, at most ``cap_m``) along its
    arc before the disc of ``radius_m`` meets an echo or an obstacle cell's centre."""
    grid = obs.grid
    dec = grid.decisions()
    ranges, poses = echo_beams(obs)
    size = len(ranges) + dec.size
    lx, ly, lr2 = np.empty(size), np.empty(size), np.empty(size)
    m, ahead = _arc_points(np.asarray(ranges, dtype=np.float64),
                           np.asarray(poses, dtype=np.float64), dec,
                           float(grid.x_min_m), float(grid.y_min_m), float(grid.cell_size_m),
                           float(obs.x_m), float(obs.y_m), float(obs.heading_rad),
                           float(obs.goal_xy[0]), float(obs.goal_xy[1]),
                           float(obs.goal_tolerance_m), float(radius_m), float(cap_m),
                           lx, ly, lr2)
    out = np.empty((len(vs), len(ws)))
    _arcs_pruned(lx, ly, lr2, m, ahead, np.asarray(vs, dtype=np.float64),
                 np.asarray(ws, dtype=np.float64), float(radius_m), float(cap_m), out)
    return out


def arc_distances_plain(obs: Observation, vs: np.ndarray, ws: np.ndarray, *, radius_m: float,
                        cap_m: float) -> np.ndarray:
    """:func:`arc_distances` without the pruning: every point's arc length for every arc
    (:func:`_arc_kernel`), the reference ``tests/control/test_dwa.py`` holds the pruned
    kernel to, bit for bit."""
    grid = obs.grid
    pts = ring_echoes(obs)
    out = np.empty((len(vs), len(ws)))
    _arc_kernel(pts, grid.decisions(), float(grid.x_min_m), float(grid.y_min_m),
                float(grid.cell_size_m), float(obs.x_m), float(obs.y_m), float(obs.heading_rad),
                float(obs.goal_xy[0]), float(obs.goal_xy[1]), float(obs.goal_tolerance_m),
                np.asarray(vs, dtype=np.float64), np.asarray(ws, dtype=np.float64),
                float(radius_m), float(cap_m), out)
    return out


@njit(cache=True, error_model="numpy")
def _choose_kernel(dist, vs, ws, x, y, th, gx, gy, t, v_max, vb, wb, alpha, beta, gamma, cap,
                   smooth, g):  # pragma: no cover - numba
    """The objective into ``g (len(vs), len(ws))`` (``-inf`` where inadmissible) and the index
    ``(i, j)`` of its maximum (the first), or ``(-1, -1)`` when no velocity is admissible: the
    loops of :func:`choose_numpy`, in its order of operations."""
    nv, nw = dist.shape
    head = np.empty((nv, nw))
    top_h, top_c, top_v = 0.0, 0.0, 0.0
    c, s = math.cos(th), math.sin(th)
    # The turn's factors by turn rate, once for all speeds (the same values as per pair).
    fwds, sides = np.empty(nw), np.empty(nw)
    for j in range(nw):
        wt = ws[j] * t
        if abs(wt) < 1e-9:
            fwds[j], sides[j] = 1.0, 0.0
        else:
            fwds[j], sides[j] = math.sin(wt) / wt, (1.0 - math.cos(wt)) / wt
    for i in range(nv):
        top_v = max(top_v, vs[i] / v_max)
        for j in range(nw):
            ax, ay = vs[i] * t * fwds[j], vs[i] * t * sides[j]
            x1, y1 = x + c * ax - s * ay, y + s * ax + c * ay
            err = mod_turn(math.atan2(gy - y1, gx - x1) - (th + ws[j] * t) + math.pi)
            h = 1.0 - abs(err - math.pi) / math.pi
            head[i, j] = h
            top_h = max(top_h, h)
            top_c = max(top_c, dist[i, j] / cap)
    for i in range(nv):
        for j in range(nw):
            h = head[i, j] / top_h if top_h > 0.0 else head[i, j]
            cl = dist[i, j] / cap
            cl = cl / top_c if top_c > 0.0 else cl
            ve = vs[i] / v_max
            ve = ve / top_v if top_v > 0.0 else ve
            g[i, j] = alpha * h + beta * cl + gamma * ve
    if smooth:
        tmp = np.empty((nv, nw))
        for i in range(nv):
            for j in range(nw):
                a, b = g[max(i - 1, 0), j], g[min(i + 1, nv - 1), j]
                tmp[i, j] = (a + 2.0 * g[i, j] + b) / 4.0
        for i in range(nv):
            for j in range(nw):
                a, b = tmp[i, max(j - 1, 0)], tmp[i, min(j + 1, nw - 1)]
                g[i, j] = (a + 2.0 * tmp[i, j] + b) / 4.0
    bi, bj = -1, -1
    best = -np.inf
    for i in range(nv):
        for j in range(nw):
            ok = (vs[i] <= math.sqrt(2.0 * dist[i, j] * vb) + 1e-12) and (
                abs(ws[j]) <= math.sqrt(2.0 * dist[i, j] * wb) + 1e-12)
            if not ok:
                g[i, j] = -np.inf
            elif bi < 0 or g[i, j] > best:
                bi, bj, best = i, j, g[i, j]
    return bi, bj


def _smooth(g: np.ndarray) -> np.ndarray:
    """σ: a [1, 2, 1] / 4 kernel along each axis, the edges repeated."""
    p = np.pad(g, 1, mode="edge")
    g = (p[:-2, :] + 2.0 * p[1:-1, :] + p[2:, :]) / 4.0
    return (g[:, :-2] + 2.0 * g[:, 1:-1] + g[:, 2:]) / 4.0


def _normalised(a: np.ndarray) -> np.ndarray:
    top = float(a.max())
    return a / top if top > 0.0 else a


def choose_numpy(obs: Observation, p: DWAParams, dist: np.ndarray, vs: np.ndarray,
                 ws: np.ndarray) -> tuple[np.ndarray, int, int]:
    """The numpy twin of :func:`_choose_kernel`: the objective (``-inf`` where inadmissible)
    and the index of its maximum, ``(-1, -1)`` when no velocity is admissible."""
    vb = obs.max_accel_mps2 * p.brake_fraction
    wb = obs.max_turn_accel_radps2 * p.brake_fraction
    admissible = ((vs[:, None] <= np.sqrt(2.0 * dist * vb) + 1e-12)
                  & (np.abs(ws)[None, :] <= np.sqrt(2.0 * dist * wb) + 1e-12))
    gx, gy = obs.goal_xy
    t = obs.dt_s
    # The pose after the interval on each arc (exact for a differential drive).
    wt = ws * t
    small = np.abs(wt) < 1e-9
    safe = np.where(small, 1.0, wt)
    fwd = np.where(small, 1.0, np.sin(safe) / safe)
    side = np.where(small, 0.0, (1.0 - np.cos(safe)) / safe)
    c, s = math.cos(obs.heading_rad), math.sin(obs.heading_rad)
    ax = vs[:, None] * t * fwd[None, :]
    ay = vs[:, None] * t * side[None, :]
    x1 = obs.x_m + c * ax - s * ay
    y1 = obs.y_m + s * ax + c * ay
    th1 = obs.heading_rad + ws[None, :] * t
    err = (np.arctan2(gy - y1, gx - x1) - th1 + math.pi) % (2.0 * math.pi)
    heading = 1.0 - np.abs(err - math.pi) / math.pi
    velocity = np.broadcast_to(vs[:, None] / obs.max_speed_mps, dist.shape)
    g = (p.alpha * _normalised(heading) + p.beta * _normalised(dist / p.horizon_m)
         + p.gamma * _normalised(velocity))
    if p.smooth:
        g = _smooth(g)
    g = np.where(admissible, g, -np.inf)
    if not admissible.any():
        return g, -1, -1
    i, j = np.unravel_index(int(np.argmax(g)), g.shape)
    return g, int(i), int(j)


def dynamic_window(obs: Observation, p: DWAParams) -> tuple[np.ndarray, np.ndarray]:
    """The lattice of the dynamic window: forward speeds (m/s) and turn rates (rad/s) reachable
    within ``dt_s`` from the drive's present velocity, within its limits."""
    dv = obs.max_accel_mps2 * obs.dt_s
    dw = obs.max_turn_accel_radps2 * obs.dt_s
    v_lo, v_hi = max(0.0, obs.v_mps - dv), min(obs.max_speed_mps, obs.v_mps + dv)
    w_lo = max(-obs.max_turn_rate_radps, obs.omega_radps - dw)
    w_hi = min(obs.max_turn_rate_radps, obs.omega_radps + dw)
    vs = np.linspace(v_lo, max(v_hi, v_lo), p.v_samples)
    if p.min_speed_mps > 0.0 and v_lo == 0.0:
        vs[1:] = np.maximum(vs[1:], min(p.min_speed_mps, v_hi))
    ws = np.linspace(w_lo, max(w_hi, w_lo), p.w_samples)
    return vs, ws


#: The order of the constants :func:`_dwa_step` takes in one array (``DWA._consts``).
_CONSTS = ("min_speed_mps", "radius_m", "horizon_m", "brake_fraction", "alpha", "beta", "gamma",
           "smooth")


@njit(cache=True, error_model="numpy")
def _dwa_step(ranges, poses, dec, x0, y0, cs, x, y, th, gx, gy, arrive, v, w, dt, v_max,
              w_max, acc, w_acc, k, vs, ws, dist, g):  # pragma: no cover - numba
    """One DWA step in one call: the window (:func:`_window_into`) into ``vs``, ``ws``, the
    arcs' distances (:func:`_arc_points`, :func:`_arcs_pruned`) into ``dist``, the objective
    (:func:`_choose_kernel`) into ``g``: ``(i, j, forward)``, the chosen index and whether a
    forward velocity (a row past the first) is admissible. What :func:`dynamic_window`,
    :func:`arc_distances` and :func:`_choose_kernel` give, bit for bit, without the Python
    between them (which cost as much as the arcs). ``k``: the constants in the order of
    :data:`_CONSTS` (one array: each argument costs the call)."""
    min_speed, r, cap, brake, alpha, beta, gamma = k[0], k[1], k[2], k[3], k[4], k[5], k[6]
    smooth = k[7] != 0.0
    _window_into(v, w, dt, v_max, w_max, acc, w_acc, min_speed, vs, ws)
    ny, nx = dec.shape
    span = int(math.ceil((cap + r) / cs)) * 2 + 2
    size = ranges.shape[0] + min(ny, span) * min(nx, span)
    lx = np.empty(size)
    ly = np.empty(size)
    lr2 = np.empty(size)
    m, ahead = _arc_points(ranges, poses, dec, x0, y0, cs, x, y, th, gx, gy, arrive, r, cap,
                           lx, ly, lr2)
    _arcs_pruned(lx, ly, lr2, m, ahead, vs, ws, r, cap, dist)
    bi, bj = _choose_kernel(dist, vs, ws, x, y, th, gx, gy, dt, v_max, acc * brake,
                            w_acc * brake, alpha, beta, gamma, cap, smooth, g)
    forward = False
    for i in range(1, g.shape[0]):
        for j in range(g.shape[1]):
            forward = forward or (g[i, j] > -np.inf)
    return bi, bj, forward


class DWA:
    """The Dynamic Window Approach (see the module's text for the steps and their sources)."""

    name = "dwa"
    params_class = DWAParams

    def __init__(self, **params: float) -> None:
        self.p = DWAParams(**params)
        self.turning = 0.0  # the side of a turn on the spot under way (+1 left, -1 right)
        p = self.p
        # The step's arrays, made once: the window, the arcs' distances, the objective.
        self._vs, self._ws = np.empty(p.v_samples), np.empty(p.w_samples)
        self._dist = np.empty((p.v_samples, p.w_samples))
        self._g = np.empty((p.v_samples, p.w_samples))
        values = {"radius_m": robot_radius_m(p), "smooth": 1.0 if p.smooth else 0.0}
        self._consts = np.array([float(values[f] if f in values else getattr(p, f))
                                 for f in _CONSTS])

    def __call__(self, obs: Observation) -> Command:
        grid = obs.grid
        vs, ws = self._vs, self._ws
        ranges, poses = echo_beams(obs)
        i, j, forward = _dwa_step(
            ranges, poses, grid.decisions(), float(grid.x_min_m),
            float(grid.y_min_m), float(grid.cell_size_m), float(obs.x_m), float(obs.y_m),
            float(obs.heading_rad), float(obs.goal_xy[0]), float(obs.goal_xy[1]),
            float(obs.goal_tolerance_m), float(obs.v_mps), float(obs.omega_radps),
            float(obs.dt_s), float(obs.max_speed_mps), float(obs.max_turn_rate_radps),
            float(obs.max_accel_mps2), float(obs.max_turn_accel_radps2), self._consts, vs, ws,
            self._dist, self._g)
        if i < 0:
            # No velocity lets the robot stop in time: brake as hard as the window allows.
            self.turning = 0.0
            return Command(float(vs[0]), 0.0)
        v, w = float(vs[i]), float(ws[j])
        if v <= 0.0 and not forward:
            # Only standing or turning on the spot is admissible (an obstacle ahead inside the
            # disc): the objective's heading term would hold the robot facing it for good. Turn
            # on the spot, the way with more room by the ring, until a forward arc opens
            # (move_base's rotate recovery).
            if self.turning == 0.0:
                self.turning = _roomier_side(obs)
            return Command(0.0, self.turning * obs.max_turn_rate_radps)
        self.turning = 0.0
        dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
        return Command(min(v, max(dist_goal, 0.05)), w)


def _roomier_side(obs: Observation) -> float:
    """+1 (left) or -1 (right): the side whose beams (:func:`echo_beams`) see farther, no echo
    and anything farther counted as 5 m."""
    ranges, poses = echo_beams(obs)
    rel = (poses[:, 2] - obs.heading_rad + math.pi) % (2.0 * math.pi) - math.pi
    r = np.minimum(ranges, pioneer.SONAR_MAX_RANGE_M)
    left = float(r[(rel > 0.1) & (rel < math.pi - 0.1)].sum())
    right = float(r[(rel < -0.1) & (rel > -math.pi + 0.1)].sum())
    return 1.0 if left >= right else -1.0
