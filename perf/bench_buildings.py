"""Real floor plans: the planner (or another controller) from a start to a goal far apart, through
doors, on Stage's own worlds; per plan the outcome, the simulated time, the path beside the
shortest path, and the wall-clock time.

    python perf/bench_buildings.py [--stage DIR] [--controller NAME] [--cell-size M]
                                   [--seed N] [--cases A,B] [--png-dir DIR]

DIR is Stage's ``worlds`` folder (default ``../shared/datasets/stage/worlds`` beside the
repository). Without ``--cell-size`` each world keeps its own grid (the default, 0.8 m). The
shortest path is measured on the raster of :mod:`robosim.world.reach` (0.1 m cells, walls grown
by the robot's half-width): a lower bound for a robot that knows the map. The time limit is the
Stage loader's: four times the shortest path's driving time plus a minute, at least 300 s.
"""

from __future__ import annotations

import argparse
import functools
import json
import operator
import time
from pathlib import Path

from robosim.sim.simulation import run
from robosim.world.loading import load_stage_world
from robosim.world.reach import reach_from

HERE = Path(__file__).resolve().parent
DEFAULT_STAGE = HERE.parent.parent / "shared" / "datasets" / "stage" / "worlds"
#: name: (world file, start (x, y, heading deg) or None for the file's Pioneer, goal (x, y) or
#: None for the free point farthest by path), all in Stage's frame.
CASES: dict[str, tuple[str, tuple[float, float, float] | None, tuple[float, float] | None]] = {
    # The hospital section, 40 x 18 m: the file's robot1 in the corridor, to the farthest point.
    "section": ("everything.world", None, None),
    # The same plan from a room south of the corridor to a room at the north-east end.
    "section-rooms": ("everything.world", (-13.0, -3.5, 90.0), (13.0, 6.5)),
    # The Autonomy Lab, 20 x 20 m: out of the north-west room, through the hall, through the
    # south door into the south corridor.
    "autolab": ("autolab.world", (-8.0, 8.5, 0.0), (1.5, -9.0)),
    # The UoA robotics lab, 6.27 x 15.7 m: the file's robot to the farthest point, behind the
    # partition's door.
    "uoa-lab": ("uoa_robotics_lab.world", None, None),
    # Stage's hospital, 140 x 60 m: from a room of the west wing's north row, along the
    # corridor, into a room of the south row.
    "hospital-wing": ("benchmark/hospital.world", (-57.0, -10.5, -90.0), (-37.0, -18.0)),
    # The cave of simple.world, 16 x 16 m: no doors, the file's robot to the farthest point.
    "cave": ("simple.world", None, None),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", type=Path, default=DEFAULT_STAGE, help="Stage's worlds folder")
    ap.add_argument("--controller", default="planner")
    ap.add_argument("--cell-size", type=float, metavar="M", help="grid cell (default: the "
                                                                 "world's, 0.8 m)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", help=f"comma-separated, of: {', '.join(CASES)} (default: all)")
    ap.add_argument("--png-dir", type=Path, help="write a PNG of each run's last frame here")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    names = a.cases.split(",") if a.cases else list(CASES)
    rows = []
    for name in names:
        file, start, goal = CASES[name]
        world = load_stage_world(a.stage / file, start=start, goal=goal)
        world = world.with_overrides(controller=a.controller, cell_size=a.cell_size,
                                     seed=a.seed)
        placed = world._geometry()[2]
        shortest = reach_from(placed, world.start_pose[:2]).length_to(*world.goal_xy)
        t0 = time.perf_counter()
        if a.png_dir is not None:
            from robosim.viz.renderer import Renderer
            from robosim.viz.writers import Recording

            a.png_dir.mkdir(parents=True, exist_ok=True)
            renderer = Renderer(width_px=900)
            last: list = [None]
            with Recording(png=a.png_dir / f"{name}.png", progress=False) as rec:
                r = run(world, on_step=functools.partial(operator.setitem, last, 0))
                rec.final(renderer.draw(last[0]))  # the simulation, in its last state
        else:
            r = run(world)
        wall_s = time.perf_counter() - t0
        row = {"case": name, "world": file, "outcome": r.outcome, "success": r.success,
               "sim_time_s": round(r.sim_time_s, 1), "max_time_s": world.limits.max_time,
               "path_m": round(r.path_length_m, 1), "shortest_m": round(shortest, 1),
               "path_ratio": round(r.path_length_m / shortest, 2) if r.success else None,
               "collisions": len(r.collisions), "wall_s": round(wall_s, 1),
               "steps_per_s": round(r.steps / wall_s), "cell_size_m": r.cell_size_m,
               "controller": r.controller, "seed": r.seed, "reason": r.reason}
        rows.append(row)
        if not a.json:
            print(f"{name:<14} {r.outcome:<9} t {r.sim_time_s:6.1f} s of {world.limits.max_time:g}"
                  f"  path {r.path_length_m:6.1f} m (shortest {shortest:5.1f} m"
                  + (f", x{r.path_length_m / shortest:.2f})" if r.success else ")")
                  + f"  collisions {len(r.collisions)}  wall {wall_s:6.1f} s "
                  f"({r.steps / wall_s:.0f} steps/s)  cells {r.cell_size_m:g} m", flush=True)
    if a.json:
        print(json.dumps(rows))
    else:
        ok = sum(r["success"] for r in rows)
        print(f"{ok} of {len(rows)} reached the goal ({a.controller}, seed {a.seed})")


if __name__ == "__main__":
    main()
