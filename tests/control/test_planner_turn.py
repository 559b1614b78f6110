"""The planner's turn guard (``turn_guard_m``): off by default; the footprint's distance to a
point; a turn on the spot beside a wall that would swing a corner into it is replaced by one
that keeps the gap, in :func:`guard_turn` and in the planner's command; other commands pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import pioneer
from robosim.control.base import Command, Observation
from robosim.control.planner import Planner
from robosim.control.planner_params import PlannerParams
from robosim.control.planner_turn import _footprint_distance, guard_turn, swept_clearance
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
