"""The contract of sensing: what one reading of a ring of range sensors is.

A ring's reading is the sensors' world poses ``(n, 3)`` (x m, y m, heading rad) and their ranges
``(n,)`` in metres, ``math.inf`` where a sensor had no echo; ranges are never zero, negative or
NaN. The evidence grid (:meth:`robosim.evidence.grid.EvidenceGrid.update`) fuses exactly this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from robosim import pioneer
from robosim.geometry import Capsules

#: The largest incidence (from a surface's normal) that still echoes when walls are specular, deg.
SPECULAR_MAX_INCIDENCE_DEG = 70.0


class Reading(NamedTuple):
    """One ring's reading: ``poses (n, 3)`` world poses, ``ranges_m (n,)`` (inf = no echo)."""

    poses: np.ndarray
    ranges_m: np.ndarray


class Sensor(Protocol):
    """A ring of range sensors on the robot: read at a pose with a random generator.
    ``dynamic``: capsules that hold for this reading only (movers, other robots), sensed as
    the world's own walls are."""

    def sense(self, x_m: float, y_m: float, heading_rad: float, rng: np.random.Generator, *,
              dynamic: Capsules | None = None) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class RingParams:
    """Parameters of the sonar ring (metres, radians, probabilities)."""

    #: Full beam width of each sonar, radians (Stage: 15 degrees).
    divergence_rad: float = math.radians(pioneer.SONAR_DIVERGENCE_DEG)
    #: Rays cast per sonar, spread evenly over the beam (odd: the middle one is the axis).
    rays_per_sonar: int = 11
    #: Closest range the sensor reports, metres; closer echoes report this.
    min_range_m: float = pioneer.SONAR_MIN_RANGE_M
    #: Farthest range sensed, metres; farther or noisy values at or beyond it are no echo.
    max_range_m: float = pioneer.SONAR_MAX_RANGE_M
    #: Standard deviation of the additive Gaussian range noise, metres.
    noise_std_m: float = 0.01
    #: Proportional noise: ``range * noise_prop * U(-1, 1)`` (Stage's model), dimensionless.
    noise_prop: float = 0.0
    #: Probability that a reading is lost (no echo).
    dropout_prob: float = 0.0
    #: Whether rays at grazing incidence get no echo (specular reflection away from the sonar).
    specular: bool = False
    #: Largest incidence angle (from the surface normal) that still echoes, radians.
    specular_max_incidence_rad: float = math.radians(SPECULAR_MAX_INCIDENCE_DEG)
    #: With ``specular``: a specular ray's mirror image is cast, and a second surface it meets
    #: within the specular angle returns the long echo ``d1 + d2`` (robosim.sensing.failures).
    specular_bounce: bool = False
    #: Probability that a reading hears a neighbour's pulse instead (crosstalk).
    crosstalk_prob: float = 0.0

    def __post_init__(self) -> None:
        def bad(msg: str) -> None:
            raise ValueError(f"RingParams: {msg}")

        if not (math.isfinite(self.divergence_rad) and 0.0 <= self.divergence_rad < math.pi):
            bad(f"divergence_rad must be in [0, pi), got {self.divergence_rad!r}")
        if isinstance(self.rays_per_sonar, bool) or int(self.rays_per_sonar) != self.rays_per_sonar:
            bad(f"rays_per_sonar must be an integer, got {self.rays_per_sonar!r}")
        if self.rays_per_sonar < 1:
            bad(f"rays_per_sonar must be >= 1, got {self.rays_per_sonar!r}")
        if not (0.0 < self.min_range_m < self.max_range_m < math.inf):
            bad(
                "need 0 < min_range_m < max_range_m < inf, got "
                f"{self.min_range_m!r}, {self.max_range_m!r}"
            )
        if not (math.isfinite(self.noise_std_m) and self.noise_std_m >= 0.0):
            bad(f"noise_std_m must be finite and >= 0, got {self.noise_std_m!r}")
        if not (math.isfinite(self.noise_prop) and self.noise_prop >= 0.0):
            bad(f"noise_prop must be finite and >= 0, got {self.noise_prop!r}")
        if not (0.0 <= self.dropout_prob <= 1.0):
            bad(f"dropout_prob must be in [0, 1], got {self.dropout_prob!r}")
        if not (0.0 <= self.crosstalk_prob <= 1.0):
            bad(f"crosstalk_prob must be in [0, 1], got {self.crosstalk_prob!r}")
        if not (0.0 <= self.specular_max_incidence_rad <= math.pi / 2):
            bad(
                "specular_max_incidence_rad must be in [0, pi/2], got "
                f"{self.specular_max_incidence_rad!r}"
            )
