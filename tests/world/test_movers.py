"""Movers in world files: the schema, the motion as a function of time, the truth mask."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.errors import WorldError
from robosim.world.loading import world_from_dict
from robosim.world.movers import (
    Shapes,
    mover_capsules,
    mover_mask,
    mover_states,
    world_motions,
)


def world(movers, **kw):
    return world_from_dict({"name": "m", "arena": {"width": 10, "height": 8},
                            "start": {"x": 1, "y": 1}, "movers": movers, **kw})


def test_pingpong_path_at_times():
    w = world([{"radius": 0.3, "path": [[2, 1], [2, 7]], "speed": 0.5}])
    (m,) = world_motions(w)
    # 6 m at 0.5 m/s: 12 s out, 12 s back, period 24 s.
    for t, y, th in [(0, 1, 90), (4, 3, 90), (12, 7, -90), (18, 4, -90), (24, 1, 90),
                     (28, 3, 90)]:
        x, yy, h = m.state_at(t)
        assert (x, yy) == pytest.approx((2, y)) and math.degrees(h) == pytest.approx(th)


def test_loop_runs_back_to_the_first_point_and_phase_shifts():
    w = world([{"radius": 0.3, "path": [[0, 0], [3, 0], [3, 4]], "speed": 1.0,
                "mode": "loop", "phase": 1.0}])
    (m,) = world_motions(w)
    assert m.times[-1] == pytest.approx(12.0)  # 3 + 4 + 5 m at 1 m/s
    assert m.state_at(0)[:2] == pytest.approx((1, 0))  # a second in
    assert m.state_at(8.5)[:2] == pytest.approx((1.5, 2.0))  # half way down the chord
    assert m.state_at(11)[:2] == pytest.approx((0, 0))


def test_speeds_per_leg():
    w = world([{"box": [0.8, 0.4], "path": [[0, 0], [2, 0], [2, 2]], "speed": [1.0, 0.5]}])
    (m,) = world_motions(w)
    assert m.times.tolist() == pytest.approx([0, 2, 6, 10, 12])


def test_polynomial_samples_its_curve():
    w = world([{"radius": 0.5, "polynomial": {"coeffs": [0.5, 0, 1], "x": [4, 0],
                                              "samples": 5}, "speed": 1.0}])
    (m,) = world_motions(w)
    assert m.points[:5, 0].tolist() == [4, 3, 2, 1, 0]
    assert m.points[:5, 1] == pytest.approx(0.5 * m.points[:5, 0] ** 2 + 1)


def test_wander_stays_in_region_is_seeded_and_lasts():
    spec = [{"radius": 0.2, "wander": {"region": [1, 2, 4, 5], "speed": 0.5}}]
    w = world(spec, seed=3, limits={"max_time": 100})
    (m,) = world_motions(w)
    assert m.times[-1] > 100
    xy = np.array([m.state_at(t)[:2] for t in np.linspace(0, 100, 400)])
    assert (xy >= (1, 2)).all() and (xy <= (4, 5)).all()
    (m2,) = world_motions(world(spec, seed=3, limits={"max_time": 100}))
    (m3,) = world_motions(world(spec, seed=4, limits={"max_time": 100}))
    assert np.array_equal(m.points, m2.points) and not np.array_equal(m.points, m3.points)
    # A longer time limit draws more legs, the same ones first.
    (m4,) = world_motions(world(spec, seed=3, limits={"max_time": 900}))
    assert np.array_equal(m4.points[:len(m.points)], m.points)
    # The speed along the walk.
    d = np.hypot(*(np.array(m.state_at(10.1)[:2]) - m.state_at(10.0)[:2]))
    assert d <= 0.05 + 1e-9


@pytest.mark.parametrize("mover, words", [
    ({"radius": 0.3, "path": [[0, 0], [1, 1]], "sped": 1}, "did you mean 'speed'"),
    ({"radius": 0.3, "path": [[0, 0], [1, 1]]}, "'speed' (m/s) is required"),
    ({"radius": 0.3, "box": [1, 1], "path": [[0, 0], [1, 1]], "speed": 1}, "exactly one shape"),
    ({"radius": 0.3, "speed": 1}, "exactly one motion"),
    ({"radius": 0.3, "path": [[0, 0]], "speed": 1}, "at least 2"),
    ({"radius": 0.3, "path": [[0, 0], [1, 1]], "speed": 0}, "a speed in (0, 20]"),
    ({"radius": 0.3, "path": [[0, 0], [1, 1]], "speed": [1, 1]}, "one value per leg"),
    ({"radius": 0.3, "path": [[0, 0], [1, 1]], "speed": 1, "mode": "bounce"}, "pingpong"),
    ({"radius": 0.3, "wander": {"region": [0, 0, 1, 1], "speed": 1}, "speed": 1}, "belongs"),
    ({"radius": 0.3, "wander": {"region": [2, 0, 1, 1], "speed": 1}}, "x1 > x0"),
    ({"radius": 0.3, "polynomial": {"coeffs": [1], "x": [1, 1]}, "speed": 1}, "must differ"),
])
def test_bad_movers_are_refused_naming_the_key(mover, words):
    with pytest.raises(WorldError) as exc:
        world([mover])
    assert "movers[0]" in str(exc.value) and words in str(exc.value)


def test_capsules_disc_and_box_sides():
    w = world([{"box": [2.0, 1.0], "path": [[5, 5], [5, 9]], "speed": 1},
               {"radius": 0.3, "path": [[1, 1], [2, 1]], "speed": 1}])
    st = mover_states(world_motions(w), 0.0)
    caps = mover_capsules(Shapes.of(w), st)
    assert len(caps) == 5
    assert caps.a[0].tolist() == caps.b[0].tolist() == [1, 1] and caps.radius[0] == 0.3
    # The box's length along its heading (+y): x spans 1 m, y spans 2 m.
    sides = np.vstack([caps.a[1:], caps.b[1:]])
    assert sides.min(0) == pytest.approx((4.5, 4)) and sides.max(0) == pytest.approx((5.5, 6))
    assert (caps.radius[1:] == 0).all()


def test_mask_marks_cell_centres_inside():
    w = world([{"radius": 0.6, "path": [[2.5, 2.5], [2.5, 6]], "speed": 1},
               {"box": [2.0, 0.2], "path": [[6, 4.5], [9, 4.5]], "speed": 1}])
    st = mover_states(world_motions(w), 0.0)
    mask = mover_mask(Shapes.of(w), st, shape=(8, 10), x_min_m=0, y_min_m=0, cell_m=1.0)
    assert set(zip(*np.nonzero(mask), strict=True)) == {(2, 2), (4, 5), (4, 6)}
    # A brute-force check over a fine grid.
    fine = mover_mask(Shapes.of(w), st, shape=(80, 100), x_min_m=0, y_min_m=0, cell_m=0.1)
    cx, cy = np.meshgrid(np.arange(100) * 0.1 + 0.05, np.arange(80) * 0.1 + 0.05)
    disc = np.hypot(cx - 2.5, cy - 2.5) <= 0.6
    box = (np.abs(cx - 6) <= 1.0) & (np.abs(cy - 4.5) <= 0.1)
    assert np.array_equal(fine, disc | box)


def test_one_time_state_is_the_vectorised_state_bit_for_bit():
    from robosim.world.movers import states_at

    w = world([{"box": [0.8, 0.4], "path": [[0, 0], [2, 0], [2, 2]], "speed": [1.0, 0.5],
                "phase": 0.7},
               {"radius": 0.3, "polynomial": {"coeffs": [0.1, -1, 3], "x": [9, 1]},
                "speed": 0.4, "mode": "loop"},
               {"radius": 0.2, "wander": {"region": [1, 1, 9, 7], "speed": 0.6}}],
              limits={"max_time": 60})
    ts = np.linspace(-2.0, 80.0, 997)
    for m in world_motions(w):
        xy, th = states_at(m, ts)
        one = np.array([m.state_at(float(t)) for t in ts])
        assert np.array_equal(one[:, :2], xy) and np.array_equal(one[:, 2], th)


@pytest.mark.parametrize("mover, words", [
    ({"radius": 0.3, "path": [[0, 0], [1e300, 0]], "speed": 1}, "within 1e+07 m"),
    ({"radius": 0.3, "polynomial": {"coeffs": [1e200, 0, 0], "x": [0, 5]}, "speed": 1},
     "within 1e+07 m"),
    ({"radius": 0.3, "path": [[0, 0], [1, 0]], "speed": 21}, "in (0, 20]"),
    ({"radius": 0.3, "wander": {"region": [0, 0, 1, 1], "speed": 21}}, "less than or equal"),
])
def test_sizes_that_would_stall_a_run_are_refused(mover, words):
    with pytest.raises(WorldError) as exc:
        world([mover])
    assert words in str(exc.value)


def test_a_wander_with_too_many_legs_repeats(monkeypatch):
    import robosim.world.movers as mv

    monkeypatch.setattr(mv, "MAX_WANDER_LEGS", 100)
    w = world([{"radius": 0.2, "wander": {"region": [1, 1, 2, 2], "speed": 1.0}}],
              limits={"max_time": 1000})
    (m,) = world_motions(w)
    assert m.periodic and len(m.points) <= 100 + 66 and (m.points[-1] == m.points[0]).all()
    assert m.state_at(3.0) == m.state_at(3.0 + float(m.times[-1]))


def test_the_compiled_table_and_its_numpy_twin_give_every_state_bit_for_bit(monkeypatch):
    import robosim.world.movers as mv
    from robosim.world.movers import MotionTable, table_states_numpy

    monkeypatch.setattr(mv, "MAX_WANDER_LEGS", 100)  # a periodic wander too
    w = world([{"box": [0.8, 0.4], "path": [[0, 0], [2, 0], [2, 2]], "speed": [1.0, 0.5],
                "phase": 0.7},
               {"radius": 0.3, "polynomial": {"coeffs": [0.1, -1, 3], "x": [9, 1]},
                "speed": 0.4, "mode": "loop", "phase": -3.1},
               {"radius": 0.2, "wander": {"region": [1, 1, 9, 7], "speed": 0.6}},
               {"radius": 0.2, "wander": {"region": [1, 1, 2, 2], "speed": 1.0}},
               {"radius": 0.4, "path": [[3, 3], [3, 3]], "speed": 1.0}],
              limits={"max_time": 300})
    motions = world_motions(w)
    assert [m.periodic for m in motions] == [True, True, False, True, True]
    table = MotionTable.of(motions)
    # Random times, times stepped as a run's clock steps them, every waypoint's time (the
    # legs' ends, where bisect and the clamps decide) a period on either side, and signed 0.
    rng = np.random.default_rng(3)
    ts = [*rng.uniform(-20.0, 400.0, 2000), *np.cumsum(np.full(500, 0.1)), 0.0, -0.0,
          *(t + k * m.times[-1] - m.phase_s for m in motions for t in m.times
            for k in (-1, 0, 1))]
    out = np.empty((len(motions), 3))
    for t in ts:
        want = mover_states(motions, float(t)).tobytes()
        assert table.states(float(t), out).tobytes() == want
        assert table_states_numpy(table, float(t)).tobytes() == want
