"""The walls the physics holds: the footprint's clearance pruned to the near capsules (the
same float as over every capsule), and on big maps a window of the walls that follows the robot
(every wall it can reach in it, runs repeated bit for bit); a 5000 x 5000 map answers in seconds."""

from __future__ import annotations

import subprocess
import sys

from tests._cli import world
from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"


def test_polygon_nearest_is_the_brute_force_minimum():
    """The pruned clearance is the same float, and the same capsule, as over every capsule."""
    import numpy as np

    from robosim import geometry, pioneer

    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(1, 3000))
        a = rng.uniform(-20, 20, (n, 2))
        b = a + rng.normal(0, 1.0 if trial % 2 else 0.05, (n, 2))
        dots = rng.random(n) < 0.1  # capsules whose ends coincide: circles
        b[dots] = a[dots]
        caps = geometry.Capsules(a, b, rng.uniform(0.0, 0.3, n))
        fp = pioneer.footprint_world(*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi))
        p0, p1 = fp[:, None, :], np.roll(fp, -1, axis=0)[:, None, :]
        d = geometry.segment_segment_distance(p0, p1, caps.a[None], caps.b[None]) \
            - caps.radius[None]
        assert geometry.polygon_nearest(fp, caps) == (float(d.min()),
                                                      int(np.argmin(d.min(axis=0))))


def _drive(physics, seed: int, steps: int) -> list:
    """Drive ``physics`` on a seeded random walk of (v, omega) commands; the poses."""
    import numpy as np

    rng = np.random.default_rng(seed)
    poses = []
    for i in range(steps):
        if i % 20 == 0:
            v, om = rng.uniform(0.2, 0.6), rng.uniform(-1.0, 1.0)
        physics.step(v, om, 0.1)
        poses.append(physics.pose)
    return poses


def test_window_of_walls_holds_every_wall_the_robot_can_reach(monkeypatch):
    """On a map of WINDOW_MIN_CAPSULES capsules or more (lowered here), the space holds a
    window of the walls: at every step each capsule within the footprint's radius plus a step
    of the robot is in it, the window moves, and the same run repeats bit for bit."""
    import numpy as np

    import robosim.sim.physics as ph
    from robosim import geometry, pioneer
    from robosim.world.maps import occupancy_capsules

    rng = np.random.default_rng(3)
    occ = rng.random((300, 300)) < 0.004  # posts, 0.1 m cells: a 30 m square
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[140:160, 140:160] = False
    caps = occupancy_capsules(occ, cell_size_m=0.1)
    monkeypatch.setattr(ph, "WINDOW_MIN_CAPSULES", 1000)
    monkeypatch.setattr(ph, "WINDOW_HALF_M", 1.5)
    assert len(caps) > 1000
    p = ph.Physics(caps, start_pose=(15.0, 15.0, 0.0))
    assert 0 < len(p._walls) < len(caps)
    reach = pioneer.FOOTPRINT_RADIUS_M + 0.7 * 0.1 + p.max_substep_m
    centres, moves = set(), 0
    for i in range(400):
        if i % 20 == 0:
            v, om = rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3)
        x, y, _ = p.pose
        near = np.flatnonzero(geometry.point_segment_distance(np.array([x, y]), caps.a, caps.b)
                              - caps.radius <= reach)
        assert set(near.tolist()) <= set(p._walls), "a reachable wall is not in the space"
        assert len(p.space.shapes) == len(p._walls) + 1  # the walls and the robot
        p.step(v, om, 0.1)
        moves += p._window not in centres
        centres.add(p._window)
    assert moves > 3  # the window followed the robot
    again = [ph.Physics(caps, start_pose=(15.0, 15.0, 0.0)) for _ in range(2)]
    assert _drive(again[0], 1, 300) == _drive(again[1], 1, 300)


def test_below_the_window_threshold_every_wall_is_in_the_space():
    """Every shipped world and data set is far below WINDOW_MIN_CAPSULES: its physics holds
    all its walls, with no window (so their runs do not depend on it)."""
    import robosim.sim.physics as ph
    from robosim.world.loading import load_world

    w = load_world(SCENE)
    p = ph.Physics(w._geometry()[0], start_pose=w.start_pose)
    assert p._window is None and len(p.space.shapes) == len(w._geometry()[0]) + 1


def test_a_5000_by_5000_map_answers_in_seconds(tmp_path):
    """A 5000 x 5000 .npy map of 1% posts (977,000 wall capsules): the start checks and the
    physics took 72 s of CPU (docs/limits.md); now a run of 1 s answers in a few seconds."""
    import numpy as np

    rng = np.random.default_rng(0)
    occ = rng.random((5000, 5000)) < 0.01
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[4800:4999, 1:200] = False
    np.save(tmp_path / "posts.npy", occ)
    del occ
    w = world(tmp_path, "name: big\nmap: {file: posts.npy, cell_size: 0.01}\n"
                        "start: {x: 1, y: 1}\ngoal: {x: 40, y: 40}\nlimits: {max_time: 1}\n")
    launch = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:], "
              "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); "
              "r = resource.getrusage(resource.RUSAGE_CHILDREN); "
              "print(rc, r.ru_utime + r.ru_stime, r.ru_maxrss)")
    done = subprocess.run([sys.executable, "-c", launch, sys.executable, "-m", "robosim", "run",
                           str(w)], capture_output=True, text=True, check=True, timeout=300)
    rc, cpu_s, maxrss_kib = done.stdout.split()
    assert int(rc) == 0
    assert float(cpu_s) < 20.0  # CPU seconds, not wall: the machine may be shared
    assert int(maxrss_kib) < 800 * 1024

