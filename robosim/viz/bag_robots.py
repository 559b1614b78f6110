"""The further robots of a run in its ROS 2 bag (:mod:`robosim.viz.bag`), each in a namespace.

A world's ``robots:`` (``docs/dynamic.md``, "Other robots") are written beside
the first robot's topics, robot ``i`` of the world's list (``robots[i]``) as ``robot{i}``:

- ``/tf_static``: ``map -> robot{i}/odom`` (identity: a further robot's pose is the truth) and
  ``robot{i}/base_link -> robot{i}/sonar_N`` for each of its sonars (with a ring);
- ``/tf``: ``robot{i}/odom -> robot{i}/base_link`` at each reading, in the same message as the
  first robot's transform;
- ``/robot{i}/odom`` (``nav_msgs/Odometry``): its pose at the reading and the twist from the pose
  change since the previous one, as ``/odom`` is;
- ``/robot{i}/sonar/N`` (``sensor_msgs/Range``, a run's bag): its ring's ranges (m; ``+inf``:
  no echo), in frame ``robot{i}/sonar_N``;
- ``/robot{i}/map`` (``nav_msgs/OccupancyGrid``, a run's bag): its own grid's decisions, at the
  stamps of ``/map``.

A trace holds the further robots' poses only (``robot_states``), so its bag has their
transforms and ``/robot{i}/odom`` and no ranges or maps. A world without ``robots:`` writes none
of these: its bag is what it is without this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid


@dataclass(frozen=True)
class RobotReading:
    """One further robot at one reading: its pose (x m, y m, heading rad), and where known its
    sonars' world poses ``(s, 3)``, their ranges ``(s,)`` (m, inf = no echo) and its grid."""

    pose: tuple[float, float, float]
    sonar_poses: np.ndarray | None = None
    ranges_m: np.ndarray | None = None
    grid: EvidenceGrid | None = None


def name(i: int) -> str:
    """Robot ``i``'s namespace and frame prefix (``robots[i]`` of the world)."""
    return f"robot{i}"


class RobotTopics:
    """What a :class:`~robosim.viz.bag.BagWriter` writes of the further robots, reading by
    reading (it keeps their previous poses, for the twist)."""

    def __init__(self, writer: Any) -> None:
        self.w = writer
        self._prev: dict[int, tuple[float, float, float]] = {}

    def static_transforms(self, t_ns: int, robots: list[RobotReading]) -> list[Any]:
        """The further robots' part of ``/tf_static``, from their first reading."""
        w, out = self.w, []
        for i, r in enumerate(robots):
            n = name(i)
            out.append(w._transform(t_ns, "map", f"{n}/odom", 0.0, 0.0, 0.0))
            if r.sonar_poses is None:
                continue
            x, y, th = r.pose
            c, s = math.cos(th), math.sin(th)
            for j, (sx, sy, sth) in enumerate(np.asarray(r.sonar_poses, dtype=np.float64)):
                dx, dy = sx - x, sy - y  # the sonar in the robot's frame: rotate by -heading
                out.append(w._transform(t_ns, f"{n}/base_link", f"{n}/sonar_{j}",
                                        c * dx + s * dy, -s * dx + c * dy,
                                        math.remainder(float(sth) - th, math.tau)))
        return out

    def transforms(self, t_ns: int, robots: list[RobotReading]) -> list[Any]:
        """The further robots' part of ``/tf`` at a reading."""
        return [self.w._transform(t_ns, f"{name(i)}/odom", f"{name(i)}/base_link", *r.pose)
                for i, r in enumerate(robots)]

    def write(self, t_ns: int, robots: list[RobotReading], *, dt_s: float) -> None:
        """Each further robot's ``odom`` and sonar ranges at a reading."""
        w, t = self.w, self.w._t
        V3 = t["geometry_msgs/msg/Vector3"]
        cov = np.zeros(36, dtype=np.float64)  # unknown: robosim models no covariance
        sonar = w.world.sonar
        Range = t["sensor_msgs/msg/Range"]
        for i, r in enumerate(robots):
            n = name(i)
            x, y, th = (float(v) for v in r.pose)
            vx = wz = 0.0
            if i in self._prev:
                px, py, pth = self._prev[i]
                c, s = math.cos(pth), math.sin(pth)
                vx = (c * (x - px) + s * (y - py)) / dt_s  # forward speed in base_link, m/s
                wz = math.remainder(th - pth, math.tau) / dt_s
            self._prev[i] = (x, y, th)
            odom = t["nav_msgs/msg/Odometry"](
                header=w._header(t_ns, f"{n}/odom"), child_frame_id=f"{n}/base_link",
                pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=w._pose(x, y, 0.0, th),
                                                               covariance=cov),
                twist=t["geometry_msgs/msg/TwistWithCovariance"](
                    twist=t["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=0.0, z=0.0),
                                                       angular=V3(x=0.0, y=0.0, z=wz)),
                    covariance=cov))
            w._write(f"/{n}/odom", "nav_msgs/msg/Odometry", odom, t_ns)
            if r.ranges_m is None:
                continue
            for j, rng in enumerate(np.asarray(r.ranges_m, dtype=np.float64)):
                w._write(f"/{n}/sonar/{j}", "sensor_msgs/msg/Range", Range(
                    header=w._header(t_ns, f"{n}/sonar_{j}"), radiation_type=Range.ULTRASOUND,
                    field_of_view=math.radians(sonar.divergence),
                    min_range=float(sonar.min_range), max_range=float(sonar.max_range),
                    range=float(rng)), t_ns)

    def maps(self, t_ns: int, robots: list[RobotReading], *, occupancy: np.ndarray) -> None:
        """Each further robot's grid's decisions as ``/robot{i}/map`` (where it has a grid),
        ``occupancy`` mapping a decision to its OccupancyGrid value."""
        for i, r in enumerate(robots):
            if r.grid is not None:
                dec = occupancy[np.asarray(r.grid.decisions())]
                self.w._write(f"/{name(i)}/map", "nav_msgs/msg/OccupancyGrid",
                              self.w._grid_msg(t_ns, r.grid, dec), t_ns)


def of_simulation(sim: Any) -> list[RobotReading] | None:
    """The further robots of a running simulation at its latest reading (None: it has none)."""
    if sim.robots is None:
        return None
    return [RobotReading(pose=tuple(float(v) for v in rover.sensed_pose),
                         sonar_poses=rover.sonar_poses if rover.sonar_enabled else None,
                         ranges_m=rover.ranges_m if rover.sonar_enabled else None,
                         grid=rover.grid) for rover in sim.robots]


def of_trace(states: np.ndarray) -> list[RobotReading] | None:
    """The further robots of a trace's reading, ``states (r, 3)`` (None: it has none)."""
    if states.shape[0] == 0:
        return None
    return [RobotReading(pose=(float(s[0]), float(s[1]), float(s[2]))) for s in states]
