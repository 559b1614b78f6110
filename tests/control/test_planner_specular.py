"""The planner's ``specular_guard``: off by default; with it a cell a close echo confirmed is
neither carved by a far beam through it nor left carved, and it is planned as an obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.control.base import Observation
from robosim.control.planner import Planner
from robosim.control.planner_memory import CellMemory
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN
from robosim.evidence.grid import EvidenceGrid

#: One sonar at (1, 5) looking along +x; the cell its close echo at 1 m confirms lies at
#: x = 2.0-2.2 (the arc 5 cm beyond the range), y = 5.0-5.2 (the beam's axis).
SONAR = (1.0, 5.1, 0.0)
WALL_RC = (25, 10)


def _obs(grid: EvidenceGrid, range_m: float, time_s: float) -> Observation:
    return Observation(x_m=0.5, y_m=5.1, heading_rad=0.0, goal_xy=(9.0, 5.1),
                       goal_tolerance_m=0.3, grid=grid, ranges_m=np.array([range_m]),
                       sonar_poses=np.array([SONAR]), time_s=time_s, dt_s=0.1,
                       max_speed_mps=0.5, max_turn_rate_radps=math.pi / 2)


def _run(guard: bool, ranges_m: list[float]) -> tuple[CellMemory, np.ndarray, np.ndarray]:
    """The memory after one reading per step (``ranges_m``), on decisions all unknown (the
    grid's own say is left out: only the memory's)."""
    grid = EvidenceGrid(width_m=10.0, height_m=10.0, cell_size_m=0.2)
    raw = np.full(grid.shape, UNKNOWN, dtype=np.int8)
    mem = CellMemory(confirm_m=2.0, inspect_m=1.0, echo_block_m=0.0, specular_guard=guard)
    for k, r in enumerate(ranges_m):
        dec, plan, _, _ = mem.step(_obs(grid, r, 0.1 * k), raw, None, None)
    return mem, dec, plan


def test_the_guard_is_off_by_default() -> None:
    assert Planner().memory.specular_guard is False
    assert Planner(specular_guard=True).memory.specular_guard is True


@pytest.mark.parametrize("value", [1, 0.5])
def test_a_guard_that_is_not_a_boolean_is_refused_by_name(value) -> None:
    with pytest.raises(ValueError, match="controller.params.specular_guard"):
        Planner(specular_guard=value)


def test_a_long_reading_does_not_carve_a_confirmed_cell_with_the_guard() -> None:
    # A close echo (1 m) confirms the wall's cell; then the same sonar reads 4 m (a specular
    # bounce): its sector covers the cell.
    mem, dec, plan = _run(False, [1.0, 4.0])
    assert mem.carved[WALL_RC] and dec[WALL_RC] == EMPTY and plan[WALL_RC] == EMPTY
    mem, dec, plan = _run(True, [1.0, 4.0])
    assert mem.confirmed[WALL_RC] and not mem.carved[WALL_RC]
    assert plan[WALL_RC] == OBSTACLE and dec[WALL_RC] == UNKNOWN
    assert mem.carved[WALL_RC[0], WALL_RC[1] + 5]  # the beam's other cells still are


def test_a_confirmed_cell_is_carved_no_more_with_the_guard() -> None:
    # The long reading first carves the wall's cell, the close echo then confirms it.
    mem, _, plan = _run(False, [4.0, 1.0, 1.0])
    assert mem.carved[WALL_RC] and plan[WALL_RC] == EMPTY
    mem, _, plan = _run(True, [4.0, 1.0, 1.0])
    assert not mem.carved[WALL_RC] and plan[WALL_RC] == OBSTACLE


def test_the_guard_spares_a_cell_the_grid_decides_an_obstacle() -> None:
    grid = EvidenceGrid(width_m=10.0, height_m=10.0, cell_size_m=0.2)
    raw = np.full(grid.shape, UNKNOWN, dtype=np.int8)
    raw[WALL_RC] = OBSTACLE
    for guard in (False, True):
        mem = CellMemory(confirm_m=2.0, inspect_m=1.0, echo_block_m=0.0, specular_guard=guard)
        mem.step(_obs(grid, 4.0, 0.0), raw, None, None)
        assert mem.carved[WALL_RC] is np.bool_(not guard)


def _world(params: dict) -> dict:
    return {"name": "guard", "arena": {"width": 5, "height": 5}, "start": {"x": 1, "y": 1},
            "goal": {"x": 4, "y": 4}, "controller": {"type": "planner", "params": params}}


def test_the_world_file_takes_the_guard_as_a_boolean_only() -> None:
    from robosim.errors import WorldError
    from robosim.world.loading import world_from_dict

    assert world_from_dict(_world({"specular_guard": True})).controller.params == {
        "specular_guard": True}
    with pytest.raises(WorldError, match="controller.params.specular_guard: expected true or"):
        world_from_dict(_world({"specular_guard": 2}))
