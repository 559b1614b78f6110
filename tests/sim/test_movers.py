"""Movers in a run: kinematic bodies on their motions, contacts of kind mover, the sonars see
them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.control.base import Command
from robosim.geometry import Capsules
from robosim.sensing.ring import SonarRing
from robosim.sim.simulation import Simulation
from robosim.world.loading import world_from_dict
from robosim.world.movers import Shapes, mover_capsules


class Still:
    """A controller that never moves: whatever touches the robot came to it."""

    name = "still"

    def __call__(self, obs):
        return Command(0.0, 0.0)


def world(movers, **kw):
    return world_from_dict({"name": "m", "arena": {"width": 10, "height": 8},
                            "start": {"x": 5, "y": 4}, "goal": {"x": 9, "y": 7},
                            "movers": movers, **kw})


def test_a_mover_that_reaches_the_robot_is_a_mover_collision():
    w = world([{"radius": 0.4, "path": [[1, 4], [9, 4]], "speed": 0.5}])
    sim = Simulation(w, controller=Still())
    while sim.outcome is None:
        sim.advance()
    r = sim.result(0.0)
    assert r.outcome == "collision" and "touched a mover" in r.reason
    s = r.summary()
    assert (s["collisions"], s["wall_collisions"], s["mover_collisions"]) == (1, 0, 1)
    assert s["collision_events"][0]["kind"] == "mover"
    # The disc's front (x = 1 + 0.5 t + 0.4) meets the footprint's rear a little before t = 7 s.
    assert 5.0 < r.sim_time_s < 8.0


def test_a_mover_that_passes_by_touches_nothing():
    w = world([{"radius": 0.4, "path": [[1, 1], [9, 1]], "speed": 0.5}],
              limits={"max_time": 10})
    sim = Simulation(w, controller=Still())
    while sim.outcome is None:
        sim.advance()
    assert sim.outcome == "timeout" and not sim.physics.collisions


def test_bodies_follow_their_motion():
    w = world([{"box": [0.8, 0.4], "path": [[1, 1], [8, 1], [8, 7]], "speed": 0.7,
                "mode": "loop"}, {"radius": 0.3, "wander": {"region": [1, 5, 4, 7],
                                                            "speed": 0.4}}])
    sim = Simulation(w, controller=Still())
    for _ in range(120):
        sim.advance()
    t = sim.physics.time_s
    want = sim.movers.states_at(t)
    for i, (body, (x, y, th)) in enumerate(zip(sim.movers.bodies, want, strict=True)):
        assert body.position.x == pytest.approx(x, abs=1e-6)
        assert body.position.y == pytest.approx(y, abs=1e-6)
        if i == 0:  # the box turns along its motion (a disc's heading is left alone)
            assert math.remainder(body.angle - th, math.tau) == pytest.approx(0.0, abs=1e-6)
    assert math.degrees(want[0, 2]) == pytest.approx(90.0)  # on its second leg


def test_the_sonars_see_the_movers_as_a_ring_built_over_walls_and_movers():
    w = world([{"radius": 0.5, "path": [[6.5, 4], [6.5, 7]], "speed": 0.2},
               {"box": [1.0, 0.6], "path": [[3, 4], [3, 1]], "speed": 0.3}])
    sim = Simulation(w, controller=Still())
    seen = []
    for _ in range(20):
        sim.advance()
        seen.append((sim.sensed_pose, sim.mover_states.copy(), sim.ranges_m.copy()))
    rng = np.random.default_rng(w.seed)
    for pose, states, ranges in seen:
        both = Capsules.concat([w.capsules(), mover_capsules(Shapes.of(w), states)])
        ring = SonarRing(both, sim.ring.params)
        _, want = ring.sense(*pose, rng)
        assert np.array_equal(ranges, want)
    # And the movers were seen: the sonar facing +x reads the disc 1 m away, not the wall.
    assert min(seen[0][2]) < 1.5


def test_a_world_without_movers_has_none():
    sim = Simulation(world([]))
    assert sim.movers is None and sim.physics.movers is None and sim.mover_states.shape == (0, 3)


def test_trace_records_the_movers_and_resense_reproduces_the_readings(tmp_path):
    from robosim.sim.simulation import run
    from robosim.sim.trace import Trace, TraceRecorder, replay_grid, resense

    w = world([{"radius": 0.5, "path": [[7, 1], [7, 7]], "speed": 0.4},
               {"box": [0.8, 0.5], "wander": {"region": [1, 1, 4, 7], "speed": 0.3}}],
              limits={"max_time": 6}, controller={"type": "planner"}, grid={"cell_size": 0.4})
    rec = TraceRecorder()
    r = run(w, on_step=rec)
    tr = rec.trace()
    assert tr.mover_states.shape == (len(tr), 2, 3)
    tr.save(tmp_path / "t.npz")
    back = Trace.load(tmp_path / "t.npz")
    assert np.array_equal(back.mover_states, tr.mover_states)
    poses, ranges = resense(back, back.to_world())
    assert np.array_equal(ranges, back.ranges_m) and np.array_equal(poses, back.sonar_poses)
    # Without the movers the same poses read otherwise: the recorded readings saw them.
    bare = Trace(**{**back.__dict__, "mover_states": np.zeros((len(back), 0, 3))})
    assert r.outcome == "timeout"
    data = back.world.copy()
    data.pop("movers")
    from robosim.world.loading import world_from_dict as wfd
    _, plain = resense(bare, wfd(data))
    assert not np.array_equal(plain, back.ranges_m)
    assert np.array_equal(replay_grid(back).masses, replay_grid(tr).masses)


def test_a_trace_without_movers_has_no_mover_key(tmp_path):
    from robosim.sim.simulation import run
    from robosim.sim.trace import Trace, TraceRecorder

    rec = TraceRecorder()
    run(world([], limits={"max_time": 1}), on_step=rec)
    tr = rec.trace()
    assert "mover_states" not in tr.arrays()
    tr.save(tmp_path / "t.npz")
    assert Trace.load(tmp_path / "t.npz").mover_states.shape == (0, 0, 3)


def test_disc_capsules_fast_path_equals_the_general_one():
    from robosim.sim.movers import Movers

    w = world([{"radius": 0.5, "path": [[7, 1], [7, 7]], "speed": 0.4},
               {"radius": 0.2, "wander": {"region": [1, 1, 4, 7], "speed": 0.3}}])
    mv = Movers.of(w)
    assert mv._discs is not None
    for t in (0.0, 3.3, 17.0):
        st = mv.states_at(t)
        a, b = mv.capsules_of(st), mover_capsules(Shapes.of(w), st)
        assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("a", "b", "radius"))


def test_the_renderer_and_the_html_replay_draw_the_movers(tmp_path):
    from robosim.sim.simulation import run
    from robosim.sim.trace import TraceRecorder
    from robosim.viz.colours import MOVER_RGB
    from robosim.viz.html import build_html
    from robosim.viz.renderer import Renderer

    w = world([{"radius": 0.6, "path": [[7, 2], [7, 6]], "speed": 0.3},
               {"box": [1.2, 0.8], "path": [[2, 7], [4, 7]], "speed": 0.2}])
    sim = Simulation(w, controller=Still())
    sim.advance()
    frame = Renderer(width_px=400).draw(sim)
    mover_px = np.all(frame == np.array(MOVER_RGB, dtype=np.uint8), axis=-1).sum()
    assert mover_px > 100
    bare = Simulation(world([]), controller=Still())
    bare.advance()
    frame0 = Renderer(width_px=400).draw(bare)
    assert np.all(frame0 == np.array(MOVER_RGB, dtype=np.uint8), axis=-1).sum() == 0

    rec = TraceRecorder()
    run(w.with_overrides(max_time=1.0), controller=Still(), on_step=rec)
    page, _ = build_html(rec.trace())
    assert '"movers":[[0.6,0.0,0.0],[0.0,1.2,0.8]]' in page and '"movers":"' in page


def test_the_mover_fingerprint_is_the_same_for_the_same_run_and_sees_a_mover_moved():
    import copy

    from perf.mover_fingerprint import MIXED, fingerprint

    data = {**copy.deepcopy(MIXED), "limits": {"max_time": 3.0}}
    first, again = fingerprint(copy.deepcopy(data)), fingerprint(copy.deepcopy(data))
    assert first == again and first["steps"] == 30
    moved = copy.deepcopy(data)
    moved["movers"][0]["path"][0][0] += 1e-9  # a box's first waypoint, a nanometre on
    assert fingerprint(moved)["sha"] != first["sha"]


def test_the_states_kept_for_recent_times_are_those_of_the_time_asked():
    from robosim.sim.movers import Movers
    from robosim.world.movers import mover_states, world_motions

    w = world([{"box": [0.8, 0.4], "path": [[1, 1], [8, 1], [8, 7]], "speed": 0.7},
               {"radius": 0.3, "wander": {"region": [1, 5, 4, 7], "speed": 0.4}}])
    mv, motions = Movers.of(w), world_motions(w)
    for t in (0.1, 0.2, 0.1, 0.1 + 1e-10, 0.1, 0.30000000000000004, 0.3, 0.2, 5.0, 0.1):
        got = mv.states_at(t)
        assert got.tobytes() == mover_states(motions, t).tobytes() and not got.flags.writeable
