"""``robosim bench movingai MAP SCEN``: Moving AI grid problems as robosim worlds.

Each problem of the scenario file becomes a world: the map's blocked cells as wall outlines
(``cell_size_m`` metres per map cell), the start at its cell's centre heading straight at the
goal, the goal at its cell's centre, a time limit from the times of the optimal path and of an
idealised explorer's (see :data:`TIME_FACTOR`). The robot knows nothing of the map: it senses it
with its sonars, like any world. The result of each problem sits beside the scenario's
optimal length (8-connected, scaled to metres), and beside the path of an idealised explorer
(:mod:`robosim.benchmarks.explorer`: perfect all-round sight out to the sonars' maximum range,
perfect control, the free-space assumption), which knows nothing of the map either: the optimum
is the path of one who knows it all, and on the deep problems no explorer drives it.

``--min-backtrack CELLS`` keeps only the problems whose optimal path backs away from the goal by
``CELLS`` or more (:func:`backtrack_cells`): at 8 on ``maze-32-32-4-random-1.scen``, the 90 deep
problems, in the file's order and numbered 0-89 as in a file that holds just them.

The command runs as a sweep (:mod:`robosim.experiments.bench`): this module says which worlds
and how they are printed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from robosim import pioneer
from robosim.benchmarks.explorer import explorer_length
from robosim.errors import MapError
from robosim.paths.wavefront import cost_to_go
from robosim.sim.base import OUTCOMES
from robosim.world.maps import MovingAIProblem, cell_center_world, read_map, read_scen

#: Grid cells per map cell: a one-cell corridor is four grid cells wide, so that walls on both
#: sides and the robot's inflated footprint still leave free cells between them.
GRID_CELLS_PER_MAP_CELL = 4
#: The time limit: four times the time to drive the optimal path at top speed, or twice the time to
#: drive the idealised explorer's path (:mod:`~robosim.benchmarks.explorer`) where that is longer,
#: plus a minute. The robot knows nothing of the map, and the optimal path is the path of one who
#: knows it all: on a maze's deep problems even a perfect explorer must first try the dead ends that
#: lead toward the goal, and a robot slows for every turn. Twice the optimal time timed such runs
#: out while they were still making progress; on problem 17 of the deep mazes the idealised
#: explorer's own path is 3.46 times the optimum, so four times the optimal time left a robot that
#: slows in turns no chance even on the explorer's path. The limit only ends a run; the path ratios
#: over successes are still reported, so a run that wanders does not pass as a good one.
TIME_FACTOR, EXPLORER_TIME_FACTOR, TIME_EXTRA_S = 4.0, 2.0, 60.0

#: The eight steps (rows, cols) of the optimal path, in the order that settles the ties
#: :func:`optimal_path` leaves: east, west, south, north (row 0 at the top), then the diagonals.
_STEPS = ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def optimal_path(blocked: np.ndarray, start_rc: tuple[int, int],
                 goal_rc: tuple[int, int]) -> np.ndarray:
    """The optimal path from ``start_rc`` to ``goal_rc`` (cells, (row, col)) on ``blocked
    (rows, cols)`` (True = blocked), as ``(n, 2)`` int (row, col) cells, start and goal included.

    Shortest as Moving AI defines it: 8-connected, a side step 1 cell, a diagonal sqrt 2, no
    diagonal past a blocked cell (both cells beside it free). The path is the steepest descent of
    the goal's cost-to-go field (:func:`robosim.paths.wavefront.cost_to_go`): from each cell, the
    step to the neighbour of lowest cost-to-go among those on a shortest path. Where a diagonal
    and a side step are both optimal, that is the diagonal (it falls sqrt 2, the side step 1);
    neighbours whose cost-to-go is equal (to 1e-9 relative) go by the order of :data:`_STEPS`.
    Raises ``ValueError`` when a cell lies off the map or is blocked, or the goal cannot be
    reached."""
    occ = np.asarray(blocked, dtype=bool)
    if occ.ndim != 2:
        raise ValueError(f"blocked: expected a 2-D map, got shape {occ.shape}")
    ny, nx = occ.shape
    (sr, sc), (gr, gc) = ((int(a), int(b)) for a, b in (start_rc, goal_rc))
    for what, r, c in (("start", sr, sc), ("goal", gr, gc)):
        if not (0 <= r < ny and 0 <= c < nx):
            raise ValueError(f"{what} cell (row {r}, col {c}) lies off the {nx}x{ny} map")
        if occ[r, c]:
            raise ValueError(f"{what} cell (row {r}, col {c}) is blocked")
    field = cost_to_go(np.where(occ, np.inf, 1.0), (gr, gc))
    if not math.isfinite(field[sr, sc]):
        raise ValueError(f"no path from (row {sr}, col {sc}) to the goal (row {gr}, col {gc})")
    path = [(sr, sc)]
    r, c = sr, sc
    while (r, c) != (gr, gc):
        here = float(field[r, c])
        tol = 1e-9 * max(1.0, here)
        best: tuple[int, int] | None = None
        best_v = math.inf
        for dr, dc in _STEPS:
            rr, cc = r + dr, c + dc
            if not (0 <= rr < ny and 0 <= cc < nx) or occ[rr, cc]:
                continue
            if dr and dc and (occ[r, cc] or occ[rr, c]):
                continue  # no corner cutting
            v = float(field[rr, cc])
            if abs(v + (math.sqrt(2.0) if dr and dc else 1.0) - here) > tol:
                continue  # not on a shortest path
            if v < best_v - tol:
                best, best_v = (rr, cc), v
        if best is None or len(path) > occ.size:  # pragma: no cover - a broken field
            raise ValueError(f"no descent from (row {r}, col {c}) in the cost-to-go field")
        r, c = best
        path.append(best)
    return np.array(path, dtype=np.int64)


def backtrack_cells(blocked: np.ndarray, start_rc: tuple[int, int],
                    goal_rc: tuple[int, int]) -> float:
    """How far (cells) the optimal path from ``start_rc`` to ``goal_rc`` ((row, col) cells of
    ``blocked (rows, cols)``, True = blocked) backs away from the goal: the largest rise, along
    the path of :func:`optimal_path`, of the straight-line distance from a cell's centre to the
    goal's above the smallest distance reached so far (start included). 0 when the distance
    never grows (a straight corridor, an open field); a U-trap's depth when the path must leave
    the trap's bottom to go round its wall. Raises ``ValueError`` as :func:`optimal_path` does.

    The ties of :func:`optimal_path` matter: on ``maze-32-32-4-random-1.scen``, 10 of the 395
    problems cross 8 cells or not depending on which shortest path is taken; the diagonal-first
    descent gives exactly the 90 problems of ``maze-32-32-4-deep.scen``."""
    path = optimal_path(blocked, start_rc, goal_rc)
    d = np.hypot(path[:, 0] - int(goal_rc[0]), path[:, 1] - int(goal_rc[1]))
    return float(np.max(d - np.minimum.accumulate(d)))


def _check_size(prob: MovingAIProblem, k: int, occ: np.ndarray, scen: Path,
                map_path: Path) -> None:
    """``MapError`` unless problem ``k`` of ``scen`` is made for a map of ``occ``'s size."""
    h, w = occ.shape
    if (prob.width, prob.height) != (w, h):
        raise MapError(f"{scen}: problem {k}: made for a {prob.width}x{prob.height} map, "
                       f"but {map_path} is {w}x{h}")


def _check_cells(prob: MovingAIProblem, k: int, occ: np.ndarray, scen: Path,
                 map_path: Path) -> None:
    """``MapError`` unless problem ``k``'s start and goal are distinct free cells of ``occ``."""
    h, w = occ.shape
    for what, c, r in (("start", prob.start_col, prob.start_row),
                       ("goal", prob.goal_col, prob.goal_row)):
        if not (0 <= r < h and 0 <= c < w):
            raise MapError(f"{scen}: problem {k}: the {what} cell ({c}, {r}) lies off the "
                           f"{w}x{h} map {map_path}")
        if occ[r, c]:
            raise MapError(f"{scen}: problem {k}: the {what} cell ({c}, {r}) is blocked in "
                           f"{map_path}")
    if (prob.start_col, prob.start_row) == (prob.goal_col, prob.goal_row):
        raise MapError(f"{scen}: problem {k}: the start is the goal ({prob.start_col}, "
                       f"{prob.start_row})")


def keep_backtracking(occ: np.ndarray, problems: list[MovingAIProblem], min_cells: float, *,
                      scen: Path, map_path: Path,
                      limit: int | None = None) -> list[MovingAIProblem]:
    """The problems of ``scen`` (in their order) whose optimal path on ``occ`` (the map
    ``map_path``) backs away from the goal by ``min_cells`` cells or more
    (:func:`backtrack_cells`), at most ``limit`` of them (the rest of the file is not looked at).
    ``MapError`` naming problem ``k`` (its index in the file) when it is made for another map
    size or has no path."""
    kept: list[MovingAIProblem] = []
    for k, prob in enumerate(problems):
        if limit is not None and len(kept) >= limit:
            break
        _check_size(prob, k, occ, scen, map_path)
        try:
            back = backtrack_cells(occ, (prob.start_row, prob.start_col),
                                   (prob.goal_row, prob.goal_col))
        except ValueError as exc:
            raise MapError(f"{scen}: problem {k}: {exc} on {map_path}") from None
        if back >= min_cells:
            kept.append(prob)
    return kept


def problem_world(map_path: Path, prob: MovingAIProblem, index: int, *, height: int, width: int,
                  cell_size_m: float, controller: str, seed: int, max_speed_mps: float = 0.5,
                  explorer_m: float | None = None) -> dict[str, Any]:
    """A world dict for one problem (the world-file schema); ``explorer_m``, the idealised
    explorer's path (metres), raises the time limit where it is long (see :data:`TIME_FACTOR`)."""
    sx, sy = cell_center_world(prob.start_row, prob.start_col, height=height,
                               cell_size_m=cell_size_m)
    gx, gy = cell_center_world(prob.goal_row, prob.goal_col, height=height,
                               cell_size_m=cell_size_m)
    optimal_m = prob.optimal_length * cell_size_m
    drive_m = TIME_FACTOR * optimal_m
    if explorer_m is not None and math.isfinite(explorer_m):
        drive_m = max(drive_m, EXPLORER_TIME_FACTOR * explorer_m)
    return {
        "name": f"{map_path.stem} problem {index}",
        "arena": {"width": width * cell_size_m, "height": height * cell_size_m},
        "start": {"x": sx, "y": sy, "heading": math.degrees(math.atan2(gy - sy, gx - sx))},
        "goal": {"x": gx, "y": gy},
        "map": {"file": str(map_path.resolve()), "format": "movingai", "cell_size": cell_size_m},
        "seed": seed,
        "robot": {"max_speed": max_speed_mps},
        "grid": {"cell_size": cell_size_m / GRID_CELLS_PER_MAP_CELL},
        "controller": {"type": controller},
        "limits": {
            "max_time": round(drive_m / max_speed_mps + TIME_EXTRA_S, 1),
            "goal_tolerance": min(0.4, cell_size_m / 2),
        },
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Totals over the problems: success and collision rates, mean path ratio over successes."""
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    ratios = [r["path_length_m"] / r["optimal_m"] for r in ok if r["optimal_m"] > 0]
    explorer = [r["explorer_m"] / r["optimal_m"] for r in rows
                if r.get("explorer_m") is not None and r["optimal_m"] > 0]
    vs_explorer = [r["path_length_m"] / r["explorer_m"] for r in ok if r.get("explorer_m")]
    outcomes = {k: sum(r["outcome"] == k for r in rows)
                for k in OUTCOMES}
    return {
        "summary": True,
        "problems": n,
        "success_rate": round(len(ok) / n, 4) if n else 0.0,
        "successes": len(ok),
        "collisions": sum(r["collisions"] for r in rows),
        "outcomes": outcomes,
        "mean_path_ratio": round(sum(ratios) / len(ratios), 4) if ratios else None,
        # The idealised explorer's path / optimal over all problems, and the robot's path / the
        # explorer's over the successes: what knowing nothing costs, and what the robot adds.
        "mean_explorer_ratio": (round(sum(explorer) / len(explorer), 4) if explorer
                                else None),
        "mean_path_vs_explorer": (round(sum(vs_explorer) / len(vs_explorer), 4) if vs_explorer
                                  else None),
        "mean_sim_time_s": round(sum(r["sim_time_s"] for r in rows) / n, 2) if n else 0.0,
        "mean_runtime_ms": round(sum(r["runtime_ms"] for r in rows) / n, 1) if n else 0.0,
    }


def bench_problems(map_path: Path, scen: Path, *, cell_size_m: float = 1.0,
                   limit: int | None = None, min_backtrack: float | None = None,
                   controller: str = "planner",
                   seed: int = 0) -> list[tuple[int, dict[str, Any], tuple]]:
    """The benchmark's problems of ``scen`` on the map ``map_path`` as worlds, in the file's
    order: ``(k, world dict, extra result keys)`` each, ``k`` numbering the problems kept
    (the first ``limit``, of those backing away by ``min_backtrack`` cells or more if given).
    The extra keys are ``problem``, ``bucket``, ``optimal_m``, ``explorer_m``, ``start_cell``
    and ``goal_cell``. ``MapError`` (before anything runs) for a bad map or scenario."""
    occ = read_map(map_path, "movingai")
    problems = read_scen(scen)
    if min_backtrack is not None:
        # Numbered from 0 among the problems kept, as in a file that holds just them.
        problems = keep_backtracking(occ, problems, min_backtrack, scen=scen,
                                     map_path=map_path, limit=limit)
    if limit is not None:
        problems = problems[:limit]
    if not problems:  # an empty set would "succeed" with nothing run
        what = " with --min-backtrack" if min_backtrack is not None else ""
        raise MapError(f"{scen}: no problems to run{what}")
    h, w = occ.shape
    out = []
    for k, prob in enumerate(problems):
        _check_size(prob, k, occ, scen, map_path)
        _check_cells(prob, k, occ, scen, map_path)
        try:
            explorer = explorer_length(occ, (prob.start_row, prob.start_col),
                                       (prob.goal_row, prob.goal_col),
                                       range_cells=pioneer.SONAR_MAX_RANGE_M / cell_size_m)
        except ValueError as exc:
            raise MapError(f"{scen}: problem {k}: {exc} on {map_path}") from None
        world = problem_world(map_path, prob, k, height=h, width=w, cell_size_m=cell_size_m,
                              controller=controller, seed=seed,
                              explorer_m=explorer * cell_size_m)
        out.append((k, world, (("problem", k), ("bucket", prob.bucket),
                               ("optimal_m", round(prob.optimal_length * cell_size_m, 4)),
                               ("explorer_m", round(explorer * cell_size_m, 4)
                                if math.isfinite(explorer) else None),
                               ("start_cell", [prob.start_col, prob.start_row]),
                               ("goal_cell", [prob.goal_col, prob.goal_row]))))
    return out


def print_results(rows: list[dict[str, Any]], *, map_file: Path, scen: Path, controller: str,
                  cell_size_m: float, seed: int, min_backtrack: float | None = None,
                  as_json: bool = False) -> None:
    """Print the problems' results ``rows`` (in the order of the problems) and their totals as
    ``robosim bench movingai`` does: a table, or JSON (``as_json``). The other arguments are
    the command's settings (``cell_size_m``: metres per map cell), printed with the totals."""
    min_back = min_backtrack
    total = summarise(rows)
    total.update(map=str(map_file), scen=str(scen), controller=controller,
                 cell_size_m=cell_size_m, seed=seed, min_backtrack_cells=min_back)
    if as_json:
        print(json.dumps([*rows, total]))
        return
    print(f"{'#':>4} {'outcome':<9} {'time s':>7} {'path m':>7} {'optimal m':>9} {'ratio':>6} "
          f"{'explorer m':>10} {'coll':>4}")
    for r in rows:
        ratio = r["path_length_m"] / r["optimal_m"] if r["optimal_m"] else float("nan")
        explorer = math.nan if r["explorer_m"] is None else r["explorer_m"]
        print(f"{r['problem']:>4} {r['outcome']:<9} {r['sim_time_s']:>7.1f} "
              f"{r['path_length_m']:>7.2f} {r['optimal_m']:>9.2f} {ratio:>6.2f} "
              f"{explorer:>10.2f} {r['collisions']:>4}")
    ratio = total["mean_path_ratio"]
    e_ratio, vs_e = total["mean_explorer_ratio"], total["mean_path_vs_explorer"]
    print(f"{Path(map_file).name} with {controller}: success "
          f"{total['successes']}/{total['problems']} ({100 * total['success_rate']:.1f}%), "
          f"collisions {total['collisions']}, "
          f"outcomes {total['outcomes']}, mean path / optimal over successes "
          f"{'n/a' if ratio is None else f'{ratio:.3f}'}; {cell_size_m:g} m per map cell")
    if min_back is not None:
        print(f"only the problems whose optimal path backs away from the goal by {min_back:g} "
              "cells or more (--min-backtrack)")
    print(f"idealised explorer (sight {pioneer.SONAR_MAX_RANGE_M:g} m): path / optimal "
          f"{'n/a' if e_ratio is None else f'{e_ratio:.3f}'} on average; the robot's path / "
          f"the explorer's over successes {'n/a' if vs_e is None else f'{vs_e:.3f}'}")
