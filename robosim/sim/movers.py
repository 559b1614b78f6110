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
from robosim.world.movers import Motion, Shapes, box_corners, mover_capsules, mover_states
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
        self._discs = None if np.isnan(shapes.radius).any() else shapes.radius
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
        """Every mover's ``(x m, y m, heading rad)`` at ``t_s`` seconds, ``(m, 3)``."""
        return mover_states(self.motions, t_s)

    def capsules_at(self, t_s: float) -> Capsules:
        """The movers' outlines at ``t_s`` seconds as capsules (the sensors' ``dynamic``)."""
        return self.capsules_of(self.states_at(t_s))

    def capsules_of(self, states: np.ndarray) -> Capsules:
        """The movers' outlines at ``states (m, 3)`` (x m, y m, heading rad) as capsules."""
        if self._discs is not None:  # discs only: the centres are the capsules' both ends
            xy = np.ascontiguousarray(states[:, :2])
            return Capsules(xy, xy, self._discs)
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

    def drive(self, t_s: float, h_s: float) -> None:
        """Set every body to its motion's pose at ``t_s`` and its velocity to reach the pose at
        ``t_s + h_s`` at the end of a sub-step of ``h_s`` seconds."""
        t1 = t_s + h_s
        for body, m in zip(self.bodies, self.motions, strict=True):
            x0, y0, a0 = m.state_at(t_s)
            x1, y1, a1 = m.state_at(t1)
            body.position = (x0, y0)
            body.angle = a0
            body.velocity = ((x1 - x0) / h_s, (y1 - y0) / h_s)
            body.angular_velocity = math.remainder(a1 - a0, math.tau) / h_s

    def gap_m(self, x_m: float, y_m: float, t_s: float) -> float:
        """A lower bound on the gap (m) between the robot centred at (x, y) and any mover at
        ``t_s`` seconds: centre distances less both reaches."""
        gap = math.inf
        for m, reach in zip(self.motions, self._reach, strict=True):
            x, y, _ = m.state_at(t_s)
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
