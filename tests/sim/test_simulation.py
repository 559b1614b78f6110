"""The run loop: outcomes, determinism, the result's fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import control, sim
from robosim.world import world_from_dict


def room(**over):
    data = {
        "name": "test room",
        "arena": {"width": 6.0, "height": 4.0},
        "start": {"x": 1.0, "y": 2.0, "heading": 0},
        "goal": {"x": 5.0, "y": 2.0},
        "walls": [],
        "seed": 3,
        "sonar": {"noise_std": 0.02, "noise_prop": 0.01},
        "grid": {"cell_size": 0.4},
        "limits": {"max_time": 30.0},
    }
    data.update(over)
    return world_from_dict(data)


class Constant:
    """Drives a fixed (v, omega): for testing the loop without a controller's decisions."""

    name = "constant"

    def __init__(self, v: float, w: float = 0.0) -> None:
        self.v, self.w = v, w

    def __call__(self, obs: control.Observation) -> control.Command:
        return control.Command(self.v, self.w)


def test_reaches_an_open_goal():
    r = sim.run(room())
    assert r.outcome == "goal" and r.success
    assert r.path_length_m == pytest.approx(4.0 - 0.4, abs=0.4)
    assert r.steps == len(r.trace) - 1
    assert r.sim_time_s == pytest.approx(r.steps * 0.1)
    assert r.min_clearance_m > 0
    assert math.hypot(*(r.trace[-1] - (5.0, 2.0))) <= 0.4 + 0.05


def test_collision_ends_the_run_and_is_recorded():
    w = room(walls=[{"points": [[3.0, 0.5], [3.0, 3.5]]}])
    r = sim.run(w, controller=Constant(0.5))
    assert r.outcome == "collision" and not r.success
    c = r.collisions[0]
    assert abs(c.x_m - 3.0) < 0.1 and 0.5 <= c.y_m <= 3.5 and c.time_s > 0
    assert r.min_clearance_m <= 0.01
    s = r.summary()
    assert s["collisions"] == 1 and s["collision_events"][0]["x_m"] == pytest.approx(c.x_m, 1e-3)


def test_timeout():
    r = sim.run(room(limits={"max_time": 2.0}), controller=Constant(0.0, 0.5))
    assert r.outcome == "timeout" and r.steps == 20


def test_stall_is_stuck():
    w = room(limits={"max_time": 30.0, "stall_time": 5.0})
    r = sim.run(w, controller=Constant(0.0, 0.0))
    assert r.outcome == "stuck" and "no progress" in r.reason
    assert r.sim_time_s == pytest.approx(5.0)


def test_same_seed_same_run_bit_for_bit():
    w = room(walls=[{"points": [[3.0, 1.0], [3.0, 3.0]]}])
    a, b = sim.run(w), sim.run(w)
    np.testing.assert_array_equal(a.trace, b.trace)
    sa, sb = a.summary(), b.summary()
    sa.pop("runtime_ms"), sb.pop("runtime_ms")
    assert sa == sb


def test_different_seed_different_noise():
    w = room(walls=[{"points": [[3.0, 1.0], [3.0, 3.0]]}])
    a = sim.Simulation(w)
    b = sim.Simulation(w.with_overrides(seed=4))
    a.sense()
    b.sense()
    assert not np.array_equal(a.ranges_m, b.ranges_m)


def test_randomness_comes_from_the_world_not_global_state():
    w = room(walls=[{"points": [[3.0, 1.0], [3.0, 3.0]]}])
    a = sim.run(w)
    np.random.seed(123)  # noqa: NPY002 -- global state must not matter
    _ = np.random.random(1000)  # noqa: NPY002
    b = sim.run(w)
    np.testing.assert_array_equal(a.trace, b.trace)


def test_every_rule_runs():
    for rule in ("dsmh", "yager", "dempster", "pcr5", "logodds"):
        r = sim.run(room().with_overrides(rule=rule))
        assert r.outcome == "goal", rule
        assert np.all(np.isfinite(sim.Simulation(room()).grid.masses))


def test_observe_and_step_with_are_advance_in_two_halves():
    # A command from outside the loop (what robosim.gym drives) gives the run advance() gives.
    w = room(walls=[{"points": [[3.0, 1.0], [3.0, 3.0]]}])
    ref = sim.run(w)
    s = sim.Simulation(w)
    ctl = control.make(w.controller.type)
    while (obs := s.observe()) is not None:
        s.step_with(ctl(obs))
    np.testing.assert_array_equal(s.trace, ref.trace)
    assert (s.outcome, s.step) == (ref.outcome, ref.steps)


def test_step_with_needs_a_step_begun():
    s = sim.Simulation(room())
    with pytest.raises(RuntimeError, match="observe"):
        s.step_with(control.Command(0.1, 0.0))
    assert s.observe() is not None
    s.step_with(control.Command(0.1, 0.0))
    with pytest.raises(RuntimeError, match="observe"):  # one command per observation
        s.step_with(control.Command(0.1, 0.0))
