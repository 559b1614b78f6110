"""Bug2: it follows the m-line, goes round a wall with the wall on its right, leaves it on the
m-line nearer the goal, and says ``stuck`` when it comes back to its hit point."""

from __future__ import annotations

import pytest

from robosim import control, sim
from robosim.sim.base import GOAL, STUCK
from robosim.world import load_world, world_from_dict
from robosim.world.bundled import bundled_root


def test_bug2_leaves_the_deep_u_trap_by_following_its_wall() -> None:
    """The paper's scene 10, where the paper's reactive controller times out."""
    world = load_world(bundled_root() / "paper" / "10_deep_u_trap.yaml")
    r = sim.run(world.with_overrides(controller="bug2"))
    assert r.outcome == GOAL and not r.collisions, (r.outcome, r.reason)


def test_bug2_says_stuck_back_at_its_hit_point_when_the_goal_is_walled_in() -> None:
    world = world_from_dict({
        "name": "goal in a closed box",
        "arena": {"width": 10.0, "height": 8.0},
        "start": {"x": 1.0, "y": 4.0, "heading": 0},
        "goal": {"x": 7.0, "y": 4.0},
        "walls": [{"points": [[5.5, 2.5], [8.5, 2.5], [8.5, 5.5], [5.5, 5.5]],
                   "closed": True}],
        "controller": {"type": "bug2"},
        "limits": {"max_time": 300.0},
    })
    r = sim.run(world)
    assert r.outcome == STUCK and "hit point" in r.reason, (r.outcome, r.reason)
    assert not r.collisions
    # It went round the box: its path is at least the box's perimeter (12 m).
    assert r.path_length_m > 12.0


def test_the_m_line_distance_is_to_the_segment() -> None:
    b = control.make("bug2")
    b.start = (0.0, 0.0)
    assert b.off_line_m(1.0, 1.0, (2.0, 0.0)) == pytest.approx(1.0)
    assert b.off_line_m(3.0, 0.0, (2.0, 0.0)) == pytest.approx(1.0)  # past the goal's end


def test_bug2_params_are_checked() -> None:
    with pytest.raises(ValueError, match="wall_m"):
        control.make("bug2", {"wall_m": 0.0})


def test_passing_the_hit_point_the_other_way_is_not_coming_back_to_it() -> None:
    """Near the hit point after following a wall, heading against the way it set off (the far
    side of a narrow dead end), Bug2 goes on; heading the same way, it says stuck."""
    import math

    import numpy as np

    from robosim.control.base import Observation
    from robosim.evidence.grid import EvidenceGrid

    def obs(heading_rad: float) -> Observation:
        return Observation(x_m=2.1, y_m=2.0, heading_rad=heading_rad, goal_xy=(8.0, 2.0),
                           goal_tolerance_m=0.4, grid=EvidenceGrid(width_m=10, height_m=4),
                           ranges_m=np.full(16, np.inf), sonar_poses=np.zeros((16, 3)),
                           time_s=0.0, dt_s=0.1, max_speed_mps=0.5, max_turn_rate_radps=1.5)

    for heading, stuck in ((math.pi / 2 + math.pi, False), (math.pi / 2 + 0.3, True)):
        b = control.make("bug2")
        b.start, b.hit, b.hit_goal_m = (0.0, 2.0), (2.0, 2.0), 6.0
        b.followed_m, b.follow_heading, b.last_xy = 10.0, math.pi / 2, (2.1, 2.0)
        assert b(obs(heading)).stuck is stuck
