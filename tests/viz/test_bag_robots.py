"""Every robot of a run in its ROS 2 bag (robosim.viz.bag_robots), read back with mcap_ros2."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
pytest.importorskip("mcap.reader")
pytest.importorskip("mcap_ros2.decoder")

from robosim import cli  # noqa: E402
from robosim.sim.trace import Trace  # noqa: E402
from tests.viz.test_bag import read_bag  # noqa: E402


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """The bundled corridor crossing (two robots) for 4 s, its bag, trace, and the trace's bag."""
    d = tmp_path_factory.mktemp("robots")
    run_bag, trace = d / "run.mcap", d / "trace.npz"
    assert cli.main(["run", "corridor_crossing", "--set", "limits.max_time=4", "--bag",
                     str(run_bag), "--bag-map-rate", "2", "--save-trace", str(trace)]) == 0
    replay_bag = d / "replay.mcap"
    assert cli.main(["replay", str(trace), "--bag", str(replay_bag)]) == 0
    return {"run": read_bag(run_bag), "replay": read_bag(replay_bag), "trace": Trace.load(trace)}


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def test_the_other_robot_has_its_own_odom_sonars_map_and_frames(crossing):
    b, tr = crossing["run"], crossing["trace"]
    n = len(tr)
    msgs = b["msgs"]
    assert b["schemas"]["/robot0/odom"][0] == "nav_msgs/msg/Odometry"
    assert len(msgs["/robot0/odom"]) == n == len(msgs["/odom"])
    assert all(len(msgs[f"/robot0/sonar/{j}"]) == n for j in range(16))
    assert b["schemas"]["/robot0/map"][0] == "nav_msgs/msg/OccupancyGrid"
    assert len(msgs["/robot0/map"]) == len(msgs["/map"]) >= 2
    # Its poses are the recorded ones, in its own odom frame, and /tf carries them too.
    want = tr.robot_states[:, 0]
    got = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                     _yaw(m.pose.pose.orientation)] for _, m, _ in msgs["/robot0/odom"]])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert {m.header.frame_id for _, m, _ in msgs["/robot0/odom"]} == {"robot0/odom"}
    for k, (_, tf, _) in enumerate(msgs["/tf"]):
        frames = {(t.header.frame_id, t.child_frame_id): t.transform for t in tf.transforms}
        assert set(frames) == {("odom", "base_link"), ("robot0/odom", "robot0/base_link")}
        other = frames[("robot0/odom", "robot0/base_link")]
        np.testing.assert_allclose([other.translation.x, other.translation.y,
                                    _yaw(other.rotation)], want[k], atol=1e-9)
    (_, static, _), = msgs["/tf_static"]
    pairs = {(t.header.frame_id, t.child_frame_id) for t in static.transforms}
    assert ("map", "robot0/odom") in pairs
    assert {("robot0/base_link", f"robot0/sonar_{j}") for j in range(16)} <= pairs
    ranges = [m.range for _, m, _ in msgs["/robot0/sonar/0"]]
    assert {m.header.frame_id for _, m, _ in msgs["/robot0/sonar/0"]} == {"robot0/sonar_0"}
    assert any(math.isfinite(r) for r in ranges)  # it sees the corridor's walls
    # Its map is its own grid's, not the first robot's: the two have mapped different ends.
    assert list(msgs["/robot0/map"][-1][1].data) != list(msgs["/map"][-1][1].data)


def test_a_traces_bag_holds_the_other_robots_poses(crossing):
    b, tr = crossing["replay"], crossing["trace"]
    got = np.array([[m.pose.pose.position.x, m.pose.pose.position.y]
                    for _, m, _ in b["msgs"]["/robot0/odom"]])
    np.testing.assert_allclose(got, tr.robot_states[:, 0, :2], atol=1e-9)
    assert not [t for t in b["msgs"] if t.startswith("/robot0/sonar")]  # a trace has no ranges
