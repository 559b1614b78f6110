"""The planner's turn guard (``turn_guard_m``): off by default; the footprint's distance to a
point; a turn on the spot beside a wall that would swing a corner into it is replaced by one
that keeps the gap, in :func:`guard_turn` and in the planner's command; other commands pass."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robosim import pioneer
from robosim.control.base import Command, Observation
from robosim.control.planner import Planner
from robosim.control.planner_params import PlannerParams
from robosim.control.planner_turn import (
    BodyTrail,
    _footprint_distance,
    blind_outline,
    guard_turn,
    swept_clearance,
    uncovered,
)
from robosim.evidence.grid import EvidenceGrid

MARGIN_M = 0.04
#: A wall of echoes beside the robot's left side, 0.02 m from it (the robot at (5, 5), heading 0).
WALL = np.column_stack([np.linspace(4.3, 5.7, 71),
                        np.full(71, 5.0 + pioneer.HALF_WIDTH_M + 0.02)])


def _obs(*, echo_points, goal_xy=(1.0, 5.0), v_mps=0.0, omega_radps=0.0):
    grid = EvidenceGrid(width_m=10.0, height_m=10.0, cell_size_m=0.2)
    poses = np.column_stack([np.full(16, 5.0), np.full(16, 5.0), pioneer.SONAR_POSES[:, 2]])
    return Observation(x_m=5.0, y_m=5.0, heading_rad=0.0, goal_xy=goal_xy,
                       goal_tolerance_m=0.3, grid=grid, ranges_m=np.full(16, np.inf),
                       sonar_poses=poses, time_s=0.0, dt_s=0.1, max_speed_mps=0.5,
                       max_turn_rate_radps=math.pi / 2, echo_points=echo_points,
                       v_mps=v_mps, omega_radps=omega_radps)


def test_the_guard_is_off_by_default():
    assert PlannerParams().turn_guard_m == 0.0


def test_the_footprints_distance():
    pts = np.array([[0.3, 0.0], [0.1, 0.0], [0.0, 0.25], [-0.3, 0.0]])
    assert _footprint_distance(pts) == pytest.approx([0.12, -0.08, 0.06, 0.04])


def test_a_turn_on_the_spot_swings_a_corner_into_the_wall_beside():
    obs = _obs(echo_points=WALL)
    # From rest, one step's turn and the brake after it: a corner 5-10 mm nearer either way.
    for w in (1.0, -1.0):
        assert swept_clearance(obs, WALL, 0.0, w) < 0.015
    assert swept_clearance(obs, WALL, 0.0, 0.0) == pytest.approx(0.02, abs=1e-9)


@pytest.mark.parametrize("omega", [1.0, -1.0])
def test_the_guard_replaces_the_turn_by_one_that_comes_no_nearer(omega):
    obs = _obs(echo_points=WALL)
    cmd = guard_turn(obs, Command(0.0, omega), margin_m=MARGIN_M)
    assert (cmd.v_mps, cmd.omega_radps) != (0.0, omega)
    assert swept_clearance(obs, WALL, cmd.v_mps, cmd.omega_radps) >= 0.02 - 1e-9


def test_other_commands_pass():
    obs = _obs(echo_points=WALL)
    drive = Command(0.4, 0.3)
    assert guard_turn(obs, drive, margin_m=MARGIN_M) is drive
    far = _obs(echo_points=WALL + [0.0, 1.0])
    turn = Command(0.0, 1.0)
    assert guard_turn(far, turn, margin_m=MARGIN_M) is turn
    none = _obs(echo_points=np.full((3, 2), np.nan))
    assert guard_turn(none, turn, margin_m=MARGIN_M) is turn


def test_the_planner_commands_the_guarded_turn():
    # The goal behind the robot: the planner turns on the spot, toward the wall's side or away.
    obs = _obs(echo_points=WALL)
    plain = Planner()(obs)
    assert abs(plain.v_mps) < 0.05 and plain.omega_radps != 0.0
    assert swept_clearance(obs, WALL, plain.v_mps, plain.omega_radps) < MARGIN_M
    guarded = Planner(turn_guard_m=MARGIN_M)(obs)
    assert swept_clearance(obs, WALL, guarded.v_mps, guarded.omega_radps) >= 0.02 - 1e-9


@pytest.mark.parametrize("value", [-0.1, math.nan])
def test_a_bad_turn_guard_is_refused_by_name(value):
    with pytest.raises(ValueError, match="turn_guard_m"):
        PlannerParams(turn_guard_m=value)


def test_the_replacement_creeps_rather_than_stops():
    # Beside the wall the turn with a creep sweeps a corner in, the creep straight does not:
    # the guard keeps the robot moving (one step's acceleration), not stopped.
    obs = _obs(echo_points=WALL)
    creep = obs.max_accel_mps2 * obs.dt_s
    for w in (1.0, -1.0):
        cmd = guard_turn(obs, Command(0.0, w), margin_m=MARGIN_M)
        assert (cmd.v_mps, cmd.omega_radps) == pytest.approx((creep, 0.0))


#: The ring beside the left wall: sonars 0 and 15 (the left side's) clamped at the minimum range.
CLAMPED = np.full(16, np.inf)
CLAMPED[[0, 15]] = pioneer.SONAR_MIN_RANGE_M


def _blind_obs():
    """The robot at (5, 5) heading 0, its left side within the sonars' minimum range of a wall:
    the echoes of sonars 0 and 15, now and along the way, lie at the minimum range, 0.046 m
    beyond the side."""
    sp = np.asarray(pioneer.SONAR_POSES, dtype=np.float64)
    poses = np.column_stack([5.0 + sp[:, 0], 5.0 + sp[:, 1], np.radians(sp[:, 2])])
    y = poses[0, 1] + pioneer.SONAR_MIN_RANGE_M
    obs = _obs(echo_points=np.column_stack([np.linspace(4.3, 5.1, 41), np.full(41, y)]))
    return dataclasses.replace(obs, ranges_m=CLAMPED.copy(), sonar_poses=poses)


def _trail_behind():
    """The body came along +x to (5, 5): a trail from (4.5, 5)."""
    trail = BodyTrail()
    for x in np.linspace(4.5, 5.0, 101):
        trail.add(float(x), 5.0, 0.0)
    return trail


def test_the_outline_near_a_clamped_sonar():
    obs = _blind_obs()
    pts = blind_outline(obs)
    # Within 0.2 m of sonar 0 (0.069, 0.136) or 15 (-0.157, 0.136): the left half's outline
    # with both left corners, nothing of the right side.
    sonars = np.asarray(pioneer.SONAR_POSES)[[0, 15], :2]
    d = np.hypot(*(pts[:, None, :] - sonars[None]).transpose(2, 0, 1)).min(axis=1)
    assert (d <= 0.2 + 1e-12).all() and (pts[:, 1] > -0.05).all()
    for corner in ([0.092, 0.19], [-0.172, 0.19]):
        assert np.hypot(*(pts - corner).T).min() < 1e-12
    assert len(blind_outline(dataclasses.replace(obs, ranges_m=np.full(16, 0.11)))) == 0


def test_the_trail_covers_where_the_body_has_been():
    obs = _blind_obs()
    pts = blind_outline(obs)
    past = _trail_behind().near(5.0, 5.0, 2.0)
    assert uncovered(obs, pts, past, -0.1, 0.0) == 0.0  # back along the trail
    assert uncovered(obs, pts, past, 0.1, 0.0) > 0.004  # forward: new ground
    assert uncovered(obs, pts, past, 0.0, 1.0) > 0.0  # the turn sweeps the side out


def test_blind_the_guard_backs_along_the_trail():
    # The echoes allow the creep forward (the wall's gap they show, 0.046 m, is kept), but
    # the clamped side may be touching a wall askew: the body goes back where it has been.
    # The turn away from the wall at the full rate, as the planner commands it there.
    obs = _blind_obs()
    trail = _trail_behind()
    creep = obs.max_accel_mps2 * obs.dt_s
    away = Command(0.0, -obs.max_turn_rate_radps)
    seen = guard_turn(obs, away, margin_m=MARGIN_M)
    assert (seen.v_mps, seen.omega_radps) == pytest.approx((creep, 0.0))
    for w in (-1.0, 1.0):  # and toward it, which the echoes allow
        cmd = guard_turn(obs, Command(0.0, w * obs.max_turn_rate_radps), margin_m=MARGIN_M,
                         trail=trail)
        assert (cmd.v_mps, cmd.omega_radps) == pytest.approx((-creep, 0.0))
    # Without a clamped reading the trail is not consulted.
    seen = dataclasses.replace(obs, ranges_m=np.full(16, 0.11))
    assert guard_turn(seen, away, margin_m=MARGIN_M, trail=trail) == \
        guard_turn(seen, away, margin_m=MARGIN_M)


def test_the_planner_keeps_a_trail_with_the_guard_only():
    assert Planner().trail is None
    planner = Planner(turn_guard_m=MARGIN_M)
    planner(_blind_obs())
    assert len(planner.trail.near(5.0, 5.0, 0.1)) == 1


def test_blind_the_creep_keeps_its_way():
    # The body has been both ahead and behind: the creep goes on the way the last one went
    # (back at first), not back and forth over the same centimetre.
    obs = _blind_obs()
    trail = BodyTrail()
    for x in np.linspace(4.5, 5.5, 201):
        trail.add(float(x), 5.0, 0.0)
    creep = obs.max_accel_mps2 * obs.dt_s
    away = Command(0.0, -obs.max_turn_rate_radps)
    assert guard_turn(obs, away, margin_m=MARGIN_M, trail=trail).v_mps == pytest.approx(-creep)
    assert trail.creep_sign == -1.0
    trail.creep_sign = 1.0
    assert guard_turn(obs, away, margin_m=MARGIN_M, trail=trail).v_mps == pytest.approx(creep)
    assert trail.creep_sign == 1.0
    # Forward onto new ground it may not: back, and the way turns.
    ahead_unseen = _trail_behind()
    ahead_unseen.creep_sign = 1.0
    assert guard_turn(obs, away, margin_m=MARGIN_M, trail=ahead_unseen).v_mps == \
        pytest.approx(-creep)
    assert ahead_unseen.creep_sign == -1.0
