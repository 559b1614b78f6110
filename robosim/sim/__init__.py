"""The simulation: a run's contract (:mod:`.base`), the pymunk physics of the drive and the walls
(:mod:`.physics`), and the run loop that senses, fuses, decides and moves (:mod:`.simulation`).
Many runs go through :mod:`robosim.experiments.runner`."""

from __future__ import annotations

from typing import TYPE_CHECKING

from robosim.sim.base import OUTCOMES, Collision, DriveLimits, RunResult

if TYPE_CHECKING:
    from robosim.sim.simulation import Simulation, run

__all__ = ["OUTCOMES", "Collision", "DriveLimits", "RunResult", "Simulation", "run"]


def __getattr__(name: str) -> object:
    # The run loop imports every stage (numba, pymunk); the contract above does not.
    if name in ("Simulation", "run"):
        from robosim.sim import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module 'robosim.sim' has no attribute {name!r}")
