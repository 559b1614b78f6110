"""A bag's /scan, /plan and /movers (robosim.viz.bag), read back with the OTHER library: mcap
+ mcap_ros2."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")
pytest.importorskip("mcap.reader")
pytest.importorskip("mcap_ros2.decoder")

from robosim import cli  # noqa: E402
from robosim.sim.trace import Trace  # noqa: E402
from tests.viz.test_bag import read_bag  # noqa: E402

#: A laser beside the sonars, the planner, a wall to go round; it arrives.
LASER = {
    "name": "laser room", "arena": {"width": 6.0, "height": 4.0},
    "start": {"x": 1.0, "y": 2.0}, "goal": {"x": 5.0, "y": 2.0},
    "walls": [{"points": [[3.0, 0.5], [3.0, 2.5]]}],
    "controller": {"type": "planner"}, "limits": {"max_time": 30.0},
    "laser": {"samples": 90, "range_max_m": 5.0, "pose": [0.1, 0.0, 0.0], "noise_std_m": 0.01},
}
#: Movers, a disc and a box, with the reactive controller (no /plan).
MOVERS = {
    "name": "movers", "arena": {"width": 8.0, "height": 6.0},
    "start": {"x": 1.0, "y": 3.0}, "goal": {"x": 7.0, "y": 3.0},
    "controller": {"type": "reactive"}, "limits": {"max_time": 8.0},
    "movers": [{"radius": 0.3, "path": [[4.0, 1.0], [4.0, 5.0]], "speed": 0.4},
               {"box": [0.8, 0.4], "path": [[6.0, 5.0], [6.0, 1.0]], "speed": 0.3}],
}
CYLINDER, CUBE = 3, 1


def _bags(tmp: Path, world: dict) -> dict:
    (tmp / "w.yaml").write_text(yaml.safe_dump(world))
    run_bag, trace, replay_bag = tmp / "run.mcap", tmp / "t.npz", tmp / "replay.mcap"
    assert cli.main(["run", str(tmp / "w.yaml"), "--bag", str(run_bag), "--bag-map-rate", "2",
                     "--save-trace", str(trace)]) == 0
    assert cli.main(["replay", str(trace), "--bag", str(replay_bag), "--bag-map-rate", "2"]) == 0
    return {"run": read_bag(run_bag), "replay": read_bag(replay_bag), "trace": Trace.load(trace),
            "dir": tmp}


@pytest.fixture(scope="module")
def laser(tmp_path_factory):
    return _bags(tmp_path_factory.mktemp("laser"), LASER)


@pytest.fixture(scope="module")
def movers(tmp_path_factory):
    return _bags(tmp_path_factory.mktemp("movers"), MOVERS)


def test_scan_types_counts_frames_stamps(laser):
    b, tr = laser["run"], laser["trace"]
    assert b["schemas"]["/scan"] == ("sensor_msgs/msg/LaserScan", "ros2msg", "cdr")
    assert b["schemas"]["/plan"] == ("nav_msgs/msg/Path", "ros2msg", "cdr")
    scans = b["msgs"]["/scan"]
    assert len(scans) == len(tr) == len(b["msgs"]["/odom"])
    assert [t for t, _, _ in scans] == [t for t, _, _ in b["msgs"]["/odom"]]
    for t, m, _ in scans:
        assert m.header.frame_id == "laser"
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
    static = {(tf.header.frame_id, tf.child_frame_id): tf
              for tf in b["msgs"]["/tf_static"][0][1].transforms}
    mount = static["base_link", "laser"].transform
    assert (mount.translation.x, mount.translation.y) == (0.1, 0.0)
    assert (mount.rotation.z, mount.rotation.w) == (0.0, 1.0)


def test_scan_geometry_and_ranges_equal_the_traces(laser):
    tr = laser["trace"]
    f32 = np.float32
    for k, (_, m, _) in enumerate(laser["run"]["msgs"]["/scan"]):
        assert (m.angle_min, m.angle_max) == (f32(-math.pi / 2), f32(math.pi / 2))
        assert m.angle_increment == f32(math.pi / 89)
        assert m.range_min == f32(0.001) and m.range_max == f32(5.0)
        assert math.isclose(m.scan_time, 0.1, rel_tol=1e-6) and m.time_increment == 0.0
        np.testing.assert_array_equal(np.asarray(m.ranges), tr.laser_ranges_m[k].astype(f32))
        assert len(m.intensities) == 0
    allr = tr.laser_ranges_m
    assert np.isfinite(allr).any() and np.isinf(allr).any()  # returns and no returns (inf)


def test_plan_with_the_planner_ends_at_the_goal(laser):
    b, tr = laser["run"]["msgs"], laser["trace"]
    assert tr.outcome == "goal"
    plans = b["/plan"]
    assert [t for t, _, _ in plans] == [t for t, _, _ in b["/map"]]  # with each map
    goal = np.array([LASER["goal"]["x"], LASER["goal"]["y"]])
    cell = 0.2  # the planner's default cell
    for k, (t, m, _) in enumerate(plans):
        assert m.header.frame_id == "map" and len(m.poses) >= 2
        xy = np.array([(p.pose.position.x, p.pose.position.y) for p in m.poses])
        assert all(p.header.frame_id == "map" for p in m.poses)
        # from where the robot was (the pose of that reading) ...
        reading = round(t / 1e8)
        np.testing.assert_allclose(xy[0], tr.robot_poses[reading, :2], atol=1e-12)
        # ... by neighbouring cells, to the goal's cell
        assert np.all(np.abs(np.diff(xy[1:], axis=0)) <= cell + 1e-9)
        assert np.linalg.norm(xy[-1] - goal) <= cell * math.sqrt(0.5) + 1e-9, k
        # the path never crosses the wall x = 3 for 0.5 <= y <= 2.5
        crossing = (np.diff(np.sign(xy[:, 0] - 3.0)) != 0)
        mid_y = 0.5 * (xy[1:, 1] + xy[:-1, 1])
        assert not np.any(crossing & (mid_y <= 2.5 + cell)), k
    first = np.array([(p.pose.position.x, p.pose.position.y) for p in plans[0][1].poses])
    assert first[:, 1].max() > 2.5  # it goes round the wall's open end


def test_plan_does_not_change_the_run(laser, tmp_path):
    assert cli.main(["run", str(laser["dir"] / "w.yaml"), "--save-trace",
                     str(tmp_path / "t.npz")]) == 0
    alone, with_bag = Trace.load(tmp_path / "t.npz"), laser["trace"]
    assert np.array_equal(alone.robot_poses, with_bag.robot_poses)
    assert np.array_equal(alone.commands, with_bag.commands, equal_nan=True)


def test_replay_bag_equals_the_runs_but_for_the_plan(laser):
    run, rep = laser["run"], laser["replay"]
    assert set(run["msgs"]) - set(rep["msgs"]) == {"/plan"}  # the trace has no planner state
    for topic, items in rep["msgs"].items():
        assert [raw for *_, raw in items] == [raw for *_, raw in run["msgs"][topic]], topic


def test_movers_markers(movers):
    b, tr = movers["run"]["msgs"], movers["trace"]
    assert "/plan" not in b and "/scan" not in b  # the reactive controller, no laser
    assert movers["run"]["schemas"]["/movers"][0] == "visualization_msgs/msg/MarkerArray"
    items = b["/movers"]
    assert len(items) == len(tr) == len(b["/odom"])
    assert tr.mover_states.shape[1] == 2
    moved = set()
    for k, (t, arr, _) in enumerate(items):
        assert len(arr.markers) == 2
        disc, box = arr.markers
        assert (disc.type, box.type) == (CYLINDER, CUBE)
        assert (disc.id, box.id) == (0, 1) and disc.ns == box.ns == "movers"
        assert (disc.scale.x, disc.scale.y) == (0.6, 0.6)
        assert (box.scale.x, box.scale.y) == (0.8, 0.4)
        for m, (x, y, th) in zip(arr.markers, tr.mover_states[k], strict=True):
            assert m.header.frame_id == "map"
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
            assert (m.pose.position.x, m.pose.position.y) == (x, y)
            q = m.pose.orientation
            assert math.isclose(math.remainder(2 * math.atan2(q.z, q.w) - th, math.tau), 0.0,
                                abs_tol=1e-12)
        moved.add((round(disc.pose.position.y, 6), round(box.pose.position.y, 6)))
    assert len(moved) > 10  # they move
    rep = movers["replay"]["msgs"]["/movers"]
    assert [raw for *_, raw in rep] == [raw for *_, raw in items]


def test_topics_counted_as_the_docs_say():
    root = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
    doc = (root / "docs" / "ros.md").read_text()
    for topic, kind in (("/scan", "sensor_msgs/LaserScan"), ("/plan", "nav_msgs/Path"),
                        ("/movers", "visualization_msgs/MarkerArray")):
        assert f"| `{topic}` | `{kind}` |" in doc
    layout = json.loads((root / "docs" / "foxglove-layout.json").read_text())
    shown = Counter(t for cfg in layout["configById"].values() for t in cfg.get("topics", {}))
    assert shown["/scan"] and shown["/plan"] and shown["/movers"]


@pytest.mark.parametrize("path", [np.zeros((0, 2)), np.array([[1.0, 2.0]]),
                                  np.array([[1.0, 2.0], [1.2, 2.2], [1.2, 2.4]])])
def test_plan_of_any_length_written(tmp_path, path):
    """No way to the goal (no poses), a lone point, a path: each a well-formed Path."""
    from robosim.sim.simulation import make_grid
    from robosim.viz.bag import BagWriter
    from robosim.world.loading import world_from_dict

    world = world_from_dict(LASER, source="test")
    out = tmp_path / "p.mcap"
    with BagWriter(out, world=world) as w:
        w.reading(robot_pose=(1.0, 2.0, 0.0), sonar_poses=np.zeros((0, 3)),
                  ranges_m=np.zeros(0), grid=make_grid(world), plan=lambda: path)
    (_, m, _), = read_bag(out)["msgs"]["/plan"]
    got = np.array([(p.pose.position.x, p.pose.position.y) for p in m.poses]).reshape(-1, 2)
    np.testing.assert_array_equal(got, path)
    heads = [2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in m.poses]
    if len(path) == 3:
        np.testing.assert_allclose(heads, [math.pi / 4, math.pi / 2, math.pi / 2], atol=1e-12)


def test_laser_alone_has_no_sonar_topics(tmp_path):
    world = {**LASER, "sonar": {"enabled": False}, "limits": {"max_time": 3.0}}
    b = _bags(tmp_path, world)
    topics = set(b["run"]["msgs"])
    assert not any(t.startswith("/sonar") for t in topics)
    assert {"/scan", "/plan", "/odom", "/map"} <= topics
    frames = {tf.child_frame_id for tf in b["run"]["msgs"]["/tf_static"][0][1].transforms}
    assert frames == {"odom", "laser"}
    assert len(b["run"]["msgs"]["/scan"]) == len(b["trace"])
