"""The path down a cost-to-go field (robosim.paths.descent)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.paths.base import SQRT2
from robosim.paths.descent import descend
from robosim.paths.wavefront import cost_to_go


def _costs(seed: int, shape=(30, 40)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = 1.0 + 3.0 * rng.random(shape)
    c[rng.random(shape) < 0.2] = np.inf  # walls
    return c


def _length(path: np.ndarray, cost: np.ndarray) -> float:
    total = 0.0
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:], strict=True):
        dr, dc = abs(r1 - r0), abs(c1 - c0)
        assert max(dr, dc) == 1  # neighbours
        if dr and dc:  # no corner cutting
            assert cost[r0, c1] < np.inf and cost[r1, c0] < np.inf
        total += 0.5 * (cost[r0, c0] + cost[r1, c1]) * (SQRT2 if dr and dc else 1.0)
    return total


@pytest.mark.parametrize("seed", range(5))
def test_descent_is_a_cheapest_path_to_the_goal(seed):
    cost = _costs(seed)
    goal = (15, 20)
    cost[goal] = 1.0
    field = cost_to_go(cost, goal)
    starts = np.argwhere(np.isfinite(field) & (field > 10))
    assert len(starts) > 20
    for r, c in starts[:: max(1, len(starts) // 20)]:
        path = descend(field, cost, start_rc=(int(r), int(c)))
        assert tuple(path[0]) == (r, c) and tuple(path[-1]) == goal
        assert math.isclose(_length(path, cost), field[r, c], rel_tol=1e-12)
        assert np.all(np.diff(field[path[:, 0], path[:, 1]]) < 0)  # always down


def test_no_path_from_an_unreachable_or_unsettled_start():
    cost = np.ones((5, 5))
    cost[:, 2] = np.inf
    field = cost_to_go(cost, (0, 0))
    assert descend(field, cost, start_rc=(4, 4)).shape == (0, 2)  # walled off
    assert descend(field, cost, start_rc=(4, 1), below=field[4, 1]).shape == (0, 2)
    assert len(descend(field, cost, start_rc=(4, 1), below=field[4, 1] + 1e-9)) == 5


def test_bad_arguments_refused():
    with pytest.raises(ValueError, match="one"):
        descend(np.zeros((3, 3)), np.ones((3, 4)), start_rc=(0, 0))
    with pytest.raises(ValueError, match="outside"):
        descend(np.zeros((3, 3)), np.ones((3, 3)), start_rc=(3, 0))
