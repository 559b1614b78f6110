"""The planner's turn guard (``turn_guard_m`` > 0): a turn on the spot checked against the
remembered echoes before it is commanded.

Why: the Pioneer's body is an octagon whose rear corners lie 0.256 m from the centre of rotation
and its sides 0.19 m; a robot squeezed along a wall (``squeeze_m``) and then turned on the spot
swings a corner into that wall. The check integrates the drive from its observed velocity under
the command for one step, then braked to rest within the acceleration limits (the robot can
always do that much), and measures the footprint's distance to the echoes along the way. A turn
that would bring the body nearer than ``turn_guard_m`` (or nearer than it already is, when it
is that near) is replaced by the first of a few others that does not: the same turn with a creep
forward or backward (the speed one step's acceleration gives), a creep without the turn, a stop.

Where the ring is blind the echoes say nothing of the gap: a sonar reports an echo nearer than
its minimum range (0.1 m) as that range, and the Pioneer's side sonars sit 0.054 m inside the
body's side, so a wall anywhere from touching to 0.046 m beside it leaves its echo 0.046 m
beyond the side. Squeezed along a wall 5° askew, the creeps the echoes allow (forward, back,
forward twice) drifted the front corner 0.03 m into it over 45 s (deep maze problem 55) with
the echoes 0.043-0.045 m off all along. So while a reading lies at the minimum range, the
body's outline near that sonar (within twice the minimum range of it: the hidden surface lies
within the minimum range of the sonar, the body's points within the minimum range of that
surface are the ones whose gap the ring cannot tell) may only sweep where the body has been
(:class:`BodyTrail`, the poses it passed through), and a command that would take it elsewhere
is replaced as above.
"""

from __future__ import annotations

import math
from collections import deque
from functools import cache

import numpy as np

from robosim import pioneer
from robosim.control.base import Command, Observation

#: A command counts as a turn on the spot below this forward speed, as a fraction of the top
#: speed (``drive_toward`` scales the speed by the squared cosine of the heading error: a
#: quarter of it past 60°).
TURN_SPEED_FRACTION = 0.25
#: A reading at most this far above the sonar's minimum range (m; ``pioneer.SONAR_MIN_RANGE_M``,
#: 0.1 m) is a clamped one: the surface is somewhere nearer.
CLAMP_TOL_M = 1e-6
#: The trail keeps a pose unless one is kept within this distance (m) and angle (rad) of it,
#: and at most this many of them.
TRAIL_STEP_M = 0.002
TRAIL_STEP_RAD = math.radians(0.5)
TRAIL_LEN = 4000
#: A point of the outline counts as where the body has been within this distance (m) of a past
#: footprint: what the trail's lattice moves a footprint's corner by (1.4 mm of position and
#: 0.25° of heading at 0.28 m), a third of a creep's step (0.01 m).
COVER_TOL_M = 0.003
#: :func:`uncovered` reads every this many of the sweep's poses (tenths of a step) and the last.
SWEEP_EVERY = 5


def _footprint_distance(pts_robot: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points in the robot frame, ``(..., 2)``, to the footprint
    (:data:`robosim.pioneer.FOOTPRINT_M`, convex, counter-clockwise): negative inside."""
    a = np.asarray(pioneer.FOOTPRINT_M)
    b = np.roll(a, -1, axis=0)
    e = b - a  # (8, 2) the edges
    rel = pts_robot[..., None, :] - a  # (..., 8, 2)
    t = np.clip((rel * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    d = np.hypot(rel[..., 0] - t * e[:, 0], rel[..., 1] - t * e[:, 1]).min(-1)
    cross = e[:, 0] * rel[..., 1] - e[:, 1] * rel[..., 0]
    inside = (cross >= 0.0).all(-1)
    return np.where(inside, -d, d)


@cache
def _outline(step_m: float = 0.02) -> np.ndarray:
    """Points along the footprint's outline, robot frame ``(k, 2)``, at most ``step_m`` apart."""
    a = np.asarray(pioneer.FOOTPRINT_M)
    b = np.roll(a, -1, axis=0)
    out = []
    for p, q in zip(a, b, strict=True):
        n = max(1, math.ceil(float(np.hypot(*(q - p))) / step_m))
        t = np.arange(n)[:, None] / n
        out.append(p + t * (q - p))
    return np.concatenate(out)


class BodyTrail:
    """The poses (x m, y m, heading rad) the body has passed through: the ground it swept is
    free, whatever the ring can tell of it."""

    def __init__(self) -> None:
        self._poses: deque[tuple[float, float, float]] = deque(maxlen=TRAIL_LEN)
        self._seen: set[tuple[int, int, int]] = set()
        #: The way (+1 forward, -1 back) the guard's last straight creep went.
        self.creep_sign = -1.0

    def add(self, x_m: float, y_m: float, heading_rad: float) -> None:
        """Keep the pose unless one within :data:`TRAIL_STEP_M` and :data:`TRAIL_STEP_RAD` of
        it (on their lattice) is kept already: a robot that rocks on the spot adds nothing."""
        key = _lattice(x_m, y_m, heading_rad)
        if key in self._seen:
            return
        if len(self._poses) == self._poses.maxlen:
            self._seen.discard(_lattice(*self._poses[0]))
        self._seen.add(key)
        self._poses.append((float(x_m), float(y_m), float(heading_rad)))

    def near(self, x_m: float, y_m: float, radius_m: float) -> np.ndarray:
        """The kept poses ``(n, 3)`` whose centre lies within ``radius_m`` of (x, y)."""
        if not self._poses:
            return np.zeros((0, 3))
        p = np.asarray(self._poses)
        return p[np.hypot(p[:, 0] - x_m, p[:, 1] - y_m) <= radius_m]


def _lattice(x_m: float, y_m: float, heading_rad: float) -> tuple[int, int, int]:
    """A pose's cell on the trail's lattice (:data:`TRAIL_STEP_M`, :data:`TRAIL_STEP_RAD`)."""
    return (round(x_m / TRAIL_STEP_M), round(y_m / TRAIL_STEP_M),
            round(math.remainder(heading_rad, math.tau) / TRAIL_STEP_RAD))


def _to_frames(pts: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World points ``(k, 2)`` in the frames of ``poses (n, 3)``: ``(n, k, 2)``."""
    dx = pts[None, :, 0] - poses[:, None, 0]
    dy = pts[None, :, 1] - poses[:, None, 1]
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def blind_outline(obs: Observation) -> np.ndarray:
    """The outline's points (robot frame ``(k, 2)``) within twice the minimum range of a sonar
    whose reading is clamped at it (see the module's docstring); empty when none is."""
    ranges = np.asarray(obs.ranges_m, dtype=np.float64)
    clamped = ranges <= pioneer.SONAR_MIN_RANGE_M + CLAMP_TOL_M
    if not clamped.any():
        return np.zeros((0, 2))
    sp = np.asarray(obs.sonar_poses, dtype=np.float64)[clamped, :2]
    pose = np.array([[obs.x_m, obs.y_m, obs.heading_rad]], dtype=np.float64)
    sonars = _to_frames(sp, pose)[0]
    pts = _outline()
    d = np.hypot(pts[:, None, 0] - sonars[None, :, 0], pts[:, None, 1] - sonars[None, :, 1])
    return pts[(d <= 2.0 * pioneer.SONAR_MIN_RANGE_M).any(axis=1)]


def uncovered(obs: Observation, outline: np.ndarray, trail: np.ndarray, v_mps: float,
              omega_radps: float) -> float:
    """How far (m) the points ``outline`` (robot frame) get, over the poses of :func:`_poses`
    under the command, from every footprint at the poses ``trail (n, 3)``: 0 when they stay
    where the body has been (within :data:`COVER_TOL_M`)."""
    if len(outline) == 0:
        return 0.0
    # The body stands where it is now, whether the trail kept this pose or one near it.
    trail = np.concatenate([trail, [[obs.x_m, obs.y_m, obs.heading_rad]]])
    poses = _poses(obs, v_mps, omega_radps)
    poses = np.concatenate([poses[::SWEEP_EVERY], poses[-1:]])
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    wx = poses[:, None, 0] + c * outline[None, :, 0] - s * outline[None, :, 1]
    wy = poses[:, None, 1] + s * outline[None, :, 0] + c * outline[None, :, 1]
    world = np.stack([wx.ravel(), wy.ravel()], axis=-1)
    d = _footprint_distance(_to_frames(world, trail)).min(axis=0)
    worst = float(d.max())
    return 0.0 if worst <= COVER_TOL_M else worst


def _poses(obs: Observation, v_mps: float, omega_radps: float) -> np.ndarray:
    """The poses ``(n, 3)`` (x m, y m, heading rad) the robot passes through under the command
    for one step (``obs.dt_s``) and then braked to rest within the acceleration limits,
    integrated in tenths of a step from the observed velocity."""
    dt = obs.dt_s
    h = dt / 10.0
    x, y, th = float(obs.x_m), float(obs.y_m), float(obs.heading_rad)
    v, w = float(obs.v_mps), float(obs.omega_radps)
    a_v, a_w = obs.max_accel_mps2 * h, obs.max_turn_accel_radps2 * h
    v_cmd = min(max(v_mps, -obs.max_speed_mps), obs.max_speed_mps)
    w_cmd = min(max(omega_radps, -obs.max_turn_rate_radps), obs.max_turn_rate_radps)
    out = [(x, y, th)]
    t = 0.0
    # Long enough for the brake from the top speeds, with a margin.
    t_end = dt + max(obs.max_speed_mps / obs.max_accel_mps2,
                     obs.max_turn_rate_radps / obs.max_turn_accel_radps2) + 2.0 * dt
    while t < t_end - 1e-12:
        tv, tw = (v_cmd, w_cmd) if t < dt - 1e-12 else (0.0, 0.0)
        v += min(max(tv - v, -a_v), a_v)
        w += min(max(tw - w, -a_w), a_w)
        x += v * math.cos(th + 0.5 * w * h) * h
        y += v * math.sin(th + 0.5 * w * h) * h
        th += w * h
        out.append((x, y, th))
        t += h
        if t >= dt and v == 0.0 and w == 0.0:
            break
    return np.asarray(out)


def swept_clearance(obs: Observation, pts: np.ndarray, v_mps: float,
                    omega_radps: float) -> float:
    """The least distance (m; negative: inside) from the world points ``pts (k, 2)`` to the
    footprint over the poses of :func:`_poses` under the command; ``inf`` for no points."""
    if len(pts) == 0:
        return math.inf
    poses = _poses(obs, v_mps, omega_radps)
    dx = pts[None, :, 0] - poses[:, None, 0]
    dy = pts[None, :, 1] - poses[:, None, 1]
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    local = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)
    return float(_footprint_distance(local).min())


def guard_turn(obs: Observation, cmd: Command, *, margin_m: float,
               trail: BodyTrail | None = None) -> Command:
    """``cmd``, or in its place a command whose swept footprint keeps ``margin_m`` (m) from the
    remembered echoes (or, when the body is already nearer, comes no nearer) when ``cmd`` is a
    turn on the spot that would not; with ``trail``, also one whose outline near a clamped
    sonar stays where the body has been when ``cmd`` would not (:func:`uncovered`); see the
    module's docstring. Other commands pass as they are (the drive's braking keeps the front
    off echoes ahead)."""
    if cmd.stuck or cmd.omega_radps == 0.0 or \
            abs(cmd.v_mps) > TURN_SPEED_FRACTION * obs.max_speed_mps:
        return cmd
    pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
    reach = pioneer.FOOTPRINT_RADIUS_M + margin_m + obs.max_speed_mps * 1.0
    d2 = (pts[:, 0] - obs.x_m) ** 2 + (pts[:, 1] - obs.y_m) ** 2
    pts = pts[d2 <= reach * reach]  # NaN (no echo) fails the test
    blind = np.zeros((0, 2)) if trail is None else blind_outline(obs)
    if len(blind):
        return _guard_blind(obs, cmd, pts, margin_m, blind, trail)
    if len(pts) == 0:
        return cmd
    local = _footprint_distance(np.stack([
        math.cos(obs.heading_rad) * (pts[:, 0] - obs.x_m)
        + math.sin(obs.heading_rad) * (pts[:, 1] - obs.y_m),
        -math.sin(obs.heading_rad) * (pts[:, 0] - obs.x_m)
        + math.cos(obs.heading_rad) * (pts[:, 1] - obs.y_m)], axis=-1))
    need = min(margin_m, float(local.min())) - 1e-9
    if swept_clearance(obs, pts, cmd.v_mps, cmd.omega_radps) >= need:
        return cmd
    creep = obs.max_accel_mps2 * obs.dt_s
    others = [(creep, cmd.omega_radps), (-creep, cmd.omega_radps), (creep, 0.0), (-creep, 0.0),
              (0.0, 0.0)]
    best, best_d = others[-1], -math.inf
    for v, w in others:
        d = swept_clearance(obs, pts, v, w)
        if d >= need:
            return Command(v, w)
        if d > best_d:
            best, best_d = (v, w), d
    return Command(*best)


def _guard_blind(obs: Observation, cmd: Command, pts: np.ndarray, margin_m: float,
                 blind: np.ndarray, trail: BodyTrail) -> Command:
    """:func:`guard_turn` with a clamped reading: the first of ``cmd`` and its replacements
    that keeps the echoes' gap and whose ``blind`` outline stays on the trail's footprints
    near the robot; failing that, the one that leaves them least, then the one keeping the
    most gap. The creep without the turn goes the way the last one went while it may
    (:attr:`BodyTrail.creep_sign`, back at first): rocking forward onto ground the body had
    just left and back again, both allowed, held deep problem 36 on the spot for 60 s."""
    # A past footprint that could hold a swept point: its centre within two radii and the
    # sweep's reach (a step and the brake at a creep's speed, well under 0.1 m).
    past = trail.near(obs.x_m, obs.y_m, 2.0 * pioneer.FOOTPRINT_RADIUS_M + 0.1)
    if len(pts):
        local = _footprint_distance(_to_frames(pts, np.array(
            [[obs.x_m, obs.y_m, obs.heading_rad]]))[0])
        need = min(margin_m, float(local.min())) - 1e-9
    else:
        need = -math.inf
    creep = obs.max_accel_mps2 * obs.dt_s
    way = trail.creep_sign * creep
    cands = [(cmd.v_mps, cmd.omega_radps), (creep, cmd.omega_radps),
             (-creep, cmd.omega_radps), (way, 0.0), (-way, 0.0), (0.0, 0.0)]
    gaps = [swept_clearance(obs, pts, v, w) for v, w in cands]
    outs: list[float | None] = [None] * len(cands)
    for i, (v, w) in enumerate(cands):
        if gaps[i] >= need:
            outs[i] = uncovered(obs, blind, past, v, w)
            if outs[i] == 0.0:
                return cmd if i == 0 else _creeping(trail, v, w)
    for i, (v, w) in enumerate(cands):
        if outs[i] is None:
            outs[i] = uncovered(obs, blind, past, v, w)
    best = min(range(len(cands)), key=lambda i: (outs[i], -gaps[i]))
    return _creeping(trail, *cands[best])


def _creeping(trail: BodyTrail, v_mps: float, omega_radps: float) -> Command:
    """The command, the straight creep's way kept in ``trail``."""
    if omega_radps == 0.0 and v_mps != 0.0:
        trail.creep_sign = 1.0 if v_mps > 0.0 else -1.0
    return Command(v_mps, omega_radps)
