"""A robot of one's own: its footprint polygon and its sonar layout, checked and normalised.

``robot.footprint`` is a polygon ``[[x, y], ...]`` in the robot's frame (metres, x forward, y
left, the origin the centre of rotation): at least three vertices, simple (no two edges
cross), of non-zero area, holding the origin strictly inside; given clockwise it is reversed
(pymunk wants its vertices counter-clockwise). ``robot.sonars`` is a list of mounts ``{x, y,
heading, divergence}`` (metres and degrees in the robot's frame). Without them the robot is the
Pioneer 2 DX of :mod:`robosim.pioneer`, exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robosim import pioneer


def signed_area(poly: np.ndarray) -> float:
    """The polygon's signed area, m² (positive counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _segments_cross(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> bool:
    """Whether the closed segments ``p-q`` and ``r-s`` meet (touching counts)."""
    d1, d2 = _cross(r, s, p), _cross(r, s, q)
    d3, d4 = _cross(p, q, r), _cross(p, q, s)
    if ((d1 > 0) != (d2 > 0)) and d1 != 0 and d2 != 0 and ((d3 > 0) != (d4 > 0)) \
            and d3 != 0 and d4 != 0:
        return True

    def on(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> bool:
        return d == 0 and min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) \
            and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    return on(r, s, p, d1) or on(r, s, q, d2) or on(p, q, r, d3) or on(p, q, s, d4)


def footprint_problem(points: Sequence[Sequence[float]]) -> str | None:
    """What is wrong with a footprint polygon, or ``None``."""
    poly = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(poly)
    if n < 3:
        return f"expected a polygon of at least 3 vertices, got {n}"
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                if np.array_equal(poly[i], poly[j]):
                    return f"vertices {i} and {j} coincide"
                continue  # neighbours share a vertex
            if _segments_cross(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]):
                return f"edges {i} and {j} cross: the polygon is not simple"
    if abs(signed_area(poly)) < 1e-9:
        return "the polygon has no area"
    from robosim.geometry import point_in_polygon

    if not point_in_polygon(np.zeros(2), poly):
        return "the origin (the centre of rotation) is not inside the polygon"
    return None


def counter_clockwise(points: Sequence[Sequence[float]]) -> np.ndarray:
    """The polygon ``(k, 2)`` with its vertices counter-clockwise (reversed if clockwise)."""
    poly = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return poly[::-1].copy() if signed_area(poly) < 0 else poly.copy()


@dataclass(frozen=True)
class RobotShape:
    """The robot's footprint ``(k, 2)`` (m, counter-clockwise) and sonar poses ``(n, 3)``
    (x m, y m, heading deg), both in its frame; the radius of the circle about the origin
    that holds the footprint (m)."""

    footprint_m: np.ndarray
    sonar_poses: np.ndarray
    radius_m: float


#: The Pioneer 2 DX's: the default, the same arrays robosim.pioneer holds.
PIONEER = RobotShape(footprint_m=pioneer.FOOTPRINT_M, sonar_poses=pioneer.SONAR_POSES,
                     radius_m=pioneer.FOOTPRINT_RADIUS_M)


def robot_shape(footprint: Sequence[Sequence[float]] | None,
                sonars: Sequence[tuple[float, float, float]] | None) -> RobotShape:
    """The shape of a robot from its world keys (``None``: the Pioneer's)."""
    if footprint is None and sonars is None:
        return PIONEER
    fp = pioneer.FOOTPRINT_M if footprint is None else counter_clockwise(footprint)
    poses = pioneer.SONAR_POSES if sonars is None else np.asarray(sonars, dtype=np.float64)
    radius = (pioneer.FOOTPRINT_RADIUS_M if footprint is None
              else float(np.max(np.hypot(fp[:, 0], fp[:, 1]))))
    for arr in (fp, poses):
        arr.setflags(write=False)
    return RobotShape(footprint_m=fp, sonar_poses=poses.reshape(-1, 3), radius_m=radius)
