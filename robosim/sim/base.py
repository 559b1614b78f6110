"""The contract of a run: the drive's limits, what a collision is, how a run ends, what it did."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from robosim import pioneer


@dataclass(frozen=True)
class DriveLimits:
    """Speed and acceleration limits of the differential drive (m/s, rad/s, m/s², rad/s²)."""

    max_speed_mps: float = pioneer.MAX_SPEED_MPS
    max_turn_rate_radps: float = math.radians(pioneer.MAX_TURN_RATE_DPS)
    max_accel_mps2: float = pioneer.MAX_ACCEL_MPS2
    max_turn_accel_radps2: float = math.radians(pioneer.MAX_TURN_ACCEL_DPS2)


@dataclass(frozen=True)
class Collision:
    """A contact of the robot: simulated time (s), the contact point (m), and what it touched
    (``kind``: ``"wall"``, ``"mover"`` or ``"robot"``, another robot of the run)."""

    time_s: float
    x_m: float
    y_m: float
    kind: Literal["wall", "mover", "robot"] = "wall"


#: How a run ends: at the goal, touching a wall, at the time limit, or stuck (no progress, or
#: the controller knows the goal cannot be reached). Named once; compare with these.
GOAL, COLLISION, TIMEOUT, STUCK = "goal", "collision", "timeout", "stuck"
OUTCOMES = (GOAL, COLLISION, TIMEOUT, STUCK)
Outcome = Literal["goal", "collision", "timeout", "stuck"]


@dataclass(frozen=True)
class RunResult:
    """What one run did. Times in seconds, lengths in metres; ``runtime_ms`` the run's wall
    clock, milliseconds, ``compile_ms`` the part of it spent compiling kernels that were not
    in the cache yet (0 once they are)."""

    world: str
    outcome: str
    sim_time_s: float
    steps: int
    path_length_m: float
    collisions: tuple[Collision, ...]
    min_clearance_m: float
    runtime_ms: float
    seed: int
    rule: str
    controller: str
    cell_size_m: float
    reason: str = ""
    kappa: float = 1.0
    trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    compile_ms: float = 0.0
    #: The believed pose's error against the truth (``pose_error_mean_m``,
    #: ``pose_error_final_m``, ``heading_error_final_deg``; robosim.sensing.odometry), ``None``
    #: with ``localization: truth``.
    pose_error: dict | None = None
    #: Each further robot's outcome (robosim.sim.robots: ``Rover.summary``), in the world's
    #: ``robots`` order; ``None``: the world has none.
    robots: tuple[dict, ...] | None = None

    @property
    def success(self) -> bool:
        """The goal reached with no collision."""
        return self.outcome == GOAL and not self.collisions

    def summary(self) -> dict:
        """A JSON-ready dict of the result (no trace, no ``compile_ms``: these keys are a
        sweep store's columns and the Gymnasium environment's final info)."""
        return {
            "world": self.world,
            "outcome": self.outcome,
            "success": self.success,
            "sim_time_s": round(self.sim_time_s, 3),
            "steps": self.steps,
            "path_length_m": round(self.path_length_m, 3),
            "collisions": len(self.collisions),
            "wall_collisions": sum(c.kind == "wall" for c in self.collisions),
            "mover_collisions": sum(c.kind == "mover" for c in self.collisions),
            "min_clearance_m": round(self.min_clearance_m, 4),
            "runtime_ms": round(self.runtime_ms, 1),
            "seed": self.seed,
            "rule": self.rule,
            "controller": self.controller,
            "cell_size_m": self.cell_size_m,
            "kappa": self.kappa,
            "reason": self.reason,
            "collision_events": [
                {"time_s": round(c.time_s, 3), "x_m": round(c.x_m, 3), "y_m": round(c.y_m, 3),
                 "kind": c.kind}
                for c in self.collisions
            ],
            **(self.pose_error or {}),
            **({} if self.robots is None else {
                "robot_collisions": sum(c.kind == "robot" for c in self.collisions),
                "robots": list(self.robots)}),
        }


