"""The Pioneer 2 DX's real geometry: footprint and the 16-sonar ring.

Robot frame: x forward, y left, origin at the centre of rotation (midpoint of the drive wheels).
Sources: Player's p2os robot parameter table and Stage's ``pioneer.inc``
(see ``shared/notes/pioneer2.md``).
"""

from __future__ import annotations

import numpy as np

#: The body outline as an octagon in the robot frame, metres, counter-clockwise.
FOOTPRINT_M: np.ndarray = np.array(
    [
        (0.18, -0.089),
        (0.18, 0.089),
        (0.092, 0.19),
        (-0.172, 0.19),
        (-0.26, 0.089),
        (-0.26, -0.089),
        (-0.172, -0.19),
        (0.092, -0.19),
    ],
    dtype=np.float64,
)
FOOTPRINT_M.setflags(write=False)

#: Radius of the smallest circle about the centre of rotation that holds the footprint, metres.
FOOTPRINT_RADIUS_M: float = float(np.max(np.hypot(FOOTPRINT_M[:, 0], FOOTPRINT_M[:, 1])))

#: Half the body's width, and how far its front (the nose) reaches ahead of the centre, metres.
HALF_WIDTH_M: float = float(FOOTPRINT_M[:, 1].max())
FRONT_M: float = float(FOOTPRINT_M[:, 0].max())

MASS_KG: float = 23.0

#: Stage's speed limits for the P2DX.
MAX_SPEED_MPS: float = 0.5
MAX_TURN_RATE_DPS: float = 90.0
#: The drive's acceleration limits used here, m/s² and deg/s².
MAX_ACCEL_MPS2: float = 1.0
MAX_TURN_ACCEL_DPS2: float = 360.0

#: Sonar poses (x m, y m, heading deg), numbered 0-15 clockwise from the left front.
SONAR_POSES: np.ndarray = np.array(
    [
        (0.069, 0.136, 90.0),
        (0.114, 0.119, 50.0),
        (0.148, 0.078, 30.0),
        (0.166, 0.027, 10.0),
        (0.166, -0.027, -10.0),
        (0.148, -0.078, -30.0),
        (0.114, -0.119, -50.0),
        (0.069, -0.136, -90.0),
        (-0.157, -0.136, -90.0),
        (-0.203, -0.119, -130.0),
        (-0.237, -0.078, -150.0),
        (-0.255, -0.027, -170.0),
        (-0.255, 0.027, 170.0),
        (-0.237, 0.078, 150.0),
        (-0.203, 0.119, 130.0),
        (-0.157, 0.136, 90.0),
    ],
    dtype=np.float64,
)
SONAR_POSES.setflags(write=False)

SONAR_MIN_RANGE_M: float = 0.1
SONAR_MAX_RANGE_M: float = 5.0
SONAR_DIVERGENCE_DEG: float = 15.0


def sonar_world_poses(x_m: float, y_m: float, heading_rad: float) -> np.ndarray:
    """World poses ``(16, 3)`` of the sonars, as ``(x m, y m, heading rad)``, for a robot pose."""
    from robosim.geometry import poses_to_world  # compiled: loads numba only when asked

    return poses_to_world(float(x_m), float(y_m), float(heading_rad),
                          np.ascontiguousarray(SONAR_POSES[:, :2]),
                          np.deg2rad(SONAR_POSES[:, 2]), np.empty((len(SONAR_POSES), 3)))


def footprint_world(x_m: float, y_m: float, heading_rad: float) -> np.ndarray:
    """The footprint octagon ``(8, 2)`` in world coordinates, metres."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    fx, fy = FOOTPRINT_M[:, 0], FOOTPRINT_M[:, 1]
    return np.stack([x_m + c * fx - s * fy, y_m + s * fx + c * fy], axis=1)
