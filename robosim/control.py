"""Controllers: from what the robot knows (its evidence grid and last sonar ring) to a command.

A controller is a callable ``(Observation) -> Command`` built by a factory registered in
:data:`CONTROLLERS`; adding one is adding one factory. Factories take keyword parameters (the
world file's ``controller.params``), checked by :func:`make`.

``reactive`` is the paper's method as far as the paper describes it: each step it looks at the
cells around the robot and steers toward the direction that best combines progress toward the goal
with evidence of being empty, never into a cell decided to be an obstacle. It is purely local and,
like the paper's, is expected to fail in a deep U-shaped trap.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit

from . import evidence, pioneer
from .grid import EvidenceGrid


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one control step (world frame, metres, radians, seconds)."""

    x_m: float
    y_m: float
    heading_rad: float
    goal_xy: tuple[float, float]
    goal_tolerance_m: float
    grid: EvidenceGrid
    ranges_m: np.ndarray  # (16,) the last ring, inf = no echo
    sonar_poses: np.ndarray  # (16, 3) world poses of the sonars at that reading
    time_s: float
    dt_s: float
    max_speed_mps: float
    max_turn_rate_radps: float
    #: (k, 2) world points of the echoes of the last few seconds (``EchoMemory``): the
    #: short-term sensor memory the safety checks use between coarse cells.
    echo_points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True)
class Command:
    """Forward speed (m/s) and turn rate (rad/s, counter-clockwise); ``stuck`` ends the run
    with outcome ``stuck`` (the controller knows the goal cannot be reached)."""

    v_mps: float
    omega_radps: float
    stuck: bool = False
    reason: str = ""


class Controller(Protocol):
    name: str

    def __call__(self, obs: Observation) -> Command: ...


CONTROLLERS: dict[str, Callable[..., Controller]] = {}


def register(name: str) -> Callable[[Callable[..., Controller]], Callable[..., Controller]]:
    """Register a controller factory under ``name``."""

    def deco(factory: Callable[..., Controller]) -> Callable[..., Controller]:
        CONTROLLERS[name] = factory
        return factory

    return deco


def _ensure_registered() -> None:
    # The planner lives in its own module; importing it registers it.
    from . import plan  # noqa: F401


def make(name: str, params: dict | None = None) -> Controller:
    """Build the controller ``name`` with ``params``; ``ValueError`` naming what is wrong."""
    _ensure_registered()
    if name not in CONTROLLERS:
        near = difflib.get_close_matches(name, list(CONTROLLERS), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise ValueError(
            f"unknown controller {name!r}{hint} (known: {', '.join(sorted(CONTROLLERS))})"
        )
    return CONTROLLERS[name](**check_params(name, params or {}))


def params_class(name: str) -> type:
    _ensure_registered()
    return CONTROLLERS[name].params_class  # type: ignore[attr-defined]


def check_params(name: str, params: dict) -> dict:
    """``params`` checked against the controller's parameter dataclass (names and types)."""
    cls = params_class(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in params.items():
        if key not in fields:
            near = difflib.get_close_matches(key, list(fields), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ValueError(f"controller.params.{key}: unknown parameter of {name!r}{hint}")
        want = str(getattr(fields[key].type, "__name__", fields[key].type))
        if want == "bool":
            ok = isinstance(value, bool)
        elif want == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value)
        if not ok:
            what = {"bool": "true or false", "int": "a whole number"}.get(want, "a finite number")
            raise ValueError(f"controller.params.{key}: expected {what}, got {value!r}")
    cls(**params)  # runs the dataclass's own range checks
    return dict(params)


@njit(cache=True)
def _echo_points(sonar_poses, ranges, offsets, frame):
    """Into ``frame (n * k, 2)``: for each sonar, ``k`` points across its beam (``offsets``,
    radians off the axis) at its range; NaN where it had no echo."""
    k = offsets.shape[0]
    for i in range(ranges.shape[0]):
        r = ranges[i] if math.isfinite(ranges[i]) else math.nan
        for j in range(k):
            a = sonar_poses[i, 2] + offsets[j]
            frame[i * k + j, 0] = sonar_poses[i, 0] + r * math.cos(a)
            frame[i * k + j, 1] = sonar_poses[i, 1] + r * math.sin(a)


class EchoMemory:
    """World points of recent sonar echoes: for each echo, points across the beam at the
    measured range, kept for ``duration_s``. The robot's pose is known (simulated odometry)."""

    def __init__(self, *, divergence_rad: float, duration_s: float = 3.0, dt_s: float = 0.1,
                 points_per_echo: int = 3) -> None:
        self.offsets = np.linspace(-0.5, 0.5, points_per_echo) * divergence_rad
        self.keep = max(1, round(duration_s / dt_s))
        self._buf: np.ndarray | None = None  # (keep, sonars * points_per_echo, 2), NaN = none
        self._next = 0

    def push(self, sonar_poses: np.ndarray, ranges_m: np.ndarray) -> np.ndarray:
        """Add one ring's echoes; returns the remembered points ``(k, 2)`` (a view, valid until
        the next push; rows of NaN where a sonar had no echo, which no distance test passes)."""
        per = len(ranges_m) * len(self.offsets)
        if self._buf is None:
            self._buf = np.full((self.keep, per, 2), np.nan)
        _echo_points(np.asarray(sonar_poses, dtype=np.float64),
                     np.asarray(ranges_m, dtype=np.float64), self.offsets,
                     self._buf[self._next % self.keep])
        self._next += 1
        return self._buf[: min(self._next, self.keep)].reshape(-1, 2)


# --- local steering, shared by the controllers --------------------------------------------------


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


#: Half the robot's width, and how far its front and back reach from the centre, metres.
HALF_WIDTH_M = float(pioneer.FOOTPRINT_M[:, 1].max())
FRONT_M = float(pioneer.FOOTPRINT_M[:, 0].max())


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
    hit = grid.inside(rows, cols) & (dec[rr, cc] == evidence.OBSTACLE)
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
                                     HALF_WIDTH_M + p.clearance_m)[0]) - FRONT_M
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
    half_w = HALF_WIDTH_M + p.clearance_m
    free = grid_free_length(obs, dirs, p.lookahead_m, half_w)
    near_ok = echo_free_distance(obs, dirs, half_w) > FRONT_M + p.clearance_m + 0.1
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
    half_w = HALF_WIDTH_M + p.clearance_m
    if grid_free_length(obs, d, dist, half_w)[0] < dist - 1e-9:
        return True
    return bool(echo_free_distance(obs, d, half_w)[0] <= FRONT_M + p.clearance_m + 0.1)


def candidate_directions(p: SteeringParams) -> np.ndarray:
    return np.linspace(-math.pi, math.pi, p.directions, endpoint=False)


def escape_turn(obs: Observation) -> Command:
    """Turn in place toward the side with more room (every direction is blocked)."""
    left = sonar_free_distance(obs, np.array([obs.heading_rad + math.pi / 2]))[0]
    right = sonar_free_distance(obs, np.array([obs.heading_rad - math.pi / 2]))[0]
    sign = 1.0 if left >= right else -1.0
    return Command(0.0, sign * 0.5 * obs.max_turn_rate_radps)


# --- the paper's reactive controller ------------------------------------------------------------


class Reactive:
    """The paper's method: steer toward the place ahead that best combines progress to the goal
    (cosine of the angle to the goal) with evidence of being empty (mean m_E on the way), never
    through a cell decided to be an obstacle. The chosen place (``step_m`` away) is kept as a
    target until it is reached or becomes blocked, so that the robot does not dither between two
    near-equal directions; then the next one is chosen. Purely local: it has no memory of
    where it has been beyond what the grid holds."""

    name = "reactive"
    params_class = SteeringParams

    def __init__(self, **params: float) -> None:
        self.p = SteeringParams(**params)
        self.dirs = candidate_directions(self.p)
        self.target: tuple[float, float] | None = None
        self.target_since_s = 0.0

    def score(self, obs: Observation) -> np.ndarray:
        p = self.p
        gx, gy = obs.goal_xy
        goal_dir = math.atan2(gy - obs.y_m, gx - obs.x_m)
        empty = obs.grid.masses[..., evidence.E]
        return (
            p.w_goal * np.cos(self.dirs - goal_dir)
            + p.w_empty * mean_along(obs, empty, self.dirs, p.lookahead_m)
            + p.w_heading * np.cos(self.dirs - obs.heading_rad)
        )

    def __call__(self, obs: Observation) -> Command:
        p = self.p
        if self.target is not None and target_done(obs, self.target, self.target_since_s, p):
            self.target = None
        if self.target is None:
            best = choose_direction(obs, self.score(obs), self.dirs, p)
            if best is None:
                return escape_turn(obs)
            self.target = target_along(obs, best, p)
            self.target_since_s = obs.time_s
        tx, ty = self.target
        return drive_toward(obs, math.atan2(ty - obs.y_m, tx - obs.x_m), p)


register("reactive")(Reactive)
