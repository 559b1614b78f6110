"""Local steering, shared by the controllers: corridor checks, direction choice, the drive command.

All functions are of an :class:`~robosim.control.base.Observation` and plain arrays (world frame,
metres, radians, seconds); the controllers (:mod:`.reactive`, :mod:`.planner`) combine them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control.base import Command, Observation
from robosim.evidence.base import OBSTACLE, PAPER_CELL_M


@dataclass(frozen=True)
class SteeringParams:
    """Parameters of the local steering (defaults documented in ``docs/experiment.md``).

    ``lookahead_m``: how far ahead a candidate direction must be free of obstacle cells (a
    direction free only part of the way is used only when none is free all the way);
    ``directions``: candidate headings evenly around the robot; ``w_goal``, ``w_empty``,
    ``w_heading``: weights of progress toward the goal (cosine of the angle to it), evidence of
    emptiness along the direction (mean m_E) and keeping the current heading; ``clearance_m``:
    the gap kept on each side of the robot's body to obstacle cells and remembered echoes;
    ``slow_m``: within this distance of an echo ahead of its front the robot slows down
    linearly; ``brake_mps2``: when > 0, the robot instead drives near an echo ahead no faster
    than it can stop from, decelerating at this rate (m/s², below the drive's limit for a
    margin), short of ``clearance_m`` and of one step's travel at top speed; ``turn_gain``:
    rad/s per rad of heading error; ``step_m``: how far ahead the place the robot steers to
    lies (two of the paper's cells).
    """

    lookahead_m: float = 3.2
    directions: int = 72
    w_goal: float = 1.0
    w_empty: float = 0.5
    w_heading: float = 0.25
    clearance_m: float = 0.12
    slow_m: float = 1.0
    brake_mps2: float = 0.0
    turn_gain: float = 2.0
    step_m: float = 1.6

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v < 0 or (f.name in ("lookahead_m", "directions", "slow_m", "step_m") and v <= 0):
                raise ValueError(f"controller.params.{f.name}: must be > 0, got {v}")


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Angle wrapped to [-pi, pi)."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def sonar_free_distance(obs: Observation, directions_rad: np.ndarray) -> np.ndarray:
    """Free distance (m, from the sonar) along each world direction, from the last ring:
    the nearest echo among sonars whose beam lies within 20° of the direction; ``inf`` where no
    sonar looks that way or none echoes."""
    sonar_dirs = obs.sonar_poses[:, 2]
    off = np.abs(wrap_angle(directions_rad[:, None] - sonar_dirs[None, :]))
    near = off <= math.radians(20.0)
    ranges = np.where(near, obs.ranges_m[None, :], np.inf)
    return ranges.min(axis=1)


def echo_free_distance(obs: Observation, directions_rad: np.ndarray,
                       half_width_m: float) -> np.ndarray:
    """Distance (m, from the robot's centre) along each direction to the nearest remembered
    echo inside the corridor of half width ``half_width_m``; ``inf`` where there is none."""
    dirs = np.asarray(directions_rad, dtype=np.float64).reshape(-1)
    out = np.full(len(dirs), np.inf)
    _echo_into(obs, np.cos(dirs), np.sin(dirs), half_width_m, out)
    return out


def _points(obs: Observation) -> np.ndarray:
    """The observation's echo points as the kernels take them, ``(k, 2)`` float64."""
    pts = obs.echo_points
    if pts.dtype != np.float64 or pts.ndim != 2:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    return pts


def _echo_into(obs: Observation, c: np.ndarray, s: np.ndarray, half_width_m: float,
               out: np.ndarray) -> None:
    """:func:`echo_free_distance` for the directions of cosines ``c`` and sines ``s``, into
    ``out`` (filled with ``inf`` by the caller)."""
    pts = obs.echo_points
    if pts.dtype != np.float64 or pts.ndim != 2:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        _echo_free(float(obs.x_m), float(obs.y_m), pts, c, s, float(half_width_m), out)


@njit(cache=True)
def _echo_ahead(x, y, pts, th, half_w):  # pragma: no cover - numba
    """:func:`_echo_free` for the one direction ``th`` (rad), its cosine and sine computed
    here (libm's, as numpy's ``cos`` and ``sin`` of a float64 are): the same tests of the same
    expressions, so the same minimum. One compiled call for the drive's look ahead, in place of
    four numpy calls round the kernel that cost twice what it does."""
    c, s = math.cos(th), math.sin(th)
    best = np.inf
    for k in range(pts.shape[0]):
        dx, dy = pts[k, 0] - x, pts[k, 1] - y
        # No test for NaN (a sonar without an echo): its comparisons are False, its value inf,
        # the minimum unchanged; without the branch the loop is a sixth faster.
        along = c * dx + s * dy
        v = along if (along > 0.0) & (abs(-s * dx + c * dy) <= half_w) else np.inf
        best = min(best, v)
    return best


@njit(cache=True)
def _echo_free(x, y, pts, c, s, half_w, out):  # pragma: no cover - numba
    """The loop of :func:`echo_free_distance`, into ``out``: compiled, since the memory holds
    about 1,400 points and the planner asks for 72 directions twice a step (numpy's
    temporaries made it a quarter of the step). NaN points fail every test."""
    for k in range(pts.shape[0]):
        dx, dy = pts[k, 0] - x, pts[k, 1] - y
        if not (dx == dx and dy == dy):
            continue  # NaN: a sonar without an echo (a third of the memory, often)
        for i in range(c.shape[0]):
            along = c[i] * dx + s[i] * dy
            # Branch-free (a fifth faster): the minimum of the same values.
            v = along if (along > 0.0) & (abs(-s[i] * dx + c[i] * dy) <= half_w) else np.inf
            out[i] = min(out[i], v)


def echo_blocked(obs: Observation, directions_rad: np.ndarray, half_width_m: float,
                 reach_m: float) -> np.ndarray:
    """Per direction, whether a remembered echo lies inside the corridor of half width
    ``half_width_m`` within ``reach_m`` (m, from the robot's centre) ahead: ``(n,)`` bool,
    exactly ``echo_free_distance(obs, directions_rad, half_width_m) <= reach_m``.

    Why apart from :func:`echo_free_distance`: the checks ask only this, and only points
    within ``hypot(reach_m, half_width_m)`` of the robot can answer it; the memory holds about
    1,400 points, and testing each against 72 directions was most of the planner's choice."""
    dirs = np.asarray(directions_rad, dtype=np.float64).reshape(-1)
    out = np.zeros(len(dirs), dtype=np.bool_)
    _blocked_into(obs, np.cos(dirs), np.sin(dirs), half_width_m, reach_m, out)
    return out


def _blocked_into(obs: Observation, c: np.ndarray, s: np.ndarray, half_width_m: float,
                  reach_m: float, out: np.ndarray) -> None:
    """:func:`echo_blocked` for the directions of cosines ``c`` and sines ``s``, into ``out``
    (``False`` filled by the caller)."""
    pts = obs.echo_points
    if pts.dtype != np.float64 or pts.ndim != 2:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        _echo_within(float(obs.x_m), float(obs.y_m), pts, c, s, float(half_width_m),
                     float(reach_m), out)


@njit(cache=True)
def _echo_within(x, y, pts, c, s, half_w, reach, out):  # pragma: no cover - numba
    """The loop of :func:`echo_blocked`, into ``out``. A point in a corridor within ``reach``
    lies within ``hypot(reach, half_w)`` of the robot (along and across are its coordinates in
    the direction's frame): the others are skipped on a distance test, with a margin far above
    the rounding of along and across, and the rest tested as :func:`_echo_free` tests them
    (the same expressions), so the answer is ``_echo_free``'s, compared with ``reach``."""
    r2 = (reach * reach + half_w * half_w) * (1.0 + 1e-9) + 1e-12
    for k in range(pts.shape[0]):
        dx, dy = pts[k, 0] - x, pts[k, 1] - y
        if not dx * dx + dy * dy <= r2:
            continue  # too far to matter, or NaN (a sonar without an echo)
        for i in range(c.shape[0]):
            along = c[i] * dx + s[i] * dy
            if along > 0.0 and along <= reach and abs(-s[i] * dx + c[i] * dy) <= half_w:
                out[i] = True


@njit(cache=True, inline="always")
def _within_one(x, y, pts, c, s, half_w, reach):  # pragma: no cover - numba
    """:func:`_echo_within` for one direction (cosine ``c``, sine ``s``): whether a point lies
    in its corridor within ``reach``, by the same tests."""
    r2 = (reach * reach + half_w * half_w) * (1.0 + 1e-9) + 1e-12
    for k in range(pts.shape[0]):
        dx, dy = pts[k, 0] - x, pts[k, 1] - y
        if not dx * dx + dy * dy <= r2:
            continue
        along = c * dx + s * dy
        if along > 0.0 and along <= reach and abs(-s * dx + c * dy) <= half_w:
            return True
    return False


@functools.lru_cache(maxsize=64)
def _lateral(half_width_m: float, cell_size_m: float) -> np.ndarray:
    """The offsets (m) across a corridor at which :func:`grid_free_length` samples it: at most
    a cell apart, at least three (read-only; made once per corridor width and cell size)."""
    n = max(3, math.ceil(2 * half_width_m / cell_size_m) + 1)
    out = np.linspace(-half_width_m, half_width_m, n)
    out.setflags(write=False)
    return out


@njit(cache=True, error_model="numpy")
def _grid_free(dec, x0, y0, cs, x, y, gx, gy, c, s, length, step, lateral, arrive_m,
               out):  # pragma: no cover - numba
    """The sampling of :func:`grid_free_length`, into ``out``: per direction (cosine ``c[k]``,
    sine ``s[k]``) the points ``step, 2 step, ...`` (m) out to ``length`` (those of
    ``np.arange(step, length + 1e-9, step)``, computed as numpy does: ``step + i * step``) at
    each of the ``lateral`` offsets, walked outward and stopped at the first obstacle cell
    (a direction's whole corridor was sampled before: compiled, with the early exit, the
    reactive step's checks cost a tenth of what they did). Every coordinate is computed in
    numpy's order (``(x + c * s_i) - s * lat``), so the result is bit for bit numpy's.

    ``arrive_m`` (m): the arrival disc round the goal ``(gx, gy)``, or a negative number for
    none. A corridor whose middle enters the disc is free for its whole ``length`` (the run
    ends there), and no point inside it counts as an obstacle (see :func:`choose_direction`)."""
    arrive_r2 = arrive_m * arrive_m if arrive_m >= 0.0 else -1.0
    own_r, own_c, goal_r, goal_c, n = _free_setup(x0, y0, cs, x, y, gx, gy, length, step)
    for k in range(c.shape[0]):
        out[k] = _free_one(dec, x0, y0, cs, x, y, own_r, own_c, goal_r, goal_c, n, c[k], s[k],
                           length, step, lateral, gx, gy, arrive_r2)


@njit(cache=True, inline="always")
def _free_setup(x0, y0, cs, x, y, gx, gy, length, step):  # pragma: no cover - numba
    """The robot's and the goal's cells and the number of samples of :func:`_grid_free`."""
    own_r = math.floor((y - y0) / cs)
    own_c = math.floor((x - x0) / cs)
    goal_r = math.floor((gy - y0) / cs)
    goal_c = math.floor((gx - x0) / cs)
    n = math.ceil(((length + 1e-9) - step) / step)  # np.arange's length
    return own_r, own_c, goal_r, goal_c, n


@njit(cache=True, inline="always", error_model="numpy")
def _free_one(dec, x0, y0, cs, x, y, own_r, own_c, goal_r, goal_c, n, ck, sk, length, step,
              lateral, gx, gy, arrive_r2):  # pragma: no cover - numba
    """One direction of :func:`_grid_free` (cosine ``ck``, sine ``sk``): its free length.
    ``arrive_r2``: the square of the arrival disc's radius (m²) round the goal ``(gx, gy)``, or
    a negative number for none."""
    ny, nx = dec.shape
    first = length
    for i in range(n):
        si = step + i * step
        mx, my = x + ck * si - gx, y + sk * si - gy
        if mx * mx + my * my < arrive_r2:
            break  # the robot's centre would be in the arrival disc here: the run ends
        hit = False
        for j in range(lateral.shape[0]):
            px = x + ck * si - sk * lateral[j]
            py = y + sk * si + ck * lateral[j]
            col = math.floor((px - x0) / cs)
            row = math.floor((py - y0) / cs)
            if row < 0 or row >= ny or col < 0 or col >= nx or dec[row, col] != OBSTACLE:
                continue
            if (row == own_r and col == own_c) or (row == goal_r and col == goal_c):
                continue
            if (px - gx) * (px - gx) + (py - gy) * (py - gy) < arrive_r2:
                continue
            hit = True
            break
        if hit:
            first = si - step
            break
    return first if first >= 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def _target_blocked(dec, x0, y0, cs, x, y, gx, gy, tx, ty, dist, step, lateral, pts, half_w,
                    reach, arrive_m):  # pragma: no cover - numba
    """The corridor checks of :func:`target_done` in one compiled call: whether the corridor
    to the target ``(tx, ty)``, ``dist`` away, meets an obstacle cell before it (as
    :func:`_grid_free` samples it, with the arrival disc ``arrive_m``) or a
    remembered echo within ``reach`` (as
    :func:`_echo_within` tests it). The direction's cosine and sine are libm's (numpy's for
    float64). One call in place of two kernels and six numpy calls round them, which cost
    four times the kernels' work."""
    d = math.atan2(ty - y, tx - x)
    c, s = math.cos(d), math.sin(d)
    own_r, own_c, goal_r, goal_c, n = _free_setup(x0, y0, cs, x, y, gx, gy, dist, step)
    free = _free_one(dec, x0, y0, cs, x, y, own_r, own_c, goal_r, goal_c, n, c, s, dist, step,
                     lateral, gx, gy, arrive_m * arrive_m)
    if free < dist - 1e-9:
        return True
    return _within_one(x, y, pts, c, s, half_w, reach)


def _free_into(obs: Observation, c: np.ndarray, s: np.ndarray, length_m: float,
               half_width_m: float, out: np.ndarray, *, arrive_m: float | None = None) -> None:
    """:func:`grid_free_length` for the directions of cosines ``c`` and sines ``s``, into
    ``out``; with ``arrive_m`` (m), with the arrival disc of that radius round the goal."""
    grid = obs.grid
    cs = grid.cell_size_m
    gx, gy = obs.goal_xy
    _grid_free(grid.decisions(), float(grid.x_min_m), float(grid.y_min_m), float(cs),
               float(obs.x_m), float(obs.y_m), float(gx), float(gy), c, s, float(length_m),
               min(cs / 2.0, 0.1), _lateral(float(half_width_m), float(cs)),
               -1.0 if arrive_m is None else float(arrive_m), out)


def grid_free_length(obs: Observation, directions_rad: np.ndarray, length_m: float,
                     half_width_m: float) -> np.ndarray:
    """How far (m, up to ``length_m``) the corridor of half width ``half_width_m`` along each
    direction runs before meeting a cell decided to be an obstacle: sampled every half cell
    (at most 0.1 m) along it, at most a cell apart across it, and the distance to the last
    sample before the first obstacle cell returned. The robot's own cell is ignored: it cannot
    leave it anyway, and a coarse cell may hold a wall the robot is beside. Nor is the goal's
    cell: the goal may lie near a wall (a corner of the arena) that makes its coarse cell an
    obstacle cell, and the robot must still be able to arrive. Compiled (``_grid_free``);
    ``tests/control/test_steering_kernels.py`` holds the numpy reference it equals."""
    dirs = np.asarray(directions_rad, dtype=np.float64).reshape(-1)
    out = np.empty(len(dirs))
    _free_into(obs, np.cos(dirs), np.sin(dirs), length_m, half_width_m, out)
    return out


@njit(cache=True, inline="always")
def _pairwise_block(a, lo, n):  # pragma: no cover - numba
    """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128``: a plain loop below 8 items,
    else eight running sums over the multiples of 8, combined as a tree, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_sum(a, lo, n):  # pragma: no cover - numba
    """Sum of ``a[lo:lo + n]`` added in the order of numpy's pairwise summation (what
    ``ndarray.sum`` and ``mean`` do along a contiguous axis): blocks of up to 128 items
    (:func:`_pairwise_block`), and above that the sum of the two halves (the first a multiple
    of 8 long), so that a compiled mean equals numpy's bit for bit. numpy recurses; this walks
    the same tree with a stack, because numba's cache does not keep recursive functions
    (loaded from the cache, one jumped to address 0)."""
    if n <= 128:
        return _pairwise_block(a, lo, n)
    # Tasks (lo, n, children done?) and the partial sums, post-order: left + right.
    t_lo = np.empty(128, dtype=np.int64)
    t_n = np.empty(128, dtype=np.int64)
    t_done = np.empty(128, dtype=np.bool_)
    vals = np.empty(128)
    nt = 1
    nv = 0
    t_lo[0], t_n[0], t_done[0] = lo, n, False
    while nt > 0:
        nt -= 1
        tl, tn, td = t_lo[nt], t_n[nt], t_done[nt]
        if tn <= 128:
            vals[nv] = _pairwise_block(a, tl, tn)
            nv += 1
        elif td:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        else:
            n2 = tn // 2
            n2 -= n2 % 8
            t_lo[nt], t_n[nt], t_done[nt] = tl, tn, True
            t_lo[nt + 1], t_n[nt + 1], t_done[nt + 1] = tl + n2, tn - n2, False  # right
            t_lo[nt + 2], t_n[nt + 2], t_done[nt + 2] = tl, n2, False  # left, first
            nt += 3
    return vals[0]


@njit(cache=True, error_model="numpy")
def _mean_along(field, x0, y0, cs, x, y, c, s, length, step, out):  # pragma: no cover - numba
    """The sampling of :func:`mean_along`, into ``out``: per direction the mean of ``field`` at
    the points ``step, 2 step, ...`` (m) out to ``length`` (0 outside the grid), summed in
    numpy's pairwise order (:func:`_pairwise_sum`)."""
    ny, nx = field.shape
    n = max(0, math.ceil(((length + 1e-9) - step) / step))  # np.arange's length
    vals = np.empty(n)
    for k in range(c.shape[0]):
        for i in range(n):
            si = step + i * step
            col = math.floor((x + c[k] * si - x0) / cs)
            row = math.floor((y + s[k] * si - y0) / cs)
            if 0 <= row < ny and 0 <= col < nx:
                vals[i] = field[row, col]
            else:
                vals[i] = 0.0
        out[k] = _pairwise_sum(vals, 0, n) / n


def mean_along(obs: Observation, field: np.ndarray, directions_rad: np.ndarray,
               length_m: float) -> np.ndarray:
    """Mean of a per-cell ``field (ny, nx)`` along each direction, sampled every half cell (at
    most 0.2 m) out to ``length_m`` (0 outside the grid). Compiled (``_mean_along``);
    ``tests/control/test_steering_kernels.py`` holds the numpy reference it equals."""
    grid = obs.grid
    dirs = np.asarray(directions_rad, dtype=np.float64).reshape(-1)
    out = np.empty(len(dirs))
    _mean_along(field, float(grid.x_min_m), float(grid.y_min_m), float(grid.cell_size_m),
                float(obs.x_m), float(obs.y_m), np.cos(dirs), np.sin(dirs), float(length_m),
                min(grid.cell_size_m / 2.0, 0.2), out)
    return out


def _clip(v: float, lo: float, hi: float) -> float:
    """``float(np.clip(v, lo, hi))`` for a float ``v`` and bounds that are not NaN, without
    numpy's cost on scalars: numpy's rule, ``v`` kept unless a bound lies beyond it (so
    ``-0.0`` stays ``-0.0`` at a bound of ``0.0``), NaN kept."""
    if lo > v:
        return lo
    if hi < v:
        return hi
    return v


def _wrap(a: float) -> float:
    """:func:`wrap_angle` of a float: Python's float ``%`` follows the same rule as numpy's
    (the remainder takes the divisor's sign), so the result is the same."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def drive_toward(obs: Observation, direction_rad: float, p: SteeringParams) -> Command:
    """(v, omega) to turn onto ``direction_rad`` and advance, slowing near echoes ahead."""
    # Scalar arithmetic in place of numpy's on 1-element arrays (a tenth of the cost), rule
    # for rule the same (see _wrap and _clip): the same commands, bit for bit.
    err = _wrap(float(direction_rad - obs.heading_rad))
    omega = _clip(p.turn_gain * err, -obs.max_turn_rate_radps, obs.max_turn_rate_radps)
    ahead = _echo_ahead(float(obs.x_m), float(obs.y_m), _points(obs), float(obs.heading_rad),
                        float(pioneer.HALF_WIDTH_M + p.clearance_m)) - pioneer.FRONT_M
    gap = ahead - p.clearance_m
    if p.brake_mps2 > 0.0:
        gap -= obs.max_speed_mps * obs.dt_s  # the command holds for a step before the next
        v = min(obs.max_speed_mps, math.sqrt(2.0 * p.brake_mps2 * max(gap, 0.0)))
    else:
        v = obs.max_speed_mps * _clip(gap / max(p.slow_m, 1e-6), 0.0, 1.0)
    v *= max(0.0, math.cos(err)) ** 2
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    v = min(v, max(dist_goal, 0.05))  # arrive, do not overshoot
    return Command(v, omega)


@njit(cache=True)
def _pick(score, free, near_ok, needs):  # pragma: no cover - numba
    """The choice of :func:`choose_direction`: for the first of ``needs`` (m) that some
    direction meets (``near_ok`` and ``free >= need``), the index ``np.argmax`` gives over the
    scores of those directions (the others at ``-inf``): the first maximum, or the first NaN;
    -1 when no need is met."""
    for m in range(needs.shape[0]):
        best_i = -1
        best = 0.0
        for i in range(score.shape[0]):
            v = score[i] if (near_ok[i] and free[i] >= needs[m]) else -np.inf
            if best_i < 0:
                best_i, best = i, v
                if math.isnan(v):
                    break
            elif math.isnan(v):
                best_i = i
                break
            elif v > best:
                best_i, best = i, v
        ok = False
        for i in range(score.shape[0]):
            if near_ok[i] and free[i] >= needs[m]:
                ok = True
                break
        if ok:
            return best_i
    return -1


def choose_direction(obs: Observation, score: np.ndarray, dirs: np.ndarray,
                     p: SteeringParams) -> float | None:
    """The best-scoring direction among those whose corridor (the robot's width plus the
    clearance on each side) is free of obstacle cells for the whole look-ahead — or, when there
    is none, for half of it, then for a quarter of it up to one paper cell (0.8 m) — and free
    of remembered echoes just ahead of the robot's front. ``None`` when every direction is
    blocked.

    All of it is geometry in metres, the same at every cell size. Near the goal a corridor
    need not be free beyond it, nor beyond the arrival disc (``goal_tolerance_m`` round the
    goal): a corridor whose middle enters the disc is free for the whole look-ahead, since the
    run ends there, and obstacle cells inside the disc do not count. The goal lies where the
    robot may be at the end, beside a wall perhaps (a corner of the arena): on fine cells the
    bands of obstacle cells a sonar lays before a wall cover that corner, and the robot must
    still be able to arrive. (The goal's own cell is passed over too; on the paper's cells it
    holds the disc.)"""
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    dirs = np.asarray(dirs, dtype=np.float64)
    c, s = np.cos(dirs), np.sin(dirs)
    free = np.empty(len(dirs))
    _free_into(obs, c, s, p.lookahead_m, half_w, free, arrive_m=obs.goal_tolerance_m)
    near = np.zeros(len(dirs), dtype=np.bool_)
    _blocked_into(obs, c, s, half_w, pioneer.FRONT_M + p.clearance_m + 0.1, near)
    near_ok = ~near
    # Near the goal, no direction needs to be free beyond it.
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    needs = np.array([min(need, dist_goal) - 1e-9 for need in
                      (p.lookahead_m, p.lookahead_m / 2,
                       min(PAPER_CELL_M, p.lookahead_m / 4))])
    best = _pick(np.asarray(score, dtype=np.float64), free, near_ok, needs)
    return None if best < 0 else float(dirs[best])


def keep_direction(obs: Observation, last_choice: float | None) -> float:
    """The direction the ``w_heading`` term favours: the one chosen last step (a commitment
    that stops the choice flipping between two near-equal directions while the robot turns),
    or the current heading at first."""
    return obs.heading_rad if last_choice is None else last_choice


def target_along(obs: Observation, direction_rad: float, p: SteeringParams) -> tuple[float, float]:
    """The place ``step_m`` ahead along a direction (or the goal, if nearer and that way)."""
    gx, gy = obs.goal_xy
    dist_goal = math.hypot(gx - obs.x_m, gy - obs.y_m)
    goal_dir = math.atan2(gy - obs.y_m, gx - obs.x_m)
    if dist_goal <= p.step_m and abs(float(wrap_angle(direction_rad - goal_dir))) < 0.2:
        return (gx, gy)
    return (obs.x_m + p.step_m * math.cos(direction_rad),
            obs.y_m + p.step_m * math.sin(direction_rad))


def target_done(obs: Observation, target: tuple[float, float], since_s: float,
                p: SteeringParams) -> bool:
    """Whether to choose a new target: this one is reached (within a third of a step), blocked
    (an obstacle cell or a near echo on the way; the arrival disc as in
    :func:`choose_direction`), or has been chased for too long."""
    tx, ty = target
    dist = math.hypot(tx - obs.x_m, ty - obs.y_m)
    if dist < p.step_m / 3:
        return True
    if obs.time_s - since_s > 2.0 * p.step_m / obs.max_speed_mps + 3.0:
        return True
    grid = obs.grid
    cs = grid.cell_size_m
    gx, gy = obs.goal_xy
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    return bool(_target_blocked(
        grid.decisions(), float(grid.x_min_m), float(grid.y_min_m), float(cs), float(obs.x_m),
        float(obs.y_m), float(gx), float(gy), float(tx), float(ty), dist, min(cs / 2.0, 0.1),
        _lateral(float(half_w), float(cs)), _points(obs), float(half_w),
        float(pioneer.FRONT_M + p.clearance_m + 0.1), float(obs.goal_tolerance_m)))


def candidate_directions(p: SteeringParams) -> np.ndarray:
    return np.linspace(-math.pi, math.pi, p.directions, endpoint=False)


def escape_turn(obs: Observation) -> Command:
    """Turn in place toward the side with more room (every direction is blocked)."""
    left = sonar_free_distance(obs, np.array([obs.heading_rad + math.pi / 2]))[0]
    right = sonar_free_distance(obs, np.array([obs.heading_rad - math.pi / 2]))[0]
    sign = 1.0 if left >= right else -1.0
    return Command(0.0, sign * 0.5 * obs.max_turn_rate_radps)
