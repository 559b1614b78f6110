"""A heuristic baseline policy for ``robosim/Sonar-v0``: steer toward the goal, away from near
echoes. It reads only the observation the environment gives a learner (ranges, echo mask, goal
in the robot's frame), so it is the yardstick a learned policy has to beat with the same inputs.

Each step it turns the echoes into points in the robot's frame and scores headings from -180°
to 180°: the cosine of the angle to the goal, plus a bonus (``keep_bonus``) for the way it
chose last, so that two near-equal ways round an obstacle do not alternate. A heading is ruled
out when an echo lies in the corridor the body would sweep along it (half the body's width plus
``side_margin_m`` either side) nearer than ``clear_m`` ahead of the nose. The turn rate is
proportional to the heading error; the speed falls with it and with the free corridor straight
ahead. It is purely local, like the paper's reactive controller, and cannot leave a deep
U-shaped trap.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from robosim import pioneer

__all__ = ["GoalSeeker"]

_SONAR_XY_M = pioneer.SONAR_POSES[:, :2]
_SONAR_DIR = np.stack([np.cos(np.deg2rad(pioneer.SONAR_POSES[:, 2])),
                       np.sin(np.deg2rad(pioneer.SONAR_POSES[:, 2]))], axis=1)


class GoalSeeker:
    """Maps an observation of ``robosim/Sonar-v0`` (continuous actions) to an action
    (v m/s, omega rad/s) as float32. ``max_speed_mps`` and ``max_turn_rate_radps`` are the
    environment's limits (:meth:`for_env` reads them). Stateful (the way it chose last): call
    :meth:`reset` at each episode's start."""

    def __init__(self, *, max_speed_mps: float, max_turn_rate_radps: float,
                 clear_m: float = 0.5, slow_m: float = 1.5, side_margin_m: float = 0.15,
                 turn_gain_per_s: float = 2.0, keep_bonus: float = 0.5,
                 headings: int = 72) -> None:
        if not (max_speed_mps > 0 and max_turn_rate_radps > 0):
            raise ValueError(f"max_speed_mps and max_turn_rate_radps: expected > 0, got "
                             f"{max_speed_mps}, {max_turn_rate_radps}")
        self.max_speed_mps = float(max_speed_mps)
        self.max_turn_rate_radps = float(max_turn_rate_radps)
        self.clear_m, self.slow_m = float(clear_m), float(slow_m)
        self.half_corridor_m = pioneer.HALF_WIDTH_M + float(side_margin_m)
        self.turn_gain_per_s, self.keep_bonus = float(turn_gain_per_s), float(keep_bonus)
        #: Candidate headings in the robot's frame, radians (0, straight ahead, among them).
        self.headings_rad = np.linspace(-math.pi, math.pi, headings, endpoint=False)
        self._u = np.stack([np.cos(self.headings_rad), np.sin(self.headings_rad)], axis=1)
        self._ahead = int(np.argmin(np.abs(self.headings_rad)))
        # The way chosen last, as an angle from the goal's bearing: that difference does not
        # change as the robot turns, and the observation carries no heading to convert with.
        self._kept_from_goal_rad: float | None = None

    @classmethod
    def for_env(cls, env: Any, **params: float) -> GoalSeeker:
        """A GoalSeeker with ``env``'s drive limits (a made or an unwrapped environment)."""
        u = env.unwrapped
        return cls(max_speed_mps=u.max_speed_mps, max_turn_rate_radps=u.max_turn_rate_radps,
                   **params)

    def reset(self) -> None:
        """Forget the way chosen last (a new episode)."""
        self._kept_from_goal_rad = None

    def free_m(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Free corridor length ahead of the nose along each candidate heading, metres (inf:
        no echo in it)."""
        echo = obs["echo_mask"] == 1
        pts = _SONAR_XY_M[echo] + obs["ranges_m"][echo, None].astype(float) * _SONAR_DIR[echo]
        along = self._u @ pts.T  # (headings, echoes)
        lateral = np.abs(self._u[:, 0:1] * pts[:, 1] - self._u[:, 1:2] * pts[:, 0])
        in_way = (lateral < self.half_corridor_m) & (along > 0.0)
        return np.where(in_way, along - pioneer.FRONT_M, np.inf).min(axis=1, initial=np.inf)

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        gx, gy = (float(v) for v in obs["goal_xy_m"])
        goal_rad, goal_m = math.atan2(gy, gx), math.hypot(gx, gy)
        free = self.free_m(obs)
        score = np.cos(self.headings_rad - goal_rad)
        if self._kept_from_goal_rad is not None:
            score += self.keep_bonus * np.cos(self.headings_rad - goal_rad
                                              - self._kept_from_goal_rad)
        blocked = free < min(self.clear_m, goal_m)  # an echo beyond the goal is no obstacle
        if blocked.all():  # boxed in: turn on the spot toward the most open side
            self._kept_from_goal_rad = None
            best = float(self.headings_rad[int(np.argmax(free))])
            return np.array([0.0, math.copysign(self.max_turn_rate_radps, best)],
                            dtype=np.float32)
        score[blocked] = -np.inf
        best = float(self.headings_rad[int(np.argmax(score))])
        self._kept_from_goal_rad = best - goal_rad
        w = float(np.clip(self.turn_gain_per_s * best, -self.max_turn_rate_radps,
                          self.max_turn_rate_radps))
        ahead = float(free[self._ahead])
        v = self.max_speed_mps * max(0.0, math.cos(best)) * min(1.0, max(0.0, ahead) / self.slow_m)
        return np.array([v, w], dtype=np.float32)
