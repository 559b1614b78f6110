"""The contract of seeing: what the renderer reads from a simulation (duck typed)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from robosim.evidence.grid import EvidenceGrid
    from robosim.geometry import Capsules


@runtime_checkable
class FrameView(Protocol):
    """What the renderer reads from the simulation (duck typed; lengths in metres, angles in
    radians, world frame: origin lower left, +x right, +y up)."""

    name: str  #: world name
    arena_size_m: tuple[float, float]  #: (width, height); the world spans [x0, x0 + w] x ...
    #: ``arena_origin_m``, optional (default (0, 0)): (x0, y0), the arena's lower-left corner
    caps: Capsules  #: the true walls
    grid: EvidenceGrid  #: the evidence grid (masses m_E, m_O, m_U per cell)
    pose: tuple[float, float, float]  #: robot (x m, y m, heading rad)
    sonar_poses: np.ndarray  #: (16, 3) world (x, y, heading) of each sonar at the last reading
    ranges_m: np.ndarray  #: (16,) last readings, metres; inf = no echo
    divergence_rad: float  #: full opening angle of a sonar beam
    max_range_m: float  #: sonar range limit
    trace: np.ndarray  #: (k, 2) path so far, from the start
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    time_s: float  #: simulated time
    step: int  #: control step
    rule: str  #: fusion rule
    controller_name: str
    outcome: str | None  #: None while running, else 'goal' / 'collision' / 'timeout' / 'stuck'
    #: ``mover_caps``, optional (default none): the movers' outlines (``Capsules``) now
    #: ``robots``, optional (default none): the further robots, each with ``pose`` (x m, y m,
    #: heading rad), ``footprint_m`` ``(k, 2)`` (its frame), ``trace`` ``(k, 2)``, ``goal_xy``
