"""The planner's guard against movers (``mover_guard_s``): off by default; its tracks give an
approaching echo its velocity and a static one none; its gaps rank the ways out of a mover's
path; and on a DynaBARN world where the planner alone is run down, the guarded planner is not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.control.base import Observation
from robosim.control.planner import Planner
from robosim.control.planner_movers import MoverGuard, path_gaps
from robosim.evidence.grid import EvidenceGrid

HEADS = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)


def _obs(grid, *, x_m, time_s, ranges_m, v_mps=0.0):
    poses = np.column_stack([np.full(16, x_m), np.full(16, 5.0), HEADS])
    return Observation(x_m=x_m, y_m=5.0, heading_rad=0.0, goal_xy=(9.0, 5.0),
                       goal_tolerance_m=0.3, grid=grid, ranges_m=np.asarray(ranges_m, float),
                       sonar_poses=poses, time_s=time_s, dt_s=0.1, max_speed_mps=0.5,
                       max_turn_rate_radps=math.pi / 2, v_mps=v_mps)


def _track(*, approach_mps, robot_mps, side):
    """The guard's threats after 1 s of a sonar seeing a surface: ahead (sonar 0) closing at
    ``approach_mps``, or beside (sonar 4, +y) at a fixed 1 m while the robot drives on."""
    grid = EvidenceGrid(width_m=10.0, height_m=10.0, cell_size_m=0.2)
    guard = MoverGuard(horizon_s=3.0, margin_m=0.3)
    for k in range(11):
        r = np.full(16, np.inf)
        if side:
            r[4] = 1.0
        else:
            r[0] = 2.5 - approach_mps * 0.1 * k
        threats = guard.threats(_obs(grid, x_m=2.0 + robot_mps * 0.1 * k, time_s=0.1 * k,
                                     ranges_m=r, v_mps=robot_mps))
    return threats


def test_the_guard_is_off_by_default():
    assert Planner().guard is None
    assert Planner(mover_guard_s=2.0).guard is not None


def test_an_approaching_echo_is_a_threat_with_its_velocity():
    threats = _track(approach_mps=0.5, robot_mps=0.0, side=False)
    assert len(threats) == 1
    assert threats[0, 2] == pytest.approx(-0.5, abs=0.02)
    assert threats[0, 3] == pytest.approx(0.0, abs=0.02)


@pytest.mark.parametrize(("approach", "robot", "side"), [(0.0, 0.0, False), (0.0, 0.5, True)])
def test_a_static_surface_is_no_threat(approach, robot, side):
    # A wall ahead that stays put, and a wall beside whose echo slides along with the robot.
    assert len(_track(approach_mps=approach, robot_mps=robot, side=side)) == 0


def test_the_gaps_rank_the_ways_out_of_a_movers_path():
    # A threat 2 m ahead coming at 0.5 m/s: driving at it closes the gap, turning aside keeps
    # it, turning away keeps the most.
    dirs = np.array([0.0, math.pi / 2, math.pi])
    gaps = path_gaps(x_m=0.0, y_m=0.0, heading_rad=0.0, dirs=dirs, speed_mps=0.5,
                     turn_rate_radps=math.pi / 2, threats=np.array([[2.0, 0.0, -0.5, 0.0]]),
                     horizon_s=3.0)
    assert gaps[0] < 0.1 < gaps[1]
    assert gaps[2] >= 0.5
    end = path_gaps(x_m=0.0, y_m=0.0, heading_rad=0.0, dirs=dirs, speed_mps=0.5,
                    turn_rate_radps=math.pi / 2, threats=np.array([[2.0, 0.0, -0.5, 0.0]]),
                    horizon_s=3.0, from_s=3.0)
    assert end[1] > gaps[1]


@pytest.mark.slow
def test_the_guard_keeps_the_planner_from_being_run_down():
    from robosim.benchmarks.dynabarn import dynabarn_world_dict
    from robosim.sim.simulation import Simulation
    from robosim.world.loading import world_from_dict

    outcomes = []
    for guard_s in (0.0, 3.0):
        d = dynabarn_world_dict(0, 2, "same", controller="planner")
        d["limits"]["max_time"] = 30.0
        d["controller"].setdefault("params", {})["mover_guard_s"] = guard_s
        sim = Simulation(world_from_dict(d))
        while sim.outcome is None:
            sim.advance()
        outcomes.append(sim.outcome)
    assert outcomes[0] == "collision"
    assert outcomes[1] != "collision"


@pytest.mark.parametrize("name", ["mover_guard_s", "mover_margin_m"])
@pytest.mark.parametrize("value", [-1.0, math.inf, math.nan])
def test_a_bad_guard_parameter_is_refused_by_name(name, value):
    with pytest.raises(ValueError, match=f"controller.params.{name}"):
        Planner(**{name: value})
