"""``bug2``: Lumelsky and Stepanov's Bug2 (Algorithmica, 1987) on the sonars.

Bug2 knows the goal and feels the walls, nothing more (it ignores the evidence grid):

* *motion to goal*: along the m-line, the segment from the start to the goal;
* at a *hit point* (the way ahead blocked: an echo of the ring, taken on its beam's
  axis, inside the strip the body sweeps driving straight on, ``clearance_m`` wider on each
  side, within ``hit_m`` of the body's front) it follows the wall, here always with the wall on
  its **right** (it turns left at the hit; a fixed side, as the algorithm allows either),
  keeping ``wall_m`` to it on the right sonars;
* it *leaves* the wall where it meets the m-line again at a point closer to the goal than the
  hit point (by ``leave_margin_m``) with the way toward the goal open (no echo in the same
  strip toward the goal within twice ``hit_m``: what would be a hit at once is no leave), and
  goes on to the goal;
* back at the hit point **on the m-line** without having left, heading the way it set off
  along the wall (so not merely passing it on the far side of a narrow dead end), the goal is
  unreachable: the command says ``stuck`` (Bug2's termination: the robot met the m-line again
  only at its hit point).

Why the strip, the m-line and the short distances: measured on BARN's worlds 0-24 (20 worlds,
seed 0), a hit counted on any front echo nearer than 0.5 m (the ±30° sonars look 15-45° off
the heading) took posts beside the m-line that the body clears for hits; the follower, keeping
0.45 m to the wall and turning at 0.5 m ahead, could not pass the 1 m gaps between posts that
the 0.38 m body fits through, lost the post it hit, went round the walls of the start area and
came back near its hit point: ``stuck`` on 6 of the 20, whose goals the planner reaches. With
the strip, the m-line and 0.3 m / 0.25 m it reaches 16 of the 20 and says ``stuck`` on none
(``docs/experiment.md``).

Its known limit: at the end of the followed wall, beside a gap the body fits through but
under about 1 m (a door, a wall's end near the arena's edge), the far side of the gap lies in
the strip ahead before the robot has rounded the end; the follower turns left there as at an
inner corner and follows the other obstacle, so the closed curve it then drives is no boundary
of the obstacle it hit, and it can come back to the hit point and say ``stuck`` though the goal
is reachable (maze-32-32-4's deep problem 1, Stage's ``uoa-lab``: ``docs/experiment.md``).

No inner loop: a few scalar tests on 16 ranges a step, in plain Python.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from robosim import pioneer
from robosim.control.base import Command, Observation

__all__ = ["Bug2", "Bug2Params"]

#: Sonars by their angle in the robot frame (pioneer.SONAR_POSES): the front four (±10°,
#: ±30°), the right side (-50°, -90°), the left side (50°, 90°).
FRONT = (2, 3, 4, 5)
RIGHT_DIAG, RIGHT = 6, 7
LEFT_DIAG, LEFT = 1, 0


@dataclass(frozen=True)
class Bug2Params:
    """Parameters of Bug2 (the world file's ``controller.params``); metres from the sonars,
    which sit at the body's edge.

    ``hit_m``: an echo in the way ahead nearer than this (m, from the body's front) is a hit
    point; ``clearance_m``: the margin beside the body (m, each side) of the strip that counts
    as the way ahead (the other controllers' 0.1 m); ``wall_m``: the distance kept to
    the wall on the right while following it; ``wall_gain``: rad/s per metre of error in that
    distance; ``line_tol_m``: how near the m-line counts as on it; ``leave_margin_m``: how much
    closer to the goal than the hit point a leave point must be; ``return_m``: how near the hit
    point counts as back at it (after ``return_path_m`` of following); ``speed_mps``: the
    speed while following (the drive's top speed on the m-line); ``turn_gain``: rad/s per rad
    of heading error on the m-line. Chosen here for the Pioneer's ring (Bug2 itself has none).
    """

    hit_m: float = 0.3
    clearance_m: float = 0.1
    wall_m: float = 0.25
    wall_gain: float = 3.0
    line_tol_m: float = 0.15
    leave_margin_m: float = 0.3
    return_m: float = 0.5
    return_path_m: float = 2.0
    speed_mps: float = 0.3
    turn_gain: float = 2.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v <= 0:
                raise ValueError(f"controller.params.{f.name}: must be > 0, got {v}")


def _side(ranges, k: int) -> float:
    """Distance (m) across from the robot's side to what sonar ``k`` echoes from (inf: none)."""
    r = float(ranges[k])
    return r * abs(math.sin(math.radians(float(pioneer.SONAR_POSES[k, 2]))))


def blocked_toward(obs: Observation, direction_rad: float, reach_m: float,
                   clearance_m: float) -> bool:
    """Whether an echo of the last ring, taken on its sonar's beam axis, lies in the strip
    the body sweeps moving along ``direction_rad`` (world, rad) from where it is: across it
    within the half-width and ``clearance_m``, along it past the centre and within ``reach_m``
    of the body's front (:data:`robosim.pioneer.FRONT_M` ahead of the centre)."""
    c, s = math.cos(direction_rad), math.sin(direction_rad)
    half = pioneer.HALF_WIDTH_M + clearance_m
    far = pioneer.FRONT_M + reach_m
    poses = obs.sonar_poses
    for k in range(len(obs.ranges_m)):
        r = float(obs.ranges_m[k])
        if not math.isfinite(r):
            continue
        a = float(poses[k, 2])
        dx = float(poses[k, 0]) + r * math.cos(a) - obs.x_m
        dy = float(poses[k, 1]) + r * math.sin(a) - obs.y_m
        along, across = c * dx + s * dy, -s * dx + c * dy
        if 0.0 < along <= far and abs(across) <= half:
            return True
    return False


class Bug2:
    """Bug2 (see the module's text): m-line, right-hand wall following, leave, stuck."""

    name = "bug2"
    params_class = Bug2Params

    def __init__(self, **params: float) -> None:
        self.p = Bug2Params(**params)
        self.start: tuple[float, float] | None = None
        self.hit: tuple[float, float] | None = None  # the hit point while following
        self.hit_goal_m = math.inf
        self.followed_m = 0.0
        self.follow_heading: float | None = None  # the heading once following is under way
        self.last_xy: tuple[float, float] | None = None

    def off_line_m(self, x: float, y: float, goal: tuple[float, float]) -> float:
        """Distance (m) from ``(x, y)`` to the m-line (the segment start-goal)."""
        sx, sy = self.start
        gx, gy = goal
        dx, dy = gx - sx, gy - sy
        L2 = dx * dx + dy * dy
        t = 0.0 if L2 == 0.0 else min(1.0, max(0.0, ((x - sx) * dx + (y - sy) * dy) / L2))
        return math.hypot(x - (sx + t * dx), y - (sy + t * dy))

    def __call__(self, obs: Observation) -> Command:
        p = self.p
        x, y = obs.x_m, obs.y_m
        if self.start is None:
            self.start = (x, y)
        gx, gy = obs.goal_xy
        dist_goal = math.hypot(gx - x, gy - y)
        goal_dir = math.atan2(gy - y, gx - x)
        err = (goal_dir - obs.heading_rad + math.pi) % (2.0 * math.pi) - math.pi
        ranges = obs.ranges_m
        front = min(float(ranges[k]) for k in FRONT)
        if self.last_xy is not None and self.hit is not None:
            self.followed_m += math.hypot(x - self.last_xy[0], y - self.last_xy[1])
        self.last_xy = (x, y)
        if self.hit is None:
            if dist_goal > p.hit_m and blocked_toward(obs, obs.heading_rad, p.hit_m,
                                                      p.clearance_m):
                self.hit = (x, y)
                self.hit_goal_m = dist_goal
                self.followed_m = 0.0
                self.follow_heading = None
            else:
                return self._to_goal(obs, err, dist_goal, front)
        # Following the wall (on the right).
        hx, hy = self.hit
        if self.follow_heading is None and self.followed_m >= p.return_m:
            self.follow_heading = obs.heading_rad
        on_line = self.off_line_m(x, y, obs.goal_xy) < p.line_tol_m
        if (self.followed_m > p.return_path_m and on_line
                and math.hypot(x - hx, y - hy) < p.return_m
                and self._same_way(obs.heading_rad)):
            return Command(0.0, 0.0, stuck=True,
                           reason=f"bug2: back at the hit point ({hx:.2f}, {hy:.2f}) without "
                                  f"leaving the wall: the goal is unreachable")
        if (self.followed_m > p.return_m and on_line
                and dist_goal < self.hit_goal_m - p.leave_margin_m
                and not blocked_toward(obs, goal_dir, 2.0 * p.hit_m, p.clearance_m)):
            self.hit = None
            return self._to_goal(obs, err, dist_goal, front)
        return self._follow(obs, front)

    def _same_way(self, heading_rad: float) -> bool:
        """Whether the robot heads within 60° of the way it set off along the wall: back at
        the hit point going round the same wall, not passing it on the far side of a narrow
        passage (a dead end), where following the wall also brings it near."""
        if self.follow_heading is None:
            return False
        off = (heading_rad - self.follow_heading + math.pi) % (2.0 * math.pi) - math.pi
        return abs(off) < math.radians(60.0)

    def _to_goal(self, obs: Observation, err: float, dist_goal: float,
                 front: float) -> Command:
        p = self.p
        w = min(max(p.turn_gain * err, -obs.max_turn_rate_radps), obs.max_turn_rate_radps)
        v = obs.max_speed_mps * max(0.0, math.cos(err)) ** 2
        v = min(v, max(dist_goal, 0.05), obs.max_speed_mps * min(1.0, front / (2 * p.hit_m)))
        return Command(v, w)

    def _follow(self, obs: Observation, front: float) -> Command:
        p = self.p
        r = obs.ranges_m
        if blocked_toward(obs, obs.heading_rad, p.hit_m, p.clearance_m):
            # A wall in the way (an inner corner, or the wall just hit): turn left on the
            # spot, until it is on the right.
            return Command(0.0, 0.5 * obs.max_turn_rate_radps)
        right = min(_side(r, RIGHT), _side(r, RIGHT_DIAG))
        if not math.isfinite(right) or right > 2.0 * p.wall_m:
            # The wall fell away on the right (an outer corner): arc round it to the right.
            v = 0.5 * p.speed_mps
            return Command(v, -v / p.wall_m)
        w = p.wall_gain * (p.wall_m - right)  # too close: turn left; too far: right
        w = min(max(w, -obs.max_turn_rate_radps), obs.max_turn_rate_radps)
        v = min(p.speed_mps, obs.max_speed_mps) * min(1.0, front / (2.0 * p.hit_m))
        return Command(v, w)
