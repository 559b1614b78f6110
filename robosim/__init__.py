"""robosim: evidential (DSmT) sonar mapping and obstacle avoidance for a simulated Pioneer 2 DX.

Importing the package does nothing but define names; the heavy parts (pygame, numba kernels)
load when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__version__ = "0.1.0"
__all__ = ["load_world", "run", "world_from_dict"]

if TYPE_CHECKING:
    from .sim import run
    from .world import load_world, world_from_dict


def __getattr__(name: str):
    # Lazy re-exports: ``robosim.load_world`` without importing the simulator up front.
    if name in ("load_world", "world_from_dict"):
        from . import world

        return getattr(world, name)
    if name == "run":
        from .sim import run

        return run
    raise AttributeError(f"module 'robosim' has no attribute {name!r}")
