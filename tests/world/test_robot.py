"""A robot of one's own: the footprint and sonar layout keys, physics and the ring using them,
a Stage world's ranger layout read into them."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from robosim import control, pioneer
from robosim.errors import WorldError
from robosim.sim.physics import Physics
from robosim.sim.simulation import Simulation, world_robot_shape
from robosim.world import load_world, world_from_dict
from robosim.world.robot import PIONEER, robot_shape

SQUARE = [[0.3, -0.3], [0.3, 0.3], [-0.3, 0.3], [-0.3, -0.3]]
FRONT8 = [{"x": 0.2, "y": 0.1 * (k - 3.5) / 3.5, "heading": 90 - 180 * k / 7}
          for k in range(8)]


def room(**robot):
    return world_from_dict({
        "name": "own robot", "arena": {"width": 6.0, "height": 4.0},
        "start": {"x": 1.0, "y": 2.0}, "goal": {"x": 5.0, "y": 2.0},
        "walls": [{"points": [[3.0, 0.5], [3.0, 3.5]]}], "seed": 1,
        "grid": {"cell_size": 0.4}, "limits": {"max_time": 3.0}, "robot": robot})


@pytest.mark.parametrize(("footprint", "msg"), [
    ([[0.3, 0.0], [0.0, 0.3]], "at least 3"),
    ([[0.3, -0.3], [-0.3, 0.3], [0.3, 0.3], [-0.3, -0.3]], "not simple"),
    ([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]], "origin"),
    ([[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]], "no area"),
])
def test_a_bad_footprint_is_refused(footprint, msg) -> None:
    with pytest.raises(WorldError, match=msg):
        room(footprint=footprint)


def test_a_clockwise_footprint_is_held_counter_clockwise() -> None:
    w = room(footprint=SQUARE[::-1])
    assert [list(p) for p in w.robot.footprint] == SQUARE[::-1][::-1]
    assert room(footprint=SQUARE).robot.footprint == w.robot.footprint


def test_sonars_of_different_beams_are_refused_and_one_beam_is_the_rings() -> None:
    with pytest.raises(WorldError, match="divergence"):
        room(sonars=[{"x": 0, "y": 0, "heading": 0, "divergence": 20},
                     {"x": 0, "y": 0, "heading": 90, "divergence": 30}])
    w = room(sonars=[{"x": 0.1, "y": 0, "heading": 0, "divergence": 25}])
    assert w.sonar_divergence_deg == 25
    assert Simulation(w).ring.params.divergence_rad == pytest.approx(math.radians(25))


def test_the_default_robot_is_the_pioneer_exactly() -> None:
    assert world_robot_shape(room()) is PIONEER
    assert robot_shape(None, None).sonar_poses is pioneer.SONAR_POSES


def test_physics_and_clearance_use_the_footprint() -> None:
    w = room(footprint=SQUARE)
    caps = w.capsules()
    own = Physics(caps, start_pose=(2.0, 2.0, 0.0), shape=world_robot_shape(w))
    default = Physics(caps, start_pose=(2.0, 2.0, 0.0))
    # the wall at x = 3 (0.05 m thick each side): the nose at 0.3 m, or the P2DX's at 0.18 m
    assert own.clearance_m() == pytest.approx(3.0 - 0.05 - 2.0 - 0.3, abs=1e-9)
    assert default.clearance_m() == pytest.approx(3.0 - 0.05 - 2.0 - pioneer.FRONT_M, abs=1e-9)
    assert own.radius_m == pytest.approx(math.hypot(0.3, 0.3))


class Ahead:
    name = "ahead"

    def __call__(self, obs: control.Observation) -> control.Command:
        return control.Command(0.4, 0.0)


def test_an_eight_sonar_front_array_senses_and_maps() -> None:
    w = room(sonars=FRONT8)
    sim = Simulation(w, controller=Ahead())
    for _ in range(5):
        sim.advance()
    assert sim.ranges_m.shape == (8,) and sim.sonar_poses.shape == (8, 3)
    # the middle sonars look ahead at the wall 2 m off, less their 0.2 m forward mount
    ahead = sim.ranges_m[3]
    assert ahead == pytest.approx(3.0 - 0.05 - sim.pose[0] - 0.2, abs=0.1)
    assert sim.grid.updates > 0


def test_a_stage_robot_of_ones_own_brings_its_ranger_layout(tmp_path, shared_datasets) -> None:
    src = shared_datasets / "stage" / "worlds"
    for f in ("pioneer.inc", "map.inc"):
        shutil.copy(src / f, tmp_path / f)
    (tmp_path / "bitmaps").mkdir()
    shutil.copy(src / "bitmaps" / "cave.png", tmp_path / "bitmaps" / "cave.png")
    body = ('include "pioneer.inc"\ninclude "map.inc"\n'
            'floorplan ( size [16 16 0.8] pose [0 0 0 0] bitmap "bitmaps/cave.png" )\n'
            'define myrobot pioneer2dx_base_no_sonar ( p3at_sonar( pose [ 0.1 0 0 0 ] ) )\n'
            'myrobot ( name "robot" pose [ -6.9 -6.9 0 45 ] )\n')
    (tmp_path / "own.world").write_text(body)
    w = load_world(tmp_path / "own.world")
    assert w.robot.sonars is not None and len(w.robot.sonars) == 16
    assert w.sonar_divergence_deg == 30  # p3dxsonar's view [0.1 5.0 30]
    first = w.robot.sonars[0]
    assert (first.x, first.y, first.heading) == pytest.approx((0.147 + 0.1, 0.136, 90))
    plain = load_world(src / "simple.world")
    assert plain.robot.sonars is None  # pioneer2dx: robosim's own P2DX ring
    np.testing.assert_array_equal(Simulation(plain).ring.local[:, :2],
                                  pioneer.SONAR_POSES[:, :2])
