"""Moving obstacles as pure functions of time: where each mover is, and which way it faces.

A world's ``movers`` (:class:`robosim.world.schema.Mover`) become :class:`Motion` objects: a
polyline of waypoints (metres) with the time each is reached, over one period of the motion.
``path`` runs its waypoints; ``polynomial`` runs ``samples`` points of its curve evenly spaced in
x; ``pingpong`` runs them forth and back, ``loop`` on from the last to the first; each leg at its
speed (one for all legs, or one per leg). ``wander`` is a random walk: straight legs at its speed
to points drawn uniformly in its region by ``numpy.random.default_rng([seed, 1, index])``, a
generator of its own (the simulation's, which the sonars draw from, is never touched), with as
many legs as the run's time limit needs (at most :data:`MAX_WANDER_LEGS`, then it repeats).
Positions are linear between waypoints; the heading is that of the current leg (radians, CCW
from +x): a box mover's length lies along it.

:func:`mover_states` gives every mover's ``(x, y, heading)`` at a time; :class:`MotionTable`
the same in one compiled call (what a run asks a few times per step), with its numpy twin
:func:`table_states_numpy`; :func:`mover_capsules` their outlines as capsules (a disc one
capsule ``a == b``, a box its four sides), what the sonars and the truth see; :func:`mover_mask`
rasterises them on a grid.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robosim._jit import njit
from robosim.geometry import Capsules
from robosim.world.schema import Mover, World

#: Legs of a wander drawn at a time, until its legs outlast the time asked for.
_WANDER_CHUNK = 64
#: At most this many legs of a wander (a tiny region walked fast for a long time would need
#: more): past them, the walk returns to its first point and repeats.
MAX_WANDER_LEGS = 100_000


@dataclass(frozen=True)
class Motion:
    """One mover's motion over one period: ``points (k, 2)`` m, ``times (k,)`` s (from 0, the
    last the period), ``phase_s``; ``periodic``: after the period it starts again (a wander's
    legs are not periodic: its times reach past the run's time limit, and it stops at the last
    point)."""

    points: np.ndarray
    times: np.ndarray
    phase_s: float
    periodic: bool

    def __post_init__(self) -> None:
        # Plain floats for state_at: a run asks for every mover's state a few times per
        # sub-step, and numpy's per-call cost on arrays this small is most of the step.
        d = np.diff(self.points, axis=0)
        object.__setattr__(self, "_t", self.times.tolist())
        object.__setattr__(self, "_p", self.points.tolist())
        object.__setattr__(self, "_h", np.arctan2(d[:, 1], d[:, 0]).tolist())

    def state_at(self, t_s: float) -> tuple[float, float, float]:
        """(x m, y m, heading rad) at time ``t_s`` (s): :func:`states_at` for one time, in
        plain floats."""
        times: list[float] = self._t  # type: ignore[attr-defined]
        period = times[-1]
        t = t_s + self.phase_s
        if self.periodic:
            t = t % period
        t = min(max(t, 0.0), period)
        k = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
        t0, t1 = times[k], times[k + 1]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        (x0, y0), (x1, y1) = self._p[k], self._p[k + 1]  # type: ignore[attr-defined]
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0), self._h[k]  # type: ignore[attr-defined]


def states_at(m: Motion, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(n, 2)`` (m) and headings ``(n,)`` (rad) of motion ``m`` at times ``t_s``
    (s, any shape flattened), vectorised."""
    t = np.asarray(t_s, dtype=np.float64).reshape(-1) + m.phase_s
    period = m.times[-1]
    if m.periodic:
        t = np.mod(t, period)
    t = np.clip(t, 0.0, period)
    # The leg each time falls in: the last whose start is <= t (the final time in the last leg).
    k = np.clip(np.searchsorted(m.times, t, side="right") - 1, 0, len(m.times) - 2)
    t0, t1 = m.times[k], m.times[k + 1]
    f = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    p0, p1 = m.points[k], m.points[k + 1]
    xy = p0 + f[:, None] * (p1 - p0)
    d = p1 - p0
    return xy, np.arctan2(d[:, 1], d[:, 0])


def _timed(points: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """Times (s) at each of ``points`` (k, 2) from 0, leg i run at ``speeds[i]`` m/s."""
    legs = np.hypot(*np.diff(points, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(legs / speeds)])


def waypoints(spec: Mover) -> np.ndarray:
    """The waypoints (k, 2), metres, of a ``path`` or ``polynomial`` mover, before its mode."""
    if spec.path is not None:
        return np.asarray(spec.path, dtype=np.float64).reshape(-1, 2)
    poly = spec.polynomial
    assert poly is not None
    x = np.linspace(poly.x[0], poly.x[1], poly.samples)
    return np.column_stack([x, np.polyval(np.asarray(poly.coeffs, dtype=np.float64), x)])


def _wander_points(spec: Mover, *, seed: int, index: int, until_s: float) -> np.ndarray:
    w = spec.wander
    assert w is not None
    x0, y0, x1, y1 = w.region
    rng = np.random.default_rng([seed, 1, index])
    pts = [rng.uniform((x0, y0), (x1, y1))]
    t = 0.0
    while t <= until_s and len(pts) <= MAX_WANDER_LEGS:
        chunk = rng.uniform((x0, y0), (x1, y1), size=(_WANDER_CHUNK, 2))
        t += float(np.hypot(*np.diff(np.vstack([pts[-1], chunk]), axis=0).T).sum()) / w.speed
        pts.extend(chunk)
    return np.asarray(pts)


def motion(spec: Mover, *, seed: int, index: int, until_s: float) -> Motion:
    """The :class:`Motion` of mover ``spec``, the ``index``-th of a world whose run has seed
    ``seed`` and lasts at most ``until_s`` seconds (a wander draws legs to outlast it)."""
    if spec.wander is not None:
        pts = _wander_points(spec, seed=seed, index=index, until_s=until_s)
        times = _timed(pts, np.full(len(pts) - 1, spec.wander.speed))
        if times[-1] > until_s:
            return Motion(pts, times, 0.0, periodic=False)
        pts = np.vstack([pts, pts[:1]])  # too many legs: back to the start, and again
        return Motion(pts, _timed(pts, np.full(len(pts) - 1, spec.wander.speed)), 0.0,
                      periodic=True)
    pts = waypoints(spec)
    assert spec.speed is not None
    loop = spec.mode == "loop"
    legs = len(pts) if loop else len(pts) - 1
    given = np.broadcast_to(np.asarray(spec.speed, dtype=np.float64), (legs,))
    if not loop:
        pts = np.vstack([pts, pts[-2::-1]])
        speeds = np.concatenate([given, given[::-1]])
    else:
        pts = np.vstack([pts, pts[:1]])
        speeds = given
    times = _timed(pts, speeds)
    if times[-1] <= 0.0:  # every waypoint the same: a mover that stands still
        times = np.arange(len(pts), dtype=np.float64)
    return Motion(pts, times, float(spec.phase or 0.0), periodic=True)


def world_motions(world: World) -> list[Motion]:
    """The motions of ``world``'s movers, in order (empty for a world without)."""
    until = world.limits.max_time + 1.0
    return [motion(m, seed=world.seed, index=i, until_s=until)
            for i, m in enumerate(world.movers)]


def mover_states(motions: Sequence[Motion], t_s: float) -> np.ndarray:
    """Every mover's ``(x m, y m, heading rad)`` at ``t_s`` seconds, ``(m, 3)``."""
    return np.array([m.state_at(t_s) for m in motions], dtype=np.float64).reshape(-1, 3)


@dataclass(frozen=True)
class MotionTable:
    """Every mover's motion in flat arrays, what the compiled states take: mover ``i``'s
    waypoints are rows ``starts[i]:starts[i + 1]`` of ``times`` (s) and ``points`` (m); the
    ``heading`` (rad) of a row is that of the leg it starts (the last row of a mover: 0, never
    read); ``phase_s (m,)``, ``periodic (m,)`` as in :class:`Motion`."""

    starts: np.ndarray
    times: np.ndarray
    points: np.ndarray
    heading: np.ndarray
    phase_s: np.ndarray
    periodic: np.ndarray

    @staticmethod
    def of(motions: Sequence[Motion]) -> MotionTable:
        counts = [len(m.times) for m in motions]
        cat = np.concatenate
        return MotionTable(
            starts=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            times=cat([m.times for m in motions]) if motions else np.zeros(0),
            points=cat([m.points for m in motions]) if motions else np.zeros((0, 2)),
            # The legs' headings as Motion computes them (the same floats), one row more each.
            heading=np.array([h for m in motions for h in [*m._h, 0.0]],  # type: ignore[attr-defined]
                             dtype=np.float64),
            phase_s=np.array([m.phase_s for m in motions], dtype=np.float64),
            periodic=np.array([m.periodic for m in motions], dtype=np.bool_))

    def __len__(self) -> int:
        return len(self.phase_s)

    def states(self, t_s: float, out: np.ndarray | None = None) -> np.ndarray:
        """Every mover's ``(x m, y m, heading rad)`` at ``t_s`` seconds, ``(m, 3)`` (into
        ``out`` when given): :func:`mover_states`' floats, bit for bit, in one compiled call."""
        if out is None:
            out = np.empty((len(self.phase_s), 3))
        _table_states(float(t_s), self.starts, self.times, self.points, self.heading,
                      self.phase_s, self.periodic, out)
        return out


@njit(cache=True)
def _table_states(t_s, starts, times, points, heading, phase_s, periodic, out):
    """The compiled body of :meth:`MotionTable.states`: :meth:`Motion.state_at`'s arithmetic,
    comparison for comparison (Python's float ``%``, ``max`` / ``min`` and ``bisect_right``
    as CPython does them), for every mover, into ``out (m, 3)``."""
    for i in range(phase_s.shape[0]):
        lo = starts[i]
        n = starts[i + 1] - lo
        period = times[lo + n - 1]
        t = t_s + phase_s[i]
        if periodic[i]:
            t = t % period
        if 0.0 > t:  # max(t, 0.0): the first argument unless the second is greater
            t = 0.0
        if period < t:  # min(t, period)
            t = period
        a, b = 0, n  # bisect_right over the mover's times
        while a < b:
            mid = (a + b) // 2
            if t < times[lo + mid]:
                b = mid
            else:
                a = mid + 1
        k = min(max(a - 1, 0), n - 2)
        t0, t1 = times[lo + k], times[lo + k + 1]
        f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        x0, y0 = points[lo + k, 0], points[lo + k, 1]
        x1, y1 = points[lo + k + 1, 0], points[lo + k + 1, 1]
        out[i, 0] = x0 + f * (x1 - x0)
        out[i, 1] = y0 + f * (y1 - y0)
        out[i, 2] = heading[lo + k]


def table_states_numpy(table: MotionTable, t_s: float) -> np.ndarray:
    """:meth:`MotionTable.states` in plain numpy (the compiled kernel's twin), ``(m, 3)``."""
    m = len(table)
    lo, hi = table.starts[:-1], table.starts[1:]
    period = table.times[hi - 1]
    t = np.full(m, float(t_s)) + table.phase_s
    t = np.where(table.periodic, np.mod(t, period), t)
    t = np.where(0.0 > t, 0.0, t)  # as max(t, 0.0) and min(t, period) choose, signed zeros too
    t = np.where(period < t, period, t)
    a = np.array([np.searchsorted(table.times[lo[i]:hi[i]], t[i], side="right")
                  for i in range(m)], dtype=np.int64).reshape(m)
    k = lo + np.minimum(np.maximum(a - 1, 0), hi - lo - 2)
    t0, t1 = table.times[k], table.times[k + 1]
    f = np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    p0, p1 = table.points[k], table.points[k + 1]
    xy = p0 + f[:, None] * (p1 - p0)
    return np.column_stack([xy, table.heading[k]]).reshape(m, 3)


@dataclass(frozen=True)
class Shapes:
    """The movers' shapes: ``radius (m,)`` m (NaN for a box), ``box (m, 2)`` length and width, m
    (NaN for a disc)."""

    radius: np.ndarray
    box: np.ndarray

    @staticmethod
    def of(world: World) -> Shapes:
        r = np.array([m.radius if m.radius is not None else math.nan for m in world.movers],
                     dtype=np.float64)
        b = np.array([m.box if m.box is not None else (math.nan, math.nan)
                      for m in world.movers], dtype=np.float64).reshape(-1, 2)
        return Shapes(r, b)

    def __len__(self) -> int:
        return len(self.radius)

    def reach_m(self) -> np.ndarray:
        """Each mover's farthest point from its centre (m)."""
        return np.where(np.isnan(self.radius), 0.5 * np.hypot(self.box[:, 0], self.box[:, 1]),
                        self.radius)


def box_corners(states: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Corners ``(m, 4, 2)`` (m, counter-clockwise) of boxes ``box (m, 2)`` (length along the
    heading, width) placed at ``states (m, 3)``."""
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    hl, hw = box[:, 0] / 2, box[:, 1] / 2
    local = np.stack([np.stack([hl, -hw], -1), np.stack([hl, hw], -1),
                      np.stack([-hl, hw], -1), np.stack([-hl, -hw], -1)], axis=1)
    x = states[:, None, 0] + local[..., 0] * c[:, None] - local[..., 1] * s[:, None]
    y = states[:, None, 1] + local[..., 0] * s[:, None] + local[..., 1] * c[:, None]
    return np.stack([x, y], axis=-1)


def mover_capsules(shapes: Shapes, states: np.ndarray) -> Capsules:
    """The movers at ``states (m, 3)`` as capsules: a disc one capsule with ``a == b`` and its
    radius; a box its four sides, zero radius. Discs first, then the boxes' sides, in order."""
    disc = ~np.isnan(shapes.radius)
    a = [states[disc, :2]]
    b = [states[disc, :2]]
    r = [shapes.radius[disc]]
    if (~disc).any():
        corners = box_corners(states[~disc], shapes.box[~disc])
        a.append(corners.reshape(-1, 2))
        b.append(np.roll(corners, -1, axis=1).reshape(-1, 2))
        r.append(np.zeros(corners.shape[0] * 4))
    return Capsules(np.concatenate(a), np.concatenate(b), np.concatenate(r))


def mover_mask(shapes: Shapes, states: np.ndarray, *, shape: tuple[int, int],
               x_min_m: float, y_min_m: float, cell_m: float) -> np.ndarray:
    """``(ny, nx)`` bool: the cells whose **centre** lies inside a mover at ``states (m, 3)``
    (a disc: within its radius; a box: inside its rectangle), on the grid of ``shape`` cells
    ``cell_m`` wide from ``(x_min_m, y_min_m)`` (row along +y, col along +x). Pure; the truth
    of the changing part of a world at one time, beside :mod:`robosim.world.truth`'s walls."""
    ny, nx = shape
    out = np.zeros(shape, dtype=bool)
    reach = shapes.reach_m()
    for i in range(len(shapes)):
        x, y, th = states[i]
        r = reach[i]
        c0 = max(int(math.floor((x - r - x_min_m) / cell_m)), 0)
        c1 = min(int(math.floor((x + r - x_min_m) / cell_m)), nx - 1)
        r0 = max(int(math.floor((y - r - y_min_m) / cell_m)), 0)
        r1 = min(int(math.floor((y + r - y_min_m) / cell_m)), ny - 1)
        if c1 < c0 or r1 < r0:
            continue
        cx = x_min_m + (np.arange(c0, c1 + 1) + 0.5) * cell_m
        cy = y_min_m + (np.arange(r0, r1 + 1) + 0.5) * cell_m
        dx, dy = cx[None, :] - x, cy[:, None] - y
        if not math.isnan(shapes.radius[i]):
            inside = dx * dx + dy * dy <= shapes.radius[i] ** 2
        else:
            c, s = math.cos(th), math.sin(th)
            along, across = dx * c + dy * s, -dx * s + dy * c
            inside = (np.abs(along) <= shapes.box[i, 0] / 2) & (np.abs(across)
                                                                 <= shapes.box[i, 1] / 2)
        out[r0:r1 + 1, c0:c1 + 1] |= inside
    return out


def world_mover_mask(world: World, t_s: float, *, shape: tuple[int, int], x_min_m: float,
                     y_min_m: float, cell_m: float) -> np.ndarray:
    """:func:`mover_mask` of ``world``'s movers at ``t_s`` seconds (all False without movers)."""
    states = mover_states(world_motions(world), t_s)
    return mover_mask(Shapes.of(world), states, shape=shape, x_min_m=x_min_m, y_min_m=y_min_m,
                      cell_m=cell_m)
