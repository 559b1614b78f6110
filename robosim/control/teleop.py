"""``teleop``: a person's commands, from the keys held in ``robosim view WORLD --controller
teleop`` (arrow keys or WASD).

Forward and back set the speed (back at ``reverse_fraction`` of the top speed), left and right
the turn rate (``turn_fraction`` of the top rate), both within the drive's limits, and each
command moves from the last one by no more than the drive's accelerations allow in a control
step. A dead-man stop: with no key held the target is standing still, reached as fast as the
drive brakes. The view tells the controller which keys are held (:meth:`Teleop.press`,
:meth:`Teleop.release`); run by anything else (``robosim run``), nothing is held and the robot
stands still until the run ends as stuck.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from robosim.control.base import Command, Observation

__all__ = ["DIRECTIONS", "Teleop", "TeleopParams"]

#: The directions a key can hold.
DIRECTIONS = ("forward", "back", "left", "right")


@dataclass(frozen=True)
class TeleopParams:
    """``reverse_fraction``: the top speed backwards, as a fraction of the drive's top speed;
    ``turn_fraction``: the turn rate held, as a fraction of the drive's top rate."""

    reverse_fraction: float = 0.5
    turn_fraction: float = 0.6

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"controller.params.{f.name}: must be in (0, 1], got {v}")


def _toward(now: float, target: float, step: float) -> float:
    return now + min(max(target - now, -step), step)


class Teleop:
    """Commands from the keys held (see the module's text)."""

    name = "teleop"
    params_class = TeleopParams
    #: The view drives this controller from the keyboard.
    teleop = True

    def __init__(self, **params: float) -> None:
        self.p = TeleopParams(**params)
        self.held: set[str] = set()
        self.v_mps = 0.0
        self.omega_radps = 0.0

    def press(self, direction: str) -> None:
        if direction not in DIRECTIONS:
            raise ValueError(f"teleop: expected one of {DIRECTIONS}, got {direction!r}")
        self.held.add(direction)

    def release(self, direction: str) -> None:
        self.held.discard(direction)

    def target(self, obs: Observation) -> tuple[float, float]:
        """The speed (m/s) and turn rate (rad/s) the keys held ask for."""
        h = self.held
        v = (("forward" in h) - ("back" in h)) * obs.max_speed_mps
        if v < 0:
            v *= self.p.reverse_fraction
        w = (("left" in h) - ("right" in h)) * obs.max_turn_rate_radps * self.p.turn_fraction
        return float(v), float(w)

    def __call__(self, obs: Observation) -> Command:
        v, w = self.target(obs)
        self.v_mps = _toward(self.v_mps, v, obs.max_accel_mps2 * obs.dt_s)
        self.omega_radps = _toward(self.omega_radps, w, obs.max_turn_accel_radps2 * obs.dt_s)
        return Command(self.v_mps, self.omega_radps)
