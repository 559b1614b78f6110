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
"""

from __future__ import annotations

import math

import numpy as np

from robosim import pioneer
from robosim.control.base import Command, Observation

#: A command counts as a turn on the spot below this forward speed, as a fraction of the top
#: speed (``drive_toward`` scales the speed by the squared cosine of the heading error: a
#: quarter of it past 60°).
TURN_SPEED_FRACTION = 0.25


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


def guard_turn(obs: Observation, cmd: Command, *, margin_m: float) -> Command:
    """``cmd``, or in its place a command whose swept footprint keeps ``margin_m`` (m) from the
    remembered echoes (or, when the body is already nearer, comes no nearer) when ``cmd`` is a
    turn on the spot that would not; see the module's docstring. Other commands pass as they
    are (the drive's braking keeps the front off echoes ahead)."""
    if cmd.stuck or cmd.omega_radps == 0.0 or \
            abs(cmd.v_mps) > TURN_SPEED_FRACTION * obs.max_speed_mps:
        return cmd
    pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
    reach = pioneer.FOOTPRINT_RADIUS_M + margin_m + obs.max_speed_mps * 1.0
    d2 = (pts[:, 0] - obs.x_m) ** 2 + (pts[:, 1] - obs.y_m) ** 2
    pts = pts[d2 <= reach * reach]  # NaN (no echo) fails the test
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
