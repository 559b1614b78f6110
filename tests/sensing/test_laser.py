"""The laser as a sensor: beam angles, hand-worked ranges, the compiled scan against its numpy
twin (fan, index, dynamic capsules), noise draws, limits; its place in a run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.control.base import Command
from robosim.errors import WorldError
from robosim.geometry import Capsules
from robosim.sensing.laser import (
    LASER_MIN_RANGE_M,
    Laser,
    LaserParams,
    beam_angles_rad,
    scan_reference,
)
from robosim.sim.simulation import Simulation
from robosim.world.loading import world_from_dict


def square_room(size_m: float, thickness_m: float = 0.1) -> Capsules:
    c = np.array([[0.0, 0.0], [size_m, 0.0], [size_m, size_m], [0.0, size_m]])
    return Capsules(c, np.roll(c, -1, axis=0), np.full(4, thickness_m / 2))


def test_beam_angles_span_the_field_of_view():
    a = beam_angles_rad(fov_rad=math.pi, samples=180)
    assert a[0] == -math.pi / 2 and a[-1] == math.pi / 2 and len(a) == 180
    full = beam_angles_rad(fov_rad=2 * math.pi, samples=4)
    np.testing.assert_allclose(full, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    np.testing.assert_array_equal(beam_angles_rad(fov_rad=1.0, samples=1), [0.0])


def test_ranges_to_the_walls_of_a_room_hand_worked():
    laser = Laser(square_room(4.0), LaserParams(fov_rad=math.pi, samples=3))
    pose, r = laser.sense(1.0, 2.0, 0.0, np.random.default_rng(0))
    assert pose == (1.0, 2.0, 0.0)
    # right wall's inner face at 3.95; left and right beams to y = 0.05 and y = 3.95
    np.testing.assert_allclose(r, [1.95, 2.95, 1.95], atol=1e-12)
    mounted = Laser(square_room(4.0), LaserParams(samples=1, pose=(0.5, 0.0, math.pi / 2)))
    pose, r = mounted.sense(1.0, 2.0, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(pose, (1.5, 2.0, math.pi / 2))
    np.testing.assert_allclose(r, [1.95])


def test_far_and_missing_hits_are_no_return():
    laser = Laser(square_room(20.0), LaserParams(samples=5, range_max_m=8.0))
    _, r = laser.sense(10.0, 10.0, 0.0, np.random.default_rng(0))
    assert np.all(np.isinf(r))
    empty = Laser(Capsules.empty(), LaserParams(samples=5))
    assert np.all(np.isinf(empty.sense(0.0, 0.0, 0.0, np.random.default_rng(0))[1]))


@pytest.mark.parametrize("fans", [True, False])
def test_compiled_scan_equals_the_numpy_twin(fans):
    rng = np.random.default_rng(3)
    room = square_room(6.0)
    posts = rng.uniform(0.5, 5.5, (30, 2))
    caps = Capsules.concat([room, Capsules(posts, posts + rng.uniform(-0.3, 0.3, (30, 2)),
                                           rng.uniform(0.05, 0.2, 30))])
    params = LaserParams(samples=181, fov_rad=math.radians(270), noise_std_m=0.03,
                         range_max_m=4.0, pose=(0.1, -0.05, 0.2))
    laser = Laser(caps, params, fans=fans)
    assert laser.fans is fans
    draws_rng = np.random.default_rng(11)
    seen = 0
    for _ in range(30):
        x, y = rng.uniform(0.3, 5.7, 2)
        th = rng.uniform(-math.pi, math.pi)
        c = rng.uniform(0.5, 5.5, (2, 2))
        dyn = Capsules(c, c + 0.2, np.full(2, 0.3)) if rng.random() < 0.5 else None
        mine = np.random.default_rng(int(rng.integers(1 << 30)))
        state = mine.bit_generator.state
        _, r = laser.sense(x, y, th, mine, dynamic=dyn)
        draws_rng.bit_generator.state = state
        ref = scan_reference(caps, params, x, y, th, draws_rng.standard_normal(181), dynamic=dyn)
        np.testing.assert_array_equal(r, ref)
        # exactly `samples` normals were drawn
        assert mine.bit_generator.state == draws_rng.bit_generator.state
        seen += int(np.sum(np.isfinite(r)))
    assert seen > 1000


def test_noise_is_gaussian_with_the_given_deviation_and_clamped_above_zero():
    laser = Laser(square_room(4.0), LaserParams(samples=2000, fov_rad=0.01, noise_std_m=0.05))
    _, r = laser.sense(1.0, 2.0, 0.0, np.random.default_rng(5))
    assert abs(np.mean(r) - 2.95) < 0.01 and abs(np.std(r) - 0.05) < 0.005
    close = Laser(square_room(4.0), LaserParams(samples=500, fov_rad=0.01, noise_std_m=1.0))
    _, r = close.sense(0.06, 2.0, math.pi, np.random.default_rng(5))
    assert np.min(r) == LASER_MIN_RANGE_M


def test_params_refuse_bad_values():
    for kw in ({"fov_rad": 0.0}, {"fov_rad": 7.0}, {"samples": 0}, {"samples": 2.5},
               {"range_max_m": math.inf}, {"noise_std_m": -1.0},
               {"pose": (0.0, math.nan, 0.0)}):
        with pytest.raises(ValueError):
            LaserParams(**kw)


# --- in a run -----------------------------------------------------------------------------------

BASE = {"name": "room", "arena": {"width": 6.0, "height": 4.0}, "start": {"x": 1.0, "y": 2.0},
        "goal": {"x": 5.0, "y": 2.0}, "seed": 4, "sonar": {"noise_std": 0.02, "dropout": 0.1},
        "walls": [{"points": [[3.0, 0.5], [3.0, 2.5]]}], "controller": {"type": "planner"}}


def _world(**extra):
    return world_from_dict({**BASE, **extra})


def test_without_a_laser_no_draws_and_no_rig():
    sim = Simulation(_world())
    assert sim.laser is None
    rng = np.random.default_rng(4)
    sim.sense()
    rng.random(16), rng.standard_normal(16), rng.random(16)  # the ring's 3 x 16
    assert sim.rng.bit_generator.state == rng.bit_generator.state


def test_the_laser_reads_after_the_ring_which_reads_as_without_it():
    plain, both = Simulation(_world()), Simulation(_world(laser={}))
    for _ in range(3):
        plain.sense()
        both.sense()
        np.testing.assert_array_equal(plain.ranges_m, both.ranges_m)
        _, ranges = both.laser.laser.sense(*plain.pose, plain.rng)  # the same next draws
        np.testing.assert_array_equal(ranges, both.laser.ranges_m)
    assert both.grid.updates > plain.grid.updates
    assert len(both.echo_points) > len(plain.echo_points)


def test_laser_alone_maps_and_arrives():
    sim = Simulation(_world(laser={}, sonar={"enabled": False}))
    assert len(sim.sonar_poses) == 0
    while sim.outcome is None and sim.step < 600:
        sim.advance()
    assert sim.outcome == "goal"
    assert len(sim.ranges_m) == 0 and sim.grid.updates > 0


def test_the_observation_holds_the_last_scan_at_the_believed_pose():
    """What a controller reads of the laser: each beam's world pose and range, the points
    they make among the remembered echoes; empty without a laser."""
    assert Simulation(_world()).observe().laser_ranges_m.shape == (0,)
    sim = Simulation(_world(laser={}))
    obs = sim.observe()
    n = sim.laser.laser.n_beams
    assert obs.laser_poses.shape == (n, 3) and obs.laser_ranges_m.shape == (n,)
    np.testing.assert_array_equal(obs.laser_ranges_m, sim.laser.ranges_m)
    np.testing.assert_array_equal(obs.laser_poses[:, 2] - obs.laser_poses[0, 2],
                                  sim.laser.laser.angles_rad - sim.laser.laser.angles_rad[0])
    hit = np.isfinite(obs.laser_ranges_m)
    pts = obs.laser_poses[hit, :2] + obs.laser_ranges_m[hit, None] * np.stack(
        [np.cos(obs.laser_poses[hit, 2]), np.sin(obs.laser_poses[hit, 2])], axis=1)
    np.testing.assert_allclose(pts, obs.echo_points[-len(pts):], atol=1e-9)
    poses = obs.laser_poses.copy()
    sim.step_with(Command(0.3, 0.2))
    sim.observe()
    np.testing.assert_array_equal(poses, obs.laser_poses)  # the scan's buffer is not shared


def test_bad_laser_keys_are_world_errors():
    for laser in ({"samples": 0}, {"fov_deg": 400}, {"range": 8}, {"no_echo": "paper"}):
        with pytest.raises(WorldError):
            _world(laser=laser)
    with pytest.raises(WorldError):
        _world(sonar={"enabled": "no"})


def test_the_laser_senses_at_the_truth_and_is_fused_at_the_belief():
    sim = Simulation(_world(laser={}, localization="odometry",
                            odometry={"error": [0.03, 0.03, 0.05]}))
    for _ in range(30):
        sim.advance()
    assert sim.estimated_pose != sim.pose
    np.testing.assert_allclose(sim.laser.pose, sim.laser.laser.world_pose(*sim.sensed_estimate))


def test_the_renderer_draws_the_scan_only_with_a_laser():
    from robosim.viz.renderer import LASER_RGB, Renderer

    counts = []
    for extra in ({}, {"laser": {}}):
        sim = Simulation(_world(**extra))
        for _ in range(5):
            sim.advance()
        frame = Renderer(width_px=300).draw(sim)
        counts.append(int(np.sum(np.all(frame == LASER_RGB, axis=-1))))
    assert counts[0] == 0 and counts[1] > 20


def test_a_laser_alone_run_records_a_trace_of_no_sonars():
    from robosim.sim.simulation import run
    from robosim.sim.trace import TraceRecorder

    w = _world(laser={}, sonar={"enabled": False}, limits={"max_time": 3.0})
    rec = TraceRecorder()
    run(w, on_step=rec)
    tr = rec.trace()
    assert tr.sonar_poses.shape == (len(tr.ranges_m), 0, 3) and len(tr.ranges_m) > 0
