"""The world's movers in a run: kinematic pymunk bodies driven along their motions, and their
shapes for the sensors.

Each mover is a kinematic body (infinite mass: it pushes the robot, nothing pushes it) whose
velocity is set each physics sub-step to carry it from where its motion
(:mod:`robosim.world.movers`) puts it at the sub-step's start to where it puts it at the end;
its position is reset to the motion's at every sub-step's start, so it never drifts from it.
A contact of the robot with a mover is a :class:`~robosim.sim.base.Collision` of kind
``"mover"``; like a wall's, it ends the run as ``collision`` (BARN's rule: any collision fails
the run). :meth:`Movers.capsules_at` gives the movers' outlines at a time, what every sensor
casts beside the walls (``SonarRing.sense(..., dynamic=...)``).
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

from robosim import pioneer
from robosim.geometry import Capsules
from robosim.world.movers import Motion, MotionTable, Shapes, box_corners, mover_capsules
from robosim.world.movers import world_motions as _world_motions
from robosim.world.schema import World


class Movers:
    """The movers of one world: their motions and shapes, and once :meth:`attach`\\ ed, their
    bodies in a pymunk space."""

    def __init__(self, motions: list[Motion], shapes: Shapes) -> None:
        self.motions = motions
        self.shapes = shapes
        self.reach_m = shapes.reach_m()
        self._reach = self.reach_m.tolist()
        self._discs = None if np.isnan(shapes.radius).any() else np.array(shapes.radius)
        if self._discs is not None:
            self._discs.setflags(write=False)
        self._box = np.isnan(shapes.radius).tolist()
        self._table = MotionTable.of(motions)
        # The states at the last two times asked for, as (t_s, states, their rows): a
        # sub-step's end is the next one's start, the sub-step count asks for the step's start
        # and the reading for the control step's time (at times the same float).
        self._recent: list[tuple[float, np.ndarray, list[list[float]]]] = []
        b = pymunk.Body
        self._setters = (b.position.fset, b.angle.fset, b.velocity.fset,
                         b.angular_velocity.fset)
        #: The fastest any mover goes (m/s): what a sub-step must allow for near one.
        self.max_speed_mps = max(
            (float(np.max(np.hypot(*np.diff(m.points, axis=0).T)
                          / np.maximum(np.diff(m.times), 1e-12))) for m in motions),
            default=0.0)
        self.bodies: list[pymunk.Body] = []
        #: pymunk shape -> the mover's index, for the contact records.
        self.index_of: dict[pymunk.Shape, int] = {}

    @staticmethod
    def of(world: World) -> Movers | None:
        """The movers of ``world``, or ``None`` for a world without any."""
        if not world.movers:
            return None
        return Movers(_world_motions(world), Shapes.of(world))

    def __len__(self) -> int:
        return len(self.motions)

    def states_at(self, t_s: float) -> np.ndarray:
        """Every mover's ``(x m, y m, heading rad)`` at ``t_s`` seconds, ``(m, 3)``, read only
        (:func:`~robosim.world.movers.mover_states`' floats)."""
        return self._at(t_s)[1]

    def _at(self, t_s: float) -> tuple[float, np.ndarray, list[list[float]]]:
        """``(t_s, states (m, 3), states as rows of floats)``, kept for the next calls."""
        recent = self._recent
        for entry in recent:
            if entry[0] == t_s:
                return entry
        states = self._table.states(t_s)
        states.setflags(write=False)  # shared by every caller until it leaves the cache
        entry = (t_s, states, states.tolist())
        self._recent = [entry, *recent[:1]]
        return entry

    def capsules_at(self, t_s: float) -> Capsules:
        """The movers' outlines at ``t_s`` seconds as capsules (the sensors' ``dynamic``)."""
        return self.capsules_of(self.states_at(t_s))

    def capsules_of(self, states: np.ndarray) -> Capsules:
        """The movers' outlines at ``states (m, 3)`` (x m, y m, heading rad) as capsules."""
        if self._discs is not None:  # discs only: the centres are the capsules' both ends
            xy = np.array(states[:, :2], dtype=np.float64, order="C")
            xy.setflags(write=False)
            return _capsules_as_made(xy, xy, self._discs)
        return mover_capsules(self.shapes, states)

    def attach(self, space: pymunk.Space, *, collision_type: int) -> None:
        """Add a kinematic body per mover to ``space``, placed as at t = 0."""
        states = self.states_at(0.0)
        for i, (x, y, th) in enumerate(states):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = (float(x), float(y))
            body.angle = float(th)
            r = self.shapes.radius[i]
            if not math.isnan(r):
                shape: pymunk.Shape = pymunk.Circle(body, float(r))
            else:
                corners = box_corners(np.zeros((1, 3)), self.shapes.box[i:i + 1])[0]
                shape = pymunk.Poly(body, [tuple(map(float, c)) for c in corners])
            shape.collision_type = collision_type
            shape.friction = 0.5
            space.add(body, shape)
            self.bodies.append(body)
            self.index_of[shape] = i

    def drive(self, t_s: float, h_s: float, *, place: bool = True) -> None:
        """Set every body's velocity to carry it from its motion's pose at ``t_s`` to the pose
        at ``t_s + h_s`` in a sub-step of ``h_s`` seconds; ``place``: put it at the pose at
        ``t_s`` first (a sub-step after the first of a step starts where the last one ended:
        the kinematic body moved by exactly its velocity). A disc's heading is not set: it
        does not change its shape."""
        s0 = self._at(t_s)[2]
        s1 = self._at(t_s + h_s)[2]
        # The properties' own setters: `body.x = ...` goes through pymunk's typing mixin's
        # __setattr__ first, which only passes it on (as the robot's body in physics).
        pos, ang, vel, spin = self._setters
        if self._discs is not None:  # discs only: the same calls, without a test per body
            if place:
                for body, (x0, y0, _), (x1, y1, _) in zip(self.bodies, s0, s1, strict=True):
                    pos(body, (x0, y0))
                    vel(body, ((x1 - x0) / h_s, (y1 - y0) / h_s))
            else:
                for body, (x0, y0, _), (x1, y1, _) in zip(self.bodies, s0, s1, strict=True):
                    vel(body, ((x1 - x0) / h_s, (y1 - y0) / h_s))
            return
        for body, box, (x0, y0, a0), (x1, y1, a1) in zip(self.bodies, self._box, s0, s1,
                                                         strict=True):
            if place:
                pos(body, (x0, y0))
                if box:
                    ang(body, a0)
            vel(body, ((x1 - x0) / h_s, (y1 - y0) / h_s))
            if box:
                spin(body, math.remainder(a1 - a0, math.tau) / h_s)

    def gap_m(self, x_m: float, y_m: float, t_s: float) -> float:
        """A lower bound on the gap (m) between the robot centred at (x, y) and any mover at
        ``t_s`` seconds: centre distances less both reaches."""
        gap = math.inf
        for (x, y, _), reach in zip(self._at(t_s)[2], self._reach, strict=True):
            gap = min(gap, math.hypot(x - x_m, y - y_m) - reach)
        return gap - pioneer.FOOTPRINT_RADIUS_M

    def substeps(self, *, x_m: float, y_m: float, t_s: float, robot_speed_mps: float,
                 dt_s: float, max_substep_m: float) -> int:
        """Sub-steps a step of ``dt_s`` seconds needs so that no mover and the robot close
        more than ``max_substep_m`` on each other in one: 1 when none can reach the robot."""
        closing = (robot_speed_mps + self.max_speed_mps) * dt_s
        if self.gap_m(x_m, y_m, t_s) > closing + 2.0 * max_substep_m:
            return 1
        return max(1, math.ceil(closing / max_substep_m))


def _capsules_as_made(a: np.ndarray, b: np.ndarray, radius: np.ndarray) -> Capsules:
    """``Capsules(a, b, radius)`` of arrays already as its constructor leaves them (float64,
    C order, ``(m, 2)``, ``(m, 2)``, ``(m,)``, read only), without its checks and copies:
    they cost more than the movers' states (a few microseconds, every reading)."""
    caps = object.__new__(Capsules)
    object.__setattr__(caps, "a", a)
    object.__setattr__(caps, "b", b)
    object.__setattr__(caps, "radius", radius)
    return caps
