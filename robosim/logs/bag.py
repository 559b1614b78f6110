"""A run written as a ROS 2 bag (rosbag2's MCAP storage, standard messages), for Foxglove, RViz and
``ros2 bag play``; written with ``rosbags`` (the ``ros`` extra), from a run's trace.

The bag is a rosbag2 folder (``metadata.yaml`` and one ``.mcap`` file). Its topics, one message
per ring reading ``k`` stamped ``k * dt`` seconds (``dt`` the world's control step; a run reads
its ring once a control step):

- ``/tf_static`` (``tf2_msgs/TFMessage``, once): ``map -> odom`` (the identity: the simulated
  odometry is the robot's pose) and ``base_link -> sonar_N`` for each sonar, its mounting;
- ``/tf``: ``odom -> base_link``, the robot's pose; ``/odom`` (``nav_msgs/Odometry``) the same,
  with the commanded speeds as its twist;
- ``/sonar/N`` (``sensor_msgs/Range``, ultrasound): the range, ``+inf`` for no echo (REP 117),
  the beam's full width as ``field_of_view`` and the ring's limits;
- ``/map`` (``nav_msgs/OccupancyGrid``): the decisions, 0 empty, 100 obstacle, -1 unknown, every
  ``map_every`` readings and after the last one (the run's final grid); ``/belief`` the same
  cells as BetP(O) in 0-100; ``/truth`` once, the ground truth (0 free, 100 occupied, -1
  unobservable); ``/walls`` (``visualization_msgs/MarkerArray``, once): the walls as one
  line-list marker, a segment per capsule.

The grids come from replaying the trace into a fresh grid (``robosim.sim.trace.replay_grid``),
which gives the run's masses bit for bit. Not written: ``/plan`` and markers for movers.
"""

from __future__ import annotations

import contextlib
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from robosim.errors import UsageError

#: The default interval of ``/map`` and ``/belief``, in readings.
MAP_EVERY = 10
FRAME_MAP, FRAME_ODOM, FRAME_BASE = "map", "odom", "base_link"


def _need():
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise UsageError("--bag needs the rosbags package: pip install 'robosim-dsmt[ros]'"
                         ) from None
    return StoragePlugin, Writer, get_typestore(Stores.ROS2_HUMBLE)


def check_bag_path(path: Path, *, option: str = "--bag") -> Path:
    """``path`` if a bag folder can be made there (it must not exist; its folder must):
    :class:`UsageError` naming ``option`` otherwise. Checked before a run."""
    p = Path(path)
    if p.exists() or p.is_symlink():
        raise UsageError(f"{option}: {p}: exists; a bag is a new folder (remove it first)")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{option}: {p}: the folder {parent} does not exist")
    _need()
    return p


def _stamp(ts: Any, t_s: float):
    sec = int(math.floor(t_s))
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t_s - sec) * 1e9))
                                                   % 1_000_000_000)


def _header(ts: Any, t_s: float, frame: str):
    return ts.types["std_msgs/msg/Header"](stamp=_stamp(ts, t_s), frame_id=frame)


def _quat(ts: Any, yaw: float):
    return ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(0.5 * yaw),
                                                    w=math.cos(0.5 * yaw))


def _transform(ts: Any, t_s: float, parent: str, child: str, x: float, y: float, yaw: float):
    T = ts.types
    tf = T["geometry_msgs/msg/Transform"](
        translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
        rotation=_quat(ts, yaw))
    return T["geometry_msgs/msg/TransformStamped"](header=_header(ts, t_s, parent),
                                                   child_frame_id=child, transform=tf)


def _grid_msg(ts: Any, t_s: float, values: np.ndarray, grid) -> Any:
    T = ts.types
    ny, nx = values.shape
    origin = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=grid.x_min_m, y=grid.y_min_m, z=0.0),
        orientation=_quat(ts, 0.0))
    info = T["nav_msgs/msg/MapMetaData"](map_load_time=_stamp(ts, t_s),
                                         resolution=float(grid.cell_size_m), width=nx, height=ny,
                                         origin=origin)
    # Row-major from the origin, rows along +y: the grid's own order.
    return T["nav_msgs/msg/OccupancyGrid"](header=_header(ts, t_s, FRAME_MAP), info=info,
                                           data=np.ascontiguousarray(values, dtype=np.int8)
                                           .ravel())


def _walls_msg(ts: Any, world) -> Any:
    """The world's walls as one ``LINE_LIST`` marker (a segment per capsule, axis to axis; a
    round post as a short segment), in ``map``, on ``/walls``."""
    T = ts.types
    caps = world.capsules()
    pts = []
    for a, b in zip(caps.a, caps.b, strict=True):
        for x, y in (a, b):
            pts.append(T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0))
    width = float(2.0 * np.mean(caps.radius)) if len(caps.radius) else 0.1
    marker = T["visualization_msgs/msg/Marker"](
        header=_header(ts, 0.0, FRAME_MAP), ns="walls", id=0, type=5, action=0,
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
            orientation=_quat(ts, 0.0)),
        scale=T["geometry_msgs/msg/Vector3"](x=width, y=0.0, z=0.0),
        color=T["std_msgs/msg/ColorRGBA"](r=0.1, g=0.3, b=0.9, a=1.0),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=pts, colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=_header(ts, 0.0, FRAME_MAP),
                                                     format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="",
                                                       data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)
    return T["visualization_msgs/msg/MarkerArray"](markers=[marker])


def decisions_to_occupancy(dec: np.ndarray) -> np.ndarray:
    """Decisions (0 empty, 1 obstacle, 2 unknown) as OccupancyGrid values (0, 100, -1)."""
    return np.choose(np.asarray(dec, dtype=np.int64), [0, 100, -1]).astype(np.int8)


def write_bag(path: Path, trace, *, map_every: int = MAP_EVERY) -> dict[str, int]:
    """Write ``trace`` (a :class:`~robosim.sim.trace.Trace`) as a bag folder at ``path`` (see the
    module's docstring), atomically: into a temporary folder beside it, renamed at the end.
    Returns the count of messages per topic."""
    from robosim.evidence.base import betp_occupied
    from robosim.sim.trace import replay_grid
    from robosim.world.truth import grid_truth

    StoragePlugin, Writer, ts = _need()
    if map_every < 1:
        raise UsageError(f"map_every: expected a whole number >= 1, got {map_every}")
    world = trace.to_world()
    dt = world.limits.dt
    n, s = trace.ranges_m.shape
    fov = math.radians(world.sonar.divergence)
    lo, hi = world.sonar.min_range, world.sonar.max_range
    target = Path(path)
    # The bag is made in a temporary folder beside the target, under the target's name (rosbag2
    # names its storage file after its folder), then moved into place.
    box = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(box, ignore_errors=True)
    box.mkdir()
    tmp = box / target.name
    counts: dict[str, int] = {}
    T = ts.types
    try:
        with Writer(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
            conns: dict[str, Any] = {}

            def put(topic: str, msg: Any, t_s: float) -> None:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=ts)
                w.write(conns[topic], int(round(t_s * 1e9)),
                        ts.serialize_cdr(msg, msg.__msgtype__))
                counts[topic] = counts.get(topic, 0) + 1

            # The sonars' mountings, from the first reading: the sonar poses in the robot's frame.
            statics = [_transform(ts, 0.0, FRAME_MAP, FRAME_ODOM, 0.0, 0.0, 0.0)]
            if n:
                rx, ry, rth = trace.robot_poses[0]
                c, si = math.cos(rth), math.sin(rth)
                for j in range(s):
                    dx, dy = trace.sonar_poses[0, j, 0] - rx, trace.sonar_poses[0, j, 1] - ry
                    statics.append(_transform(ts, 0.0, FRAME_BASE, f"sonar_{j}",
                                              c * dx + si * dy, -si * dx + c * dy,
                                              trace.sonar_poses[0, j, 2] - rth))
            put("/tf_static", T["tf2_msgs/msg/TFMessage"](transforms=statics), 0.0)
            put("/walls", _walls_msg(ts, world), 0.0)
            grid_box: dict[str, Any] = {}

            def on_reading(k: int, grid) -> None:
                t = k * dt
                x, y, th = (float(v) for v in trace.robot_poses[k])
                put("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[
                    _transform(ts, t, FRAME_ODOM, FRAME_BASE, x, y, th)]), t)
                v, om = (float(u) if math.isfinite(u) else 0.0 for u in trace.commands[k])
                pose = T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                        orientation=_quat(ts, th)), covariance=np.zeros(36))
                twist = T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=om)),
                    covariance=np.zeros(36))
                put("/odom", T["nav_msgs/msg/Odometry"](
                    header=_header(ts, t, FRAME_ODOM), child_frame_id=FRAME_BASE, pose=pose,
                    twist=twist), t)
                for j in range(s):
                    r = float(trace.ranges_m[k, j])
                    put(f"/sonar/{j}", T["sensor_msgs/msg/Range"](
                        header=_header(ts, t, f"sonar_{j}"), radiation_type=0,
                        field_of_view=fov, min_range=lo, max_range=hi,
                        range=r if r < hi else math.inf), t)
                if k == 0:
                    grid_box["grid"] = grid
                    put("/truth", _grid_msg(ts, t, np.choose(
                        grid_truth(world, grid).astype(np.int64), [0, 100, -1]).astype(np.int8),
                        grid), t)
                if k % map_every == 0 or k == n - 1:
                    put("/map", _grid_msg(ts, t, decisions_to_occupancy(grid.decisions()),
                                          grid), t)
                    put("/belief", _grid_msg(ts, t, np.rint(100.0 * betp_occupied(
                        grid.masses)).astype(np.int8), grid), t)

            replay_grid(trace, world=world, on_reading=on_reading)
        tmp.rename(target)
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(box, ignore_errors=True)
    return counts
