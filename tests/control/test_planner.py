"""The planner: traversal cost, the cost-to-go wavefront, and the controller on hand-made grids."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from robosim import control, evidence, pioneer
from robosim.control import steering
from robosim.control.base import Observation
from robosim.control.planner import Planner, PlannerParams
from robosim.control.planner_field import soft_field
from robosim.evidence.grid import EvidenceGrid
from robosim.paths.traversal import block_cells_for, inflate_cells_for, traversal_cost
from robosim.paths.wavefront import cost_to_go

E, OB, U = evidence.EMPTY, evidence.OBSTACLE, evidence.UNKNOWN
SQ2 = math.sqrt(2.0)


def octile(shape: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    r, c = np.mgrid[: shape[0], : shape[1]]
    dr, dc = np.abs(r - goal[0]), np.abs(c - goal[1])
    return np.maximum(dr, dc) + (SQ2 - 1.0) * np.minimum(dr, dc)


def descend(field: np.ndarray, start: tuple[int, int]) -> list[tuple[int, int]]:
    """The cells of steepest descent on ``field`` from ``start`` to its zero (the goal), moving
    only as the wavefront may (no corner cutting past impassable cells)."""
    path = [start]
    ny, nx = field.shape
    while field[path[-1]] > 0.0:
        r, c = path[-1]
        best = None
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < ny and 0 <= cc < nx):
                    continue
                if dr and dc and not (np.isfinite(field[r, cc]) and np.isfinite(field[rr, c])):
                    continue
                if best is None or field[rr, cc] < field[best]:
                    best = (rr, cc)
        assert field[best] < field[path[-1]], "descent must reach the goal"
        path.append(best)
    return path


def cost_of(dec: np.ndarray, unknown_cost: float = 2.0, inflate: int = 0) -> np.ndarray:
    return traversal_cost(np.asarray(dec, dtype=np.int8), inflate_cells=inflate,
                               unknown_cost=unknown_cost)


# --- traversal_cost -----------------------------------------------------------------------------


def test_traversal_cost_values_and_inflation_disc():
    dec = np.full((11, 11), E, dtype=np.int8)
    dec[0, :] = U
    dec[5, 5] = OB
    cost = traversal_cost(dec, inflate_cells=2, unknown_cost=3.5)
    r, c = np.mgrid[:11, :11]
    disc = (r - 5) ** 2 + (c - 5) ** 2 <= 4
    assert np.all(np.isinf(cost[disc]))
    assert np.all(np.isfinite(cost[~disc]))
    assert np.all(cost[0] == 3.5)
    assert np.all(cost[1:][~disc[1:]] == 1.0)
    assert cost.dtype == np.float64


def test_traversal_cost_no_inflation_blocks_only_obstacle_cells():
    dec = np.array([[E, OB, U]], dtype=np.int8)
    assert traversal_cost(dec, inflate_cells=0, unknown_cost=2.0).tolist() == [
        [1.0, math.inf, 2.0]]


def test_traversal_cost_rejects_bad_input():
    dec = np.zeros((3, 3), dtype=np.int8)
    with pytest.raises(ValueError, match="unknown_cost"):
        traversal_cost(dec, inflate_cells=0, unknown_cost=0.5)
    with pytest.raises(ValueError, match="inflate_cells"):
        traversal_cost(dec, inflate_cells=-1, unknown_cost=2.0)
    with pytest.raises(ValueError, match="decisions"):
        traversal_cost(np.full((2, 2), 7, dtype=np.int8), inflate_cells=0, unknown_cost=2.0)


@pytest.mark.parametrize(("cell", "want"), [(0.8, 0), (0.5, 1), (0.4, 1), (0.2, 1), (0.15, 2),
                                           (0.1, 3)])
def test_inflation_rounding(cell, want):
    # ceil(R / cell - 1/2) for the Pioneer's 0.275 m: the paper's 0.8 m cells are not grown.
    assert inflate_cells_for(pioneer.FOOTPRINT_RADIUS_M, cell) == want


def test_inflation_rounding_is_exact_on_the_boundary():
    # A cell k cells from an obstacle cell keeps (k - 1/2) cells to its near edge.
    assert inflate_cells_for(0.5, 1.0) == 0  # (1 - 1/2) * 1.0 = 0.5 >= 0.5: not blocked
    assert inflate_cells_for(0.51, 1.0) == 1


@pytest.mark.parametrize(("cell", "want"), [(0.8, 0), (0.4, 0), (0.25, 0), (0.2, 0), (0.15, 1),
                                           (0.1, 1), (0.05, 3)])
def test_block_rounding(cell, want):
    # ceil(h / cell) - 1 for the Pioneer's 0.19 m half-width: a cell is impassable when its
    # centre lies within h of an obstacle cell's centre.
    assert block_cells_for(pioneer.HALF_WIDTH_M, cell) == want
    assert block_cells_for(pioneer.HALF_WIDTH_M, cell) <= inflate_cells_for(
        pioneer.FOOTPRINT_RADIUS_M, cell)
    with pytest.raises(ValueError, match="block_m"):
        block_cells_for(-0.1, cell)


def test_band_costs_extra_and_blocks_nothing():
    # One obstacle cell, no growth, a band of 2 cells costing 3 more: the disc of radius 2 round
    # it costs 1 + 3 (4 + 3 where unknown), the obstacle cell alone is impassable.
    dec = np.full((9, 9), E, dtype=np.int8)
    dec[4, 6:] = U
    dec[4, 4] = OB
    cost = traversal_cost(dec, inflate_cells=0, unknown_cost=4.0, band_cells=2,
                               band_cost=3.0)
    r, c = np.mgrid[:9, :9]
    band = ((r - 4) ** 2 + (c - 4) ** 2 <= 4) & ~((r == 4) & (c == 4))
    assert np.isinf(cost[4, 4]) and np.isfinite(cost).sum() == 80
    assert np.all(cost[band & (dec == E)] == 4.0)
    assert cost[4, 6] == 7.0  # unknown and in the band
    assert np.all(cost[~band & (dec == E)] == 1.0) and cost[4, 7] == 4.0
    # With growth the grown cells are impassable and the band lies beyond them.
    grown = traversal_cost(dec, inflate_cells=1, unknown_cost=4.0, band_cells=2,
                                band_cost=3.0)
    assert np.isinf(grown[3:6, 4]).all() and np.isinf(grown[4, 3:6]).all()
    assert grown[4, 2] == 4.0 and grown[2, 4] == 4.0 and grown[4, 1] == 1.0
    with pytest.raises(ValueError, match="band_cost"):
        traversal_cost(dec, inflate_cells=0, unknown_cost=2.0, band_cells=1, band_cost=-1.0)


def test_soft_obstacle_cells_cost_and_are_not_grown():
    dec = np.full((7, 7), E, dtype=np.int8)
    dec[3, 1] = OB
    dec[3, 5] = OB
    soft = np.zeros((7, 7), dtype=bool)
    soft[3, 5] = True
    cost = traversal_cost(dec, inflate_cells=1, unknown_cost=2.0, soft=soft, soft_cost=20.0)
    assert cost[3, 5] == 20.0
    assert np.isfinite(cost[2:5, 4:7]).all()  # no growth round the soft cell
    assert np.isinf(cost[3, 0:3]).all() and np.isinf(cost[2:5, 1]).all()  # the hard cell grown
    # Without soft the same cell is a wall.
    assert np.isinf(traversal_cost(dec, inflate_cells=1, unknown_cost=2.0)[3, 5])


def test_a_one_metre_passage_at_quarter_metre_cells_stays_open():
    # The walls' cells of a 1 m passage (clear 0.94 m) leave two free 0.25 m cells: the
    # footprint's radius would grow them shut (one cell each side), its half-width does not.
    # The planner's field goes through, at the band's price.
    walls = [((0.0, 3.03), (3.03, 3.03)), ((3.97, 3.03), (6.0, 3.03)),
             ((3.03, 3.03), (3.03, 0.0)), ((3.97, 3.03), (3.97, 0.0))]
    grid = grid_with_walls(6.0, 6.0, 0.25, walls)
    dec = grid.decisions()
    assert np.isinf(traversal_cost(dec, inflate_cells=1, unknown_cost=2.0)).sum() > 0
    planner = control.make("planner")
    goal = (3.5, 0.5)
    obs = observe(grid, 3.5, 5.0, -math.pi / 2, goal)
    field = planner.field(obs)
    assert planner.inflate_used == 0 and not planner.last_resort
    r, c = grid.cell_of(3.4, 1.5)
    assert np.isfinite(field[r, c])
    assert (dec[r, grid.cell_of(3.1, 1.5)[1]], dec[r, grid.cell_of(3.9, 1.5)[1]]) == (OB, OB)
    # Closed with a growth of one cell: the goal unreachable from above.
    closed = cost_to_go(traversal_cost(dec, inflate_cells=1, unknown_cost=2.0),
                             grid.cell_of(*goal))
    assert np.isinf(closed[grid.cell_of(3.5, 5.0)])
    # The passage's cells are in the band: they cost extra.
    cost = traversal_cost(dec, inflate_cells=0, unknown_cost=2.0,
                               band_cells=1, band_cost=planner.p.near_cost)
    assert cost[r, c] == 1.0 + planner.p.near_cost


# --- cost_to_go ---------------------------------------------------------------------------------


def test_open_grid_is_octile_distance():
    for shape, goal in (((7, 9), (3, 4)), ((45, 100), (0, 99)), ((5, 5), (4, 0))):
        field = cost_to_go(np.ones(shape), goal)
        np.testing.assert_allclose(field, octile(shape, goal), atol=1e-12)


def test_uniform_cost_scales_the_field():
    field = cost_to_go(np.full((6, 6), 2.0), (0, 0))
    np.testing.assert_allclose(field, 2.0 * octile((6, 6), (0, 0)), atol=1e-12)


def test_diagonal_step_is_sqrt2_times_mean_of_the_two_cells():
    cost = np.array([[1.0, 1.0], [1.0, 3.0]])
    field = cost_to_go(cost, (0, 0))
    # Diagonal: sqrt2 * (1 + 3) / 2 = 2.83 < two side steps 1 + 2 = 3.
    assert field[1, 1] == pytest.approx(SQ2 * 2.0)
    assert field[0, 1] == pytest.approx(1.0)


def test_wall_with_one_gap_goes_through_the_gap():
    dec = np.full((9, 9), E, dtype=np.int8)
    dec[:, 4] = OB
    dec[7, 4] = E  # the gap
    field = cost_to_go(cost_of(dec), (1, 1))
    assert np.all(np.isinf(field[dec == OB]))
    start = (1, 7)
    assert field[start] > octile((9, 9), (1, 1))[start] + 1.0  # a detour, not through the wall
    assert (7, 4) in descend(field, start)
    # Exactly: no corner cutting past the wall's cells, so the gap is crossed straight, from
    # (7, 5) to (7, 3); octile distances on either side.
    via_gap = octile((9, 9), (7, 5))[start] + 2.0 + octile((9, 9), (1, 1))[7, 3]
    assert field[start] == pytest.approx(via_gap)


def test_blocked_cells_and_unreachable_cells_are_inf():
    dec = np.full((7, 7), E, dtype=np.int8)
    dec[2:5, 2] = OB
    dec[2:5, 4] = OB
    dec[2, 2:5] = OB
    dec[4, 2:5] = OB  # a closed box round (3, 3)
    field = cost_to_go(cost_of(dec), (0, 0))
    assert np.isinf(field[3, 3])
    assert np.all(np.isinf(field[dec == OB]))
    assert np.isfinite(field[6, 6])


def test_enclosed_goal_is_unreachable_everywhere():
    dec = np.full((7, 7), E, dtype=np.int8)
    dec[1:6, 1] = OB
    dec[1:6, 5] = OB
    dec[1, 1:6] = OB
    dec[5, 1:6] = OB
    field = cost_to_go(cost_of(dec), (3, 3))
    inside = np.zeros((7, 7), dtype=bool)
    inside[2:5, 2:5] = True
    assert np.all(np.isfinite(field[inside]))
    assert np.all(np.isinf(field[~inside]))


def test_blocked_goal_gives_inf_everywhere():
    cost = np.ones((3, 3))
    cost[1, 1] = np.inf
    assert np.all(np.isinf(cost_to_go(cost, (1, 1))))


def test_no_corner_cutting():
    dec = np.full((3, 3), E, dtype=np.int8)
    dec[0, 1] = OB
    dec[1, 0] = OB
    field = cost_to_go(cost_of(dec), (0, 0))
    assert np.isinf(field[1, 1])  # only a diagonal past two blocked corners leads there
    assert np.all(np.isinf(field[dec != OB][1:]))
    # One blocked side cell is enough to forbid the diagonal: round by the side instead.
    dec[1, 0] = E
    field = cost_to_go(cost_of(dec), (0, 0))
    assert field[1, 1] == pytest.approx(2.0)


def test_diagonal_wall_is_a_wall():
    dec = np.full((6, 6), E, dtype=np.int8)
    for i in range(6):
        dec[i, 5 - i] = OB  # cells touching only at their corners
    field = cost_to_go(cost_of(dec), (0, 0))
    assert np.isinf(field[5, 5])


def test_unknown_costs_more_and_an_empty_detour_wins_when_cheaper():
    # Straight from S to G through 5 unknown cells, or round through empty cells (2 rows up).
    dec = np.full((4, 11), OB, dtype=np.int8)
    dec[0, :] = U
    dec[1, 0] = dec[1, 10] = E
    dec[2, 0] = dec[2, 10] = E
    dec[3, :] = E
    start, goal = (0, 0), (0, 10)
    dec[start] = dec[goal] = E
    field = cost_to_go(cost_of(dec, unknown_cost=2.0), goal)
    path = descend(field, start)
    assert all(r >= 1 for r, _ in path[1:-1])  # the empty detour
    detour = field[start]
    assert detour == pytest.approx(16.0)  # 3 down, 10 across, 3 up (no corner cutting)
    # The straight row costs 1.5 + 8 x 2 + 1.5 = 19 (each step: the mean of its two cells).
    straight = dec.copy()
    straight[1:, :] = OB
    straight[start] = straight[goal] = E
    assert cost_to_go(cost_of(straight), goal)[start] == pytest.approx(19.0)
    # With unknown as cheap as empty, the straight row is shorter.
    field1 = cost_to_go(cost_of(dec, unknown_cost=1.0), goal)
    assert field1[start] == pytest.approx(10.0)
    assert all(r == 0 for r, _ in descend(field1, start))
    # And with a high unknown cost the detour is still what it was.
    assert cost_to_go(cost_of(dec, unknown_cost=5.0), goal)[start] == pytest.approx(detour)


def test_cost_to_go_rejects_bad_input():
    with pytest.raises(ValueError, match="goal_rc"):
        cost_to_go(np.ones((3, 3)), (3, 0))
    with pytest.raises(ValueError, match="NaN"):
        cost_to_go(np.array([[1.0, np.nan]]), (0, 0))
    with pytest.raises(ValueError, match="2-D"):
        cost_to_go(np.ones(3), (0, 0))


def test_nothing_compiles_at_import():
    code = ("import robosim.control.planner; from robosim.paths.wavefront import dijkstra; "
            "from robosim.paths.traversal import inflate_blocked; "
            "from robosim.control.planner_rays import ray_fall; "
            "print(sum(len(k.signatures) for k in (dijkstra, inflate_blocked, ray_fall)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


# --- the controller -----------------------------------------------------------------------------


def grid_with_walls(width_m: float, height_m: float, cell_m: float,
                    walls: list[tuple[tuple[float, float], tuple[float, float]]],
                    rest: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> EvidenceGrid:
    """A grid whose cells are ``rest`` (default: empty) except the cells the wall segments
    (metres) cross, which are obstacle cells."""
    nx, ny = round(width_m / cell_m), round(height_m / cell_m)
    m = np.empty((ny, nx, 3))
    m[...] = rest
    for (x0, y0), (x1, y1) in walls:
        n = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / (cell_m / 4)))
        t = np.linspace(0.0, 1.0, n + 1)
        cols = np.floor((x0 + t * (x1 - x0)) / cell_m).astype(int).clip(0, nx - 1)
        rows = np.floor((y0 + t * (y1 - y0)) / cell_m).astype(int).clip(0, ny - 1)
        m[rows, cols] = (0.0, 1.0, 0.0)
    return EvidenceGrid.from_masses(m, cell_size_m=cell_m)


def observe(grid: EvidenceGrid, x: float, y: float, heading: float,
            goal: tuple[float, float], t: float = 0.0) -> Observation:
    return Observation(
        x_m=x, y_m=y, heading_rad=heading, goal_xy=goal, goal_tolerance_m=0.4, grid=grid,
        ranges_m=np.full(16, math.inf), sonar_poses=pioneer.sonar_world_poses(x, y, heading),
        time_s=t, dt_s=0.1, max_speed_mps=0.5, max_turn_rate_radps=math.radians(90.0),
    )


#: A U open toward -x: arms along y = 2 and y = 6 from x = 3 to 9, closed end at x = 9.
U_WALLS = [((3.0, 6.0), (9.0, 6.0)), ((9.0, 6.0), (9.0, 2.0)), ((9.0, 2.0), (3.0, 2.0))]


@pytest.mark.parametrize("cell", [0.8, 0.4, 0.2])
def test_planner_leaves_a_u_trap_by_its_mouth(cell):
    grid = grid_with_walls(14.4, 8.0, cell, U_WALLS)
    # Inside the U near its closed end, facing it; the goal right behind it.
    obs = observe(grid, 7.6, 4.2, 0.0, (11.6, 4.2))
    planner = control.make("planner")
    cmd = planner(obs)
    assert not cmd.stuck
    assert planner.last_choice is not None
    assert math.cos(planner.last_choice) < -0.5  # out through the mouth (-x), not into the end
    # And a few steps on, still heading out.
    for _ in range(5):
        cmd = planner(dataclasses.replace(obs, time_s=obs.time_s + 0.1))
    assert math.cos(planner.last_choice) < -0.5
    assert cmd.omega_radps != 0.0  # turning round


def test_planner_heads_for_the_goal_in_the_open():
    grid = grid_with_walls(8.0, 8.0, 0.2, [])
    cases = (((7.0, 7.0), math.pi / 4), ((1.0, 4.0), math.pi), ((4.0, 1.0), -math.pi / 2))
    for goal, want in cases:
        planner = control.make("planner")
        planner(observe(grid, 4.0, 4.0, want, goal))
        assert math.cos(planner.last_choice - want) > math.cos(math.radians(25))


#: A closed room round (10, 4), its walls 2 m from its centre (beyond the goal's opening).
ROOM = [((8.0, 2.0), (12.0, 2.0)), ((12.0, 2.0), (12.0, 6.0)), ((12.0, 6.0), (8.0, 6.0)),
        ((8.0, 6.0), (8.0, 2.0))]


def test_planner_reports_stuck_after_stuck_after_s_and_not_before():
    # The goal walled off; the robot stands 1 m from the wall, at the cheapest breach.
    grid = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    planner = control.make("planner", {"stuck_after_s": 2.0})
    goal = (10.0, 4.0)
    for t in (5.0, 5.1, 6.0, 6.9):
        cmd = planner(observe(grid, 7.0, 4.0, 0.0, goal, t=t))
        assert not cmd.stuck, t
    cmd = planner(observe(grid, 7.0, 4.0, 0.0, goal, t=7.0))
    assert cmd.stuck
    assert cmd.reason == "goal unreachable on the evidence grid"
    assert (cmd.v_mps, cmd.omega_radps) == (0.0, 0.0)


def test_walled_off_goal_seen_from_afar_is_gone_to_before_giving_up():
    # 5 m from the room, the robot goes and looks rather than reporting stuck.
    grid = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    planner = control.make("planner", {"stuck_after_s": 2.0})
    for t in np.arange(0.0, 10.0, 0.5):
        cmd = planner(observe(grid, 3.0, 4.0, 0.0, (10.0, 4.0), t=float(t)))
        assert not cmd.stuck
    # The wall's cell straight ahead: its near edge at x = 8.2, within a tenth of a 0.4 m cell
    # (the breach is measured along the field's path, which need not be the straight line).
    assert planner.breach_m == pytest.approx(8.2 - 3.0, abs=0.04)
    assert math.cos(planner.last_choice) > 0.9
    assert cmd.v_mps > 0.0


def test_stuck_timer_restarts_when_the_goal_becomes_reachable():
    closed = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    door = grid_with_walls(14.4, 8.0, 0.4, ROOM[:3] + [((8.0, 6.0), (8.0, 4.8)),
                                                      ((8.0, 3.2), (8.0, 2.0))])
    planner = control.make("planner", {"stuck_after_s": 1.0})
    goal = (10.0, 4.0)
    assert not planner(observe(closed, 7.0, 4.0, 0.0, goal, t=0.0)).stuck
    assert not planner(observe(door, 7.0, 4.0, 0.0, goal, t=0.9)).stuck  # reachable: reset
    assert not planner(observe(closed, 7.0, 4.0, 0.0, goal, t=1.5)).stuck
    assert planner(observe(closed, 7.0, 4.0, 0.0, goal, t=2.5)).stuck


def test_robot_in_a_grown_obstacle_can_leave_it():
    # 0.1 m cells make the cells next to an obstacle cell impassable (the half-width's growth);
    # the robot stands in one, next to a wall's cells.
    grid = grid_with_walls(6.0, 6.0, 0.1, [((3.0, 0.5), (3.0, 5.5))])
    planner = control.make("planner")
    obs = observe(grid, 2.95, 3.0, 0.0, (1.0, 3.0))
    k = block_cells_for(pioneer.HALF_WIDTH_M, 0.1)
    assert k == 1
    cost = traversal_cost(grid.decisions(), inflate_cells=k, unknown_cost=2.0)
    assert np.isinf(cost[grid.cell_of(2.95, 3.0)])
    cmd = planner(obs)
    assert not cmd.stuck
    assert planner.inflate_used == k and not planner.last_resort
    assert math.cos(planner.last_choice - math.pi) > 0.7  # away from the wall, to the goal


def test_a_narrow_passage_is_tried_with_less_growth():
    # A door in a wall one free 0.1 m cell wide: closed by the half-width's growth (1 cell),
    # tried with none rather than given up.
    walls = [((3.0, 0.0), (3.0, 2.95)), ((3.0, 3.15), (3.0, 6.0))]
    grid = grid_with_walls(6.0, 6.0, 0.1, walls)
    planner = control.make("planner")
    cmd = planner(observe(grid, 1.0, 3.0, 0.0, (5.0, 3.0)))
    assert not cmd.stuck
    assert block_cells_for(planner.p.block_m, 0.1) == 1
    assert planner.inflate_used == 0 and not planner.last_resort
    assert math.cos(planner.last_choice) > 0.9


def test_goal_in_a_corner_with_obstacle_side_cells_is_reachable():
    # The paper's default goal: the centre of the upper-right 0.8 m cell, whose two side
    # neighbours hold the arena's border walls and are decided obstacles.
    m = np.zeros((15, 20, 3))
    m[..., 0] = 1.0
    for r, c in ((14, 18), (13, 19), (14, 17), (12, 19)):
        m[r, c] = (0.0, 1.0, 0.0)
    grid = EvidenceGrid.from_masses(m, cell_size_m=0.8)
    planner = control.make("planner")
    cmd = planner(observe(grid, 12.0, 9.0, 0.0, (15.6, 11.6)))
    assert not cmd.stuck
    assert planner.last_resort
    goal_dir = math.atan2(11.6 - 9.0, 15.6 - 12.0)
    assert math.cos(planner.last_choice - goal_dir) > 0.7


def test_field_is_recomputed_only_when_the_decisions_or_goal_change():
    grid = grid_with_walls(8.0, 8.0, 0.4, U_WALLS[:1])
    planner = control.make("planner")
    planner(observe(grid, 2.0, 2.0, 0.0, (7.0, 7.0)))
    n = planner.replans
    planner(observe(grid, 2.1, 2.05, 0.1, (7.0, 7.0), t=0.1))
    assert planner.replans == n
    planner(observe(grid, 2.1, 2.05, 0.1, (6.0, 7.0), t=0.2))  # another goal cell
    assert planner.replans == n + 1
    other = grid_with_walls(8.0, 8.0, 0.4, U_WALLS)
    planner(observe(other, 2.1, 2.05, 0.1, (6.0, 7.0), t=0.3))
    assert planner.replans == n + 2


def test_params_accept_every_steering_name_and_check_their_own():
    shared = {f.name: getattr(steering.SteeringParams(), f.name)
              for f in dataclasses.fields(steering.SteeringParams)}
    assert control.make("planner", shared).p.lookahead_m == shared["lookahead_m"]
    p = control.make("planner", {"unknown_cost": 3.0, "w_cost": 2.0, "inflate_m": 0.3,
                                 "stuck_after_s": 5.0}).p
    assert (p.unknown_cost, p.w_cost, p.inflate_m, p.stuck_after_s) == (3.0, 2.0, 0.3, 5.0)
    assert PlannerParams().inflate_m == pioneer.FOOTPRINT_RADIUS_M
    with pytest.raises(ValueError, match="unknown_cost"):
        control.make("planner", {"unknown_cost": 0.5})
    with pytest.raises(ValueError, match="stuck_after_s"):
        control.make("planner", {"stuck_after_s": -1.0})
    assert control.CONTROLLERS.get("planner") is Planner
    assert control.params_class("planner") is PlannerParams


def test_field_is_read_over_field_lookahead_not_lookahead():
    # Open ground, goal far to the east: following the field scores 1 whatever the look-ahead,
    # and the score depends on field_lookahead_m, not on the shared lookahead_m.
    grid = grid_with_walls(12.0, 4.0, 0.2, [])
    obs = observe(grid, 2.1, 2.1, 0.0, (11.1, 2.1))  # cell centres
    for look in (0.6, 1.0, 2.0):
        planner = control.make("planner", {"field_lookahead_m": look})
        prog = planner.progress(obs)
        east = int(np.argmin(np.abs(planner.dirs)))
        assert prog[east] == pytest.approx(1.0, abs=0.02)
        assert prog.argmax() == east
        assert prog[int(np.argmin(np.abs(planner.dirs - math.pi)))] < 0.0
    a = control.make("planner", {"lookahead_m": 1.0}).progress(obs)
    b = control.make("planner", {"lookahead_m": 5.0}).progress(obs)
    np.testing.assert_allclose(a, b)


def test_soft_field_rays_do_not_cross_walls():
    # Walled in (the goal unreachable) in a 5 m box, 0.5 m from its west wall, the goal east.
    # On the soft field a ray would cross a near wall for free and see the lower values outside
    # it (the way round the box); it must stop at the wall, and the robot head east, for the
    # cheapest breach. (Without the stop the robot turned 60 degrees, toward the north wall.)
    box = [((2.0, 1.5), (7.0, 1.5)), ((7.0, 1.5), (7.0, 6.5)), ((7.0, 6.5), (2.0, 6.5)),
           ((2.0, 6.5), (2.0, 1.5))]
    grid = grid_with_walls(14.4, 8.0, 0.2, box)
    obs = observe(grid, 2.5, 4.0, math.pi / 2, (12.0, 4.0))
    planner = control.make("planner")
    cmd = planner(obs)
    assert not cmd.stuck
    assert math.cos(planner.last_choice) > 0.9
    soft, _, _ = soft_field(obs=obs, robot_rc=grid.cell_of(2.5, 4.0), dec=planner._dec,
                            uninspected=planner.memory.uninspected(planner._dec),
                            unknown_cost=planner.p.unknown_cost)
    west = int(np.argmin(np.abs(planner.dirs - math.pi)))
    east = int(np.argmin(np.abs(planner.dirs)))
    free_rays = planner.progress(obs, soft)
    assert free_rays[west] > free_rays[east]  # the flaw the blocked cells remove
    stopped = planner.progress(obs, soft, grid.decisions() == evidence.OBSTACLE)
    assert stopped[east] > 0.0 > stopped[west]


def test_a_wall_seen_only_from_afar_is_passable_at_a_cost_until_seen_up_close():
    # A wall across the way, x = 5 m; the goal behind it. Its cells hit by echoes from 3.9 m
    # (arcs 1 m wide, which smear narrow passages shut) cost unconfirmed_cost: the goal is
    # reachable through them, and the robot goes to look. The arc of an echo from within
    # confirm_m confirms the cells it crosses: they are impassable again.
    grid = grid_with_walls(8.0, 4.0, 0.25, [((5.05, 0.0), (5.05, 4.0))])
    planner = control.make("planner")
    goal = (7.0, 2.0)
    ranges = np.full(16, math.inf)
    ranges[[3, 4]] = (5.0 - 1.0 - 0.166) / math.cos(math.radians(10.0))
    obs = dataclasses.replace(observe(grid, 1.0, 2.0, 0.0, goal), ranges_m=ranges)
    field = planner.field(obs)
    soft = planner.memory.unconfirmed(grid.decisions())
    ahead = grid.cell_of(5.1, 2.0)
    assert soft[ahead] and not soft[grid.cell_of(5.1, 3.9)]  # only where the arcs fell
    assert np.isfinite(field[grid.cell_of(1.0, 2.0)])
    assert not planner(obs).stuck
    assert math.cos(planner.last_choice) > 0.9  # toward the wall, to look
    # The same without any echo: a hand-made wall is a wall.
    assert np.isinf(control.make("planner").field(observe(grid, 1.0, 2.0, 0.0, goal))[
        grid.cell_of(1.0, 2.0)])
    # Up close (1.3 m) the arcs confirm the cells straight ahead.
    near = ranges.copy()
    near[[3, 4]] = (5.0 - 3.6 - 0.166) / math.cos(math.radians(10.0))
    planner.field(dataclasses.replace(observe(grid, 3.6, 2.0, 0.0, goal, t=1.0), ranges_m=near))
    assert not planner.memory.unconfirmed(grid.decisions())[ahead]
    cost = traversal_cost(grid.decisions(), inflate_cells=0, unknown_cost=2.0,
                               soft=planner.memory.unconfirmed(grid.decisions()), soft_cost=20.0)
    assert np.isinf(cost[ahead]) and cost[grid.cell_of(5.1, 1.0)] == 20.0


def test_cells_the_robot_stood_in_stay_open_behind_it():
    # A closed box; the robot drove in through its left wall at y = 3 m (the sonars smeared the
    # one-metre way in shut after it had passed: here the grid simply holds the wall there).
    grid = grid_with_walls(8.0, 6.0, 0.25, [((3.0, 1.0), (6.0, 1.0)), ((6.0, 1.0), (6.0, 5.0)),
                                            ((6.0, 5.0), (3.0, 5.0)), ((3.0, 5.0), (3.0, 1.0))])
    goal = (1.0, 3.0)
    inside = observe(grid, 4.5, 3.0, 0.0, goal)
    robot_rc = grid.cell_of(4.5, 3.0)
    fresh = control.make("planner")
    assert not np.isfinite(fresh.field(inside)[robot_rc])  # no way out on the grid alone
    planner = control.make("planner")
    for k, x in enumerate(np.arange(2.0, 4.5, 0.05)):
        planner(observe(grid, float(x), 3.0, 0.0, goal, t=0.1 * k))
    field = planner.field(dataclasses.replace(inside, time_s=3.0))
    assert np.isfinite(field[robot_rc])  # out the way it came
    cmd = planner(dataclasses.replace(inside, time_s=3.0))
    assert not cmd.stuck
    assert math.cos(planner.last_choice) < -0.9


def with_front_echo(obs: Observation, wall_x: float) -> Observation:
    """``obs`` with the two front sonars (±10°) reading the wall x = ``wall_x`` ahead."""
    ranges = np.full(16, math.inf)
    for i in (3, 4):
        sx, _, th = obs.sonar_poses[i]
        ranges[i] = (wall_x - sx) / math.cos(th)
    return dataclasses.replace(obs, ranges_m=ranges)


def test_an_echo_from_within_inspect_m_inspects_the_cells_on_its_arc():
    grid = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    goal = (10.0, 4.0)
    wall = grid.decisions() == evidence.OBSTACLE
    planner = control.make("planner")
    planner(with_front_echo(observe(grid, 6.75, 4.0, 0.0, goal), 8.0))  # echoes from 1.10 m
    arc = planner.memory.confirmed & wall
    assert arc.any()
    assert (planner.memory.uninspected(grid.decisions()) & arc).sum() == arc.sum()
    planner(with_front_echo(observe(grid, 7.0, 4.0, 0.0, goal, t=0.1), 8.0))  # from 0.85 m
    assert not (planner.memory.uninspected(grid.decisions()) & arc).any()


def test_no_stuck_clock_at_a_breach_seen_only_from_afar():
    # The goal walled off (unconfirmed cells impassable too); the robot 1.45 m from the wall's
    # cells, which an echo from 1.1 m (beyond inspect_m) marked: it must go and look first.
    grid = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    planner = Planner(stuck_after_s=2.0, unconfirmed_cost=math.inf)
    for t in np.arange(0.0, 5.0, 0.5):
        cmd = planner(with_front_echo(observe(grid, 6.75, 4.0, 0.0, (10.0, 4.0), t=float(t)),
                                      8.0))
        assert not cmd.stuck
        assert planner.breach_m <= 1.5 and not planner.breach_inspected
    assert math.cos(planner.last_choice) > 0.9 and cmd.v_mps > 0.0  # toward it


def test_cells_a_beam_reached_past_are_open_whatever_the_grid_says():
    # A wall of obstacle cells across the way at x = 3 m, the goal behind it: the hand-made wall
    # closes the goal off. The front sonars then read 4 m: their beams passed through the wall's
    # cells, which hold no wall, and the field goes through them.
    grid = grid_with_walls(8.0, 4.0, 0.25, [((3.1, 0.0), (3.1, 4.0))])
    goal = (6.0, 2.0)
    robot_rc = grid.cell_of(1.0, 2.0)
    blind = observe(grid, 1.0, 2.0, 0.0, goal)
    assert np.isinf(control.make("planner").field(blind)[robot_rc])
    ranges = np.full(16, math.inf)
    ranges[[3, 4]] = 4.0
    planner = control.make("planner")
    field = planner.field(dataclasses.replace(blind, ranges_m=ranges))
    assert np.isfinite(field[robot_rc])
    opened = planner.memory.carved & (grid.decisions() == evidence.OBSTACLE)
    assert opened.any() and (grid.cell_center(*np.nonzero(opened))[0] == 3.125).all()
    # Remembered: the next step, with no echo at all, the way stays open.
    field = planner.field(dataclasses.replace(blind, time_s=0.1))
    assert np.isfinite(field[robot_rc])


def test_a_wall_seen_up_close_stays_confirmed_when_its_cells_flip_empty():
    # Under DSmH a wall's coarse cells flip to empty for a step under grazing beams; losing the
    # confirmation then made the wall soft again, and the field sent the robot back into it.
    grid = grid_with_walls(14.4, 8.0, 0.4, ROOM)
    goal = (10.0, 4.0)
    wall = grid.decisions() == evidence.OBSTACLE
    planner = control.make("planner")
    planner(with_front_echo(observe(grid, 6.75, 4.0, 0.0, goal), 8.0))
    arc = planner.memory.confirmed & wall
    assert arc.any()
    m = grid.copy_masses()
    m[arc] = (1.0, 0.0, 0.0)
    flipped = EvidenceGrid.from_masses(m, cell_size_m=grid.cell_size_m)
    planner(observe(flipped, 6.75, 4.0, 0.0, goal, t=0.1))
    planner(observe(grid, 6.75, 4.0, 0.0, goal, t=0.2))
    assert not (planner.memory.unconfirmed(grid.decisions()) & arc).any()
    assert (planner.memory.confirmed & arc).sum() == arc.sum()


def test_braking_profile_near_an_echo_ahead_and_the_linear_ramp_kept_for_reactive():
    grid = grid_with_walls(8.0, 4.0, 0.25, [])
    front, cl = pioneer.FRONT_M, 0.12

    def v_at(params, gap_m):  # gap: from the robot's front to the echo, less the clearance
        obs = dataclasses.replace(observe(grid, 1.0, 2.0, 0.0, (7.5, 2.0)),
                                  echo_points=np.array([[1.0 + front + cl + gap_m, 2.0]]))
        return steering.drive_toward(obs, 0.0, params).v_mps

    braking = PlannerParams()
    assert braking.brake_mps2 == 0.5 and steering.SteeringParams().brake_mps2 == 0.0
    for gap in (0.06, 0.1, 0.2, 0.3):
        want = min(0.5, math.sqrt(2 * 0.5 * (gap - 0.5 * 0.1)))
        assert v_at(braking, gap) == pytest.approx(want)
        assert v_at(steering.SteeringParams(), gap) == pytest.approx(0.5 * gap / 1.0)
    assert v_at(braking, 0.04) == 0.0 and v_at(braking, 1.0) == 0.5

    # Driven by it at top speed toward a wall, with the drive's own acceleration limit
    # (1 m/s²) and one step's delay, the front stops short of the clearance, not far short.
    wall_x, x, v = 5.0, 1.0, 0.5
    for _ in range(100):
        obs = dataclasses.replace(observe(grid, x, 2.0, 0.0, (7.5, 2.0)),
                                  echo_points=np.array([[wall_x, 2.0]]))
        x += v * 0.1
        v += float(np.clip(steering.drive_toward(obs, 0.0, braking).v_mps - v, -0.1, 0.1))
    assert wall_x - cl - 0.06 < x + front <= wall_x - cl  # within one step's travel of it


def test_an_echo_from_a_wall_on_a_cell_boundary_confirms_the_wall_cell():
    # A grid map's walls lie on cell boundaries: the arc at the echo's range falls in the free
    # cell in front of the wall; the wall's own cell, just beyond the range, is the one to
    # confirm (else it stays soft, and the field runs through the wall's unseen inside).
    grid = grid_with_walls(8.0, 4.0, 0.25, [((5.1, 0.0), (5.1, 4.0))])  # cells x 5.0-5.25
    planner = control.make("planner")
    obs = observe(grid, 3.5, 2.0, 0.0, (7.0, 2.0))
    ranges = np.full(16, math.inf)
    for i in (3, 4):  # the ±10° sonars: the nearest echo comes along the fan's inner edge
        sx, _, th = obs.sonar_poses[i]
        ranges[i] = (5.0 - sx) / math.cos(abs(th) - math.radians(7.5))
    planner(dataclasses.replace(obs, ranges_m=ranges))
    wall_cell, in_front = grid.cell_of(5.1, 2.0), grid.cell_of(4.9, 2.0)
    assert planner.memory.confirmed[wall_cell]
    assert not planner.memory.confirmed[in_front]
    assert not planner.memory.unconfirmed(grid.decisions())[wall_cell]



def _door(gap_m: float, wall_x: float = 1.45) -> tuple[EvidenceGrid, np.ndarray]:
    """A wall across x = ``wall_x`` with a door of ``gap_m`` centred on y = 2, on 0.2 m cells
    (its cells leave two free cells, 1.8-2.2 m, whatever the gap), and the echo points its
    jambs leave in the memory (every 2 cm along the wall)."""
    h = gap_m / 2.0
    grid = grid_with_walls(4.0, 4.0, 0.2, [((wall_x, 0.0), (wall_x, 1.7)),
                                          ((wall_x, 2.3), (wall_x, 4.0))])
    ys = np.arange(0.0, 4.0 + 1e-9, 0.02)
    ys = ys[np.abs(ys - 2.0) >= h - 1e-9]
    return grid, np.stack([np.full(len(ys), wall_x), ys], axis=1)


def test_a_door_the_echoes_narrow_is_squeezed_through_only_down_the_field():
    # The UoA lab's door: its jambs' echoes left 0.60 m, less than the body (0.38 m) and the
    # clearance (2 x 0.12 m); every direction keeping the clearance led away, the robot spun.
    def planned(gap_m: float, params: dict | None = None,
                steps: int = 11) -> tuple[Planner, float]:
        # The same observation for ``steps`` steps of 0.1 s: the robot held before the door.
        grid, echoes = _door(gap_m)
        obs = dataclasses.replace(observe(grid, 1.2, 2.0, 0.0, (3.5, 2.0)), echo_points=echoes)
        planner = control.make("planner", params)
        for k in range(steps):
            v = planner(dataclasses.replace(obs, time_s=0.1 * k)).v_mps
        return planner, v

    # Not at once: a corner is turned within squeeze_after_s (1 s) ...
    planner, v = planned(0.60, steps=10)
    assert not planner.squeezed and v == 0.0
    # ... but once the clearance has blocked every way down the field for that long.
    planner, v = planned(0.60)
    assert planner.squeezed and abs(planner.last_choice) <= math.radians(10.0)  # through it
    assert v > 0.0  # and drives, with the squeezed clearance
    # With no squeeze (squeeze_m = clearance_m) the choice is the unsqueezed one: away from the
    # door.
    planner, v = planned(0.60, {"squeeze_m": 0.12})
    assert not planner.squeezed and v == 0.0
    assert planner.last_choice is None or math.cos(planner.last_choice) < 0.5
    # Through a door too narrow even for the squeeze (0.38 + 2 x 0.04 m) it does not head.
    planner, v = planned(0.44)
    assert planner.last_choice is None or abs(planner.last_choice) > math.radians(25.0)
    assert v == 0.0
    # Where a direction keeping the clearance goes down the field, nothing changes.
    planner, v = planned(0.66)
    assert not planner.squeezed and abs(planner.last_choice) <= math.radians(10.0) and v > 0.0
