"""The run loop: sense, map, decide, move, until the goal, a collision, the time limit, or stuck.

Each control step (``limits.dt`` seconds) the ring is read at the robot's pose, the readings are
fused into the evidence grid, the controller turns what the robot knows into a (v, omega)
command, and the physics advance by one control step in sub-steps.

A step is two halves, :meth:`Simulation.observe` (the end checks, sensing, fusion: what a
controller sees) and :meth:`Simulation.step_with` (a command driven, the end checks after
moving); :meth:`Simulation.advance` joins them with the world's controller between, and a
command from outside (a learning agent's, ``robosim.gym``) goes to ``step_with`` directly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from robosim._jit import compile_seconds
from robosim.control.base import Command, Controller, Observation, make
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.inverse_model import InverseModel
from robosim.geometry import Capsules
from robosim.sensing.base import RingParams
from robosim.sensing.echoes import EchoMemory
from robosim.sensing.failures import FiringSchedule, read_in_sequence
from robosim.sensing.odometry import OdometryParams, PoseErrorStats, make_estimator
from robosim.sensing.ring import SonarRing
from robosim.signals import raise_if_lost
from robosim.sim.base import COLLISION, GOAL, STUCK, TIMEOUT, DriveLimits, RunResult
from robosim.sim.movers import Movers
from robosim.sim.physics import Physics
from robosim.sim.robots import Fleet
from robosim.sim.scanning import LaserRig, joined_points
from robosim.world.robot import RobotShape, robot_shape
from robosim.world.schema import World


def world_robot_shape(world: World) -> RobotShape:
    """The world's robot: its footprint and sonar layout (the Pioneer 2 DX's by default)."""
    r = world.robot
    return robot_shape(r.footprint, None if r.sonars is None
                       else [(m.x, m.y, m.heading) for m in r.sonars])


def ring_params(world: World) -> RingParams:
    s = world.sonar
    return RingParams(
        divergence_rad=math.radians(world.sonar_divergence_deg),
        rays_per_sonar=s.rays,
        min_range_m=s.min_range,
        max_range_m=s.max_range,
        noise_std_m=s.noise_std,
        noise_prop=s.noise_prop,
        dropout_prob=s.dropout,
        specular=s.specular,
        specular_max_incidence_rad=math.radians(s.specular_angle),
        specular_bounce=s.specular_bounce,
        crosstalk_prob=s.crosstalk,
    )


def make_grid(world: World, *, rule: str | None = None,
              track_conflict: bool = False) -> EvidenceGrid:
    """The world's evidence grid, empty (``rule``: another fusion rule than the world's;
    ``track_conflict``: record the conflict of every fusion, for the map metrics)."""
    g, s = world.grid, world.sonar
    model = InverseModel(
        eps_m=g.eps,
        divergence_rad=math.radians(world.sonar_divergence_deg),
        max_range_m=s.max_range,
        kappa=g.kappa,
        variant=g.variant,
        angular_weighting=g.angular_weighting,
        no_echo=g.no_echo,
        no_echo_discount=g.no_echo_discount,
    )
    x0, y0 = world.arena.origin
    return EvidenceGrid(width_m=world.arena.width, height_m=world.arena.height, x_min_m=x0,
                        y_min_m=y0, cell_size_m=world.grid_cell_m, rule=rule or g.rule,
                        model=model, track_conflict=track_conflict,
                        adaptive=g.adapt_params())


class Simulation:
    """One run of a world, steppable; exposes what the renderer draws
    (:class:`robosim.viz.base.FrameView`)."""

    def __init__(self, world: World, *, controller: Controller | None = None,
                 track_conflict: bool = False) -> None:
        self.world = world
        self.name = world.name
        self.arena_size_m = (world.arena.width, world.arena.height)
        self.arena_origin_m = world.arena.origin
        self.caps = world.capsules()
        self.rng = np.random.default_rng(world.seed)
        self.shape = world_robot_shape(world)
        #: The robot's footprint (k, 2), m in its frame (what the renderer draws).
        self.footprint_m = self.shape.footprint_m
        self.ring = SonarRing(self.caps, ring_params(world), sonar_poses=self.shape.sonar_poses)
        self.divergence_rad = self.ring.params.divergence_rad
        self.max_range_m = self.ring.params.max_range_m
        self.grid = make_grid(world, track_conflict=track_conflict)
        self.rule = self.grid.rule
        r = world.robot
        self.limits = DriveLimits(
            max_speed_mps=r.max_speed,
            max_turn_rate_radps=math.radians(r.max_turn_rate),
            max_accel_mps2=r.max_accel,
            max_turn_accel_radps2=math.radians(r.max_turn_accel),
        )
        self.physics = Physics(self.caps, start_pose=world.start_pose, limits=self.limits,
                               shape=self.shape)
        #: What the robot believes its pose is (robosim.sensing.odometry); None: the truth.
        self.estimator = make_estimator(
            world.localization, start=world.start_pose, seed=world.seed,
            params=OdometryParams(error=world.odometry.error, noise=world.odometry.noise))
        self.pose_error = None if self.estimator is None else PoseErrorStats()
        #: The ring fired in sequence (sonar.fire_interval > 0), else None: all at once.
        self.firing = None if world.sonar.fire_interval <= 0 else FiringSchedule(
            n_sonars=self.ring.n_sonars, interval_s=world.sonar.fire_interval,
            arrays=world.sonar.fire_arrays)
        #: Which sonars the last reading fused (all of them unless fired in sequence).
        self.fired = np.ones(self.ring.n_sonars, dtype=bool)
        self._before = (world.start_pose, world.start_pose)  # true, believed: the last step's
        #: The world's movers (``None`` without), in the physics and seen by the sensors; their
        #: states ``(m, 3)`` (x m, y m, heading rad) at the last reading.
        self.movers = Movers.of(world)
        self.mover_states = np.zeros((0, 3))
        if self.movers is not None:
            self.physics.add_movers(self.movers)
            self.mover_states = self.movers.states_at(0.0)
        #: The further robots (``robots:``; ``None`` without), in the same physics.
        self.robots = Fleet.of(world, self.physics, shape=self.shape,
                               parts=(make_grid, ring_params))
        self.controller = controller or make(world.controller.type,
                                                     dict(world.controller.params))
        self.controller_name = getattr(self.controller, "name", world.controller.type)
        self.start_xy = world.start_pose[:2]
        self.goal_xy = world.goal_xy
        self.dt_s = world.limits.dt
        self.step = 0
        self.time_s = 0.0
        self.outcome: str | None = None
        self.reason = ""
        self.path_length_m = 0.0
        self.min_clearance_m = self.physics.clearance_m()
        self._trace = [self.start_xy]
        self._estimated_trace = [self.start_xy]
        self.sonar_enabled = world.sonar.enabled
        self.sonar_poses = (self.ring.world_poses(*self.pose) if self.sonar_enabled
                            else np.zeros((0, 3)))
        self.ranges_m = np.full(len(self.sonar_poses), math.inf)
        #: The laser (``None`` without a ``laser:`` section), read after the ring.
        self.laser = LaserRig.from_world(world, self.caps, dt_s=self.dt_s)
        #: Stuck when the robot stays within ``stall_radius_m`` for ``stall_time_s``.
        self.stall_time_s = world.limits.stall_time
        self.stall_radius_m = world.limits.stall_radius
        self._anchor = (self.start_xy, 0.0)
        self.echoes = EchoMemory(divergence_rad=self.divergence_rad, dt_s=self.dt_s)
        self.echo_points = np.zeros((0, 2))
        self._observed = False  # observe() began a step that step_with() has not ended
        #: Ring readings fused so far, the robot's pose at the last one (x m, y m, heading rad)
        #: and the command that followed it ((v m/s, omega rad/s), NaN until one is issued):
        #: what a trace records (robosim.sim.trace).
        self.readings = 0
        self.sensed_pose = self.pose
        #: The believed pose at the last reading (the true one with ``localization: truth``).
        self.sensed_estimate = self.pose
        self.command = (math.nan, math.nan)

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.physics.pose

    @property
    def mover_caps(self) -> Capsules | None:
        """The movers' outlines at the last reading (what the renderer draws), or ``None``."""
        if self.movers is None:
            return None
        return self.movers.capsules_of(self.mover_states)

    @property
    def estimated_pose(self) -> tuple[float, float, float]:
        """What the robot believes its pose is (x m, y m, heading rad): the true pose with
        ``localization: truth``; the controllers and the grid see this one."""
        return self.pose if self.estimator is None else self.estimator.pose

    @property
    def trace(self) -> np.ndarray:
        return np.asarray(self._trace)

    @property
    def estimated_trace(self) -> np.ndarray | None:
        """The believed path ``(k, 2)``, metres; ``None`` with ``localization: truth``."""
        return None if self.estimator is None else np.asarray(self._estimated_trace)

    def _finish(self, outcome: str, reason: str = "") -> None:
        self.outcome, self.reason = outcome, reason

    def sense(self) -> None:
        """Read the ring (and the laser) at the current pose and fuse them into the grid."""
        x, y, th = self.pose
        self.sensed_pose = self.sensed_estimate = (x, y, th)
        self.command = (math.nan, math.nan)
        dynamic = None  # the movers' outlines now, for every sensor
        if self.movers is not None:
            self.mover_states = self.movers.states_at(self.time_s)
            dynamic = self.movers.capsules_of(self.mover_states)
        if self.robots is not None:
            dynamic = self.robots.seen_by_first(dynamic, first_pose=(x, y, th))
        if self.grid.adaptive.on:  # forgetting and conflict decay: a control step has passed
            self.grid.age(self.dt_s)
        if self.sonar_enabled:
            self._sense_ring(x, y, th, dynamic)
        else:
            self.sensed_estimate = self.estimated_pose
        if self.laser is not None:  # after the ring: its draws stay those of a run without
            pts = self.laser.sense(x, y, th, self.rng, self.grid, belief=self.sensed_estimate,
                                   dynamic=dynamic)
            self.echo_points = joined_points(self.echo_points if self.sonar_enabled else None,
                                             pts)
        self.readings += 1

    def _sense_ring(self, x: float, y: float, th: float, dynamic: Capsules | None) -> None:
        """Read the ring at the true pose (x m, y m, heading rad), among the ``dynamic``
        capsules (the movers now), and fuse it where the robot believes it is."""
        if self.firing is not None:
            self._sense_in_sequence(dynamic)
            return
        self.sonar_poses, self.ranges_m = self.ring.sense(x, y, th, self.rng, dynamic=dynamic)
        if self.estimator is not None:  # ranges from the truth, fused where the robot believes
            est = self.estimator.correct(ranges_m=self.ranges_m, sonar_local=self.ring.local,
                                         grid=self.grid)
            self.sonar_poses = self.ring.world_poses(*est)
            self.sensed_estimate = est
        # The ring's own output (float64, finite poses, ranges > 0): update's checks would only
        # repeat what the ring guarantees.
        self.grid.update_unchecked(self.sonar_poses, self.ranges_m)
        self.echo_points = self.echoes.push(self.sonar_poses, self.ranges_m)

    def _sense_in_sequence(self, dynamic: Capsules | None) -> None:
        """:meth:`sense` with the ring fired in sequence: only the readings taken during the
        last step are fused, each where the robot was (and believed it was) when it fired
        (the movers, ``dynamic``, as they are at the reading)."""
        belief = self.estimated_pose
        self.sensed_estimate = belief
        self.sonar_poses = np.array(self.sonar_poses)
        self.ranges_m = np.array(self.ranges_m)
        self.fired = read_in_sequence(
            self.ring, self.firing, self.rng, t_s=self.time_s, dt_s=self.dt_s,
            true_before=self._before[0], true_after=self.pose, belief_before=self._before[1],
            belief_after=belief, poses=self.sonar_poses, ranges=self.ranges_m, dynamic=dynamic)
        if self.estimator is not None:
            self.sensed_estimate = self.estimator.correct(
                ranges_m=self.ranges_m, sonar_local=self.ring.local, grid=self.grid)
        self.grid.update_unchecked(np.ascontiguousarray(self.sonar_poses[self.fired]),
                                   np.ascontiguousarray(self.ranges_m[self.fired]))
        self.echo_points = self.echoes.push(self.sonar_poses, self.ranges_m)

    def observe(self) -> Observation | None:
        """Begin a control step: end the run at the goal or at the time limit, else read the
        ring at the current pose, fuse it into the grid and return what a controller sees now.
        ``None`` when the run has ended (now or before); else :meth:`step_with` must follow."""
        if self.outcome is not None:
            return None
        x, y, th = self.pose
        gx, gy = self.goal_xy
        if math.hypot(gx - x, gy - y) <= self.world.limits.goal_tolerance:
            self._finish(GOAL)
            return None
        if self.time_s >= self.world.limits.max_time - 1e-9:
            self._finish(TIMEOUT, f"the time limit of {self.world.limits.max_time:g} s")
            return None
        self.sense()
        if self.robots is not None:  # the further robots sense and decide at the same instant
            self.robots.observe(movers=self.mover_caps, time_s=self.time_s)
        self._observed = True
        x, y, th = self.estimated_pose
        return Observation(
            x_m=x, y_m=y, heading_rad=th, goal_xy=self.goal_xy,
            goal_tolerance_m=self.world.limits.goal_tolerance, grid=self.grid,
            ranges_m=self.ranges_m, sonar_poses=self.sonar_poses, time_s=self.time_s,
            dt_s=self.dt_s, max_speed_mps=self.limits.max_speed_mps,
            max_turn_rate_radps=self.limits.max_turn_rate_radps, echo_points=self.echo_points,
            max_accel_mps2=self.limits.max_accel_mps2,
            max_turn_accel_radps2=self.limits.max_turn_accel_radps2,
            v_mps=self.physics.v_mps, omega_radps=self.physics.omega_radps,
            **self._laser_seen(),
        )

    def _laser_seen(self) -> dict[str, np.ndarray]:
        """The last scan as :class:`Observation` holds it (nothing without a laser)."""
        if self.laser is None:
            return {}
        return {"laser_poses": self.laser.beam_poses(), "laser_ranges_m": self.laser.ranges_m}

    def step_with(self, cmd: Command) -> None:
        """End the control step that :meth:`observe` began by driving ``cmd`` (m/s, rad/s,
        within the drive's limits) for ``dt_s`` seconds; the run may end here (the command's
        ``stuck``, a collision, no progress). The hook for a command from outside the run
        loop, e.g. a learning agent's (``robosim.gym``). ``RuntimeError`` without a step
        begun: driving on without sensing would skip the goal and time checks."""
        if not self._observed:
            raise RuntimeError("step_with() needs observe() first, once per control step "
                               "(and a run that has not ended)")
        self._observed = False
        self.command = (cmd.v_mps, cmd.omega_radps)
        if cmd.stuck:
            self._finish(STUCK, cmd.reason)
            return
        before = self.pose
        self._before = (before, self.estimated_pose)
        self.path_length_m += self.physics.step(cmd.v_mps, cmd.omega_radps, self.dt_s)
        self.step += 1
        self.time_s = self.step * self.dt_s
        if self.robots is not None:
            self.robots.after_step(time_s=self.time_s)
        x, y, _ = self.pose
        self._trace.append((x, y))
        if self.estimator is not None:
            est = self.estimator.predict(before=before, after=self.pose)
            self._estimated_trace.append(est[:2])
            self.pose_error.add(true=self.pose, estimate=est)
        self.min_clearance_m = min(self.min_clearance_m, self.physics.clearance)
        if self.physics.collisions:
            c = self.physics.collisions[0]
            self._finish(COLLISION, f"touched a {c.kind} at ({c.x_m:.2f}, {c.y_m:.2f})")
            return
        (ax, ay), t0 = self._anchor
        if math.hypot(x - ax, y - ay) > self.stall_radius_m:
            self._anchor = ((x, y), self.time_s)
        elif self.time_s - t0 >= self.stall_time_s:
            self._finish(STUCK, f"no progress: stayed within {self.stall_radius_m} m "
                                  f"for {self.stall_time_s:g} s")

    def advance(self) -> None:
        """One control step (sense, decide, move), or nothing once the run has ended."""
        obs = self.observe()
        if obs is not None:
            self.step_with(self.controller(obs))

    def result(self, runtime_ms: float, *, compile_ms: float = 0.0) -> RunResult:
        """The run so far; ``runtime_ms``, ``compile_ms``: its wall clock and the part of it
        spent compiling (ms)."""
        return RunResult(
            world=self.name, outcome=self.outcome or TIMEOUT, sim_time_s=self.time_s,
            steps=self.step, path_length_m=self.path_length_m,
            collisions=tuple(self.physics.collisions), min_clearance_m=self.min_clearance_m,
            runtime_ms=runtime_ms, seed=self.world.seed, rule=self.rule,
            controller=self.controller_name, cell_size_m=self.grid.cell_size_m,
            reason=self.reason, kappa=self.grid.kappa, trace=self.trace, compile_ms=compile_ms,
            pose_error=None if self.pose_error is None else self.pose_error.summary(),
            robots=None if self.robots is None else self.robots.summaries(
                timed_out=self.outcome == TIMEOUT),
        )


def run(world: World, *, controller: Controller | None = None,
        on_step: Callable[[Simulation], None] | None = None,
        track_conflict: bool = False) -> RunResult:
    """Run ``world`` to its end; ``on_step(sim)`` is called after every control step (and once
    at the start) — a recorder hooks in there. ``track_conflict``: the grid records the
    conflict of its fusions (for the map metrics; the masses are the same either way)."""
    t0, compiled0 = time.perf_counter(), compile_seconds()
    sim = Simulation(world, controller=controller, track_conflict=track_conflict)
    if on_step is not None:
        on_step(sim)
    while sim.outcome is None:
        raise_if_lost()  # an interrupt whose exception a __del__ dropped still stops the run
        sim.advance()
        if on_step is not None:
            on_step(sim)
    return sim.result((time.perf_counter() - t0) * 1e3,
                      compile_ms=(compile_seconds() - compiled0) * 1e3)
