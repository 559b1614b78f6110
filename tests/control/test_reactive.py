"""The reactive controller's geometry is in metres: the same obstacles, the same choice, at every
cell size; and the paper's scene 7 on fine cells takes no longer than on the paper's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import sim
from robosim.control import steering
from robosim.control.base import Observation
from robosim.control.steering import SteeringParams
from robosim.evidence.grid import EvidenceGrid
from robosim.world import load_world

FINE_CELLS_M = (0.05, 0.1, 0.2, 0.4)


def obs_on(obstacle, *, cell_size_m: float, width_m: float, height_m: float,
           robot_xy: tuple[float, float], goal_xy: tuple[float, float]) -> Observation:
    """The robot at ``robot_xy`` on a grid of ``cell_size_m`` cells whose obstacle cells are
    those for which ``obstacle(x0, y0, x1, y1)`` (the cell's corners, m) holds, the others
    empty; no sonar echoes; goal tolerance 0.4 m (the world files' default)."""
    nx, ny = round(width_m / cell_size_m), round(height_m / cell_size_m)
    masses = np.tile([0.9, 0.0, 0.1], (ny, nx, 1))
    for r in range(ny):
        for c in range(nx):
            if obstacle(c * cell_size_m, r * cell_size_m, (c + 1) * cell_size_m,
                        (r + 1) * cell_size_m):
                masses[r, c] = [0.0, 0.9, 0.1]
    grid = EvidenceGrid.from_masses(masses, cell_size_m=cell_size_m)
    return Observation(
        x_m=robot_xy[0], y_m=robot_xy[1], heading_rad=0.0, goal_xy=goal_xy,
        goal_tolerance_m=0.4, grid=grid, ranges_m=np.full(16, np.inf),
        sonar_poses=np.zeros((16, 3)), time_s=0.0, dt_s=0.1, max_speed_mps=0.5,
        max_turn_rate_radps=1.7)


def choice_deg(obs: Observation, toward_rad: float) -> float | None:
    """The direction (degrees) ``choose_direction`` takes when the score prefers ``toward_rad``
    and falls off with the angle from it; ``None``: every direction blocked."""
    p = SteeringParams()
    dirs = steering.candidate_directions(p)
    score = -np.abs(steering.wrap_angle(dirs - toward_rad))
    best = steering.choose_direction(obs, score, dirs, p)
    return None if best is None else round(math.degrees(best), 6)


@pytest.mark.parametrize("cell_m", FINE_CELLS_M)
def test_a_goal_in_a_walled_corner_is_reached_straight_at_every_cell_size(cell_m: float) -> None:
    """The paper's goal lies 0.4 m from two walls; on fine cells the sonar lays bands of
    obstacle cells before them (here the last 0.4 m of the field, at the top and the right).
    The corridor toward the goal meets a band only where the robot would already have arrived
    (its centre within the goal tolerance): the robot goes straight for the goal, at every
    cell size; with the goal's own cell as the only allowance it cannot, and circles."""
    goal = (15.6, 11.6)
    obs = obs_on(lambda x0, y0, x1, y1: x1 > 15.6 + 1e-9 or y1 > 11.6 + 1e-9,
                 cell_size_m=cell_m, width_m=16.0, height_m=12.0, robot_xy=(14.1, 10.1),
                 goal_xy=goal)
    assert choice_deg(obs, math.radians(45.0)) == 45.0


@pytest.mark.parametrize("cell_m", (*FINE_CELLS_M, 0.8))
def test_obstacle_cells_inside_the_arrival_disc_do_not_count(cell_m: float) -> None:
    """Obstacle cells wholly within 0.38 m of the goal (inside its 0.4 m arrival disc, where
    the robot may be at the end) do not block a corridor that passes the goal 0.5 m off, at
    every cell size: the robot takes the direction it prefers (straight on, 0°)."""
    goal = (6.0, 4.5)

    def near_goal(x0: float, y0: float, x1: float, y1: float) -> bool:
        return all(math.hypot(x - goal[0], y - goal[1]) <= 0.38 for x in (x0, x1) for y in (y0, y1))

    obs = obs_on(near_goal, cell_size_m=cell_m, width_m=8.0, height_m=8.0, robot_xy=(4.0, 4.0),
                 goal_xy=goal)
    if cell_m < 0.4:  # the cells are there, and the corridor crosses them
        free = steering.grid_free_length(obs, np.array([0.0]), 3.2, 0.31)[0]
        assert free < 2.0
    assert choice_deg(obs, 0.0) == 0.0


@pytest.mark.parametrize("cell_m", (0.05, 0.1, 0.2))
def test_the_last_rung_of_the_need_ladder_is_in_metres(cell_m: float) -> None:
    """In a round room 0.75 m in radius every corridor is free for less than a quarter of the
    look-ahead (0.8 m): no direction passes, at every cell size, and the robot turns in place;
    a rung of one grid cell would send it toward the wall on fine cells."""
    centre = (2.0, 2.0)

    def wall(x0: float, y0: float, x1: float, y1: float) -> bool:
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        return math.hypot(cx - centre[0], cy - centre[1]) >= 0.75

    obs = obs_on(wall, cell_size_m=cell_m, width_m=4.0, height_m=4.0, robot_xy=centre,
                 goal_xy=(3.9, 3.9))
    p = SteeringParams()
    free = steering.grid_free_length(obs, steering.candidate_directions(p), p.lookahead_m, 0.31)
    assert free.max() < 0.8 and free.max() > 2 * cell_m  # longer than a cell, short of 0.8 m
    assert choice_deg(obs, 0.0) is None


def test_scene_7_on_fine_cells_takes_at_most_half_as_long_again() -> None:
    """Scene 7 (the paper's Fig. 5) at 0.2 m cells reaches the goal in no more than 1.5 times
    the simulated time it takes on the paper's 0.8 m cells (about 460 steps each)."""
    world = load_world("paper/07")
    coarse = sim.run(world.with_overrides(cell_size=0.8))
    fine = sim.run(world.with_overrides(cell_size=0.2))
    assert coarse.outcome == "goal" and fine.outcome == "goal", (coarse.outcome, fine.outcome)
    assert fine.sim_time_s <= 1.5 * coarse.sim_time_s, (fine.sim_time_s, coarse.sim_time_s)
