"""Sensing: the robot's ring of sonars (:mod:`.ring`) and its short-term memory of echoes
(:mod:`.echoes`); the reading every sensor gives is described in :mod:`.base`."""

from __future__ import annotations

from robosim.sensing.base import Reading, RingParams, Sensor

__all__ = ["Reading", "RingParams", "Sensor"]
