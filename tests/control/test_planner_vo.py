"""The planner's guard over commands (``mover_vo_s``): off by default; a disc fit to a mover's
echoes finds its centre behind its near face; the robot's rollouts obey the acceleration
limits; the gaps are to the discs' edges; a track without a fresh echo is no threat; the guard
keeps a command that stays clear, replaces one that does not, and among the
clear ones takes the lowest cost-to-go; and on a DynaBARN world where the planner alone is run
down, the guarded planner reaches the goal."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from robosim import pioneer
from robosim.control.base import Command, Observation
from robosim.control.planner import Planner
from robosim.control.planner_movers import (
    MoverGuard,
    VelocityGuard,
    disc_of,
    fit_disc,
    rollout,
    rollout_gaps,
)
from robosim.evidence.base import E

HEADS = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)


def _grid(*, empty: float) -> SimpleNamespace:
    """A 10 m x 10 m grid of 0.2 m cells whose every cell holds ``empty`` as m_E."""
    masses = np.zeros((50, 50, 3))
    masses[..., E] = empty
    return SimpleNamespace(cell_size_m=0.2, x_min_m=0.0, y_min_m=0.0, masses=masses,
                           shape=(50, 50))


def _obs(grid, *, x_m=2.0, time_s=0.0, ranges_m=None, v_mps=0.0, echo_points=None):
    poses = np.column_stack([np.full(16, x_m), np.full(16, 5.0), HEADS])
    ranges = np.full(16, np.inf) if ranges_m is None else np.asarray(ranges_m, float)
    return Observation(x_m=x_m, y_m=5.0, heading_rad=0.0, goal_xy=(9.0, 5.0),
                       goal_tolerance_m=0.3, grid=grid, ranges_m=ranges, sonar_poses=poses,
                       time_s=time_s, dt_s=0.1, max_speed_mps=0.5,
                       max_turn_rate_radps=math.pi / 2, v_mps=v_mps,
                       echo_points=np.zeros((0, 2)) if echo_points is None else echo_points)


def test_the_guard_is_off_by_default():
    assert Planner().vo_guard is None
    assert Planner(mover_vo_s=3.0).vo_guard is not None


@pytest.mark.parametrize("value", [-1.0, math.inf, math.nan])
def test_a_bad_horizon_is_refused_by_name(value):
    with pytest.raises(ValueError, match="controller.params.mover_vo_s"):
        Planner(mover_vo_s=value)


def test_a_disc_fit_finds_the_centre_and_radius_of_an_arc():
    a = np.radians(np.linspace(150.0, 210.0, 7))  # the near face, seen from -x
    pts = np.column_stack([4.0 + 0.5 * np.cos(a), 3.0 + 0.5 * np.sin(a)])
    cx, cy, r = fit_disc(pts)
    assert (cx, cy, r) == pytest.approx((4.0, 3.0, 0.5), abs=1e-9)
    assert fit_disc(pts[:2]) is None
    assert fit_disc(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) is None  # a line


def test_a_threat_disc_lies_behind_its_near_face():
    a = np.radians(np.linspace(150.0, 210.0, 7))
    pts = np.column_stack([4.0 + 0.5 * np.cos(a), 3.0 + 0.5 * np.sin(a)])
    threat = np.array([3.5, 3.0, 0.0, 0.0])
    cx, cy, r = disc_of(threat=threat, history=[(0.0, pts)], t_now_s=0.0, robot_xy=(1.0, 3.0))
    assert (cx, cy, r) == pytest.approx((4.0, 3.0, 0.5), abs=1e-9)
    # Too few echoes to fit: the point, pushed the fallback radius away from the robot.
    cx, cy, r = disc_of(threat=threat, history=[(0.0, pts[3:4])], t_now_s=0.0,
                        robot_xy=(1.0, 3.0))
    assert r > 0.0
    assert (cx, cy) == pytest.approx((3.5 + r, 3.0))
    # Echoes of a step ago are carried on at the threat's velocity before the fit.
    moving = np.array([3.6, 3.0, 1.0, 0.0])
    cx, _, _ = disc_of(threat=moving, history=[(0.0, pts)], t_now_s=0.1, robot_xy=(1.0, 3.0))
    assert cx == pytest.approx(4.1, abs=1e-9)


def test_rollouts_obey_the_acceleration_limits():
    paths = rollout(x_m=0.0, y_m=0.0, heading_rad=0.0, v_mps=0.0, omega_radps=0.0,
                    v_cmd_mps=np.array([0.5, 0.0, -0.5]), omega_cmd_radps=np.zeros(3),
                    accel_mps2=1.0, turn_accel_radps2=1.0, horizon_s=2.0)
    assert paths.shape == (3, 20, 2)
    # From rest at 1 m/s²: 0.1 m/s more each 0.1 s up to 0.5 m/s, then 0.5 m/s.
    assert paths[0, -1, 0] == pytest.approx(0.01 * (1 + 2 + 3 + 4) + 0.05 * 16)
    assert np.all(paths[1] == 0.0)
    assert paths[2, -1, 0] == pytest.approx(-paths[0, -1, 0])
    turn = rollout(x_m=0.0, y_m=0.0, heading_rad=0.0, v_mps=0.5, omega_radps=0.0,
                   v_cmd_mps=np.array([0.5]), omega_cmd_radps=np.array([1.0]),
                   accel_mps2=1.0, turn_accel_radps2=1.0, horizon_s=1.0)
    assert turn[0, -1, 1] > 0.05  # it curves left


def test_gaps_are_to_the_discs_edge_along_the_way():
    paths = np.array([[[1.0, 0.0], [2.0, 0.0]]])
    threats = np.array([[3.0, 1.0, 0.0, -10.0, 0.5]])  # at (3, 0) at 0.1 s, (3, -1) at 0.2 s
    assert rollout_gaps(paths, threats)[0] == pytest.approx(math.hypot(1.0, 1.0) - 0.5)
    assert rollout_gaps(paths, np.zeros((0, 5)))[0] == math.inf


@pytest.mark.parametrize(("empty", "fresh_threats"), [(0.0, 0), (1.0, 1)])
def test_a_track_without_a_fresh_echo_is_no_threat(empty, fresh_threats):
    # An echo ahead closing at 0.5 m/s on cells the grid held unknown (a post's or a wall's
    # echo sliding on held cells) or empty (something arrived where nothing was).
    grid = _grid(empty=empty)
    plain = MoverGuard(horizon_s=3.0, margin_m=0.3)
    fresh = MoverGuard(horizon_s=3.0, margin_m=0.3, need_fresh=True)
    for k in range(11):
        r = np.full(16, np.inf)
        r[0] = 2.5 - 0.05 * k
        obs = _obs(grid, time_s=0.1 * k, ranges_m=r)
        a, b = plain.threats(obs), fresh.threats(obs)
    assert len(a) == 1
    assert len(b) == fresh_threats


def _guarded(threats: np.ndarray, *, field: np.ndarray, echo_points=None, v_mps=0.5):
    guard = VelocityGuard(horizon_s=3.0, margin_m=0.3)
    guard.discs = lambda obs: threats  # the threats given, not tracked
    obs = _obs(_grid(empty=1.0), v_mps=v_mps, echo_points=echo_points)
    return guard, guard.command(obs, Command(0.5, 0.0), lambda: field)


def _field_to_the_east() -> np.ndarray:
    """A cost-to-go falling toward +x (the goal at x = 9 m), one per cell."""
    return np.tile(np.arange(50, 0, -1, dtype=float), (50, 1))


def test_without_a_threat_in_the_way_the_planners_command_is_kept():
    far = np.array([[8.0, 9.0, 0.0, 0.5, 0.3]])  # 4 m aside, going away
    guard, cmd = _guarded(far, field=_field_to_the_east())
    assert (cmd.v_mps, cmd.omega_radps) == (0.5, 0.0)
    assert guard.overrides == 0


def test_a_mover_crossing_ahead_is_steered_clear_of():
    # A disc of 0.5 m crossing the robot's way 1.5 m ahead, from the side, at 0.5 m/s: driving
    # on meets it; the guard's command keeps the margin.
    crossing = np.array([[3.5, 6.5, 0.0, -0.5, 0.5]])
    guard, cmd = _guarded(crossing, field=_field_to_the_east())
    assert (cmd.v_mps, cmd.omega_radps) != (0.5, 0.0)
    assert guard.overrides == 1
    paths = rollout(x_m=2.0, y_m=5.0, heading_rad=0.0, v_mps=0.5, omega_radps=0.0,
                    v_cmd_mps=np.array([cmd.v_mps]), omega_cmd_radps=np.array([cmd.omega_radps]),
                    accel_mps2=pioneer.MAX_ACCEL_MPS2,
                    turn_accel_radps2=math.radians(pioneer.MAX_TURN_ACCEL_DPS2), horizon_s=3.0)
    assert rollout_gaps(paths, crossing)[0] >= pioneer.FOOTPRINT_RADIUS_M + 0.3


def test_among_clear_commands_the_lowest_cost_to_go_is_taken():
    # The same mover; with the field falling toward -x instead, the clear command of least
    # cost drives west (backs off at full speed), not east.
    crossing = np.array([[3.5, 6.5, 0.0, -0.5, 0.5]])
    _, east = _guarded(crossing, field=_field_to_the_east())
    _, west = _guarded(crossing, field=_field_to_the_east()[:, ::-1].copy())
    assert west.v_mps < 0.0
    assert west.v_mps < east.v_mps


def test_a_command_into_a_remembered_echo_is_not_taken():
    # The field says back off to the west, but an echo lies just behind the robot (at rest,
    # so that backing off reaches it within the echo check's second).
    crossing = np.array([[3.5, 6.5, 0.0, -0.5, 0.5]])
    behind = np.array([[2.0 - pioneer.FOOTPRINT_RADIUS_M - 0.1, 5.0]])
    _, free = _guarded(crossing, field=_field_to_the_east()[:, ::-1].copy(), v_mps=0.0)
    _, walled = _guarded(crossing, field=_field_to_the_east()[:, ::-1].copy(),
                         echo_points=behind, v_mps=0.0)
    assert free.v_mps < 0.0
    assert walled.v_mps >= 0.0


@pytest.mark.slow
def test_the_guard_keeps_the_planner_from_being_run_down():
    from robosim.benchmarks.dynabarn import dynabarn_world_dict
    from robosim.sim.simulation import Simulation
    from robosim.world.loading import world_from_dict

    outcomes = []
    for vo_s in (0.0, 3.0):
        d = dynabarn_world_dict(0, 0, "same", controller="planner")
        d["controller"].setdefault("params", {})["mover_vo_s"] = vo_s
        sim = Simulation(world_from_dict(d))
        while sim.outcome is None:
            sim.advance()
        outcomes.append(sim.outcome)
    assert outcomes == ["collision", "goal"]


def test_an_echo_already_alongside_does_not_forbid_moving_on():
    # A wall's echo beside the robot, already within the footprint's disc and its margin:
    # commands that bring it no nearer stay allowed, so the guard still steers clear.
    crossing = np.array([[3.5, 6.5, 0.0, -0.5, 0.5]])
    beside = np.array([[2.0, 5.0 - pioneer.FOOTPRINT_RADIUS_M - 0.02]])
    guard, cmd = _guarded(crossing, field=_field_to_the_east(), echo_points=beside)
    assert guard.overrides == 1
    assert (cmd.v_mps, cmd.omega_radps) != (0.5, 0.0)
