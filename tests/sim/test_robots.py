"""Further robots (``robots:``): the schema, each robot sensing the others, contacts of kind
robot, outcomes, determinism, the trace and the drawing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.control.base import Command
from robosim.errors import WorldError
from robosim.sim.simulation import Simulation, run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid, resense
from robosim.world.bundled import bundled_root
from robosim.world.loading import load_world, world_from_dict
from robosim.world.overrides import load_world_with_sets

CROSSING = bundled_root() / "corridor_crossing.yaml"


class Still:
    """A first robot that never moves."""

    name = "still"

    def __call__(self, obs):
        return Command(0.0, 0.0)


def world(robots, **kw):
    data = {"name": "r", "arena": {"width": 10, "height": 6}, "start": {"x": 2, "y": 3},
            "goal": {"x": 9, "y": 5}, "controller": {"type": "planner"},
            "grid": {"cell_size": 0.2}, "limits": {"max_time": 40}, "robots": robots}
    data.update(kw)
    return world_from_dict(data)


# --- the schema ------------------------------------------------------------------------------


def test_a_robots_entry_takes_its_own_keys_and_the_worlds_sonar_under_its_own():
    w = world([{"start": [8, 3, 180], "goal": [1, 1], "rule": "yager",
                "controller": {"type": "reactive"}, "sonar": {"dropout": 0.2}}],
              sonar={"noise_std": 0.05})
    r = w.robots[0]
    assert r.start_pose == (8.0, 3.0, math.pi)
    assert r.rule == "dsmh"  # canonical, as grid.rule
    assert r.sonar.dropout == 0.2 and r.sonar.noise_std == 0.05  # its key over the world's
    # A dump reads back as the same world (the merge is stable).
    again = world_from_dict(w.model_dump(exclude_none=True))
    assert again.robots == w.robots


def test_an_unknown_robots_key_is_refused_with_what_was_meant():
    with pytest.raises(WorldError, match=r"robots\[0\]\.gaol: unknown key; did you mean 'goal'"):
        world([{"start": [8, 3], "goal": [1, 1], "gaol": [1, 1]}])


@pytest.mark.parametrize(("robot", "message"), [
    ({"start": [2.2, 3], "goal": [1, 1]}, r"robots\[0\]\.start: .*overlaps the first robot's"),
    ({"start": [20, 3], "goal": [1, 1]}, r"robots\[0\]\.start: .*outside the arena"),
    ({"start": [8, 3], "goal": [30, 1]}, r"robots\[0\]\.goal: .*outside the arena"),
    ({"start": [8, 3], "goal": [8.1, 3]}, r"robots\[0\]\.goal: .*within goal_tolerance"),
    ({"start": [8, 3], "goal": [1, 1], "controller": {"type": "nope"}},
     r"robots\[0\]\.controller\.type"),
    ({"start": [8, 3], "goal": [1, 1], "sonar": {"fire_interval": 0.05}},
     r"robots\[0\]\.sonar\.fire_interval"),
])
def test_a_bad_robot_is_refused_naming_its_key(robot, message):
    with pytest.raises(WorldError, match=message):
        world([robot])


def test_a_second_robot_on_the_first_is_refused_naming_both():
    with pytest.raises(WorldError, match=r"robots\[1\]\.start: .*overlaps robots\[0\]'s"):
        world([{"start": [8, 3], "goal": [1, 1]}, {"start": [8.1, 3.1], "goal": [1, 5]}])


def test_set_changes_a_robots_goal():
    w = load_world_with_sets(CROSSING, [("robots[0].goal", [2.0, 1.5])])
    assert w.robots[0].goal == (2.0, 1.5)
    with pytest.raises(WorldError, match=r"robots\[0\]\.goal"):
        load_world_with_sets(CROSSING, [("robots[0].goal", [200.0, 1.5])])


# --- a run -----------------------------------------------------------------------------------


def test_the_first_robots_ring_sees_a_further_robot():
    # The further robot 1.2 m ahead of the first (centre to centre); its ring sees it too.
    w = world([{"start": [3.2, 3, 180], "goal": [1, 1]}], sonar={"noise_std": 0.0})
    alone = world([], sonar={"noise_std": 0.0})
    with_robot, without = Simulation(w, controller=Still()), Simulation(alone, controller=Still())
    with_robot.observe()
    without.observe()
    front = int(np.argmin(np.abs(with_robot.ring.local[:, 2])))  # nearest to straight ahead
    assert with_robot.ranges_m[front] < 1.2 < without.ranges_m[front]
    rover = with_robot.robots.rovers[0]
    front = int(np.argmin(np.abs(rover.ring.local[:, 2])))
    assert rover.ranges_m[front] < 1.2  # the other way round: its front sees the first robot


def test_a_further_robot_draws_from_its_own_stream():
    # Far apart (beyond every ring's reach), the first robot's readings are those of a run
    # without a further robot, bit for bit: the further robot's noise is its own stream.
    big = {"arena": {"width": 30, "height": 6}}
    w = world([{"start": [28, 3, 180], "goal": [25, 3]}], **big)
    alone = world([], **big)
    a, b = Simulation(w, controller=Still()), Simulation(alone, controller=Still())
    for _ in range(5):
        a.advance()
        b.advance()
        np.testing.assert_array_equal(a.ranges_m, b.ranges_m)
    np.testing.assert_array_equal(a.grid.masses, b.grid.masses)
    assert a.robots.rovers[0].grid.masses.tobytes() != a.grid.masses.tobytes()


def test_a_robot_robot_contact_is_a_collision_of_kind_robot_for_both():
    # A blind further robot drives straight at the first one, which stands still.
    w = world([{"start": [6, 3, 180], "goal": [1, 3], "sonar": {"enabled": False}}])
    sim = Simulation(w, controller=Still())
    while sim.outcome is None:
        sim.advance()
    r = sim.result(0.0)
    assert r.outcome == "collision" and "touched a robot" in r.reason
    assert [c.kind for c in r.collisions] == ["robot"]
    s = r.summary()
    assert s["robot_collisions"] == 1 and s["wall_collisions"] == 0
    other = s["robots"][0]
    assert other["outcome"] == "collision" and other["robot_collisions"] == 1
    assert other["collision_events"][0]["kind"] == "robot"


def test_two_robots_cross_in_the_bundled_corridor_and_the_run_is_deterministic():
    w = load_world(CROSSING)
    rec = TraceRecorder()
    r = run(w, on_step=rec)
    again = run(w)
    s = r.summary()
    assert r.success and s["robots"][0]["success"], s
    assert s["robot_collisions"] == 0 and s["robots"][0]["collisions"] == 0
    np.testing.assert_array_equal(r.trace, again.trace)
    assert s["robots"] == again.summary()["robots"]
    # The trace records every further robot's pose; its replay rebuilds the first robot's map
    # bit for bit, and the ring read again along its path, among the recorded robots, gives
    # the recorded readings.
    t = rec.trace()
    assert t.robot_states.shape == (len(t), 1, 3)
    grid = replay_grid(t)
    np.testing.assert_array_equal(grid.masses, rec.sim.grid.masses)
    poses, ranges = resense(t, w)
    np.testing.assert_array_equal(ranges, t.ranges_m)
    # The other robot passed within the first's ring's reach: its outlines mattered.
    d = np.hypot(*(t.robot_states[:, 0, :2] - t.robot_poses[:, :2]).T)
    assert d.min() < w.sonar.max_range


def test_the_trace_keeps_the_robots_through_a_file(tmp_path):
    w = world([{"start": [8, 3, 180], "goal": [1, 1]}], limits={"max_time": 2})
    rec = TraceRecorder()
    run(w, on_step=rec)
    t = rec.trace()
    t.save(tmp_path / "t.npz")
    back = Trace.load(tmp_path / "t.npz")
    np.testing.assert_array_equal(back.robot_states, t.robot_states)
    alone = TraceRecorder()
    run(world([], limits={"max_time": 2}), on_step=alone)
    assert "robot_states" not in alone.trace().arrays()


def test_the_renderer_draws_every_robot():
    from robosim.viz.colours import OTHER_ROBOT_RGB
    from robosim.viz.renderer import Renderer

    w = world([{"start": [8, 3, 180], "goal": [1, 1]}])
    sim = Simulation(w, controller=Still())
    sim.advance()
    frame = Renderer(width_px=400).draw(sim)
    assert np.all(frame == OTHER_ROBOT_RGB, axis=2).sum() > 20
    sim.robots = None  # the same view without them: none of their colour
    frame = Renderer(width_px=400).draw(sim)
    assert np.all(frame == OTHER_ROBOT_RGB, axis=2).sum() == 0


def test_the_html_replay_holds_every_robots_poses_and_goal():
    import base64
    import zlib

    from robosim.viz.html import encode, replay_payload

    w = world([{"start": [8, 3, 180], "goal": [1, 1]}], limits={"max_time": 2})
    rec = TraceRecorder()
    run(w, on_step=rec)
    t = rec.trace()
    payload = encode(replay_payload(t), t)
    assert payload["meta"]["robots"] == [[1.0, 1.0]]
    raw = zlib.decompress(base64.b64decode(payload["blobs"]["robots"]))
    poses = np.frombuffer(raw, dtype=np.float32).reshape(len(t), 1, 3)
    np.testing.assert_allclose(poses, t.robot_states, atol=1e-5)


def test_the_command_line_reports_every_robot(capsys):
    import json

    from robosim.cli import main

    assert main(["run", "corridor_crossing", "--set", "limits.max_time=3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "timeout" and out["robot_collisions"] == 0
    assert [r["outcome"] for r in out["robots"]] == ["timeout"]
    assert out["robots"][0]["sim_time_s"] == 3.0 and out["robots"][0]["path_length_m"] > 0
    assert main(["run", "corridor_crossing", "--set", "limits.max_time=3"]) == 0
    assert "other robots   timeout at 3.0 s" in capsys.readouterr().out
    assert main(["run", "corridor_crossing", "--set", "robots[0].start=[1.1,1.5]"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robots[0].start" in err[0] and "overlaps the first robot" in err[0]
