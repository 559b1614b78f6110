"""ROS 2 bags read as logs by `robosim map` (robosim.logs.ros2): a paper-scene run written by
`run --bag` (robosim.viz.bag) reads back with the run's readings where they were taken, and bad
bags are one line. tests/viz/test_bag.py checks the bags themselves with an independent reader."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import cli
from tests.conftest import PAPER

pytest.importorskip("rosbags")

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    import robosim
    from robosim.sim.trace import TraceRecorder
    from robosim.viz.bag import write_trace_bag

    world = robosim.load_world(SCENE).with_overrides(max_time=20.0)
    rec = TraceRecorder()
    robosim.run(world, on_step=rec)
    trace = rec.trace()
    path = tmp_path_factory.mktemp("bag") / "run.mcap"
    write_trace_bag(path, trace)
    return trace, path


def test_a_bag_reads_back_as_a_log_with_the_runs_readings(bag_run):
    from robosim.logs.base import SONAR, detect_format, read_log

    trace, path = bag_run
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


def _tiny_bag(path, *, fov=0.5, odom_x=0.0):
    """A bag of one Odometry at (odom_x, 0), the sonar's static mounting and one Range."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def header(t_s, frame):
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=int(t_s), nanosec=int(t_s % 1 * 1e9)),
            frame_id=frame)

    def quat():
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)

    odom = T["nav_msgs/msg/Odometry"](
        header=header(0.0, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=odom_x, y=0.0, z=0.0),
                orientation=quat()), covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    static = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=header(0.0, "base_link"), child_frame_id="sonar_0",
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.0), rotation=quat()))])
    rng = T["sensor_msgs/msg/Range"](header=header(0.1, "sonar_0"), radiation_type=0,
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
