"""The paper's reactive controller.

``reactive`` is the paper's method as far as the paper describes it: each step it looks at the
cells around the robot and steers toward the direction that best combines progress toward the goal
with evidence of being empty, never into a cell decided to be an obstacle. It is purely local and,
like the paper's, is expected to fail in a deep U-shaped trap.
"""

from __future__ import annotations

import math

import numpy as np

from robosim.control.base import Command, Observation
from robosim.control.steering import (
    SteeringParams,
    candidate_directions,
    choose_direction,
    drive_toward,
    escape_turn,
    mean_along,
    target_along,
    target_done,
)
from robosim.evidence.base import E


class Reactive:
    """The paper's method: steer toward the place ahead that best combines progress to the goal
    (cosine of the angle to the goal) with evidence of being empty (mean m_E on the way), never
    through a cell decided to be an obstacle. The chosen place (``step_m`` away) is kept as a
    target until it is reached or becomes blocked, so that the robot does not dither between two
    near-equal directions; then the next one is chosen. Purely local: it has no memory of
    where it has been beyond what the grid holds.

    Its geometry is in metres, the same at every cell size: the corridors, the look-ahead and
    its fallbacks, and the goal's arrival disc (``goal_tolerance_m``), where the run ends and
    obstacle cells do not count (:func:`~robosim.control.steering.choose_direction`)."""

    name = "reactive"
    params_class = SteeringParams

    def __init__(self, **params: float) -> None:
        self.p = SteeringParams(**params)
        self.dirs = candidate_directions(self.p)
        self.target: tuple[float, float] | None = None
        self.target_since_s = 0.0

    def score(self, obs: Observation) -> np.ndarray:
        p = self.p
        gx, gy = obs.goal_xy
        goal_dir = math.atan2(gy - obs.y_m, gx - obs.x_m)
        empty = obs.grid.masses[..., E]
        return (
            p.w_goal * np.cos(self.dirs - goal_dir)
            + p.w_empty * mean_along(obs, empty, self.dirs, p.lookahead_m)
            + p.w_heading * np.cos(self.dirs - obs.heading_rad)
        )

    def __call__(self, obs: Observation) -> Command:
        p = self.p
        if self.target is not None and target_done(obs, self.target, self.target_since_s, p):
            self.target = None
        if self.target is None:
            best = choose_direction(obs, self.score(obs), self.dirs, p)
            if best is None:
                return escape_turn(obs)
            self.target = target_along(obs, best, p)
            self.target_since_s = obs.time_s
        tx, ty = self.target
        return drive_toward(obs, math.atan2(ty - obs.y_m, tx - obs.x_m), p)
