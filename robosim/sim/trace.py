"""What a run sensed and did, step by step, saved so that its map can be rebuilt exactly.

A :class:`Trace` holds, for every ring reading of a run in order, the robot's pose when it read
(x m, y m, heading rad), the sonars' world poses ``(n_sonars, 3)``, their ranges (metres, inf =
no echo) and the command that followed ((v m/s, omega rad/s); NaN where none did, e.g. the
controller said stuck), each mover's pose at the reading (``mover_states``; a trace of a world
without movers has no such key), plus the world (as its validated dict), the walls it ran among
(its capsules) and how the run ended. With a
``localization`` other than ``truth`` it also holds the believed pose at each reading
(``estimated_poses``), and the sonars' world poses are those the grid fused: computed from the
belief (the ranges were measured at the true pose).

A trace is self-contained: :meth:`Trace.to_world` makes the recorded world from the trace alone,
its walls the recorded capsules, and never opens a file the trace names (a crafted trace whose
``map.file`` names a system file makes nothing read it). A trace without its walls (written
before they were stored) still loads when its world names no map file (its walls are then the
world's own keys); one that names a map file is refused, saying to record it again.
:class:`TraceRecorder` is a ``run(on_step=...)`` hook that fills one; :func:`replay_grid` feeds
the recorded readings into a fresh grid, which reproduces the run's masses bit for bit (the same
readings, fused in the same order by the same compiled update; a laser's scans, recorded with
the key ``laser_ranges_m``, after the ring's, as the run fuses them); :func:`resense_all` reads
the ring and the laser again along the recorded poses, which with the world's own seed and sensor
settings gives the recorded readings again, and with others (another seed, ``sonar.dropout``)
new readings along the same path (what ``robosim compare --replay`` uses).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim.simulation import Simulation
    from robosim.world.schema import World

#: The version of the trace file's layout.
TRACE_FORMAT = 1


def capsules_digest(world: World) -> str:
    """A digest of a world's wall geometry (its capsules): two worlds with the same digest have
    the same walls, so a trajectory recorded in one can be driven in the other."""
    caps = world.capsules()
    return _digest(caps.a, caps.b, caps.radius)


def _digest(a: np.ndarray, b: np.ndarray, radius: np.ndarray) -> str:
    h = hashlib.sha256()
    for arr in (a, b, radius):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Trace:
    """A run's readings and commands (see the module's docstring); arrays have one row per
    reading: ``robot_poses (n, 3)``, ``sonar_poses (n, s, 3)``, ``ranges_m (n, s)``,
    ``commands (n, 2)``."""

    robot_poses: np.ndarray
    sonar_poses: np.ndarray
    ranges_m: np.ndarray
    commands: np.ndarray
    world: dict[str, Any]
    base_dir: str | None
    walls_digest: str
    outcome: str
    success: bool
    sim_time_s: float
    path_length_m: float
    steps: int
    #: The run's walls, metres: capsule end points ``(k, 2)`` and ``(k, 2)`` and radii ``(k,)``
    #: (the world's border, walls and map, as it ran); ``None``: not recorded.
    walls_a: np.ndarray | None = None
    walls_b: np.ndarray | None = None
    walls_radius: np.ndarray | None = None
    #: ``(n, m, 3)``: each mover's (x m, y m, heading rad) at each reading (m = 0: no movers)
    mover_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    #: The believed pose at each reading ``(n, 3)``; ``None``: the belief was the truth.
    estimated_poses: np.ndarray | None = None
    #: Which sonars each reading fused ``(n, s)`` bool, with the ring fired in sequence (the
    #: others hold their last reading); ``None``: all of them, every reading.
    fired: np.ndarray | None = None
    #: With a laser: its world pose as fused at each reading ``(n, 3)`` (x m, y m, heading rad;
    #: from the believed pose when that is not the truth) and its ranges ``(n, b)`` (m, inf = no
    #: return) along the world's beam angles; ``None``: no laser.
    laser_poses: np.ndarray | None = None
    laser_ranges_m: np.ndarray | None = None
    #: ``(n, r, 3)``: each further robot's (x m, y m, heading rad) at each reading, as the
    #: first robot's sensors saw it (r = 0: no further robots, ``robots:``)
    robot_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))

    def __len__(self) -> int:
        return len(self.ranges_m)

    @property
    def self_contained(self) -> bool:
        """Whether :meth:`to_world` needs no file: the walls are recorded, or the world names
        no map file."""
        return self.walls_a is not None or "map" not in self.world

    def to_world(self) -> World:
        """The recorded world, validated again, from the trace alone: its walls the recorded
        capsules (its ``map`` key, which names a file, left out), or, in a trace without them,
        the world's own walls. ``ValueError`` for a trace that is not :attr:`self_contained`."""
        from robosim.geometry import Capsules
        from robosim.world.loading import make_world

        if self.walls_a is None:
            if not self.self_contained:
                raise ValueError(NOT_SELF_CONTAINED)
            return make_world(dict(self.world), "the trace's world", None)
        caps = Capsules(self.walls_a, self.walls_b, self.walls_radius)
        data = {k: v for k, v in self.world.items() if k != "map"}
        return make_world(data, "the trace's world", None,
                          (caps, [(len(caps), "the trace's walls")], None))

    def arrays(self) -> dict[str, np.ndarray]:
        """The trace as the arrays of its ``.npz`` file (no pickled objects)."""
        movers = {"mover_states": self.mover_states} if self.mover_states.shape[1:2] != (0,) \
            else {}
        return {
            **movers,
            "format": np.array(TRACE_FORMAT),
            "robot_poses": self.robot_poses, "sonar_poses": self.sonar_poses,
            "ranges_m": self.ranges_m, "commands": self.commands,
            "world_json": np.array(json.dumps(self.world, sort_keys=True)),
            "base_dir": np.array("" if self.base_dir is None else self.base_dir),
            "walls_digest": np.array(self.walls_digest),
            "outcome": np.array(self.outcome), "success": np.array(self.success),
            "sim_time_s": np.array(self.sim_time_s),
            "path_length_m": np.array(self.path_length_m), "steps": np.array(self.steps),
            **({} if self.walls_a is None else {
                "walls_a": self.walls_a, "walls_b": self.walls_b,
                "walls_radius": self.walls_radius}),
            **({} if self.estimated_poses is None
               else {"estimated_poses": self.estimated_poses}),
            **({} if self.fired is None else {"fired": self.fired}),
            **({} if self.laser_ranges_m is None else {
                "laser_poses": self.laser_poses, "laser_ranges_m": self.laser_ranges_m}),
            **({"robot_states": self.robot_states} if self.robot_states.shape[1:2] != (0,)
               else {}),
        }

    def save(self, path: str | Path) -> None:
        """Write the trace to ``path`` (``.npz``), atomically."""
        from robosim.atomic import save_npz_atomic

        save_npz_atomic(path, self.arrays())

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        """Read a trace written by :meth:`save`; ``UsageError`` naming the file if it is not
        one."""
        from robosim.errors import UsageError
        from robosim.limits import LimitError, check_input_file, check_npz_unpacked
        from robosim.sim.trace_schema import check_trace

        try:
            check_input_file(Path(path), "trace")  # a FIFO blocked np.load for ever
            check_npz_unpacked(Path(path), "trace")
            _check_readings(Path(path))  # from the headers, before any array is read
            with np.load(path, allow_pickle=False) as npz:
                z = check_trace(npz, str(path))  # keys, kinds, shapes, ranges
                if int(z["format"]) != TRACE_FORMAT:
                    raise UsageError(f"{path}: trace format {int(z['format'])}, expected "
                                     f"{TRACE_FORMAT}")
                base = str(z["base_dir"])
                trace = cls(
                    robot_poses=z["robot_poses"], sonar_poses=z["sonar_poses"],
                    ranges_m=z["ranges_m"], commands=z["commands"],
                    world=json.loads(str(z["world_json"])), base_dir=base or None,
                    walls_digest=str(z["walls_digest"]), outcome=str(z["outcome"]),
                    success=bool(z["success"]), sim_time_s=float(z["sim_time_s"]),
                    path_length_m=float(z["path_length_m"]), steps=int(z["steps"]),
                    **_walls(npz, path),
                    **({"mover_states": z["mover_states"]} if "mover_states" in z else {}),
                    estimated_poses=z.get("estimated_poses"),
                    fired=z["fired"].astype(bool) if "fired" in z else None,
                    **_laser(z, path),
                    **({"robot_states": z["robot_states"]} if "robot_states" in z else {}),
                )
                if not isinstance(trace.world, dict):
                    raise UsageError(f"{path}: world_json: expected a world (a mapping)")
                if not trace.self_contained:
                    raise UsageError(f"{path}: {NOT_SELF_CONTAINED}")
                return trace
        except FileNotFoundError:
            raise UsageError(f"{path}: trace file not found") from None
        except LimitError as exc:
            raise UsageError(str(exc)) from None
        except (OSError, KeyError, ValueError) as exc:
            if isinstance(exc, UsageError):
                raise
            what = "missing key " + str(exc) if isinstance(exc, KeyError) else "unreadable"
            raise UsageError(f"{path}: not a robosim trace (an .npz from robosim run "
                             f"--save-trace; {what})") from None


def _check_readings(path: Path) -> None:
    """The readings of the trace at ``path``, from its ``robot_poses`` header, at most
    ``ROBOSIM_MAX_TRACE_READINGS`` (``LimitError``), so that a long trace is refused before its
    arrays are read; a file that is no zip archive passes (``np.load`` names it)."""
    from robosim.errors import UsageError
    from robosim.evidence.grid_file import npz_headers
    from robosim.limits import check

    try:
        shape = npz_headers(path, str(path), what="trace").get("robot_poses", ((), None))[0]
    except UsageError:
        return  # the loader's own checks name what is wrong
    if shape:
        check(f"{path}: a trace of", shape[0], "ROBOSIM_MAX_TRACE_READINGS", unit="readings")


#: Why a trace that names a map file but holds no walls is refused, and what to do.
NOT_SELF_CONTAINED = ("world_json: the world names a map file (map.file) and the trace holds no "
                      "walls (walls_a, walls_b, walls_radius); robosim never reads a file a "
                      "trace names: record the run again with robosim run --save-trace")


def _walls(z: Any, path: str | Path) -> dict[str, np.ndarray]:
    """The recorded walls of an opened trace file ``z`` (none: an empty dict), checked: all
    three keys, float64 ``(k, 2)``, ``(k, 2)``, ``(k,)``, finite, radii >= 0, and the digest
    the trace gives (``walls_digest``). ``UsageError`` naming the file and the key."""
    from robosim.errors import UsageError

    keys = ("walls_a", "walls_b", "walls_radius")
    have = [k for k in keys if k in z.files]
    if not have:
        return {}
    if len(have) != len(keys):
        missing = ", ".join(k for k in keys if k not in have)
        raise UsageError(f"{path}: {missing}: missing beside {', '.join(have)}")
    a, b, r = (z[k] for k in keys)
    k_walls = len(r) if r.ndim else -1  # a 0-d radius: refused below, with its shape
    for key, arr, ndim in (("walls_a", a, 2), ("walls_b", b, 2), ("walls_radius", r, 1)):
        if arr.dtype != np.float64 or arr.ndim != ndim or (ndim == 2 and arr.shape[1] != 2) \
                or len(arr) != k_walls:
            raise UsageError(f"{path}: {key}: expected float64 of shape "
                             f"{'(k, 2)' if ndim == 2 else '(k,)'} with k = len(walls_radius), "
                             f"got {arr.dtype} {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise UsageError(f"{path}: {key}: expected finite numbers")
    if np.any(r < 0):
        raise UsageError(f"{path}: walls_radius: expected radii >= 0")
    if _digest(a, b, r) != str(z["walls_digest"]):
        raise UsageError(f"{path}: walls_a, walls_b, walls_radius: their digest is not the "
                         "trace's walls_digest (a damaged or edited trace)")
    return {"walls_a": a, "walls_b": b, "walls_radius": r}


def _laser(z: dict[str, np.ndarray], path: str | Path) -> dict[str, np.ndarray]:
    """The recorded laser scans of a checked trace ``z`` (none: an empty dict): both keys or
    neither, ranges > 0 (the grid refuses zero), as many beams as the world's laser has.
    ``UsageError`` naming the file and the key."""
    from robosim.errors import UsageError

    keys = ("laser_poses", "laser_ranges_m")
    have = [k for k in keys if k in z]
    if not have:
        return {}
    if len(have) != len(keys):
        missing = ", ".join(k for k in keys if k not in have)
        raise UsageError(f"{path}: {missing}: missing beside {', '.join(have)}")
    ranges = z["laser_ranges_m"]
    if ranges.size and not (ranges > 0.0).all():
        raise UsageError(f"{path}: laser_ranges_m: holds a range of 0 m (expected > 0, or inf "
                         "for no return)")
    laser = json.loads(str(z["world_json"])).get("laser")
    samples = laser.get("samples") if isinstance(laser, dict) else None
    if laser is None or samples != ranges.shape[1]:
        want = "no laser" if laser is None else f"a laser of {samples} beams"
        raise UsageError(f"{path}: laser_ranges_m: {ranges.shape[1]} beams per scan, but the "
                         f"trace's world has {want}")
    return {"laser_poses": z["laser_poses"], "laser_ranges_m": ranges}


class ScanFuser:
    """The laser of ``world`` as a run fuses it (its beam angles, inverse model and range),
    to fuse recorded scans into a grid as the run did; ``ValueError`` when ``world`` has no
    laser."""

    def __init__(self, world: World) -> None:
        from robosim.sim.scanning import LaserRig

        rig = LaserRig.from_world(world, world.capsules(), dt_s=world.limits.dt)
        if rig is None:
            raise ValueError("the trace holds laser scans; the world has no laser section")
        self.laser = rig.laser
        self.model = rig.model
        self.range_max_m = rig.range_max_m
        self.angles_rad = rig.laser.angles_rad

    def fuse(self, grid: EvidenceGrid, pose: np.ndarray, ranges_m: np.ndarray, *,
             beams: slice | None = None) -> int:
        """Fuse one scan (the laser's world pose (x m, y m, heading rad), its ranges ``(b,)``
        m; with ``beams``, those beams' ranges only) into ``grid`` as the run's laser does;
        the number of cell fusions."""
        angles = self.angles_rad if beams is None else self.angles_rad[beams]
        return grid.update_scan((float(pose[0]), float(pose[1]), float(pose[2])), angles,
                                ranges_m, model=self.model, max_range_m=self.range_max_m)


class TraceRecorder:
    """A ``run(on_step=...)`` hook recording every reading the run fuses; :meth:`trace` after the
    run. It reads the simulation, never changes it."""

    def __init__(self) -> None:
        self._robot: list[tuple[float, float, float]] = []
        self._sonar: list[np.ndarray] = []
        self._ranges: list[np.ndarray] = []
        self._cmd: list[tuple[float, float]] = []
        self._movers: list[np.ndarray] = []
        self._est: list[tuple[float, float, float]] = []
        self._fired: list[np.ndarray] = []
        self._laser_pose: list[tuple[float, float, float]] = []
        self._laser_ranges: list[np.ndarray] = []
        self._robots: list[np.ndarray] = []
        self._seen = 0
        self.sim: Simulation | None = None

    def __call__(self, sim: Simulation) -> None:
        self.sim = sim
        if sim.readings > self._seen:  # one reading per control step at most
            self._seen = sim.readings
            self._robot.append(sim.sensed_pose)
            self._sonar.append(np.array(sim.sonar_poses, dtype=np.float64))
            self._ranges.append(np.array(sim.ranges_m, dtype=np.float64))
            self._cmd.append(sim.command)
            self._movers.append(np.array(sim.mover_states, dtype=np.float64))
            self._est.append(sim.sensed_estimate)
            self._fired.append(np.array(sim.fired, dtype=bool))
            if sim.laser is not None:
                self._laser_pose.append(sim.laser.pose)
                self._laser_ranges.append(np.array(sim.laser.ranges_m, dtype=np.float64))
            if sim.robots is not None:
                self._robots.append(np.array(sim.robots.seen_states, dtype=np.float64))

    def trace(self) -> Trace:
        sim = self.sim
        if sim is None:
            raise RuntimeError("TraceRecorder: no run was recorded")
        s = sim.ring.n_sonars if sim.sonar_enabled else 0  # none: a laser alone
        n = len(self._ranges)
        base = sim.world.base_dir
        ok = sim.outcome == "goal" and not sim.physics.collisions
        caps = sim.world.capsules()
        return Trace(
            robot_poses=np.array(self._robot, dtype=np.float64).reshape(n, 3),
            sonar_poses=np.array(self._sonar, dtype=np.float64).reshape(n, s, 3),
            ranges_m=np.array(self._ranges, dtype=np.float64).reshape(n, s),
            commands=np.array(self._cmd, dtype=np.float64).reshape(n, 2),
            world=sim.world.model_dump(mode="json", exclude_none=True),
            base_dir=None if base is None else str(Path(base).resolve()),
            walls_digest=capsules_digest(sim.world), outcome=sim.outcome or "timeout",
            success=ok, sim_time_s=sim.time_s, path_length_m=sim.path_length_m,
            steps=sim.step,
            walls_a=np.array(caps.a, dtype=np.float64).reshape(-1, 2),
            walls_b=np.array(caps.b, dtype=np.float64).reshape(-1, 2),
            walls_radius=np.array(caps.radius, dtype=np.float64).reshape(-1),
            mover_states=np.array(self._movers, dtype=np.float64).reshape(
                n, len(sim.mover_states), 3),
            estimated_poses=(None if sim.estimator is None
                             else np.array(self._est, dtype=np.float64).reshape(n, 3)),
            fired=(None if sim.firing is None or s == 0
                   else np.array(self._fired, dtype=bool).reshape(n, s)),
            **({} if sim.laser is None else {
                "laser_poses": np.array(self._laser_pose, dtype=np.float64).reshape(n, 3),
                "laser_ranges_m": np.array(self._laser_ranges, dtype=np.float64).reshape(
                    n, sim.laser.laser.n_beams)}),
            robot_states=np.array(self._robots, dtype=np.float64).reshape(
                n, 0 if sim.robots is None else len(sim.robots), 3),
        )


def replay_grid(trace: Trace, *, world: World | None = None, rule: str | None = None,
                track_conflict: bool = False,
                on_reading: Callable[[int, EvidenceGrid], None] | None = None) -> EvidenceGrid:
    """A fresh grid of ``world`` (default: the trace's) fed the recorded readings in order, by
    ``rule`` (default: the world's); ``on_reading(k, grid)`` after reading k (0-based). With the
    trace's own world and rule the masses equal the run's, bit for bit."""
    from robosim.sim.simulation import make_grid

    w = trace.to_world() if world is None else world
    grid = make_grid(w, rule=rule, track_conflict=track_conflict)
    scans = None if trace.laser_ranges_m is None else ScanFuser(w)
    for k in range(len(trace)):
        if grid.adaptive.on:  # as the run: a control step passes before each reading
            grid.age(w.limits.dt)
        if trace.fired is None:
            grid.update(trace.sonar_poses[k], trace.ranges_m[k])
        else:
            f = trace.fired[k]
            grid.update(trace.sonar_poses[k][f], trace.ranges_m[k][f])
        if scans is not None:  # the laser after the ring, as the run fuses them
            scans.fuse(grid, trace.laser_poses[k], trace.laser_ranges_m[k])
        if on_reading is not None:
            on_reading(k, grid)
    return grid


def resense(trace: Trace, world: World) -> tuple[np.ndarray, np.ndarray]:
    """The ring of ``world`` read again at every recorded robot pose: the sonars' part of
    :func:`resense_all`, ``(sonar_poses (n, s, 3), ranges_m (n, s))``."""
    again = resense_all(trace, world)
    return again.sonar_poses, again.ranges_m


@dataclass(frozen=True)
class Resensed:
    """What :func:`resense_all` reads: the sonars' world poses ``(n, s, 3)`` and ranges
    ``(n, s)`` (s = 0 without a ring), and with a laser its world poses ``(n, 3)`` and ranges
    ``(n, b)`` (``None``: the world has no laser); metres, radians, inf = no echo."""

    sonar_poses: np.ndarray
    ranges_m: np.ndarray
    laser_poses: np.ndarray | None = None
    laser_ranges_m: np.ndarray | None = None

    def fuse(self, grid: EvidenceGrid, k: int, scans: ScanFuser | None) -> None:
        """Fuse reading ``k`` into ``grid`` as the run does: the ring, then the laser
        (``scans``: the world's, :class:`ScanFuser`; needed when there are laser scans)."""
        if self.ranges_m.shape[1]:
            grid.update_unchecked(np.ascontiguousarray(self.sonar_poses[k]),
                                  np.ascontiguousarray(self.ranges_m[k]))
        if self.laser_ranges_m is not None:
            assert scans is not None
            scans.fuse(grid, self.laser_poses[k], self.laser_ranges_m[k])


def resense_all(trace: Trace, world: World) -> Resensed:
    """The sensors of ``world`` read again at every recorded robot pose, in order, with a
    generator seeded by ``world.seed``: the ring (none with ``sonar.enabled: false``), then the
    laser when ``world`` has one, as a run reads them. ``world`` must have the trace's walls
    (``ValueError`` otherwise). With the recorded world (its seed and sensor settings) these are
    the recorded readings, bit for bit: each sensor draws a fixed number of variates per
    reading, and nothing else in a run draws from the generator. A trace with believed poses
    gives the sensors' poses from those, as the run fused them."""
    from robosim.sensing.ring import SonarRing
    from robosim.sim.simulation import ring_params

    if capsules_digest(world) != trace.walls_digest:
        raise ValueError("the world's walls differ from the trace's: its trajectory belongs to "
                         "another world")
    ring = SonarRing(world.capsules(), ring_params(world)) if world.sonar.enabled else None
    laser = None if world.laser is None else ScanFuser(world).laser
    rng = np.random.default_rng(world.seed)
    n = len(trace)
    s = 0 if ring is None else ring.n_sonars
    poses = np.empty((n, s, 3))
    ranges = np.empty((n, s))
    lposes = None if laser is None else np.empty((n, 3))
    lranges = None if laser is None else np.empty((n, laser.n_beams))
    shapes = None
    if world.movers:  # the movers where the run's sensors saw them
        from robosim.world.movers import Shapes, mover_capsules

        shapes = Shapes.of(world)
        if trace.mover_states.shape[:2] != (n, len(shapes)):
            raise ValueError(f"the world has {len(shapes)} movers; the trace records "
                             f"{trace.mover_states.shape[1]}")
    footprint = _robots_footprint(world, trace, n)
    for k in range(n):
        x, y, th = (float(v) for v in trace.robot_poses[k])
        dyn = None if shapes is None else mover_capsules(shapes, trace.mover_states[k])
        if footprint is not None:  # the further robots where the run's sensors saw them
            dyn = _with_robots(dyn, footprint, trace.robot_states[k])
        est = None if trace.estimated_poses is None else trace.estimated_poses[k]
        if ring is not None:
            poses[k], ranges[k] = ring.sense(x, y, th, rng, dynamic=dyn)
            if est is not None:
                poses[k] = ring.world_poses(*est)
        if laser is not None:  # after the ring, as the run reads it (LaserRig.sense)
            lpose, lranges[k] = laser.sense(x, y, th, rng, dynamic=dyn)
            if est is not None and tuple(float(v) for v in est) != (x, y, th):
                lpose = laser.world_pose(*(float(v) for v in est))
            lposes[k] = lpose
    return Resensed(poses, ranges, lposes, lranges)


def _robots_footprint(world: World, trace: Trace, n: int) -> np.ndarray | None:
    """The further robots' footprint ``(k, 2)`` (m, robot frame) of a world that has any, its
    trace checked to record them; ``None`` for a world without."""
    if not world.robots:
        return None
    from robosim.world.robot import robot_shape

    if trace.robot_states.shape[:2] != (n, len(world.robots)):
        raise ValueError(f"the world has {len(world.robots)} further robots; the trace records "
                         f"{trace.robot_states.shape[1]}")
    return robot_shape(world.robot.footprint, None).footprint_m


def _with_robots(dyn: Any, footprint: np.ndarray, states: np.ndarray) -> Any:
    """``dyn`` (capsules or ``None``) and the outlines of robots at ``states (r, 3)``."""
    from robosim.geometry import Capsules
    from robosim.world.fleet import footprints_capsules

    return Capsules.concat([*([] if dyn is None else [dyn]),
                            footprints_capsules(footprint, states)])


def trace_summary(trace: Trace) -> dict[str, Any]:
    """The navigation part of a run summary, from the trace: outcome, success, time, path."""
    return {"outcome": trace.outcome, "success": trace.success,
            "sim_time_s": round(trace.sim_time_s, 3), "steps": trace.steps,
            "path_length_m": round(trace.path_length_m, 3)}
