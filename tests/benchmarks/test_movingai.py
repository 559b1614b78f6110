"""``--min-backtrack``: how far a Moving AI problem's optimal path backs away from the goal, and
the deep maze problems picked out of the published scenario file by it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from robosim.benchmarks.movingai import backtrack_cells, keep_backtracking, optimal_path
from robosim.world.maps import read_map, read_scen
from tests._cli import robosim


def grid(rows: list[str]) -> np.ndarray:
    """A map from rows of ``.`` (free) and ``@`` (blocked): ``(rows, cols)`` bool."""
    return np.array([[ch == "@" for ch in row] for row in rows])



def test_a_straight_corridor_never_backs_away() -> None:
    corridor = grid(["@@@@@@@",
                     ".......",
                     "@@@@@@@"])
    assert backtrack_cells(corridor, (1, 0), (1, 6)) == 0.0
    np.testing.assert_array_equal(optimal_path(corridor, (1, 0), (1, 6)),
                                  [(1, c) for c in range(7)])
    assert backtrack_cells(corridor, (1, 3), (1, 3)) == 0.0  # already there


def test_an_open_field_never_backs_away() -> None:
    assert backtrack_cells(np.zeros((9, 9), dtype=bool), (8, 0), (0, 5)) == 0.0


#: A U-trap open away from the goal: the start S = (2, 0) sits in a pocket whose bottom wall
#: (3, 0) is all that lies between it and the goal G = (4, 0), 2 cells away. The only way out is
#: up the pocket to (0, 0), 4 cells from G, along row 0 round the two-cell-thick wall to (0, 3),
#: 5 cells from G (3-4-5), then down column 3 and back along row 4 (12 side steps; no diagonal
#: is open, each would cut a corner of the wall). The distance first falls below 2 at (4, 2),
#: after the path is past its farthest point, so the trap's depth is 5 - 2 = 3 cells.
U_TRAP = ["....",
          ".@@.",
          ".@@.",
          "@@@.",
          "...."]


def test_a_u_trap_backs_away_by_its_depth() -> None:
    occ = grid(U_TRAP)
    path = optimal_path(occ, (2, 0), (4, 0))
    np.testing.assert_array_equal(path, [(2, 0), (1, 0), (0, 0), (0, 1), (0, 2), (0, 3), (1, 3),
                                         (2, 3), (3, 3), (4, 3), (4, 2), (4, 1), (4, 0)])
    assert backtrack_cells(occ, (2, 0), (4, 0)) == pytest.approx(3.0, abs=1e-12)
    # Turned round, the same ring: from (4, 0), 2 cells from (2, 0), along row 4 to (4, 3), up
    # column 3 and back along row 0; its farthest cells, (4, 3) and (0, 3), are sqrt 13 away, and
    # it first comes nearer than 2 at (1, 0), the last step.
    back = backtrack_cells(occ, (4, 0), (2, 0))
    assert back == pytest.approx(math.sqrt(13.0) - 2.0, abs=1e-12)


def test_ties_go_to_the_diagonal() -> None:
    # From (0, 0) to (2, 1) on an open field both (1, 1) and (1, 0) start a shortest path
    # (1 + sqrt 2); the steepest descent takes the diagonal, which falls sqrt 2 rather than 1.
    np.testing.assert_array_equal(optimal_path(np.zeros((3, 3), dtype=bool), (0, 0), (2, 1)),
                                  [(0, 0), (1, 1), (2, 1)])


def test_bad_cells_are_refused() -> None:
    occ = grid(U_TRAP)
    with pytest.raises(ValueError, match="start cell .* is blocked"):
        backtrack_cells(occ, (1, 1), (4, 0))
    with pytest.raises(ValueError, match="goal cell .* lies off"):
        backtrack_cells(occ, (2, 0), (5, 0))
    walled = grid([".@.",
                   ".@."])
    with pytest.raises(ValueError, match="no path"):
        backtrack_cells(walled, (0, 0), (0, 2))


@pytest.mark.parametrize("value", ["-1", "-0.5", "nan", "inf", "eight"])
def test_bad_min_backtrack_exits_2(value: str, tmp_path: Path) -> None:
    p = robosim("bench", "movingai", str(tmp_path / "m.map"), str(tmp_path / "s.scen"),
                "--min-backtrack", value)
    assert p.returncode == 2 and "--min-backtrack" in p.stderr and "Traceback" not in p.stderr


def _deep_files(root: Path) -> tuple[Path, Path, Path]:
    mai = root / "movingai"
    return (mai / "maps" / "maze-32-32-4.map", mai / "scen" / "maze-32-32-4-random-1.scen",
            mai / "scen" / "maze-32-32-4-deep.scen")


def test_filtering_random_1_at_8_gives_the_deep_file(shared_datasets: Path) -> None:
    map_path, random_1, deep = _deep_files(shared_datasets)
    occ = read_map(map_path)
    kept = keep_backtracking(occ, read_scen(random_1), 8.0, scen=random_1, map_path=map_path)
    want = read_scen(deep)
    assert len(kept) == len(want) == 90

    def key(p):
        return (p.start_col, p.start_row, p.goal_col, p.goal_row, p.optimal_length)

    assert [key(p) for p in kept] == [key(p) for p in want]  # the same problems, in order
    # With a limit the filter stops at the limit-th problem kept: the same first ones.
    first = keep_backtracking(occ, read_scen(random_1), 8.0, scen=random_1, map_path=map_path,
                              limit=3)
    assert first == kept[:3]


def test_bench_on_filtered_random_1_equals_the_deep_file(shared_datasets: Path) -> None:
    map_path, random_1, deep = _deep_files(shared_datasets)
    a = robosim("bench", "movingai", str(map_path), str(random_1), "--min-backtrack", "8",
                "--limit", "1", "--json")
    b = robosim("bench", "movingai", str(map_path), str(deep), "--limit", "1", "--json")
    assert a.returncode == 0, a.stderr
    assert b.returncode == 0, b.stderr
    ra, rb = json.loads(a.stdout), json.loads(b.stdout)
    assert len(ra) == len(rb) == 2
    times = {"runtime_ms", "mean_runtime_ms"}
    for x, y in zip(ra[:1], rb[:1], strict=True):  # problem 0 of either, every key
        assert {k: v for k, v in x.items() if k not in times} == \
            {k: v for k, v in y.items() if k not in times}
    # The summaries differ only in the file they name and the filter they record.
    differ = times | {"scen", "min_backtrack_cells"}
    assert {k: v for k, v in ra[1].items() if k not in differ} == \
        {k: v for k, v in rb[1].items() if k not in differ}
    assert ra[1]["min_backtrack_cells"] == 8.0 and rb[1]["min_backtrack_cells"] is None
