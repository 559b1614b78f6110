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


def _ring_obs(ranges: dict[int, float], *, x: float = 2.0, y: float = 2.0,
              heading_rad: float = 0.0, goal_xy: tuple[float, float] = (8.0, 2.0)):
    """An observation at ``(x, y, heading_rad)`` with the Pioneer's sonars at their world
    poses and the given ranges (by sonar index; the others no echo)."""
    import math

    import numpy as np

    from robosim import pioneer
    from robosim.control.base import Observation
    from robosim.evidence.grid import EvidenceGrid

    c, s = math.cos(heading_rad), math.sin(heading_rad)
    local = pioneer.SONAR_POSES
    poses = np.column_stack([x + c * local[:, 0] - s * local[:, 1],
                             y + s * local[:, 0] + c * local[:, 1],
                             heading_rad + np.radians(local[:, 2])])
    r = np.full(16, np.inf)
    for k, v in ranges.items():
        r[k] = v
    return Observation(x_m=x, y_m=y, heading_rad=heading_rad, goal_xy=goal_xy,
                       goal_tolerance_m=0.4, grid=EvidenceGrid(width_m=10, height_m=4),
                       ranges_m=r, sonar_poses=poses, time_s=0.0, dt_s=0.1,
                       max_speed_mps=0.5, max_turn_rate_radps=1.5)


def test_only_an_echo_in_the_way_ahead_is_a_hit() -> None:
    """The +30° sonar (index 2) echoing 0.45 m off its mounting puts the echo 0.30 m left of
    the centre line, outside the strip the body (half-width 0.19 m) and 0.1 m sweep: no hit,
    though it is nearer than ``hit_m`` to the body. The -10° sonar's echo at 0.2 m lies in the
    strip: a hit."""
    from robosim.control.bug2 import blocked_toward

    beside = _ring_obs({2: 0.45})
    assert not blocked_toward(beside, 0.0, 0.3, 0.1)
    assert not control.make("bug2")(beside).stuck
    ahead = _ring_obs({4: 0.2})
    assert blocked_toward(ahead, 0.0, 0.3, 0.1)
    # Farther than hit_m past the front, or behind the centre: not in the way.
    assert not blocked_toward(_ring_obs({4: 0.6}), 0.0, 0.3, 0.1)
    b = control.make("bug2")
    b(ahead)
    assert b.hit is not None  # it starts following the wall there
    b = control.make("bug2")
    b(beside)
    assert b.hit is None  # it keeps to the m-line


def test_near_the_hit_point_off_the_m_line_is_not_back_at_it() -> None:
    """Bug2's termination is meeting the m-line again at the hit point: 0.35 m beside it (a
    wall followed round past it, within ``return_m``), the robot goes on; on the m-line, at the
    same distance along it, it says stuck."""
    import math

    for (x, y), stuck in (((2.0, 2.35), False), ((2.35, 2.0), True)):
        b = control.make("bug2")
        b.start, b.hit, b.hit_goal_m = (0.0, 2.0), (2.0, 2.0), 6.0
        b.followed_m, b.follow_heading, b.last_xy = 10.0, math.pi / 2, (x, y)
        assert b(_ring_obs({}, x=x, y=y, heading_rad=math.pi / 2)).stuck is stuck
