"""A paper-scene run written as a ROS 2 bag by rosbags, read back by an independent reader
(mcap-ros2-support): types, counts, frames, stamps, and the final /map equal to the run's grid."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from robosim import cli
from tests.conftest import PAPER

pytest.importorskip("rosbags")
reader = pytest.importorskip("mcap_ros2.reader")

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
TYPES = {"/tf_static": "tf2_msgs/msg/TFMessage", "/tf": "tf2_msgs/msg/TFMessage",
         "/odom": "nav_msgs/msg/Odometry", "/map": "nav_msgs/msg/OccupancyGrid",
         "/belief": "nav_msgs/msg/OccupancyGrid", "/truth": "nav_msgs/msg/OccupancyGrid",
         "/walls": "visualization_msgs/msg/MarkerArray",
         **{f"/sonar/{j}": "sensor_msgs/msg/Range" for j in range(16)}}


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    import robosim
    from robosim.logs.bag import write_bag
    from robosim.sim.trace import TraceRecorder

    world = robosim.load_world(SCENE).with_overrides(max_time=20.0)
    rec = TraceRecorder()
    seen = {}
    robosim.run(world, on_step=lambda s: (rec(s), seen.__setitem__("sim", s)))
    trace = rec.trace()
    path = tmp_path_factory.mktemp("bag") / "run"
    counts = write_bag(path, trace, map_every=7)
    msgs = defaultdict(list)
    for m in reader.read_ros2_messages(str(path / "run.mcap")):
        msgs[m.channel.topic].append(m)
    return trace, seen["sim"], counts, msgs, path


def test_topics_types_and_counts(bag_run):
    trace, _, counts, msgs, path = bag_run
    n = len(trace)
    assert (path / "metadata.yaml").is_file()
    assert set(msgs) == set(TYPES)
    for topic, typ in TYPES.items():
        assert {m.schema.name for m in msgs[topic]} == {typ}, topic
        assert len(msgs[topic]) == counts[topic]
    assert len(msgs["/odom"]) == len(msgs["/tf"]) == len(msgs["/sonar/3"]) == n
    assert len(msgs["/map"]) == len(range(0, n, 7)) + (0 if (n - 1) % 7 == 0 else 1)


def test_frames_and_stamps(bag_run):
    trace, sim, _, msgs, _ = bag_run
    static = msgs["/tf_static"][0].ros_msg.transforms
    assert [t.child_frame_id for t in static] == ["odom", *[f"sonar_{j}" for j in range(16)]]
    assert static[0].header.frame_id == "map"
    assert all(t.header.frame_id == "base_link" for t in static[1:])
    stamps = [m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec
              for m in msgs["/odom"]]
    dt = sim.world.limits.dt
    np.testing.assert_allclose(stamps, np.arange(len(trace)) * dt, atol=1e-9)
    assert [m.log_time_ns for m in msgs["/odom"]] == sorted(m.log_time_ns for m in msgs["/odom"])
    tf = msgs["/tf"][5].ros_msg.transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
    x, y, th = trace.robot_poses[5]
    assert math.isclose(tf.transform.translation.x, x) and math.isclose(
        2 * math.atan2(tf.transform.rotation.z, tf.transform.rotation.w), th, abs_tol=1e-9)


def test_ranges_carry_the_beam_and_inf_for_no_echo(bag_run):
    trace, sim, _, msgs, _ = bag_run
    r = msgs["/sonar/2"]
    assert r[0].ros_msg.header.frame_id == "sonar_2" and r[0].ros_msg.radiation_type == 0
    assert math.isclose(r[0].ros_msg.field_of_view, math.radians(sim.world.sonar.divergence),
                        rel_tol=1e-6)
    assert math.isclose(r[0].ros_msg.max_range, sim.world.sonar.max_range, rel_tol=1e-6)
    got = np.array([m.ros_msg.range for m in r])
    want = trace.ranges_m[:, 2]
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-6)
    assert np.all(np.isinf(got[~np.isfinite(want)]))


def test_the_last_map_is_the_runs_final_grid(bag_run):
    _, sim, _, msgs, _ = bag_run
    last = msgs["/map"][-1].ros_msg
    g = sim.grid
    ny, nx = g.shape
    assert (last.info.width, last.info.height) == (nx, ny)
    assert math.isclose(last.info.resolution, g.cell_size_m, rel_tol=1e-6)
    cells = np.asarray(last.data, dtype=np.int64).reshape(ny, nx)
    dec = np.asarray(g.decisions())
    want = np.where(dec == 0, 0, np.where(dec == 1, 100, -1))
    assert np.array_equal(cells, want)
    belief = np.asarray(msgs["/belief"][-1].ros_msg.data, dtype=np.int64).reshape(ny, nx)
    assert np.array_equal(belief, np.rint(100 * g.betp_occupied()).astype(np.int64))


def test_run_bag_on_the_command_line_refuses_an_existing_folder(tmp_path, capsys):
    (tmp_path / "b").mkdir()
    status = cli.main(["run", str(SCENE), "--bag", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert status == 2 and "--bag" in err and "exists" in err


def test_run_and_replay_write_bags_from_the_command_line(tmp_path, capsys):
    trace, bag, again = tmp_path / "t.npz", tmp_path / "b", tmp_path / "c"
    assert cli.main(["run", str(SCENE), "--set", "limits.max_time=3", "--save-trace",
                     str(trace), "--bag", str(bag)]) == 0
    assert cli.main(["replay", str(trace), "--bag", str(again)]) == 0
    assert "a ROS 2 bag" in capsys.readouterr().out
    a = [(m.channel.topic, m.log_time_ns) for m in reader.read_ros2_messages(str(bag / "b.mcap"))]
    b = [(m.channel.topic, m.log_time_ns) for m in
         reader.read_ros2_messages(str(again / "c.mcap"))]
    assert a == b and len(a) > 16


def test_a_bag_reads_back_as_a_log_with_the_runs_readings(bag_run):
    from robosim.logs.base import SONAR, detect_format, read_log

    trace, _, _, _, path = bag_run
    assert detect_format(path) == "ros2"
    recs = [r for r in read_log(path) if r.kind == SONAR]
    n, s = trace.ranges_m.shape
    assert len(recs) == n * s
    # In the bag's order: each reading's sixteen sonars (their topics sort /sonar/0, /sonar/1,
    # /sonar/10, ...: compare by the sonar's frame instead).
    def wrap(a):
        return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi

    got = {}
    dt = trace.to_world().limits.dt
    for r in recs:
        k = int(round(r.time_s / dt))
        p = r.beam_poses()[0]
        d = (np.abs(wrap(trace.sonar_poses[k, :, 2] - p[2]))
             + np.hypot(*(trace.sonar_poses[k, :, :2] - p[:2]).T))
        got[(k, int(np.argmin(d)))] = (p, r.ranges_m[0])
    assert len(got) == n * s
    for (k, j), (pose, rng) in got.items():
        np.testing.assert_allclose(pose[:2], trace.sonar_poses[k, j, :2], atol=1e-9)
        assert abs(wrap(pose[2] - trace.sonar_poses[k, j, 2])) < 1e-9
        want = trace.ranges_m[k, j]  # Range.range is a float32
        assert (rng == np.float32(want)) if np.isfinite(want) else np.isinf(rng)


def test_a_folder_that_is_not_a_bag_is_one_message(tmp_path, capsys):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "metadata.yaml").write_text("not: a bag\n")
    status = cli.main(["map", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert status == 2 and "not a ROS 2 bag robosim can read" in err
    assert len(err.strip().splitlines()) == 1


def test_the_walls_marker_holds_every_capsule(bag_run):
    _, sim, _, msgs, _ = bag_run
    (m,) = msgs["/walls"][0].ros_msg.markers
    caps = sim.world.capsules()
    assert m.type == 5 and m.header.frame_id == "map" and len(m.points) == 2 * len(caps.a)
    got = np.array([[p.x, p.y] for p in m.points]).reshape(-1, 2, 2)
    np.testing.assert_allclose(got[:, 0], caps.a)
    np.testing.assert_allclose(got[:, 1], caps.b)


def _tiny_bag(path, *, fov=0.5, odom_x=0.0):
    """A bag of one Odometry at (odom_x, 0), the sonar's static mounting and one Range."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from robosim.logs import bag as b

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    odom = T["nav_msgs/msg/Odometry"](
        header=b._header(ts, 0.0, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=odom_x, y=0.0, z=0.0),
                orientation=b._quat(ts, 0.0)), covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    static = T["tf2_msgs/msg/TFMessage"](transforms=[
        b._transform(ts, 0.0, "base_link", "sonar_0", 0.1, 0.0, 0.0)])
    rng = T["sensor_msgs/msg/Range"](header=b._header(ts, 0.1, "sonar_0"), radiation_type=0,
                                     field_of_view=fov, min_range=0.1, max_range=5.0, range=2.0)
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        for i, (topic, msg) in enumerate((("/tf_static", static), ("/odom", odom),
                                          ("/sonar/0", rng))):
            c = w.add_connection(topic, msg.__msgtype__, typestore=ts)
            w.write(c, i, ts.serialize_cdr(msg, msg.__msgtype__))
    return path


def test_a_tiny_bag_reads_its_sonar_at_its_mounting(tmp_path):
    from robosim.logs.base import SONAR, read_log

    (rec,) = [r for r in read_log(_tiny_bag(tmp_path / "b", odom_x=1.0)) if r.kind == SONAR]
    np.testing.assert_allclose(rec.beam_poses(), [[1.1, 0.0, 0.0]], atol=1e-12)
    assert rec.ranges_m[0] == 2.0 and math.isclose(rec.divergence_rad, 0.5, rel_tol=1e-6)


@pytest.mark.parametrize("kw, message", [
    ({"fov": 4.0}, "field_of_view in (0, pi)"),
    ({"odom_x": math.nan}, "/odom message 0: a pose that is not finite"),
])
def test_bad_bag_messages_are_one_line(tmp_path, capsys, kw, message):
    status = cli.main(["map", str(_tiny_bag(tmp_path / "b", **kw))])
    err = capsys.readouterr().err
    assert status == 2 and message in err and len(err.strip().splitlines()) == 1
