"""ROS 2 bags of runs (robosim.viz.bag), read back with the OTHER library: mcap + mcap_ros2."""

from __future__ import annotations

import math
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
mcap_reader = pytest.importorskip("mcap.reader")
mcap_decoder = pytest.importorskip("mcap_ros2.decoder")

from robosim import cli  # noqa: E402
from robosim.sim.trace import Trace  # noqa: E402
from robosim.world.loading import world_from_dict  # noqa: E402

SCENE = "paper/07"
READING_TOPICS = {"/tf", "/odom", *(f"/sonar/{i}" for i in range(16))}
TYPES = {"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
         "/odom": "nav_msgs/msg/Odometry", "/map": "nav_msgs/msg/OccupancyGrid",
         "/belief": "nav_msgs/msg/OccupancyGrid", "/truth": "nav_msgs/msg/OccupancyGrid",
         "/walls": "visualization_msgs/msg/MarkerArray",
         **{f"/sonar/{i}": "sensor_msgs/msg/Range" for i in range(16)}}


def read_bag(path: Path) -> dict:
    """Everything in the bag: per topic the (log_time ns, decoded message, raw bytes) in order,
    the schemas' names and encodings per topic, and the header's profile."""
    msgs: dict[str, list] = defaultdict(list)
    schemas: dict[str, tuple[str, str, str]] = {}
    with open(path, "rb") as fh:
        r = mcap_reader.make_reader(fh, decoder_factories=[mcap_decoder.DecoderFactory()])
        profile = r.get_header().profile
        chunks = {c.compression for c in r.get_summary().chunk_indexes}
        for schema, ch, m, dec in r.iter_decoded_messages(log_time_order=False):
            msgs[ch.topic].append((m.log_time, dec, bytes(m.data)))
            schemas[ch.topic] = (schema.name, schema.encoding, ch.message_encoding)
    return {"msgs": dict(msgs), "schemas": schemas, "profile": profile, "chunks": chunks}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """A paper scene run with --bag (2 Hz maps), its grid and trace; the trace replayed to a
    bag."""
    d = tmp_path_factory.mktemp("bag")
    run_bag, grid, trace = d / "run.mcap", d / "grid.npz", d / "trace.npz"
    assert cli.main(["run", SCENE, "--bag", str(run_bag), "--bag-map-rate", "2",
                     "--save-grid", str(grid), "--save-trace", str(trace)]) == 0
    replay_bag = d / "replay.mcap"
    assert cli.main(["replay", str(trace), "--bag", str(replay_bag), "--bag-map-rate", "2"]) == 0
    tr = Trace.load(trace)
    with np.load(grid) as z:
        saved = {k: z[k] for k in z.files}
    return {"dir": d, "run": read_bag(run_bag), "replay": read_bag(replay_bag), "trace": tr,
            "grid": saved, "world": world_from_dict(tr.world, source="test")}


def test_topics_types_and_encoding(bags):
    b = bags["run"]
    assert b["profile"] == "ros2"
    assert b["chunks"] == {"zstd"}  # compressed chunks, as rosbag2's zstd storage presets
    assert set(b["msgs"]) == set(TYPES)
    for topic, (name, enc, msg_enc) in b["schemas"].items():
        assert (name, enc, msg_enc) == (TYPES[topic], "ros2msg", "cdr"), topic


def test_message_counts(bags):
    b, tr = bags["run"]["msgs"], bags["trace"]
    n = len(tr)
    assert n > 100
    counts = Counter({t: len(v) for t, v in b.items()})
    for topic in READING_TOPICS:
        assert counts[topic] == n, topic
    for topic in ("/tf_static", "/truth", "/walls"):
        assert counts[topic] == 1, topic
    dt = bags["world"].limits.dt
    last_s = (n - 1) * dt
    periodic = math.floor(last_s * 2 + 1e-9) + 1  # 2 Hz from t = 0
    on_period = abs(last_s * 2 - round(last_s * 2)) < 1e-9
    assert counts["/map"] == counts["/belief"] == periodic + (0 if on_period else 1)


def test_stamps_from_simulated_time_increasing(bags):
    dt = bags["world"].limits.dt
    for topic, items in bags["run"]["msgs"].items():
        times = [t for t, _, _ in items]
        assert np.all(np.diff(np.array(times, dtype=np.int64)) > 0), topic
        for t, msg, _ in items:
            stamps = ([tf.header.stamp for tf in msg.transforms] if topic.startswith("/tf")
                      else [m.header.stamp for m in msg.markers] if topic == "/walls"
                      else [msg.header.stamp])
            for s in stamps:
                assert s.sec * 10**9 + s.nanosec == t, topic
        if topic in READING_TOPICS:
            assert times == [round(k * dt * 1e9) for k in range(len(times))], topic


def _pose_of(tf) -> tuple[float, float, float]:
    q = tf.transform.rotation
    assert q.x == q.y == 0.0
    assert math.isclose(q.z * q.z + q.w * q.w, 1.0, abs_tol=1e-12)
    return tf.transform.translation.x, tf.transform.translation.y, 2 * math.atan2(q.z, q.w)


def test_frames_and_poses(bags):
    b, tr = bags["run"]["msgs"], bags["trace"]
    static = b["/tf_static"][0][1].transforms
    edges = {(tf.header.frame_id, tf.child_frame_id): tf for tf in static}
    assert set(edges) == {("map", "odom"), *(("base_link", f"sonar_{i}") for i in range(16))}
    assert _pose_of(edges["map", "odom"]) == (0.0, 0.0, 0.0)
    for k, (_, msg, _) in enumerate(b["/tf"]):
        (tf,) = msg.transforms
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
        x, y, th = _pose_of(tf)
        np.testing.assert_allclose([x, y], tr.robot_poses[k, :2], atol=1e-12)
        assert math.isclose(math.remainder(th - tr.robot_poses[k, 2], math.tau), 0.0,
                            abs_tol=1e-9)
        if k % 50:
            continue
        # each sonar's frame composed with base_link's is where the ring read from
        for i in range(16):
            sx, sy, sth = _pose_of(edges["base_link", f"sonar_{i}"])
            c, s = math.cos(th), math.sin(th)
            got = (x + c * sx - s * sy, y + s * sx + c * sy)
            np.testing.assert_allclose(got, tr.sonar_poses[k, i, :2], atol=1e-9)
            assert math.isclose(math.remainder(th + sth - tr.sonar_poses[k, i, 2], math.tau),
                                0.0, abs_tol=1e-9)
    for k, (_, od, _) in enumerate(b["/odom"]):
        assert (od.header.frame_id, od.child_frame_id) == ("odom", "base_link")
        p = od.pose.pose.position
        np.testing.assert_allclose([p.x, p.y], tr.robot_poses[k, :2], atol=1e-12)
        assert len(od.pose.covariance) == len(od.twist.covariance) == 36
        assert math.isfinite(od.twist.twist.linear.x) and math.isfinite(od.twist.twist.angular.z)
    # the twist is the pose change over one step, in base_link
    dt = bags["world"].limits.dt
    k = len(tr) // 2
    (x0, y0, t0), (x1, y1, _) = tr.robot_poses[k - 1], tr.robot_poses[k]
    vx = (math.cos(t0) * (x1 - x0) + math.sin(t0) * (y1 - y0)) / dt
    assert math.isclose(b["/odom"][k][1].twist.twist.linear.x, vx, rel_tol=1e-9, abs_tol=1e-12)


def test_sonar_ranges_well_formed(bags):
    b, tr, s = bags["run"]["msgs"], bags["trace"], bags["world"].sonar
    f32 = np.float32
    for i in range(16):
        items = b[f"/sonar/{i}"]
        for k, (_, m, _) in enumerate(items):
            assert m.header.frame_id == f"sonar_{i}"
            assert m.radiation_type == 0  # ULTRASOUND
            assert m.field_of_view == f32(math.radians(s.divergence))
            assert (m.min_range, m.max_range) == (f32(s.min_range), f32(s.max_range))
            assert m.range == f32(tr.ranges_m[k, i])  # inf (no echo) stays inf
            assert math.isinf(m.range) or s.min_range - 1e-6 <= m.range <= s.max_range + 1e-6
    assert any(math.isfinite(m.range) for i in range(16) for _, m, _ in b[f"/sonar/{i}"])


def _cells(msg) -> np.ndarray:
    info = msg.info
    data = np.asarray(msg.data, dtype=np.int8)
    assert data.size == info.width * info.height
    return data.reshape(info.height, info.width)


def test_grids_well_formed_and_last_map_is_the_final_grid(bags):
    b, g = bags["run"]["msgs"], bags["grid"]
    ny, nx = g["decisions"].shape
    for topic in ("/map", "/belief", "/truth"):
        for _, m, _ in b[topic]:
            assert m.header.frame_id == "map"
            assert (m.info.width, m.info.height) == (nx, ny)
            assert math.isclose(m.info.resolution, float(g["cell_size_m"]), rel_tol=1e-6)
            assert (m.info.origin.position.x, m.info.origin.position.y) == (
                float(g["x_min_m"]), float(g["y_min_m"]))
            cells = _cells(m)
            allowed = {0, 100, -1} if topic != "/belief" else set(range(101))
            assert set(np.unique(cells).tolist()) <= allowed, topic
    want = np.array([0, 100, -1], np.int8)[g["decisions"]]
    last = _cells(b["/map"][-1][1])
    np.testing.assert_array_equal(last, want)
    assert not np.array_equal(_cells(b["/map"][0][1]), want)  # the map grew during the run
    np.testing.assert_array_equal(_cells(b["/truth"][0][1]),
                                  np.array([0, 100, -1], np.int8)[g["truth"]])
    m = g["masses"]
    betp = m[..., 1] + m[..., 2] / 2.0
    np.testing.assert_array_equal(_cells(b["/belief"][-1][1]),
                                  np.clip(np.rint(betp * 100), 0, 100).astype(np.int8))
    # the last /map is stamped at the last reading
    assert b["/map"][-1][0] == b["/odom"][-1][0]


def test_wall_markers(bags):
    (_, arr, _), = bags["run"]["msgs"]["/walls"]
    caps = bags["world"].capsules()
    post = np.all(caps.a == caps.b, axis=1)
    lines = [m for m in arr.markers if m.type == 5]  # LINE_LIST
    cyl = [m for m in arr.markers if m.type == 3]  # CYLINDER
    assert len(lines) + len(cyl) == len(arr.markers)
    assert sum(len(m.points) for m in lines) == 2 * int((~post).sum())
    assert len(cyl) == int(post.sum())
    assert sorted(m.scale.x for m in lines) == sorted(2 * np.unique(caps.radius[~post]))
    assert len({m.id for m in arr.markers}) == len(arr.markers)
    seg = {(round(p.x, 9), round(p.y, 9)) for m in lines for p in m.points}
    ends = {(round(float(v[0]), 9), round(float(v[1]), 9))
            for v in np.concatenate([caps.a[~post], caps.b[~post]])}
    assert seg == ends


def test_replay_bag_equals_the_runs(bags):
    run, rep = bags["run"], bags["replay"]
    assert rep["schemas"] == run["schemas"]
    for topic, items in run["msgs"].items():
        assert [(t, raw) for t, _, raw in rep["msgs"][topic]] == [
            (t, raw) for t, _, raw in items], topic


def test_no_temporaries_left(bags):
    assert sorted(p.name for p in bags["dir"].iterdir()) == [
        "grid.npz", "replay.mcap", "run.mcap", "trace.npz"]


def test_replay_with_another_rule_changes_only_the_maps(bags, tmp_path):
    out = tmp_path / "pcr5.mcap"
    assert cli.main(["replay", str(bags["dir"] / "trace.npz"), "--bag", str(out),
                     "--rules", "pcr5", "--bag-map-rate", "2"]) == 0
    other, run = read_bag(out)["msgs"], bags["run"]["msgs"]
    for topic in READING_TOPICS:
        assert [raw for *_, raw in other[topic]] == [raw for *_, raw in run[topic]]
    assert [raw for *_, raw in other["/belief"]] != [raw for *_, raw in run["/belief"]]


@pytest.mark.parametrize(("argv", "says"), [
    (["run", SCENE, "--bag", "{d}/run.bag"], "must end in .mcap"),
    (["run", SCENE, "--bag", "{d}/nowhere/run.mcap"], "does not exist"),
    (["run", SCENE, "--bag", "{d}/a.mcap", "--bag-map-rate", "1000"], "--bag-map-rate"),
    (["run", SCENE, "--bag", "{d}/a.mcap", "--save-trace", "{d}/a.mcap"], "the same file"),
    (["replay", "{d}/missing.npz", "--bag", "{d}/a.mcap"], "trace file not found"),
    (["replay", "{d}/missing.npz"], "--bag PATH"),
    (["run", SCENE, "--bag-map-rate", "2"], "only with --bag"),
])
def test_bad_bag_options_one_line_exit_2(argv, says, tmp_path, capsys):
    assert cli.main([a.format(d=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def test_missing_rosbags_named_before_the_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags", None)  # import rosbags now raises ImportError
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    assert cli.main(["run", SCENE, "--bag", str(tmp_path / "a.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert "pip install 'robosim-dsmt[ros]'" in err and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def test_aborted_writer_leaves_nothing(bags, tmp_path):
    from robosim.viz.bag import BagWriter

    target = tmp_path / "x.mcap"
    target.write_bytes(b"old")
    tr = bags["trace"]
    from robosim.sim.trace import replay_grid

    grid = replay_grid(tr)
    w = BagWriter(target, world=bags["world"])
    w.reading(robot_pose=tr.robot_poses[0], sonar_poses=tr.sonar_poses[0],
              ranges_m=tr.ranges_m[0], grid=grid)
    assert len(list(tmp_path.iterdir())) > 1  # the temporary file and rosbags' folder
    w.abort()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.mcap"]
    assert target.read_bytes() == b"old"


def test_sonar_frames_at_a_turned_start(bags, tmp_path):
    """The static sonar frames hold in base_link when the first reading is at a heading other
    than 0 (where rotating by the heading or by its opposite would agree)."""
    from robosim.sensing.ring import SonarRing
    from robosim.sim.simulation import make_grid, ring_params
    from robosim.viz.bag import BagWriter

    world = bags["world"]
    ring = SonarRing(world.capsules(), ring_params(world))
    x, y, th = 3.0, 2.0, 0.7
    poses = ring.world_poses(x, y, th)
    out = tmp_path / "turned.mcap"
    with BagWriter(out, world=world) as w:
        w.reading(robot_pose=(x, y, th), sonar_poses=poses,
                  ranges_m=np.full(len(poses), math.inf), grid=make_grid(world))
    (_, static, _), = read_bag(out)["msgs"]["/tf_static"]
    sonar = {tf.child_frame_id: _pose_of(tf) for tf in static.transforms
             if tf.header.frame_id == "base_link"}
    c, s = math.cos(th), math.sin(th)
    for i, (px, py, pth) in enumerate(poses):
        sx, sy, sth = sonar[f"sonar_{i}"]
        np.testing.assert_allclose([x + c * sx - s * sy, y + s * sx + c * sy], [px, py],
                                   atol=1e-9)
        assert math.isclose(math.remainder(th + sth - pth, math.tau), 0.0, abs_tol=1e-9)


def test_same_trace_same_bytes(bags, tmp_path):
    """The bag names the file it becomes (not its temporary name): written twice, the same."""
    out = []
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        path = tmp_path / sub / "bag.mcap"
        assert cli.main(["replay", str(bags["dir"] / "trace.npz"), "--bag", str(path)]) == 0
        out.append(path.read_bytes())
    assert out[0] == out[1]
    assert b"bag.mcap" in out[0] and b".bag-" not in out[0] and b".tmp-" not in out[0]


def test_foxglove_layout_names_the_bags_topics():
    import json

    root = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
    layout = json.loads((root / "docs" / "foxglove-layout.json").read_text())
    named = set()
    for cfg in layout["configById"].values():
        named |= set(cfg.get("topics", {}))
        named |= {p["value"].split(".")[0] for p in cfg.get("paths", [])}
        if "topicPath" in cfg:
            named.add(cfg["topicPath"])
    # with a laser, the planner and movers (tests/viz/test_bag_sensors.py)
    more = {"/scan", "/plan", "/movers"}
    assert named and named <= set(TYPES) | more, named - set(TYPES) - more

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


@pytest.mark.parametrize(("exc", "status", "says"), [
    (KeyboardInterrupt(), 130, "interrupted"),
    (OSError(28, "No space left on device"), 2, "no space left"),
])
def test_a_run_stopped_mid_bag_leaves_no_file(exc, status, says, tmp_path, capsys, monkeypatch):
    from robosim.viz import bag

    real = bag.BagWriter.reading

    def reading(self, **kw):
        if self.count == 20:
            raise exc
        real(self, **kw)

    monkeypatch.setattr(bag.BagWriter, "reading", reading)
    (tmp_path / "run.mcap").write_bytes(b"old")
    assert cli.main(["run", SCENE, "--bag", str(tmp_path / "run.mcap")]) == status
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
    assert (tmp_path / "run.mcap").read_bytes() == b"old"


def test_map_rate_warning_names_a_rate_that_fits(bags):
    from robosim.viz.bag import map_bytes_bound, map_rate_warning

    world = bags["world"].with_overrides(cell_size=0.05)
    budget = map_bytes_bound(world, 1.0)
    assert map_rate_warning(world, 1.0, budget_bytes=budget) is None
    text = map_rate_warning(world, 10.0, budget_bytes=budget)
    assert text is not None and "--bag-map-rate" in text
    fits = float(text.split("--bag-map-rate ")[1].split()[0])
    assert 0.9 <= fits <= 1.0 and map_rate_warning(world, fits, budget_bytes=budget) is None
