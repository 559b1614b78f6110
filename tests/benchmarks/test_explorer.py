"""The idealised explorer: the yardstick for robots that know nothing of the map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.benchmarks.explorer import explorer_length, visible_offsets
from robosim.paths.wavefront import cost_to_go


def optimal(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    return float(cost_to_go(np.where(blocked, np.inf, 1.0), goal)[start])


def parse(rows: list[str]) -> np.ndarray:
    return np.array([[ch == "@" for ch in row] for row in rows])


def test_open_map_is_driven_straight():
    blocked = np.zeros((10, 12), dtype=bool)
    # 9 columns and 4 rows apart: 4 diagonal steps and 5 side steps.
    length = explorer_length(blocked, (2, 1), (6, 10), range_cells=3.0)
    assert length == pytest.approx(4 * math.sqrt(2) + 5)


#: A U open to the left, the goal straight behind its closed end. Worked by hand: the optimum
#: goes round the U's lower arm (row 6), from (3, 2) down to row 6 and along it.
U_MAP = parse([
    "..........",
    "...@@@@...",
    "......@...",
    "......@...",
    "......@...",
    "...@@@@...",
    "..........",
])


def test_short_sight_walks_into_the_u_and_pays_for_it():
    start, goal = (3, 1), (3, 8)
    best = optimal(U_MAP, start, goal)
    lengths = [explorer_length(U_MAP, start, goal, range_cells=r) for r in (1.5, 2.0, 3.0)]
    # Seeing its neighbours only, it walks to the closed end, 4 side steps from the start, and
    # out again before going round.
    assert lengths[0] >= best + 8.0
    # Farther sight shows the closed end sooner: never longer, and never shorter than the optimum.
    assert lengths[0] > lengths[1] > lengths[2] >= best


def test_never_shorter_than_the_optimum_on_random_maps():
    rng = np.random.default_rng(3)
    for _ in range(20):
        blocked = rng.random((12, 12)) < 0.25
        free = np.argwhere(~blocked)
        s, g = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
        best = optimal(blocked, s, g)
        got = explorer_length(blocked, s, g, range_cells=3.0)
        if math.isinf(best):
            assert math.isinf(got)
        else:
            assert got >= best - 1e-9


def test_walled_off_goal_is_inf():
    blocked = parse([".....", ".@@@.", ".@.@.", ".@@@.", "....."])
    assert math.isinf(explorer_length(blocked, (0, 0), (2, 2), range_cells=2.0))


def test_bad_arguments():
    blocked = np.zeros((4, 4), dtype=bool)
    blocked[1, 1] = True
    with pytest.raises(ValueError, match="start_rc"):
        explorer_length(blocked, (1, 1), (3, 3), range_cells=2.0)
    with pytest.raises(ValueError, match="goal_rc"):
        explorer_length(blocked, (0, 0), (4, 0), range_cells=2.0)
    with pytest.raises(ValueError, match="range_cells"):
        explorer_length(blocked, (0, 0), (3, 3), range_cells=-1.0)
    with pytest.raises(ValueError, match="2-D"):
        explorer_length(np.zeros(4, dtype=bool), (0, 0), (3, 3), range_cells=2.0)


def test_line_of_sight_cells():
    targets, between, has = visible_offsets(2.0)
    rows = {tuple(t): {tuple(b) for b, h in zip(between[i], has[i], strict=True) if h}
            for i, t in enumerate(targets.tolist())}
    assert (2, 2) not in rows and (2, 0) in rows and (0, 0) in rows  # the disc of radius 2
    assert rows[(0, 2)] == {(0, 1)}
    assert rows[(1, 0)] == set()  # a neighbour: nothing between
    assert rows[(1, 1)] == set()
