"""Local steering, shared by the controllers: corridor checks, direction choice, the drive command.

All functions are of an :class:`~robosim.control.base.Observation` and plain arrays (world frame,
metres, radians, seconds); the controllers (:mod:`.reactive`, :mod:`.planner`) combine them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer
from robosim._jit import njit
from robosim.control.base import Command, Observation
from robosim.evidence.base import OBSTACLE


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
    pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        _echo_free(float(obs.x_m), float(obs.y_m), pts, np.cos(dirs), np.sin(dirs),
                   float(half_width_m), out)
    return out


@njit(cache=True)
def _echo_free(x, y, pts, c, s, half_w, out):
    """The loop of :func:`echo_free_distance`, into ``out``: compiled, since the memory holds
    about 1,400 points and the planner asks for 72 directions twice a step (numpy's
    temporaries made it a quarter of the step). NaN points fail every test."""
    for k in range(pts.shape[0]):
        dx, dy = pts[k, 0] - x, pts[k, 1] - y
        for i in range(c.shape[0]):
            along = c[i] * dx + s[i] * dy
            if along > 0.0 and abs(-s[i] * dx + c[i] * dy) <= half_w and along < out[i]:
                out[i] = along


def grid_free_length(obs: Observation, directions_rad: np.ndarray, length_m: float,
                     half_width_m: float) -> np.ndarray:
    """How far (m, up to ``length_m``) the corridor of half width ``half_width_m`` along each
    direction runs before meeting a cell decided to be an obstacle. The robot's own cell is
    ignored: it cannot leave it anyway, and a coarse cell may hold a wall the robot is beside."""
    grid = obs.grid
    dec = grid.decisions()
    cs = grid.cell_size_m
    step = min(cs / 2.0, 0.1)
    s = np.arange(step, length_m + 1e-9, step)
    lateral = np.linspace(-half_width_m, half_width_m, max(3, math.ceil(2 * half_width_m / cs) + 1))
    c, si = np.cos(directions_rad), np.sin(directions_rad)
    px = obs.x_m + c[:, None, None] * s[None, :, None] - si[:, None, None] * lateral[None, None, :]
    py = obs.y_m + si[:, None, None] * s[None, :, None] + c[:, None, None] * lateral[None, None, :]
    rows, cols = grid.cell_of(px, py)
    own_r, own_c = grid.cell_of(obs.x_m, obs.y_m)
    ny, nx = grid.shape
    rr, cc = np.clip(rows, 0, ny - 1), np.clip(cols, 0, nx - 1)
    hit = grid.inside(rows, cols) & (dec[rr, cc] == OBSTACLE)
    hit &= ~((rows == own_r) & (cols == own_c))
    # Nor is the goal's cell: the goal may lie near a wall (a corner of the arena) that makes
    # its coarse cell an obstacle cell, and the robot must still be able to arrive.
    goal_r, goal_c = grid.cell_of(*obs.goal_xy)
    hit &= ~((rows == goal_r) & (cols == goal_c))
    hit = hit.any(axis=2)
    first = np.where(hit.any(axis=1), s[np.argmax(hit, axis=1)] - step, length_m)
    return np.maximum(first, 0.0)


def mean_along(obs: Observation, field: np.ndarray, directions_rad: np.ndarray,
               length_m: float) -> np.ndarray:
    """Mean of a per-cell ``field (ny, nx)`` along each direction, out to ``length_m``."""
    grid = obs.grid
    step = min(grid.cell_size_m / 2.0, 0.2)
    s = np.arange(step, length_m + 1e-9, step)
    px = obs.x_m + np.cos(directions_rad)[:, None] * s[None, :]
    py = obs.y_m + np.sin(directions_rad)[:, None] * s[None, :]
    rows, cols = grid.cell_of(px, py)
    ny, nx = grid.shape
    vals = field[np.clip(rows, 0, ny - 1), np.clip(cols, 0, nx - 1)]
    return np.where(grid.inside(rows, cols), vals, 0.0).mean(axis=1)


def drive_toward(obs: Observation, direction_rad: float, p: SteeringParams) -> Command:
    """(v, omega) to turn onto ``direction_rad`` and advance, slowing near echoes ahead."""
    err = float(wrap_angle(direction_rad - obs.heading_rad))
    omega = float(np.clip(p.turn_gain * err, -obs.max_turn_rate_radps, obs.max_turn_rate_radps))
    ahead = float(echo_free_distance(obs, np.array([obs.heading_rad]),
                                     pioneer.HALF_WIDTH_M + p.clearance_m)[0]) - pioneer.FRONT_M
    gap = ahead - p.clearance_m
    if p.brake_mps2 > 0.0:
        gap -= obs.max_speed_mps * obs.dt_s  # the command holds for a step before the next
        v = min(obs.max_speed_mps, math.sqrt(2.0 * p.brake_mps2 * max(gap, 0.0)))
    else:
        v = obs.max_speed_mps * float(np.clip(gap / max(p.slow_m, 1e-6), 0.0, 1.0))
    v *= max(0.0, math.cos(err)) ** 2
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    v = min(v, max(dist_goal, 0.05))  # arrive, do not overshoot
    return Command(v, omega)


def choose_direction(obs: Observation, score: np.ndarray, dirs: np.ndarray,
                     p: SteeringParams) -> float | None:
    """The best-scoring direction among those whose corridor (the robot's width plus the
    clearance on each side) is free of obstacle cells for the whole look-ahead — or, when there
    is none, for half of it, then for one cell — and free of remembered echoes just ahead of the
    robot's front. ``None`` when every direction is blocked."""
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    free = grid_free_length(obs, dirs, p.lookahead_m, half_w)
    near_ok = echo_free_distance(obs, dirs, half_w) > pioneer.FRONT_M + p.clearance_m + 0.1
    # Near the goal, no direction needs to be free beyond it.
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    for need in (p.lookahead_m, p.lookahead_m / 2, min(obs.grid.cell_size_m, p.lookahead_m / 4)):
        ok = near_ok & (free >= min(need, dist_goal) - 1e-9)
        if ok.any():
            return float(dirs[np.argmax(np.where(ok, score, -np.inf))])
    return None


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
    (an obstacle cell or a near echo on the way), or has been chased for too long."""
    tx, ty = target
    dist = math.hypot(tx - obs.x_m, ty - obs.y_m)
    if dist < p.step_m / 3:
        return True
    if obs.time_s - since_s > 2.0 * p.step_m / obs.max_speed_mps + 3.0:
        return True
    d = np.array([math.atan2(ty - obs.y_m, tx - obs.x_m)])
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    if grid_free_length(obs, d, dist, half_w)[0] < dist - 1e-9:
        return True
    return bool(echo_free_distance(obs, d, half_w)[0] <= pioneer.FRONT_M + p.clearance_m + 0.1)


def candidate_directions(p: SteeringParams) -> np.ndarray:
    return np.linspace(-math.pi, math.pi, p.directions, endpoint=False)


def escape_turn(obs: Observation) -> Command:
    """Turn in place toward the side with more room (every direction is blocked)."""
    left = sonar_free_distance(obs, np.array([obs.heading_rad + math.pi / 2]))[0]
    right = sonar_free_distance(obs, np.array([obs.heading_rad - math.pi / 2]))[0]
    sign = 1.0 if left >= right else -1.0
    return Command(0.0, sign * 0.5 * obs.max_turn_rate_radps)
