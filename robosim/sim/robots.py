"""The further robots of a run (``robots:``): each a body in the run's one pymunk space, sensing
the others, mapping into a grid of its own and deciding on its own.

Each control step, after the first robot has read its ring, every further robot still on its
way ends at its goal (within ``limits.goal_tolerance``) or reads its ring at its pose, among the
walls, the movers and the outlines of every other robot (the first one's included; the first
robot's ring sees the further robots' outlines the same way), fuses the reading into its own
grid by its own rule and asks its own controller for a command. The physics then drive every
body together, sub-step by sub-step (:class:`Traffic`, in the place of the movers' hook of
:class:`~robosim.sim.physics.Physics`). A contact between two robots is a
:class:`~robosim.sim.base.Collision` of kind ``"robot"`` for both. A further robot ends as the
first one does (``goal``, ``collision``, ``stuck``) and then stays where it stopped, an
obstacle every ring sees; the run ends with the first robot's run, and a further robot still on
its way then is ``timeout`` if the run reached its time limit, else ``running``. Its pose
is always the true one (``localization: truth``); its noise comes from a generator of its own,
seeded by the run's seed and its index, so the first robot's readings draw what they draw
without further robots.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pymunk

from robosim import pioneer
from robosim.control.base import Command, Observation, make
from robosim.errors import WorldError
from robosim.evidence.grid import EvidenceGrid
from robosim.geometry import Capsules
from robosim.sensing.base import RingParams
from robosim.sensing.echoes import EchoMemory
from robosim.sensing.ring import SonarRing
from robosim.sim.base import COLLISION, GOAL, STUCK, TIMEOUT, Collision, DriveLimits
from robosim.sim.physics import (
    _MOVER,
    _ROBOT,
    _WALL,
    WINDOW_MIN_CAPSULES,
    Physics,
    _footprint_clearance,
    _footprint_clearance_indexed,
)
from robosim.world.fleet import footprints_capsules, robot_view
from robosim.world.robot import RobotShape
from robosim.world.schema import World

#: The further robots' collision type (robosim.sim.physics: 1 the robot, 2 walls, 3 movers).
_OTHER = 4
#: The key that separates each further robot's random stream from the run's (both seeded by
#: the world's seed): robot ``i`` draws from ``SeedSequence(seed, spawn_key=(key, i))``.
ROBOTS_STREAM = 0x0B0
#: The outcome of a further robot still on its way when the first robot's run ended.
RUNNING = "running"


#: How a run builds a robot's grid and ring from its world (``robosim.sim.simulation``'s
#: ``make_grid`` and ``ring_params``, handed in: that module imports this one).
Parts = tuple[Callable[[World], EvidenceGrid], Callable[[World], RingParams]]


def drive_limits(world: World) -> DriveLimits:
    """The drive's limits of the world's robot model (m/s, rad/s, m/s², rad/s²)."""
    r = world.robot
    return DriveLimits(max_speed_mps=r.max_speed,
                       max_turn_rate_radps=math.radians(r.max_turn_rate),
                       max_accel_mps2=r.max_accel,
                       max_turn_accel_radps2=math.radians(r.max_turn_accel))


class Rover:
    """One further robot: its ring, grid, controller and body, and what it did."""

    def __init__(self, world: World, index: int, *, space: pymunk.Space, shape: RobotShape,
                 caps: Capsules, parts: Parts) -> None:
        make_grid, ring_params = parts
        view = robot_view(world, index)
        self.index = index
        self.view = view
        self.ring = SonarRing(caps, ring_params(view), sonar_poses=shape.sonar_poses)
        self.sonar_enabled = view.sonar.enabled
        self.rng = np.random.default_rng(
            np.random.SeedSequence(world.seed, spawn_key=(ROBOTS_STREAM, index)))
        self.grid = make_grid(view)
        self.rule = self.grid.rule
        self.controller = make(view.controller.type, dict(view.controller.params))
        self.controller_name = getattr(self.controller, "name", view.controller.type)
        self.limits = drive_limits(world)
        self.dt_s = view.limits.dt
        self.goal_xy = view.goal_xy
        self.goal_tolerance_m = view.limits.goal_tolerance
        self.footprint_m = shape.footprint_m
        self.radius_m = shape.radius_m
        self.echoes = EchoMemory(divergence_rad=self.ring.params.divergence_rad, dt_s=self.dt_s)
        x, y, th = view.start_pose
        verts = [tuple(v) for v in shape.footprint_m]
        self.body = pymunk.Body(pioneer.MASS_KG, pymunk.moment_for_poly(pioneer.MASS_KG, verts))
        self.body.position = (x, y)
        self.body.angle = th
        self.shape = pymunk.Poly(self.body, verts)
        self.shape.collision_type = _OTHER
        self.shape.friction = 0.5
        space.add(self.body, self.shape)
        self.pose = (float(x), float(y), float(th))
        #: The pose at the last reading (what a trace records).
        self.sensed_pose = self.pose
        self.v_mps = self.omega_radps = 0.0
        self.command = (0.0, 0.0)
        #: Normals (robot -> what it touches) of the last sub-step's contacts, as the first
        #: robot's: the drive does not push along them.
        self.normals: list[tuple[float, float]] = []
        self.collisions: list[Collision] = []
        self.outcome: str | None = None
        self.reason = ""
        self.steps = 0
        self.time_s = 0.0
        self.path_length_m = 0.0
        self._last_xy = (float(x), float(y))
        self._trace = [(float(x), float(y))]
        self._anchor = ((float(x), float(y)), 0.0)
        n = self.ring.n_sonars if self.sonar_enabled else 0
        self.sonar_poses = np.zeros((n, 3))
        self.ranges_m = np.full(n, math.inf)
        self.echo_points = np.zeros((0, 2))
        self.clearance_m = math.inf
        self.min_clearance_m = math.inf

    @property
    def active(self) -> bool:
        """Still on its way (no outcome yet)."""
        return self.outcome is None

    @property
    def trace(self) -> np.ndarray:
        """The true path so far ``(k, 2)``, metres."""
        return np.asarray(self._trace)

    def park(self, outcome: str, reason: str = "") -> None:
        """End this robot's run: its body stays where it stopped, immovable (kinematic, at
        rest), an obstacle for the others."""
        self.outcome, self.reason = outcome, reason
        self.v_mps = self.omega_radps = 0.0
        self.body.body_type = pymunk.Body.KINEMATIC
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0

    def observe(self, *, time_s: float, dynamic: Capsules | None) -> None:
        """End at the goal, or read the ring among ``dynamic`` (the movers and the other
        robots now), fuse it and take the controller's command (see the module)."""
        x, y, th = self.pose
        gx, gy = self.goal_xy
        if math.hypot(gx - x, gy - y) <= self.goal_tolerance_m:
            self.park(GOAL)
            return
        self.sensed_pose = self.pose
        if self.grid.adaptive.on:
            self.grid.age(self.dt_s)
        if self.sonar_enabled:
            self.sonar_poses, self.ranges_m = self.ring.sense(x, y, th, self.rng,
                                                              dynamic=dynamic)
            self.grid.update_unchecked(self.sonar_poses, self.ranges_m)
            self.echo_points = self.echoes.push(self.sonar_poses, self.ranges_m)
        lim = self.limits
        cmd: Command = self.controller(Observation(
            x_m=x, y_m=y, heading_rad=th, goal_xy=self.goal_xy,
            goal_tolerance_m=self.goal_tolerance_m, grid=self.grid, ranges_m=self.ranges_m,
            sonar_poses=self.sonar_poses, time_s=time_s, dt_s=self.dt_s,
            max_speed_mps=lim.max_speed_mps, max_turn_rate_radps=lim.max_turn_rate_radps,
            echo_points=self.echo_points, max_accel_mps2=lim.max_accel_mps2,
            max_turn_accel_radps2=lim.max_turn_accel_radps2, v_mps=self.v_mps,
            omega_radps=self.omega_radps))
        self.command = (cmd.v_mps, cmd.omega_radps)
        if cmd.stuck:
            self.park(STUCK, cmd.reason)
            return
        # The drive's speeds for this step within its limits, as Physics.step ramps the
        # first robot's.
        b = lim.max_speed_mps
        v = min(max(float(cmd.v_mps), -b), b)
        b = lim.max_turn_rate_radps
        w = min(max(float(cmd.omega_radps), -b), b)
        b = lim.max_accel_mps2 * self.dt_s
        self.v_mps += min(max(v - self.v_mps, -b), b)
        b = lim.max_turn_accel_radps2 * self.dt_s
        self.omega_radps += min(max(w - self.omega_radps, -b), b)

    @property
    def speed_mps(self) -> float:
        """The fastest any point of the footprint moves (m/s): |v| + |omega| R."""
        return abs(self.v_mps) + abs(self.omega_radps) * self.radius_m

    def drive(self, h_s: float) -> None:
        """Set the body's velocity for a sub-step of ``h_s`` seconds: along the chord of the
        arc the drive follows, less any push into what it touches (as Physics.step)."""
        body = self.body
        x, y = body.position
        self.path_length_m += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._last_xy = (float(x), float(y))
        if not self.active:
            return
        wh = self.omega_radps * h_s
        if abs(wh) > 1e-9:
            fwd = self.v_mps * math.sin(wh) / wh
            side = self.v_mps * (1.0 - math.cos(wh)) / wh
        else:
            fwd, side = self.v_mps, 0.0
        c, s = math.cos(body.angle), math.sin(body.angle)
        vx, vy = fwd * c - side * s, fwd * s + side * c
        for nx, ny in self.normals:
            into = vx * nx + vy * ny
            if into > 0.0:
                vx, vy = vx - into * nx, vy - into * ny
        body.velocity = (vx, vy)
        body.angular_velocity = self.omega_radps if not self.normals else 0.0
        self.normals = []

    def after_step(self, *, time_s: float, physics: Physics, stall_radius_m: float,
                   stall_time_s: float) -> None:
        """Read the pose the physics left, and end the run at a collision or without
        progress (as the first robot's)."""
        x, y = self.body.position
        self.path_length_m += math.hypot(x - self._last_xy[0], y - self._last_xy[1])
        self._last_xy = (float(x), float(y))
        self.pose = (float(x), float(y), float(self.body.angle))
        if not self.active:
            return
        self.steps += 1
        self.time_s = time_s
        self._trace.append(self._last_xy)
        self.clearance_m = wall_clearance(physics, self.footprint_m, self.radius_m, self.pose)
        self.min_clearance_m = min(self.min_clearance_m, self.clearance_m)
        if self.collisions:
            c = self.collisions[0]
            self.park(COLLISION, f"touched a {c.kind} at ({c.x_m:.2f}, {c.y_m:.2f})")
            return
        (ax, ay), t0 = self._anchor
        if math.hypot(x - ax, y - ay) > stall_radius_m:
            self._anchor = ((float(x), float(y)), time_s)
        elif time_s - t0 >= stall_time_s:
            self.park(STUCK, f"no progress: stayed within {stall_radius_m} m for "
                             f"{stall_time_s:g} s")

    def summary(self, *, timed_out: bool = False) -> dict:
        """What this robot did, JSON-ready (``--json``'s ``robots`` entries); ``timed_out``:
        the run ended at its time limit (a robot still on its way then is ``timeout``)."""
        kinds = [c.kind for c in self.collisions]
        return {
            "outcome": self.outcome or (TIMEOUT if timed_out else RUNNING),
            "success": self.outcome == GOAL and not self.collisions,
            "reason": self.reason,
            "sim_time_s": round(self.time_s, 3),
            "steps": self.steps,
            "path_length_m": round(self.path_length_m, 3),
            "collisions": len(kinds),
            "wall_collisions": kinds.count("wall"),
            "mover_collisions": kinds.count("mover"),
            "robot_collisions": kinds.count("robot"),
            "min_clearance_m": round(self.min_clearance_m, 4),
            "controller": self.controller_name,
            "rule": self.rule,
            "start": [round(v, 3) for v in self._trace[0]],
            "goal": list(self.goal_xy),
            "final_pose": [round(self.pose[0], 3), round(self.pose[1], 3),
                           round(math.degrees(self.pose[2]), 2)],
            "collision_events": [
                {"time_s": round(c.time_s, 3), "x_m": round(c.x_m, 3), "y_m": round(c.y_m, 3),
                 "kind": c.kind} for c in self.collisions],
        }


def wall_clearance(physics: Physics, footprint_m: np.ndarray, radius_m: float,
                   pose: tuple[float, float, float]) -> float:
    """The distance from a footprint at ``pose`` to the nearest wall surface (m), as
    :meth:`Physics.clearance_m` measures the first robot's."""
    caps = physics.caps
    if len(caps.radius) == 0:
        return math.inf
    x, y, th = pose
    ix = physics._index
    if ix is not None:
        return float(_footprint_clearance_indexed(
            footprint_m, x, y, th, radius_m, caps.a, caps.b, caps.radius, ix.x0_m, ix.y0_m,
            ix.bucket_m, ix.nx, ix.ny, ix.starts, ix.items))
    return float(_footprint_clearance(footprint_m, x, y, th, radius_m, caps.a, caps.b,
                                      caps.radius))


def _contact_point(arbiter: pymunk.Arbiter, body: pymunk.Body) -> tuple[float, float]:
    pts = arbiter.contact_point_set.points
    if pts:
        return float(pts[0].point_a.x), float(pts[0].point_a.y)
    x, y = body.position
    return float(x), float(y)


class Fleet:
    """The further robots of a run, in the first robot's physics (see the module)."""

    def __init__(self, world: World, physics: Physics, *, shape: RobotShape,
                 parts: Parts) -> None:
        if len(physics.caps) >= WINDOW_MIN_CAPSULES:  # the space holds only the first's walls
            raise WorldError(world.source, "robots",
                             f"further robots run among fewer than {WINDOW_MIN_CAPSULES:,} wall "
                             f"capsules (the map has {len(physics.caps):,})")
        self.physics = physics
        self.footprint_m = np.ascontiguousarray(shape.footprint_m, dtype=np.float64)
        self.first_radius_m = shape.radius_m
        self.rovers = [Rover(world, i, space=physics.space, shape=shape, caps=physics.caps,
                             parts=parts) for i in range(len(world.robots))]
        for r in self.rovers:
            r.clearance_m = r.min_clearance_m = wall_clearance(physics, r.footprint_m,
                                                               r.radius_m, r.pose)
        self._of_shape = {r.shape: r for r in self.rovers}
        #: The further robots' poses ``(r, 3)`` when the first robot's sensors last cast
        #: among their outlines (what a trace records: ``robot_states``).
        self.seen_states = self.states()
        self._now = Capsules.empty()
        self._keep: dict[tuple[int, int], np.ndarray] = {}
        self.stall_radius_m = world.limits.stall_radius
        self.stall_time_s = world.limits.stall_time
        space = physics.space
        space.on_collision(_ROBOT, _OTHER, begin=self._first_begin, pre_solve=self._first_touch)
        space.on_collision(_OTHER, _WALL, begin=self._begin("wall"), pre_solve=self._touch)
        space.on_collision(_OTHER, _MOVER, begin=self._begin("mover"), pre_solve=self._touch)
        space.on_collision(_OTHER, _OTHER, begin=self._both_begin, pre_solve=self._both_touch)
        physics.movers = Traffic(physics.movers, self)  # type: ignore[assignment]

    @staticmethod
    def of(world: World, physics: Physics, *, shape: RobotShape, parts: Parts) -> Fleet | None:
        """The further robots of ``world`` in ``physics``, or ``None`` for a world without;
        ``parts``: how a robot's grid and ring are built (:data:`Parts`)."""
        return Fleet(world, physics, shape=shape, parts=parts) if world.robots else None

    def __len__(self) -> int:
        return len(self.rovers)

    def __iter__(self) -> Iterator[Rover]:
        """The further robots in the world's order (what the renderer draws)."""
        return iter(self.rovers)

    # --- contacts: each a Collision of the robot's, kind "robot" between two robots ---------

    def _record(self, rover: Rover, arbiter: pymunk.Arbiter, kind: str) -> None:
        x, y = _contact_point(arbiter, rover.body)
        rover.collisions.append(Collision(self.physics.time_s, x, y, kind))  # type: ignore

    def _begin(self, kind: str):
        def begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
            self._record(self._of_shape[arbiter.shapes[0]], arbiter, kind)
        return begin

    def _touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        n = arbiter.contact_point_set.normal
        self._of_shape[arbiter.shapes[0]].normals.append((float(n.x), float(n.y)))

    def _first_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.physics._on_contact(arbiter, space, data, kind="robot")
        self._record(self._of_shape[arbiter.shapes[1]], arbiter, "robot")

    def _first_touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.physics._touching(arbiter, space, data)
        n = arbiter.contact_point_set.normal
        self._of_shape[arbiter.shapes[1]].normals.append((-float(n.x), -float(n.y)))

    def _both_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        for shape in arbiter.shapes:
            self._record(self._of_shape[shape], arbiter, "robot")

    def _both_touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        n = arbiter.contact_point_set.normal
        a, b = (self._of_shape[s] for s in arbiter.shapes)
        a.normals.append((float(n.x), float(n.y)))
        b.normals.append((-float(n.x), -float(n.y)))

    # --- a control step ------------------------------------------------------------------------

    def states(self) -> np.ndarray:
        """Every further robot's true pose now ``(r, 3)`` (x m, y m, heading rad)."""
        return np.array([r.pose for r in self.rovers], dtype=np.float64).reshape(-1, 3)

    def sensed_states(self) -> np.ndarray:
        """Every further robot's pose at its last reading ``(r, 3)`` (where it stopped, once
        its run has ended)."""
        return np.array([r.sensed_pose if r.active else r.pose for r in self.rovers],
                        dtype=np.float64).reshape(-1, 3)

    def seen_by_first(self, dynamic: Capsules | None, *,
                      first_pose: tuple[float, float, float]) -> Capsules:
        """What the first robot's sensors cast among beside the walls: ``dynamic`` (the
        movers, or ``None``) and the further robots' outlines. Every robot's outline now
        (the first at ``first_pose``) is kept for :meth:`observe`, which follows at the same
        instant."""
        self.seen_states = self.states()
        every = footprints_capsules(self.footprint_m, np.vstack([first_pose, self.seen_states]))
        parts = [every] if dynamic is None else [dynamic, every]
        self._now = Capsules.concat(parts)
        return self._among(0, len(self._now) - len(every))

    def _among(self, robot: int, movers: int) -> Capsules:
        """The capsules of :meth:`seen_by_first` but robot ``robot``'s own outline (0 the
        first robot, ``i + 1`` further robot ``i``); ``movers``: the movers' capsules before
        the robots' (the same every step)."""
        key = (robot, movers)
        keep = self._keep.get(key)
        if keep is None:
            k = len(self.footprint_m)
            keep = np.r_[0:movers + robot * k, movers + (robot + 1) * k:len(self._now)]
            self._keep[key] = keep
        now = self._now
        return Capsules(now.a[keep], now.b[keep], now.radius[keep])

    def observe(self, *, movers: Capsules | None, time_s: float) -> None:
        """Every further robot on its way senses and decides, all at the same instant (the
        poses before any of them moves, the outlines :meth:`seen_by_first` kept);
        ``movers``: the movers' outlines now."""
        m = 0 if movers is None else len(movers)
        for i, r in enumerate(self.rovers):
            if r.active:
                r.observe(time_s=time_s, dynamic=self._among(i + 1, m))

    def after_step(self, *, time_s: float) -> None:
        """After the physics' step: every robot's pose, collisions and progress."""
        for r in self.rovers:
            r.after_step(time_s=time_s, physics=self.physics,
                         stall_radius_m=self.stall_radius_m, stall_time_s=self.stall_time_s)

    def summaries(self, *, timed_out: bool = False) -> tuple[dict, ...]:
        """Every further robot's :meth:`Rover.summary`, in the world's order (``timed_out``:
        the run ended at its time limit)."""
        return tuple(r.summary(timed_out=timed_out) for r in self.rovers)

    # --- the physics' sub-steps (through Traffic) -----------------------------------------------

    def substeps(self, *, x_m: float, y_m: float, robot_speed_mps: float, dt_s: float,
                 max_substep_m: float, movers: object | None, t_s: float) -> int:
        """Sub-steps a step needs so that no further robot closes more than
        ``max_substep_m`` on a wall, a mover or another robot (the first one at (x, y) moving
        at ``robot_speed_mps``) in one; 1 when none is near anything it could reach."""
        n = 1
        bodies = [(x_m, y_m, self.first_radius_m, robot_speed_mps)] + [
            (r.pose[0], r.pose[1], r.radius_m, r.speed_mps) for r in self.rovers]
        for r in self.rovers:
            if not r.active:
                continue
            reach = r.speed_mps * dt_s
            if r.clearance_m <= reach + 2.0 * max_substep_m:
                n = max(n, math.ceil(reach / max_substep_m))
            if movers is not None:
                n = max(n, movers.substeps(x_m=r.pose[0], y_m=r.pose[1], t_s=t_s,  # type: ignore
                                           robot_speed_mps=r.speed_mps, dt_s=dt_s,
                                           max_substep_m=max_substep_m))
        for i, (xi, yi, ri, si) in enumerate(bodies):
            for xj, yj, rj, sj in bodies[i + 1:]:
                closing = (si + sj) * dt_s
                if math.hypot(xi - xj, yi - yj) - ri - rj <= closing + 2.0 * max_substep_m:
                    n = max(n, math.ceil(closing / max_substep_m))
        return max(n, 1)

    def drive(self, h_s: float) -> None:
        for r in self.rovers:
            r.drive(h_s)


class Traffic:
    """What moves in the physics beside the first robot: the movers (or none) and the
    further robots, behind the movers' hook of :class:`Physics` (``substeps``, ``drive``)."""

    def __init__(self, movers: object | None, fleet: Fleet) -> None:
        self.movers = movers
        self.fleet = fleet

    def substeps(self, *, x_m: float, y_m: float, t_s: float, robot_speed_mps: float,
                 dt_s: float, max_substep_m: float) -> int:
        n = 1 if self.movers is None else self.movers.substeps(  # type: ignore[attr-defined]
            x_m=x_m, y_m=y_m, t_s=t_s, robot_speed_mps=robot_speed_mps, dt_s=dt_s,
            max_substep_m=max_substep_m)
        return max(n, self.fleet.substeps(x_m=x_m, y_m=y_m, robot_speed_mps=robot_speed_mps,
                                          dt_s=dt_s, max_substep_m=max_substep_m,
                                          movers=self.movers, t_s=t_s))

    def drive(self, t_s: float, h_s: float, *, place: bool = True) -> None:
        if self.movers is not None:
            self.movers.drive(t_s, h_s, place=place)  # type: ignore[attr-defined]
        self.fleet.drive(h_s)
