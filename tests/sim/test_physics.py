"""Physics: differential drive, limits, contact recording, and no tunnelling at top speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import pioneer
from robosim.geometry import Capsules
from robosim.sim.base import DriveLimits
from robosim.sim.physics import Physics


def wall(a, b, thickness):
    return Capsules(np.array([a]), np.array([b]), np.array([thickness / 2]))


def test_straight_drive_and_turn_follow_the_command():
    ph = Physics(Capsules.empty(), start_pose=(0.0, 0.0, 0.0),
                 limits=DriveLimits(max_accel_mps2=1e9, max_turn_accel_radps2=1e9))
    for _ in range(10):
        ph.step(0.5, 0.0, 0.1)
    x, y, th = ph.pose
    assert (x, y, th) == pytest.approx((0.5, 0.0, 0.0), abs=1e-6)
    for _ in range(10):
        ph.step(0.0, math.pi / 2, 0.1)
    assert ph.pose[2] == pytest.approx(math.pi / 2, abs=1e-6)
    assert ph.pose[:2] == pytest.approx((0.5, 0.0), abs=1e-6)  # turns about its centre


def test_speed_and_acceleration_limits():
    lim = DriveLimits(max_speed_mps=0.5, max_accel_mps2=1.0)
    ph = Physics(Capsules.empty(), start_pose=(0.0, 0.0, 0.0), limits=lim)
    ph.step(10.0, 0.0, 0.1)
    assert ph.v_mps == pytest.approx(0.1)  # 1 m/s² for 0.1 s
    for _ in range(20):
        ph.step(10.0, 0.0, 0.1)
    assert ph.v_mps == pytest.approx(0.5)
    ph.step(0.0, 100.0, 0.1)
    assert ph.omega_radps <= lim.max_turn_accel_radps2 * 0.1 + 1e-12


@pytest.mark.parametrize("angle_deg", np.arange(-80, 81, 10))
def test_no_tunnelling_at_top_speed_into_a_thin_wall(angle_deg):
    # The real P2DX firmware's top speed (2.2 m/s), into a 2 cm wall, from many angles.
    thin = wall((2.0, -50.0), (2.0, 50.0), 0.02)  # long: the robot slides along it
    th = math.radians(angle_deg)
    lim = DriveLimits(max_speed_mps=2.2, max_accel_mps2=1e9)
    ph = Physics(thin, start_pose=(1.0, 0.0, th), limits=lim)
    for _ in range(40):  # 4 s at 2.2 m/s: far past the wall if it could pass through
        ph.step(2.2, 0.0, 0.1)
        poly = pioneer.footprint_world(*ph.pose)
        assert poly[:, 0].max() < 2.0, "part of the robot is beyond the wall's centre line"
    assert ph.collisions, "driving into a wall must record a collision"
    c = ph.collisions[0]
    assert abs(c.x_m - 2.0) < 0.05 and c.time_s > 0


def test_no_tunnelling_through_a_post_while_spinning():
    post = Capsules(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([0.075]))
    lim = DriveLimits(max_speed_mps=2.2, max_turn_rate_radps=math.radians(500),
                      max_accel_mps2=1e9, max_turn_accel_radps2=1e9)
    ph = Physics(post, start_pose=(0.0, 0.0, 0.0), limits=lim)
    for _ in range(30):
        ph.step(2.2, math.radians(500), 0.1)
        assert np.hypot(*(np.array(ph.pose[:2]) - (1.0, 0.0))) > 0.075 + 0.05
    assert ph.collisions or ph.clearance_m() > 0


def test_clearance_matches_geometry():
    w = wall((2.0, -5.0), (2.0, 5.0), 0.1)
    ph = Physics(w, start_pose=(1.0, 0.0, 0.0))
    # front of the footprint at x = 1.18; wall surface at x = 1.95
    assert ph.clearance_m() == pytest.approx(0.77, abs=1e-9)
    assert Physics(Capsules.empty(), start_pose=(0, 0, 0)).clearance_m() == math.inf
