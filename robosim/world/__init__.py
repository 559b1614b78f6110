"""Worlds: the world file's schema (:mod:`.schema`), the wall geometry it describes
(:mod:`.walls`), the checks beyond the schema (:mod:`.checks`), loading files and dicts
(:mod:`.loading`), occupancy-map readers (:mod:`.maps`) and the bundled example worlds
(:mod:`.bundled`)."""

from __future__ import annotations

from robosim.errors import WorldError
from robosim.world.loading import load_world, world_from_dict
from robosim.world.schema import World

__all__ = ["World", "WorldError", "load_world", "world_from_dict"]
