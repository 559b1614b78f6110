"""A run written as a ROS 2 bag: rosbag2's MCAP storage, standard messages, simulated time.

:class:`BagWriter` takes one call per ring reading (:meth:`BagWriter.reading`: the robot's pose,
the sonars' world poses, their ranges and the grid after the reading was fused) and writes, with
`rosbags <https://gitlab.com/ternaris/rosbags>`_ (ROS 2 Humble message definitions, CDR):

- ``/tf_static`` (``tf2_msgs/TFMessage``, once): ``map -> odom`` (identity: the pose a run
  senses at is the true one) and ``base_link -> sonar_N`` for each sonar;
- ``/tf`` (each reading): ``odom -> base_link`` at the pose the ring read at;
- ``/odom`` (``nav_msgs/Odometry``, each reading): that pose, and the twist in ``base_link``
  from the pose change since the previous reading (zero at the first);
- ``/sonar/N`` (``sensor_msgs/Range``, each reading): ``ULTRASOUND``, the beam's full width as
  ``field_of_view`` (rad), ``min_range``/``max_range`` (m), the range (m; ``+inf`` for no echo,
  as REP 117 says);
- ``/map`` (``nav_msgs/OccupancyGrid``): the grid's decisions (0 empty, 100 obstacle, -1
  unknown) at ``map_rate_hz`` of simulated time, from the first reading; the last message is the
  final grid;
- ``/belief`` (``nav_msgs/OccupancyGrid``): BetP(O) as 0..100, at the same stamps as ``/map``;
- ``/truth`` (``nav_msgs/OccupancyGrid``, once): the ground truth of the grid's cells
  (:mod:`robosim.world.truth`): 0 free, 100 occupied, -1 unobservable;
- ``/walls`` (``visualization_msgs/MarkerArray``, once): the walls' capsules, segments as one
  ``LINE_LIST`` per radius (line width = thickness), round posts as cylinders;
- ``/scan`` (``sensor_msgs/LaserScan``, each reading, with a laser): the scan in frame
  ``laser`` (``base_link -> laser`` in ``/tf_static``, the world's ``laser.pose``), its beams'
  angles, ``range_min`` (the laser's 1 mm floor) and ``range_max`` (m), the ranges as float32
  (``+inf``: no return);
- ``/movers`` (``visualization_msgs/MarkerArray``, each reading, in a world with movers): each
  mover at its pose of the reading, a disc as a ``CYLINDER``, a box as a ``CUBE`` (id = the
  mover's index);
- ``/plan`` (``nav_msgs/Path``, with ``/map``, when the caller gives a plan: the planner's): the
  path down its field from the pose it planned from (:meth:`robosim.control.planner.Planner.
  descent_path`); no poses where it has none.

A world's further robots are written too, each in a namespace ``/robotN/`` with frames of its
own (:mod:`robosim.viz.bag_robots`).

Reading ``k`` is stamped ``k * dt`` (the world's control step): a run reads the ring once per
control step from time 0. ``/tf_static``, ``/truth`` and ``/walls`` are offered as
``transient_local`` (latched), so ``ros2 bag play`` gives them to late subscribers.

The file is one ``.mcap``: rosbags writes its bag folder in a temporary folder beside the
target; the finished ``.mcap`` is moved into the writer's temporary file and renamed onto the
target on commit (:class:`robosim.atomic.AtomicWriter`); the folder is removed either way.
``ros2 bag play run.mcap``, ``ros2 bag info run.mcap`` and Foxglove open the file directly
(``docs/ros.md``). Chunks are zstd-compressed (about 5 times smaller for a paper scene).

rosbags is optional (``pip install 'robosim-dsmt[ros]'``); :func:`require_rosbags` says so in
one line. Nothing here imports it before a bag is asked for.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from robosim.atomic import AtomicWriter, check_output_path
from robosim.errors import UsageError

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim.simulation import Simulation
    from robosim.sim.trace import Trace
    from robosim.world.schema import World

__all__ = ["DEFAULT_MAP_RATE_HZ", "MAP_RATE_RANGE_HZ", "BagRecorder", "BagWriter",
           "check_bag_output", "check_map_rate", "map_bytes_bound", "map_rate_warning",
           "require_rosbags", "write_trace_bag"]

#: ``/map`` and ``/belief`` messages per second of simulated time, by default.
DEFAULT_MAP_RATE_HZ = 1.0
#: The rates ``--bag-map-rate`` accepts, Hz: 0.01 is one map per 100 s; above 100 every reading
#: of a 0.01 s step would be one already.
MAP_RATE_RANGE_HZ: tuple[float, float] = (0.01, 100.0)
#: Map messages (``/map`` and ``/belief``, before compression) over which ``--bag`` warns, bytes.
MAP_BYTES_WARNING = 2_000_000_000
#: How tall the movers' markers stand, m (the simulation is planar; a height to draw them).
MOVER_HEIGHT_M = 0.3
#: The message set: ROS 2 Humble's definitions (those of Iron and Jazzy for these types).
_STORE = "ROS2_HUMBLE"
_INSTALL = "pip install 'robosim-dsmt[ros]'"

# OccupancyGrid values of the decisions (EMPTY 0, OBSTACLE 1, UNKNOWN 2) and of the truth's codes
# (FREE 0, OCCUPIED 1, UNOBSERVABLE 2): the same order, so one table serves both.
_OCCUPANCY = np.array([0, 100, -1], dtype=np.int8)


def require_rosbags() -> None:
    """Raise :class:`UsageError` (one line, exit 2) unless rosbags can be imported."""
    try:
        import rosbags.rosbag2  # noqa: F401
        import rosbags.typesys  # noqa: F401
    except ImportError:
        raise UsageError(f"--bag needs the rosbags package: {_INSTALL}") from None


def check_map_rate(rate_hz: float, *, option: str = "--bag-map-rate") -> float:
    """``rate_hz`` within :data:`MAP_RATE_RANGE_HZ`, else :class:`UsageError`."""
    lo, hi = MAP_RATE_RANGE_HZ
    if not (math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise UsageError(f"{option}: expected {lo:g}..{hi:g} Hz, got {rate_hz:g}")
    return float(rate_hz)


def check_bag_output(path: str | os.PathLike, *, option: str = "--bag",
                     others: tuple[tuple[str, Path | None], ...] = ()) -> Path:
    """``path`` checked before a run: ends in ``.mcap``, a file robosim may write
    (:func:`robosim.atomic.check_output_path`), none of ``others`` (``(option, path)``), and
    rosbags installed. Returns it; raises :class:`UsageError`."""
    p = Path(path)
    if p.suffix.lower() != ".mcap":
        raise UsageError(f"{option}: {p}: a bag is written as MCAP; the file must end in .mcap")
    check_output_path(p, option=option)
    here = os.path.normcase(os.path.abspath(p))
    for opt, q in others:
        if q is not None and os.path.normcase(os.path.abspath(q)) == here:
            raise UsageError(f"{option} {p}: the same file as {opt} {q}; give each output its "
                             "own path")
    require_rosbags()
    return p


def map_bytes_bound(world: World, map_rate_hz: float) -> int:
    """The most bytes the ``/map`` and ``/belief`` messages of a run of ``world`` can take
    before compression (one byte a cell each, at ``map_rate_hz`` over ``limits.max_time``, and
    the final grid)."""
    x0, y0, x1, y1 = world.arena.bounds
    cell = world.grid_cell_m
    cells = math.ceil((x1 - x0) / cell) * math.ceil((y1 - y0) / cell)
    maps = math.floor(world.limits.max_time * map_rate_hz) + 2
    return 2 * maps * cells


def map_rate_warning(world: World, map_rate_hz: float, *,
                     budget_bytes: int = MAP_BYTES_WARNING) -> str | None:
    """A warning when the maps of a run could exceed ``budget_bytes`` before compression
    (:func:`map_bytes_bound`), naming the ``--bag-map-rate`` that keeps them within; else
    None. A warning, not a refusal: zstd shrinks grids many times, and a long run may end
    early."""
    need = map_bytes_bound(world, map_rate_hz)
    if need <= budget_bytes:
        return None
    per_map = map_bytes_bound(world, 0.0) / 2  # the bound with two maps: bytes of one
    # rounded down to 1 mHz, so that the rate named fits
    fits = math.floor((budget_bytes / per_map - 2) / world.limits.max_time * 1000) / 1000
    hint = (f"--bag-map-rate {fits:g} keeps them within" if fits >= MAP_RATE_RANGE_HZ[0]
            else "a coarser --cell-size or a shorter limits.max_time keeps them smaller")
    return (f"--bag: the maps of this run may take up to {need / 1e9:.3g} GB before "
            f"compression ({map_rate_hz:g} Hz over {world.limits.max_time:g} s); {hint}")


def _stamp(t_ns: int, types: dict[str, Any]) -> Any:
    return types["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000,
                                                 nanosec=t_ns % 1_000_000_000)


def _yaw_quaternion(theta_rad: float, types: dict[str, Any]) -> Any:
    return types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta_rad / 2.0),
                                                 w=math.cos(theta_rad / 2.0))


class BagWriter(AtomicWriter):
    """A ROS 2 bag (MCAP) of one run of ``world`` at ``path`` (see the module's docstring);
    ``map_rate_hz``: ``/map`` and ``/belief`` messages per simulated second. Feed
    :meth:`reading` once per reading, in order; :meth:`close` writes the final grid and puts the
    file in place."""

    def __init__(self, path: str | os.PathLike, *, world: World,
                 map_rate_hz: float = DEFAULT_MAP_RATE_HZ) -> None:
        require_rosbags()
        check_map_rate(map_rate_hz)
        super().__init__(path)
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.world = world
        self.dt_s = float(world.limits.dt)
        self.map_period_s = 1.0 / float(map_rate_hz)
        self._store = get_typestore(getattr(Stores, _STORE))
        self._t = self._store.types
        # rosbags writes a bag folder NAME holding NAME.mcap and records that file's name in the
        # bag's metadata: the folder is named after the target (in a temporary folder of its
        # own), so that the bag names the file it becomes and the same run gives the same bytes.
        self._dir = self.path.with_name(
            f".{self.path.name}.bag-{os.getpid()}-{secrets.token_hex(4)}")
        try:
            self._dir.mkdir()
            self._w = Writer(self._dir / self.path.stem, version=9,
                             storage_plugin=StoragePlugin.MCAP)
            # zstd chunks, as rosbag2's own zstd storage presets write: the grids, repeated at
            # every map message, shrink most (MCAP readers, Foxglove, rosbag2 read them)
            self._w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._w.open()
        except BaseException:
            self.abort()
            raise
        self._conn: dict[str, Any] = {}
        self.count = 0  # readings written
        self.messages: dict[str, int] = {}
        self._prev_pose: tuple[float, float, float] | None = None
        self._next_map_s = 0.0
        self._last: tuple[int, EvidenceGrid] | None = None  # (stamp ns, grid) of the latest
        self._map_written_ns = -1
        self._frames: list[str] = []
        self._plan: Callable[[], np.ndarray] | None = None  # the latest reading's
        self._scan_angles: np.ndarray | None = None  # the laser's beam angles, rad
        from robosim.viz.bag_robots import RobotTopics

        self._robots = RobotTopics(self)  # a world's further robots (robosim.viz.bag_robots)
        self._last_robots: list | None = None

    # -- writing messages
    def _write(self, topic: str, msgtype: str, msg: Any, t_ns: int, *,
               latched: bool = False) -> None:
        conn = self._conn.get(topic)
        if conn is None:
            qos = self._latched_qos() if latched else ()
            conn = self._w.add_connection(topic, msgtype, typestore=self._store,
                                          offered_qos_profiles=qos)
            self._conn[topic] = conn
        self._w.write(conn, t_ns, self._store.serialize_cdr(msg, msgtype))
        self.messages[topic] = self.messages.get(topic, 0) + 1

    @staticmethod
    def _latched_qos() -> tuple:
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        zero = QosTime(sec=0, nsec=0)
        return (Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                    QosDurability.TRANSIENT_LOCAL, zero, zero, QosLiveliness.AUTOMATIC, zero,
                    False),)

    def _header(self, t_ns: int, frame: str) -> Any:
        return self._t["std_msgs/msg/Header"](stamp=_stamp(t_ns, self._t), frame_id=frame)

    def _transform(self, t_ns: int, parent: str, child: str, x: float, y: float,
                   th: float) -> Any:
        t = self._t
        return t["geometry_msgs/msg/TransformStamped"](
            header=self._header(t_ns, parent), child_frame_id=child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=t["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
                rotation=_yaw_quaternion(float(th), t)))

    def _grid_msg(self, t_ns: int, grid: EvidenceGrid, data: np.ndarray) -> Any:
        t = self._t
        ny, nx = grid.shape
        info = t["nav_msgs/msg/MapMetaData"](
            map_load_time=_stamp(t_ns, t), resolution=float(grid.cell_size_m), width=nx,
            height=ny, origin=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=grid.x_min_m, y=grid.y_min_m, z=0.0),
                orientation=_yaw_quaternion(0.0, t)))
        # rows along +y from the origin, columns along +x: the grid's own layout, row-major
        flat = np.ascontiguousarray(data, dtype=np.int8).reshape(-1)
        return t["nav_msgs/msg/OccupancyGrid"](header=self._header(t_ns, "map"), info=info,
                                               data=flat)

    def _write_maps(self, t_ns: int, grid: EvidenceGrid) -> None:
        dec = _OCCUPANCY[np.asarray(grid.decisions())]
        self._write("/map", "nav_msgs/msg/OccupancyGrid", self._grid_msg(t_ns, grid, dec), t_ns)
        # BetP(O) in [0, 1] as a percentage (clipped: rounding must not leave 0..100)
        bel = np.clip(np.rint(grid.betp_occupied() * 100.0), 0, 100).astype(np.int8)
        self._write("/belief", "nav_msgs/msg/OccupancyGrid", self._grid_msg(t_ns, grid, bel),
                    t_ns)
        if self._plan is not None:
            self._write("/plan", "nav_msgs/msg/Path", self._path(t_ns, self._plan()), t_ns)
        if self._last_robots:
            self._robots.maps(t_ns, self._last_robots, occupancy=_OCCUPANCY)
        self._map_written_ns = t_ns

    def _write_static(self, t_ns: int, robot_pose: np.ndarray, sonar_poses: np.ndarray,
                      grid: EvidenceGrid, robots: list | None = None) -> None:
        t = self._t
        x, y, th = (float(v) for v in robot_pose)
        c, s = math.cos(th), math.sin(th)
        tfs = [self._transform(t_ns, "map", "odom", 0.0, 0.0, 0.0)]
        for i, (sx, sy, sth) in enumerate(np.asarray(sonar_poses, dtype=np.float64)):
            dx, dy = sx - x, sy - y  # the sonar in the robot's frame: rotate by -heading
            rel_th = math.remainder(float(sth) - th, math.tau)
            tfs.append(self._transform(t_ns, "base_link", f"sonar_{i}", c * dx + s * dy,
                                       -s * dx + c * dy, rel_th))
            self._frames.append(f"sonar_{i}")
        if self.world.laser is not None:  # the laser's mount on the robot (m, deg)
            lx, ly, lth = self.world.laser.pose
            tfs.append(self._transform(t_ns, "base_link", "laser", lx, ly, math.radians(lth)))
            self._frames.append("laser")
        if robots:
            tfs += self._robots.static_transforms(t_ns, robots)
        self._write("/tf_static", "tf2_msgs/msg/TFMessage",
                    t["tf2_msgs/msg/TFMessage"](transforms=tfs), t_ns, latched=True)
        from robosim.world.truth import grid_truth

        truth = _OCCUPANCY[np.asarray(grid_truth(self.world, grid), dtype=np.intp)]
        self._write("/truth", "nav_msgs/msg/OccupancyGrid", self._grid_msg(t_ns, grid, truth),
                    t_ns, latched=True)
        self._write("/walls", "visualization_msgs/msg/MarkerArray", self._walls(t_ns), t_ns,
                    latched=True)

    def _marker(self, t_ns: int, *, ns: str, marker_id: int, kind: int, pose: Any,
                scale: tuple[float, float, float], colour: tuple[float, float, float],
                points: list) -> Any:
        """One ``visualization_msgs/Marker`` in frame ``map`` (every field set: CDR has no
        defaults)."""
        t = self._t
        Marker = t["visualization_msgs/msg/Marker"]
        r, g, b = colour
        return Marker(
            header=self._header(t_ns, "map"), ns=ns, id=marker_id, type=kind,
            action=Marker.ADD, pose=pose,
            scale=t["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1], z=scale[2]),
            color=t["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=1.0),
            lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False, points=points, colors=[],
            texture_resource="", texture=t["sensor_msgs/msg/CompressedImage"](
                header=self._header(0, ""), format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=t["visualization_msgs/msg/MeshFile"](filename="",
                                                           data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False)

    def _pose(self, x: float, y: float, z: float, th: float) -> Any:
        t = self._t
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
            orientation=_yaw_quaternion(float(th), t))

    def _walls(self, t_ns: int) -> Any:
        t = self._t
        caps = self.world.capsules()
        markers: list[Any] = []
        grey = (0.35, 0.35, 0.35)
        Marker = t["visualization_msgs/msg/Marker"]
        Point = t["geometry_msgs/msg/Point"]
        a, b, r = caps.a, caps.b, caps.radius
        post = np.all(a == b, axis=1)
        for radius in np.unique(r[~post]):
            sel = np.flatnonzero(~post & (r == radius))
            pts = [Point(x=float(p[0]), y=float(p[1]), z=0.0)
                   for k in sel for p in (a[k], b[k])]
            markers.append(self._marker(
                t_ns, ns="walls", marker_id=len(markers), kind=Marker.LINE_LIST,
                pose=self._pose(0.0, 0.0, 0.0, 0.0), scale=(2.0 * float(radius), 0.0, 0.0),
                colour=grey, points=pts))
        for k in np.flatnonzero(post):
            d = 2.0 * float(r[k])
            markers.append(self._marker(
                t_ns, ns="walls", marker_id=len(markers), kind=Marker.CYLINDER,
                pose=self._pose(a[k, 0], a[k, 1], 0.0, 0.0), scale=(d, d, 0.1), colour=grey,
                points=[]))
        return t["visualization_msgs/msg/MarkerArray"](markers=markers)

    def _movers(self, t_ns: int, states: np.ndarray) -> Any:
        """The movers at ``states (m, 3)`` (x m, y m, heading rad): a disc as a cylinder, a
        box as a cube (length along its heading), 0.3 m tall, standing on the floor."""
        t = self._t
        Marker = t["visualization_msgs/msg/Marker"]
        movers = self.world.movers
        if len(states) != len(movers):
            raise ValueError(f"bag: {len(states)} mover states, the world has {len(movers)} "
                             "movers")
        h = MOVER_HEIGHT_M
        markers = []
        for i, (m, (x, y, th)) in enumerate(zip(movers, states, strict=True)):
            if m.box is None:
                kind, scale = Marker.CYLINDER, (2.0 * m.radius, 2.0 * m.radius, h)
            else:
                kind, scale = Marker.CUBE, (float(m.box[0]), float(m.box[1]), h)
            markers.append(self._marker(t_ns, ns="movers", marker_id=i, kind=kind,
                                        pose=self._pose(x, y, h / 2.0, th), scale=scale,
                                        colour=(0.9, 0.45, 0.1), points=[]))
        return t["visualization_msgs/msg/MarkerArray"](markers=markers)

    def _scan(self, t_ns: int, ranges_m: np.ndarray) -> Any:
        t = self._t
        laser = self.world.laser
        if laser is None:
            raise ValueError("bag: a laser scan, but the world has no laser")
        if self._scan_angles is None:
            from robosim.sensing.laser import beam_angles_rad

            self._scan_angles = beam_angles_rad(fov_rad=math.radians(laser.fov_deg),
                                                samples=laser.samples)
        ang = self._scan_angles
        ranges = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
        if len(ranges) != len(ang):
            raise ValueError(f"bag: a scan of {len(ranges)} beams, the laser has {len(ang)}")
        from robosim.sensing.laser import LASER_MIN_RANGE_M

        step = float(ang[1] - ang[0]) if len(ang) > 1 else 0.0
        return t["sensor_msgs/msg/LaserScan"](
            header=self._header(t_ns, "laser"), angle_min=float(ang[0]),
            angle_max=float(ang[-1]), angle_increment=step,
            time_increment=0.0,  # every beam at the reading's instant, as the simulation reads
            scan_time=self.dt_s, range_min=LASER_MIN_RANGE_M, range_max=float(laser.range_max_m),
            ranges=ranges.astype(np.float32), intensities=np.zeros(0, np.float32))

    def _path(self, t_ns: int, xy: np.ndarray) -> Any:
        """A ``nav_msgs/Path`` in ``map`` through ``xy (k, 2)`` (m), each pose heading to the
        next point (the last as the one before it)."""
        t = self._t
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        d = np.diff(xy, axis=0)
        heading = np.arctan2(d[:, 1], d[:, 0])
        if len(xy):  # the last point heads as the one before it (a lone point: along +x)
            heading = np.append(heading, heading[-1] if len(heading) else 0.0)
        PoseStamped = t["geometry_msgs/msg/PoseStamped"]
        poses = [PoseStamped(header=self._header(t_ns, "map"),
                             pose=self._pose(x, y, 0.0, th))
                 for (x, y), th in zip(xy, heading, strict=True)]
        return t["nav_msgs/msg/Path"](header=self._header(t_ns, "map"), poses=poses)

    def reading(self, *, robot_pose: np.ndarray | tuple[float, float, float],
                sonar_poses: np.ndarray, ranges_m: np.ndarray, grid: EvidenceGrid,
                scan_ranges_m: np.ndarray | None = None,
                mover_states: np.ndarray | None = None,
                plan: Callable[[], np.ndarray] | None = None,
                robots: list | None = None) -> None:
        """Write reading number :attr:`count` (stamped ``count * dt``): the robot's pose where
        the ring read (x m, y m, heading rad), the sonars' world poses ``(s, 3)``, their ranges
        ``(s,)`` (m, inf = no echo), and ``grid`` after the reading was fused; the laser's
        ranges ``(b,)`` (m) with a laser, the movers' states ``(m, 3)`` (x m, y m, heading
        rad) in a world with movers, and ``plan``: what gives the path ``(k, 2)`` (m) of
        ``/plan``, called only when the maps are written (None: no ``/plan``); ``robots``: the
        further robots (:class:`robosim.viz.bag_robots.RobotReading`, the world's order)."""
        if self._done or self._finished:
            raise ValueError("bag writer is closed")
        t = self._t
        k = self.count
        time_s = k * self.dt_s
        t_ns = round(time_s * 1e9)
        x, y, th = (float(v) for v in robot_pose)
        if k == 0:
            self._write_static(t_ns, np.asarray(robot_pose), sonar_poses, grid, robots)
        self._write("/tf", "tf2_msgs/msg/TFMessage", t["tf2_msgs/msg/TFMessage"](
            transforms=[self._transform(t_ns, "odom", "base_link", x, y, th),
                        *(self._robots.transforms(t_ns, robots) if robots else ())]), t_ns)
        vx = wz = 0.0
        if self._prev_pose is not None:
            px, py, pth = self._prev_pose
            c, s = math.cos(pth), math.sin(pth)
            vx = (c * (x - px) + s * (y - py)) / self.dt_s  # forward speed in base_link, m/s
            wz = math.remainder(th - pth, math.tau) / self.dt_s
        self._prev_pose = (x, y, th)
        V3 = t["geometry_msgs/msg/Vector3"]
        cov = np.zeros(36, dtype=np.float64)  # unknown: robosim models no covariance
        odom = t["nav_msgs/msg/Odometry"](
            header=self._header(t_ns, "odom"), child_frame_id="base_link",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=_yaw_quaternion(th, t)), covariance=cov),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=V3(x=vx, y=0.0, z=0.0),
                                                   angular=V3(x=0.0, y=0.0, z=wz)),
                covariance=cov))
        self._write("/odom", "nav_msgs/msg/Odometry", odom, t_ns)
        sonar = self.world.sonar
        Range = t["sensor_msgs/msg/Range"]
        for i, r in enumerate(np.asarray(ranges_m, dtype=np.float64)):
            self._write(f"/sonar/{i}", "sensor_msgs/msg/Range", Range(
                header=self._header(t_ns, f"sonar_{i}"), radiation_type=Range.ULTRASOUND,
                field_of_view=math.radians(sonar.divergence), min_range=float(sonar.min_range),
                max_range=float(sonar.max_range), range=float(r)), t_ns)
        if scan_ranges_m is not None:
            self._write("/scan", "sensor_msgs/msg/LaserScan", self._scan(t_ns, scan_ranges_m),
                        t_ns)
        if mover_states is not None and self.world.movers:
            self._write("/movers", "visualization_msgs/msg/MarkerArray",
                        self._movers(t_ns, np.asarray(mover_states, dtype=np.float64)), t_ns)
        if robots:
            self._robots.write(t_ns, robots, dt_s=self.dt_s)
        self._plan = plan
        self._last_robots = robots
        if time_s >= self._next_map_s - 1e-9:
            self._write_maps(t_ns, grid)
            while self._next_map_s <= time_s + 1e-9:
                self._next_map_s += self.map_period_s
        self._last = (t_ns, grid)
        self.count += 1

    # -- AtomicWriter
    def _finish(self) -> None:
        if self._last is None:
            raise ValueError(f"bag {self.path}: no readings were written")
        t_ns, grid = self._last
        if self._map_written_ns != t_ns:  # the final grid is the last /map and /belief
            self._write_maps(t_ns, grid)
        self._w.close()
        mcap = self._dir / self.path.stem / f"{self.path.stem}.mcap"
        assert self.tmp_path is not None
        os.replace(mcap, self.tmp_path)
        shutil.rmtree(self._dir, ignore_errors=True)

    def _cleanup(self) -> None:
        with contextlib.suppress(BaseException):
            self._w.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    def abort(self) -> None:
        super().abort()
        d = getattr(self, "_dir", None)
        if d is not None:  # also when the rosbags writer never opened
            shutil.rmtree(d, ignore_errors=True)


class BagRecorder:
    """A ``run(on_step=...)`` hook feeding each new reading of the run to ``writer``; it reads
    the simulation, never changes it."""

    def __init__(self, writer: BagWriter) -> None:
        self.writer = writer
        self._seen = 0

    def __call__(self, sim: Simulation) -> None:
        from robosim.viz import bag_robots

        if sim.readings > self._seen:  # one reading per control step at most
            self._seen = sim.readings
            self.writer.reading(
                robot_pose=sim.sensed_pose, sonar_poses=sim.sonar_poses, ranges_m=sim.ranges_m,
                grid=sim.grid, scan_ranges_m=None if sim.laser is None else sim.laser.ranges_m,
                mover_states=sim.mover_states if sim.movers is not None else None,
                plan=_plan_of(sim), robots=bag_robots.of_simulation(sim))


def _plan_of(sim: Simulation) -> Callable[[], np.ndarray] | None:
    """What gives the path down the planner's field from the pose it planned from (the believed
    pose of the reading), or None for a controller without one."""
    descent = getattr(sim.controller, "descent_path", None)
    if descent is None:
        return None
    x, y, _ = sim.sensed_estimate
    grid = sim.grid
    return lambda: descent(grid, x_m=x, y_m=y)


def write_trace_bag(path: str | os.PathLike, trace: Trace, *, rule: str | None = None,
                    map_rate_hz: float = DEFAULT_MAP_RATE_HZ,
                    on_reading: Callable[[int], None] | None = None) -> dict[str, int]:
    """The bag of a saved trace: its readings replayed into a fresh grid of its world
    (:func:`robosim.sim.trace.replay_grid`, by ``rule``, default the run's), written as the
    run's bag is. With the run's rule it holds the run's messages. Returns the message count per
    topic."""
    from robosim.sim.trace import replay_grid
    from robosim.viz import bag_robots

    world = trace.to_world()
    with BagWriter(path, world=world, map_rate_hz=map_rate_hz) as w:
        def each(k: int, grid: EvidenceGrid) -> None:
            w.reading(robot_pose=trace.robot_poses[k], sonar_poses=trace.sonar_poses[k],
                      ranges_m=trace.ranges_m[k], grid=grid,
                      scan_ranges_m=(None if trace.laser_ranges_m is None
                                     else trace.laser_ranges_m[k]),
                      mover_states=trace.mover_states[k] if world.movers else None,
                      robots=(bag_robots.of_trace(trace.robot_states[k])
                              if world.robots and len(trace.robot_states) else None))
            if on_reading is not None:
                on_reading(k)

        replay_grid(trace, world=world, rule=rule, on_reading=each)
    return dict(w.messages)
