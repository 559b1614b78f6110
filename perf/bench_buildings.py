"""Real floor plans: the planner (or another controller) from a start to a goal far apart, through
doors, on Stage's own worlds; per plan the outcome, the simulated time, the path beside the
shortest path, and the wall-clock time.

    python -m perf.bench_buildings [--stage DIR] [--controller NAME] [--cell-size M]
                                      [--seed N] [--cases A,B] [--png-dir DIR]
                                      [--map-png DIR] [--explorer]

DIR is Stage's ``worlds`` folder (default ``../shared/datasets/stage/worlds`` beside the
repository). Without ``--cell-size`` each world keeps its own grid (the default, 0.8 m). The
shortest path is measured on the raster of :mod:`robosim.world.reach` (0.1 m cells, walls grown
by the robot's half-width): a lower bound for a robot that knows the map. The time limit is the
Stage loader's: four times the shortest path's driving time plus a minute, at least 300 s.

``--explorer`` adds the path of the idealised explorer of :mod:`robosim.benchmarks.explorer` on
the same raster (the cells a robot's centre may occupy; sight 5 m, the sonars' range, all
round, without noise): what knowing nothing of the plan costs an explorer with perfect sensing.
``--map-png DIR`` writes a small picture of each run: the robot's own evidence grid at the end
(its decisions) and its path, without the plan's true walls (Stage's bitmaps are GPL-2.0; the
picture is robosim's output, what the robot mapped).
"""

from __future__ import annotations

import argparse
import functools
import json
import operator
import time
from pathlib import Path

import numpy as np

from robosim import pioneer
from robosim.argtypes import controllers, names_from, positive_float, seed
from robosim.benchmarks.explorer import explorer_length
from robosim.experiments.rank import STAGE_CASES
from robosim.sim.simulation import Simulation, run
from robosim.world.loading import load_stage_world
from robosim.world.reach import REACH_STEP_M, closed_raster, reach_from

HERE = Path(__file__).resolve().parent
DEFAULT_STAGE = HERE.parent.parent / "shared" / "datasets" / "stage" / "worlds"
#: The cases: :data:`robosim.experiments.rank.STAGE_CASES`, the ranking's Stage suite.
CASES = STAGE_CASES
#: The suite's smoke sizes (that it runs, not how fast): the cave, 5 s of simulated time, no
#: explorer (pure Python: some 10 s on the cave).
SMOKE = {"cases": ("cave",), "max_time_s": 5.0}


def explorer_m(placed, reach, start_xy: tuple[float, float],
               goal_xy: tuple[float, float]) -> float:
    """The idealised explorer's path (metres) from start to goal on ``reach``'s raster: the
    cells the robot's centre may occupy, sight :data:`robosim.pioneer.SONAR_MAX_RANGE_M`."""
    closed = closed_raster(placed)
    s, g = reach.cell_of(*start_xy), reach.cell_of(*goal_xy)
    closed[s] = closed[g] = False  # as reach_from opens the start's cell
    cells = explorer_length(closed, s, g, range_cells=pioneer.SONAR_MAX_RANGE_M / REACH_STEP_M)
    return cells * REACH_STEP_M


def map_png(sim: Simulation, path, title: str) -> None:
    """A small PNG of the robot's evidence grid at the end of a run (obstacle dark, unknown grey,
    empty white), cropped to what it mapped, with its path, start and goal; no true walls."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN

    g = sim.grid
    dec = g.decisions()
    img = np.full(dec.shape, 0.75)
    img[dec == EMPTY] = 1.0
    img[dec == OBSTACLE] = 0.1
    # Cropped to what the robot mapped, plus a metre: a wing of the hospital is a speck of it.
    rows, cols = np.nonzero(dec != UNKNOWN)
    pad = int(round(1.0 / g.cell_size_m))
    r0, r1 = max(0, rows.min() - pad), min(dec.shape[0], rows.max() + 1 + pad)
    c0, c1 = max(0, cols.min() - pad), min(dec.shape[1], cols.max() + 1 + pad)
    img = img[r0:r1, c0:c1]
    x0, y0 = g.x_min_m + c0 * g.cell_size_m, g.y_min_m + r0 * g.cell_size_m
    x1, y1 = g.x_min_m + c1 * g.cell_size_m, g.y_min_m + r1 * g.cell_size_m
    aspect = (y1 - y0) / (x1 - x0)
    w_in = 4.0
    fig, ax = plt.subplots(figsize=(w_in, max(1.6, min(8.0, w_in * aspect)) + 0.5), dpi=100)
    ax.imshow(img, origin="lower", cmap="gray", vmin=0, vmax=1, extent=(x0, x1, y0, y1),
              interpolation="nearest")
    tr = sim.trace
    ax.plot(tr[:, 0], tr[:, 1], color="tab:blue", lw=1.2)
    ax.plot(*sim.world.start_pose[:2], "o", color="tab:green", ms=5)
    ax.plot(*sim.world.goal_xy, "*", color="tab:red", ms=9)
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.set_xlabel("x (m)", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def measure(*, stage: Path = DEFAULT_STAGE, controller: str = "planner",
            cell_size: float | None = None, seed: int = 0,
            cases: tuple[str, ...] | None = None, explorer: bool = False,
            max_time_s: float | None = None, png_dir: Path | None = None,
            map_png_dir: Path | None = None, on_row=None) -> dict:
    """One run of ``controller`` per case of :data:`CASES` (those named in ``cases``, else
    all) on Stage's worlds in ``stage`` (skipped when they are not there): per case the
    simulated and wall time (s), the path and the shortest path (m), the steps per second,
    and the path over the shortest (and over the idealised explorer's, with ``explorer``)
    when the goal is reached; ``max_time_s`` cuts each run's simulated time. ``on_row`` is
    called with each case's row as it is done."""
    stage = Path(stage)
    names = list(cases) if cases else list(CASES)
    missing = [CASES[n][0] for n in names if not (stage / CASES[n][0]).is_file()]
    if missing:
        return {"figures": {}, "ratios": {},
                "info": {"skipped": f"Stage's worlds are not in {stage} ({missing[0]})"}}
    rows = []
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    for name in names:
        file, start, goal = CASES[name]
        world = load_stage_world(stage / file, start=start, goal=goal)
        world = world.with_overrides(controller=controller, cell_size=cell_size, seed=seed,
                                     max_time=max_time_s)
        placed = world.placed_map
        reach = reach_from(placed, world.start_pose[:2])
        shortest = reach.length_to(*world.goal_xy)
        t0 = time.perf_counter()
        if png_dir is not None:
            from robosim.viz.renderer import Renderer
            from robosim.viz.writers import Recording

            png_dir.mkdir(parents=True, exist_ok=True)
            renderer = Renderer(width_px=900)
            last: list = [None]
            with Recording(png=png_dir / f"{name}.png", progress=False) as rec:
                r = run(world, on_step=functools.partial(operator.setitem, last, 0))
                rec.final(renderer.draw(last[0]))  # the simulation, in its last state
        elif map_png_dir is not None:
            map_png_dir.mkdir(parents=True, exist_ok=True)
            end: list = [None]
            r = run(world, on_step=functools.partial(operator.setitem, end, 0))
        else:
            r = run(world)
        wall_s = time.perf_counter() - t0
        if map_png_dir is not None and png_dir is None:
            map_png(end[0], map_png_dir / f"{name}.png",
                    f"{name} ({file})\n{r.outcome} in {r.sim_time_s:.1f} s, "
                    f"{r.path_length_m:.1f} m ({r.controller}, seed {r.seed})")
        explorer_path = explorer_m(placed, reach, world.start_pose[:2], world.goal_xy) if (
            explorer) else None
        row = {"case": name, "world": file, "outcome": r.outcome, "success": r.success,
               "sim_time_s": round(r.sim_time_s, 1), "max_time_s": world.limits.max_time,
               "path_m": round(r.path_length_m, 1), "shortest_m": round(shortest, 1),
               "path_ratio": round(r.path_length_m / shortest, 2) if r.success else None,
               "explorer_m": None if explorer_path is None else round(explorer_path, 1),
               "vs_explorer": (round(r.path_length_m / explorer_path, 2)
                               if r.success and explorer_path else None),
               "collisions": len(r.collisions), "wall_s": round(wall_s, 1),
               "steps_per_s": round(r.steps / wall_s), "cell_size_m": r.cell_size_m,
               "controller": r.controller, "seed": r.seed, "reason": r.reason}
        rows.append(row)
        figures[f"{name}: simulated s"] = r.sim_time_s
        figures[f"{name}: path m"] = r.path_length_m
        figures[f"{name}: shortest path m"] = shortest
        if explorer_path is not None:
            figures[f"{name}: explorer's path m"] = explorer_path
        figures[f"{name}: collisions"] = len(r.collisions)
        figures[f"{name}: wall s"] = wall_s
        figures[f"{name}: steps/s"] = r.steps / wall_s
        figures[f"{name}: reached the goal"] = float(r.success)
        if r.success:
            ratios[f"{name}: path / shortest"] = r.path_length_m / shortest
            if explorer_path:
                ratios[f"{name}: path / explorer's"] = r.path_length_m / explorer_path
        if on_row is not None:
            on_row(row, shortest, explorer_path)
    return {"figures": figures, "ratios": ratios,
            "info": {"controller": controller, "seed": seed, "cell_size_m": cell_size,
                     "max_time_s": max_time_s, "clock": "wall", "rows": rows}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", type=Path, default=DEFAULT_STAGE, help="Stage's worlds folder")
    ap.add_argument("--controller", type=controllers, default="planner")
    ap.add_argument("--cell-size", type=positive_float, metavar="M",
                    help="grid cell (default: the world's, 0.8 m)")
    ap.add_argument("--seed", type=seed, default=0)
    ap.add_argument("--cases", type=names_from(CASES),
                    help=f"comma-separated, of: {', '.join(CASES)} (default: all)")
    ap.add_argument("--png-dir", type=Path, help="write a PNG of each run's last frame here")
    ap.add_argument("--map-png", type=Path, metavar="DIR",
                    help="write a small PNG of each run's evidence grid and path here")
    ap.add_argument("--explorer", action="store_true",
                    help="also the idealised explorer's path (robosim.benchmarks.explorer)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    def show(row: dict, shortest: float, explorer: float | None) -> None:
        ok, path = row["success"], row["path_m"]
        print(f"{row['case']:<14} {row['outcome']:<9} t {row['sim_time_s']:6.1f} s of "
              f"{row['max_time_s']:g}  path {path:6.1f} m (shortest {shortest:5.1f} m"
              + (f", x{row['path_ratio']:.2f})" if ok else ")")
              + ("" if explorer is None else f" explorer {explorer:5.1f} m"
                 + (f" (x{row['vs_explorer']:.2f})" if ok else ""))
              + f"  collisions {row['collisions']}  wall {row['wall_s']:6.1f} s "
              f"({row['steps_per_s']:.0f} steps/s)  cells {row['cell_size_m']:g} m", flush=True)

    res = measure(stage=a.stage, controller=a.controller, cell_size=a.cell_size, seed=a.seed,
                  cases=tuple(a.cases.split(",")) if a.cases else None, explorer=a.explorer,
                  png_dir=a.png_dir, map_png_dir=a.map_png, on_row=None if a.json else show)
    if "skipped" in res["info"]:
        # Nothing ran: the folder given (or the default) lacks the worlds. Bad input.
        ap.exit(2, f"{ap.prog}: error: argument --stage: {res['info']['skipped']}\n")
    rows = res["info"]["rows"]
    if a.json:
        print(json.dumps(rows))
    else:
        ok = sum(r["success"] for r in rows)
        print(f"{ok} of {len(rows)} reached the goal ({a.controller}, seed {a.seed})")


if __name__ == "__main__":
    main()
