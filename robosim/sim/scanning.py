"""The laser of a run: built from the world's ``laser:`` section, read and fused each step.

:class:`LaserRig` holds the :class:`~robosim.sensing.laser.Laser`, its inverse model
(:class:`~robosim.evidence.laser_model.LaserModel`) and an echo memory of its returns, one point
per beam, which the controllers' corridor checks read beside (or, with ``sonar.enabled:
false``, instead of) the sonars'. The simulation reads it after the ring, from the same
generator, so the sonars' draws are those of a run without a laser.
"""

from __future__ import annotations

import math

import numpy as np

from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.laser_model import LaserModel
from robosim.geometry import Capsules
from robosim.sensing.echoes import EchoMemory
from robosim.sensing.laser import Laser, LaserParams
from robosim.world.schema import World


class LaserRig:
    """A run's laser: the sensor, its model, its last scan and its echo memory."""

    def __init__(self, laser: Laser, model: LaserModel, *, dt_s: float) -> None:
        self.laser = laser
        self.model = model
        self.range_max_m = laser.params.range_max_m
        #: The last scan: the laser's world pose (x m, y m, heading rad) and its ranges (m).
        self.pose: tuple[float, float, float] = (math.nan, math.nan, math.nan)
        self.ranges_m = np.full(laser.n_beams, math.inf)
        self.echoes = EchoMemory(divergence_rad=0.0, dt_s=dt_s, points_per_echo=1)
        self._poses = np.empty((laser.n_beams, 3))  # each beam's world pose, for the memory

    @classmethod
    def from_world(cls, world: World, caps: Capsules, *, dt_s: float) -> LaserRig | None:
        """The world's laser, or ``None`` when it has no ``laser:`` section."""
        s = world.laser
        if s is None:
            return None
        params = LaserParams(fov_rad=math.radians(s.fov_deg), samples=s.samples,
                             range_max_m=s.range_max_m, noise_std_m=s.noise_std_m,
                             pose=(s.pose[0], s.pose[1], math.radians(s.pose[2])))
        model = LaserModel(eps_m=s.eps_m, free_mass=s.free_mass, occupied_mass=s.occupied_mass,
                           no_echo=s.no_echo, no_echo_discount=s.no_echo_discount)
        return cls(Laser(caps, params), model, dt_s=dt_s)

    def sense(self, x_m: float, y_m: float, heading_rad: float, rng: np.random.Generator,
              grid: EvidenceGrid, *, belief: tuple[float, float, float] | None = None,
              dynamic: Capsules | None = None) -> np.ndarray:
        """Scan at the robot's true pose, fuse the scan into ``grid`` where the robot believes
        it is (``belief``, x m, y m, heading rad; ``None``: the true pose) and return the
        remembered return points ``(k, 2)`` (as :meth:`EchoMemory.push` returns them)."""
        self.pose, self.ranges_m = self.laser.sense(x_m, y_m, heading_rad, rng, dynamic=dynamic)
        if belief is not None and tuple(belief) != (x_m, y_m, heading_rad):
            self.pose = self.laser.world_pose(*belief)
        grid.update_scan(self.pose, self.laser.angles_rad, self.ranges_m, model=self.model,
                         max_range_m=self.range_max_m)
        self._poses[:, 0], self._poses[:, 1] = self.pose[0], self.pose[1]
        self._poses[:, 2] = self.pose[2] + self.laser.angles_rad
        return self.echoes.push(self._poses, self.ranges_m)

    def beam_poses(self) -> np.ndarray:
        """The last scan's beams as world poses ``(n, 3)`` (x m, y m, heading rad), where the
        robot believed it was: a new array (the scan's own buffer is reused)."""
        return self._poses.copy()


def joined_points(sonar: np.ndarray | None, laser: np.ndarray) -> np.ndarray:
    """The echo points the controllers see: the laser's alone, or the sonars' then the
    laser's."""
    if sonar is None or len(sonar) == 0:
        return laser
    return np.concatenate([sonar, laser])
