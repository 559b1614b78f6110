"""Odometry that drifts (Stage's model), the believed pose in the run, its trace and summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import control
from robosim.errors import WorldError
from robosim.sensing.odometry import DeadReckoning, OdometryParams, body_motion, make_estimator
from robosim.sim.simulation import Simulation, run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid
from robosim.world import world_from_dict


def room(**over):
    data = {
        "name": "odometry room",
        "arena": {"width": 8.0, "height": 6.0},
        "start": {"x": 1.0, "y": 1.5, "heading": 20},
        "goal": {"x": 7.0, "y": 5.0},
        "walls": [{"points": [[4.0, 0.5], [4.0, 3.0]]}],
        "seed": 5,
        "grid": {"cell_size": 0.4},
        "limits": {"max_time": 12.0},
    }
    data.update(over)
    return world_from_dict(data)


class Arc:
    """A fixed (v, omega), whatever it observes; records the poses it was shown."""

    name = "arc"

    def __init__(self) -> None:
        self.seen: list[tuple[float, float, float]] = []

    def __call__(self, obs: control.Observation) -> control.Command:
        self.seen.append((obs.x_m, obs.y_m, obs.heading_rad))
        return control.Command(0.3, 0.2)


def test_body_motion_is_the_step_in_the_robot_frame() -> None:
    th = math.radians(30)
    before = (1.0, 2.0, th)
    after = (1.0 + 0.5 * math.cos(th) - 0.1 * math.sin(th),
             2.0 + 0.5 * math.sin(th) + 0.1 * math.cos(th), th + 0.25)
    assert body_motion(before, after) == pytest.approx((0.5, 0.1, 0.25), abs=1e-12)
    # a heading change across +-pi is the short way round
    assert body_motion((0, 0, 3.1), (0, 0, -3.1))[2] == pytest.approx(2 * math.pi - 6.2)


def test_without_error_dead_reckoning_follows_the_truth() -> None:
    est = DeadReckoning(start=(0.0, 0.0, 0.0), params=OdometryParams(), seed=1)
    truth = (0.0, 0.0, 0.0)
    for k in range(200):
        x, y, th = truth
        nxt = (x + 0.05 * math.cos(th), y + 0.05 * math.sin(th), th + 0.02 * math.sin(k / 9))
        est.predict(before=truth, after=nxt)
        truth = nxt
    assert est.pose == pytest.approx(truth, abs=1e-9)


def test_scale_errors_are_drawn_once_within_half_the_width() -> None:
    e = (0.03, 0.03, 0.05)
    draws = np.array([DeadReckoning(start=(0, 0, 0), params=OdometryParams(error=e),
                                    seed=s).scale_error for s in range(200)])
    assert np.all(np.abs(draws) <= np.array(e) / 2)
    assert np.all(draws.max(axis=0) > 0.8 * np.array(e) / 2)  # the whole range is used
    assert np.all(draws.min(axis=0) < -0.8 * np.array(e) / 2)


def test_a_straight_run_measures_its_length_with_the_scale_error() -> None:
    est = DeadReckoning(start=(0.0, 0.0, 0.0), params=OdometryParams(error=(0.1, 0.0, 0.0)),
                        seed=3)
    ex = est.scale_error[0]
    assert ex != 0.0
    for k in range(100):
        est.predict(before=(0.1 * k, 0.0, 0.0), after=(0.1 * (k + 1), 0.0, 0.0))
    assert est.pose == pytest.approx((10.0 * (1 + ex), 0.0, 0.0), abs=1e-9)


def test_per_step_noise_is_a_random_walk_from_its_own_seed() -> None:
    p = OdometryParams(noise=(0.0, 0.0, 0.2))
    poses = []
    for seed in (4, 4, 5):
        est = DeadReckoning(start=(0, 0, 0), params=p, seed=seed)
        for _ in range(50):
            x, y, th = est.pose
            est.predict(before=(0.0, 0.0, 0.0), after=(0.0, 0.0, 0.1))
        poses.append(est.pose)
    assert poses[0] == poses[1]
    assert poses[0] != poses[2]
    assert poses[0][2] != pytest.approx(math.remainder(5.0, 2 * math.pi))


def test_truth_keeps_no_estimator_and_sonar_is_the_corrector() -> None:
    from robosim.sensing.localize import SonarLocalization

    assert make_estimator("truth", start=(0, 0, 0), params=OdometryParams(), seed=0) is None
    est = make_estimator("sonar", start=(0, 0, 0), params=OdometryParams(), seed=0)
    assert isinstance(est, SonarLocalization)


@pytest.mark.parametrize(("over", "where"), [
    ({"localization": "gps"}, "localization"),
    ({"odometry": {"error": [0.03, -0.01, 0.05]}}, "odometry.error"),
    ({"odometry": {"error": [0.03, 0.05]}}, "odometry.error"),
    ({"odometry": {"drift": [0.0, 0.0, 0.0]}}, "odometry.drift"),
])
def test_bad_localization_settings_are_refused(over, where) -> None:
    with pytest.raises(WorldError, match=where):
        room(**over)


def drift_world(**over):
    return room(localization="odometry", odometry={"error": [0.03, 0.03, 0.05],
                                                   "noise": [0.01, 0.01, 0.01]}, **over)


def test_the_run_senses_at_the_truth_and_fuses_and_decides_at_the_belief() -> None:
    runs = {}
    for name, world in (("truth", room()), ("odometry", drift_world())):
        ctl = Arc()
        sim = Simulation(world, controller=ctl)
        rec = []
        while sim.outcome is None and sim.step < 60:
            sim.advance()
            rec.append((sim.pose, sim.estimated_pose, sim.ranges_m.copy(),
                        sim.sonar_poses.copy(), sim.sensed_estimate))
        runs[name] = (sim, ctl, rec)
    (ts, tc, tr), (os_, oc, orr) = runs["truth"], runs["odometry"]
    assert len(tr) == len(orr) == 60
    for (tp, te, trg, _, _), (op, _, org, osp, ose) in zip(tr, orr, strict=True):
        assert tp == op  # the same motion: the commands do not depend on the pose
        assert te == tp
        np.testing.assert_array_equal(trg, org)  # the sonar stream is untouched
        np.testing.assert_array_equal(osp, os_.ring.world_poses(*ose))
    # the belief drifted, and the controller and the grid saw it
    assert math.dist(orr[-1][0][:2], orr[-1][1][:2]) > 0.005
    assert oc.seen[1:] == [r[1] for r in orr[:-1]]
    assert tc.seen[1:] == [r[0] for r in tr[:-1]]
    assert not np.array_equal(ts.grid.masses, os_.grid.masses)
    assert ts.estimated_trace is None
    assert os_.estimated_trace.shape == (61, 2)


def test_summary_reports_the_pose_error_only_when_the_belief_is_not_the_truth() -> None:
    plain = run(room(), controller=Arc()).summary()
    assert "pose_error_final_m" not in plain
    s = run(drift_world(), controller=Arc()).summary()
    assert s["pose_error_final_m"] > 0.0
    assert s["pose_error_mean_m"] <= s["pose_error_final_m"] + 1e-9  # a drift that grows
    assert s["heading_error_final_deg"] > 0.0
    zero = run(room(localization="odometry"), controller=Arc()).summary()
    assert zero["pose_error_final_m"] < 1e-9


def test_the_trace_keeps_both_poses_and_replays_the_drifted_map(tmp_path) -> None:
    rec = TraceRecorder()
    sim_box = []

    def on_step(s):
        rec(s)
        sim_box.append(s)

    run(drift_world(), controller=Arc(), on_step=on_step)
    sim = sim_box[-1]
    tr = rec.trace()
    assert tr.estimated_poses is not None
    assert not np.array_equal(tr.estimated_poses, tr.robot_poses)
    np.testing.assert_array_equal(replay_grid(tr).masses, sim.grid.masses)
    tr.save(tmp_path / "t.npz")
    back = Trace.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(back.estimated_poses, tr.estimated_poses)
    # the sonars fused were placed from the belief at each reading
    np.testing.assert_array_equal(tr.sonar_poses[5], sim.ring.world_poses(*tr.estimated_poses[5]))
    plain = TraceRecorder()
    run(room(), controller=Arc(), on_step=plain)
    assert plain.trace().estimated_poses is None
    assert "estimated_poses" not in plain.trace().arrays()


def test_the_renderer_draws_the_believed_path_beside_the_true_one() -> None:
    from robosim.viz.renderer import ESTIMATE_RGB, Renderer

    def violet(world) -> int:
        sim = Simulation(world, controller=Arc())
        for _ in range(40):
            sim.advance()
        frame = Renderer(width_px=400).draw(sim)
        return int(np.all(frame == np.array(ESTIMATE_RGB, dtype=np.uint8), axis=2).sum())

    assert violet(room()) == 0
    assert violet(room(localization="odometry", odometry={"error": [0.3, 0.3, 0.5]})) > 20


def test_the_html_replay_carries_the_believed_path_and_a_ring_fired_in_sequence() -> None:
    from robosim.viz.html import encode, replay_payload

    rec = TraceRecorder()
    run(drift_world(sonar={"fire_interval": 0.04, "fire_arrays": 2}), controller=Arc(),
        on_step=rec)
    tr = rec.trace()
    data = replay_payload(tr)
    np.testing.assert_array_equal(data.streams[tr.to_world().grid.rule].final,
                                  replay_grid(tr).masses)
    assert "estimated" in encode(data, tr)["blobs"]
    plain = TraceRecorder()
    run(room(), controller=Arc(), on_step=plain)
    assert "estimated" not in encode(replay_payload(plain.trace()), plain.trace())["blobs"]


def test_a_corrector_registers_by_its_entry_point(monkeypatch) -> None:
    from robosim.sensing import odometry

    monkeypatch.setitem(odometry.ESTIMATORS, "sonar", "robosim.sensing.odometry:DeadReckoning")
    est = make_estimator("sonar", start=(1.0, 2.0, 0.5), params=OdometryParams(), seed=0)
    assert isinstance(est, DeadReckoning) and est.pose == (1.0, 2.0, 0.5)
    w = room(localization="sonar")  # no longer refused as not built
    assert Simulation(w).estimator is not None
