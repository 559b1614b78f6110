"""ROS 2 bags (rosbag2 folders, MCAP or SQLite storage) as logs, read by ``rosbags`` (the ``ros``
extra), never by a hand-written parser.

Messages read, in the bag's time order: ``nav_msgs/msg/Odometry`` (the robot's pose, the latest
one), ``tf2_msgs/msg/TFMessage`` on ``/tf`` (a transform from ``odom`` or ``map`` to the robot's
frame: the pose too) and on ``/tf_static`` (the sensors' mountings in the robot's frame, followed
through chains of static frames), ``sensor_msgs/msg/LaserScan`` (a laser scan: its beams from
``angle_min`` at ``angle_increment``) and ``sensor_msgs/msg/Range`` (one sonar reading, its beam
width ``field_of_view``). A range outside ``[range_min, range_max]``, ``+inf`` or NaN is no return
(REP 117). The robot's frame is the ``child_frame_id`` of the first Odometry message, else
``base_link``; the other message types are skipped. A scan before any pose, a pose that is not
finite, or a file that is not a bag: a :class:`~robosim.errors.LogError` naming the bag, the
topic and the message's index on it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robosim.errors import LogError
from robosim.logs.base import LASER, ODOM, SONAR, LogFormat, Record

#: The divergence of a laser beam as a record carries it (the laser model treats it as its ray).
LASER_DIVERGENCE_RAD = math.radians(0.25)
_TYPES = ("nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage", "sensor_msgs/msg/LaserScan",
          "sensor_msgs/msg/Range")


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def read_ros2(path: Path) -> Iterator[Record]:
    """The records of the rosbag2 folder at ``path`` (see the module's docstring)."""
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise LogError(f"{path}: reading a ROS 2 bag needs the rosbags package: pip install "
                       "'robosim-dsmt[ros]'") from None
    path = Path(path)
    statics: dict[str, tuple[str, tuple[float, float, float]]] = {}
    pose: tuple[float, float, float] | None = None
    base: str | None = None
    index: dict[str, int] = {}

    def mount(frame: str, where: str) -> tuple[float, float, float]:
        """The pose of ``frame`` in the robot's frame, through the static transforms."""
        out = (0.0, 0.0, 0.0)
        seen = set()
        while frame != (base or "base_link"):
            if frame not in statics or frame in seen:
                raise LogError(f"{where}: no static transform from {base or 'base_link'!r} to "
                               f"the sensor's frame {frame!r} (/tf_static)")
            seen.add(frame)
            parent, t = statics[frame]
            out = _compose(t, out)
            frame = parent
        return out

    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as exc:  # rosbags' own errors: not a bag, a damaged one
        raise LogError(f"{path}: not a ROS 2 bag robosim can read ({exc})") from None
    try:
        conns = [c for c in reader.connections if c.msgtype in _TYPES]
        for conn, t_ns, raw in reader.messages(connections=conns):
            k = index[conn.topic] = index.get(conn.topic, -1) + 1
            where = f"{path}: {conn.topic} message {k}"
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                raise LogError(f"{where}: cannot be decoded ({exc})") from None
            t_s = t_ns * 1e-9
            if conn.msgtype == "nav_msgs/msg/Odometry":
                base = base or msg.child_frame_id or "base_link"
                p = msg.pose.pose
                pose = _finite((p.position.x, p.position.y, _yaw(p.orientation)), where)
                yield Record(time_s=t_s, pose=pose, kind=ODOM, line=k)
            elif conn.msgtype == "tf2_msgs/msg/TFMessage":
                for tf in msg.transforms:
                    tr = tf.transform
                    v = _finite((tr.translation.x, tr.translation.y, _yaw(tr.rotation)), where)
                    if conn.topic == "/tf_static":
                        statics[tf.child_frame_id] = (tf.header.frame_id, v)
                    elif (tf.child_frame_id == (base or "base_link")
                          and tf.header.frame_id in ("odom", "map")):
                        pose = v
            elif pose is None:
                raise LogError(f"{where}: a reading before any pose (/odom or /tf)")
            elif conn.msgtype == "sensor_msgs/msg/LaserScan":
                if not (math.isfinite(msg.range_max) and msg.range_max > 0.0
                        and math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment)):
                    raise LogError(f"{where}: range_max must be a finite number > 0 m and the "
                                   "angles finite")
                r = np.asarray(msg.ranges, dtype=np.float64)
                angles = msg.angle_min + msg.angle_increment * np.arange(len(r))
                off = mount(msg.header.frame_id, where)
                mounts = np.empty((len(r), 3))
                mounts[:, 0], mounts[:, 1], mounts[:, 2] = off[0], off[1], off[2] + angles
                bad = ~np.isfinite(r) | (r < msg.range_min) | (r >= msg.range_max) | (r <= 0)
                r[bad] = math.inf
                yield Record(time_s=t_s, pose=pose, kind=LASER, mounts=mounts, ranges_m=r,
                             divergence_rad=LASER_DIVERGENCE_RAD,
                             max_range_m=float(msg.range_max), line=k)
            else:  # Range
                if not (math.isfinite(msg.max_range) and msg.max_range > 0.0
                        and 0.0 < msg.field_of_view < math.pi):
                    raise LogError(f"{where}: max_range must be a finite number > 0 m and "
                                   "field_of_view in (0, pi) rad")
                off = mount(msg.header.frame_id, where)
                r = float(msg.range)
                if not (math.isfinite(r) and msg.min_range <= r < msg.max_range and r > 0):
                    r = math.inf
                yield Record(time_s=t_s, pose=pose, kind=SONAR, mounts=np.array([off]),
                             ranges_m=np.array([r]),
                             divergence_rad=float(msg.field_of_view),
                             max_range_m=float(msg.max_range), line=k)
    finally:
        reader.close()


def _finite(v: tuple[float, float, float], where: str) -> tuple[float, float, float]:
    if not all(math.isfinite(x) for x in v):
        raise LogError(f"{where}: a pose that is not finite: {v}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _matches(path: Path) -> bool:
    """A rosbag2 folder, or one ``.mcap`` file (what ``run --bag`` writes)."""
    return ((path.is_dir() and (path / "metadata.yaml").is_file())
            or (path.suffix == ".mcap" and path.is_file()))


ROS2 = LogFormat(name="ros2", summary="ROS 2 bag, a rosbag2 folder (MCAP or SQLite) or one "
                 ".mcap file: "
                 "LaserScan, Range, Odometry, /tf, /tf_static", read=read_ros2, matches=_matches)
