"""Large maps: the load time of Stage's hospital (140 x 60 m, 3117 x 1189 pixels) and its step
rate beside the 16 x 16 m cave of simple.world, measured in the same run; prints the ratio.

    python -m perf.bench_maps [--stage DIR] [--steps N] [--repeat R]

DIR is Stage's ``worlds`` folder (default ``../shared/datasets/stage/worlds`` beside the
repository). Its goals: the hospital loads in under 5 s and runs at no less than half
the step rate of the 16 x 16 m map. Each rate is the best of R runs of N control steps: the
robot drives a 1 m circle, clear of every wall, in the clear spot nearest its start (found on
the raster of :mod:`robosim.world.reach`), with the full 16-sonar ring (11 rays each) and a
0.1 m evidence grid, under a fixed, tiny controller: what sensing, mapping and the physics cost.
Then ``reactive`` and ``planner`` decide, each with its default grid (0.8 m and 0.2 m;
``--planner-cell M``: the planner's grid instead, e.g. 0.8), driving from that spot toward the
free point farthest by path from it (a rate over the steps done if the run ends first).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from robosim import control, pioneer, sim
from robosim.argtypes import positive_float, positive_int
from robosim.paths.traversal import disc_offsets, inflate_blocked
from robosim.world.loading import make_world
from robosim.world.reach import REACH_STEP_M, blocked_raster, reach_from
from robosim.world.stage import stage_world

HERE = Path(__file__).resolve().parent
DEFAULT_STAGE = HERE.parent.parent / "shared" / "datasets" / "stage" / "worlds"
CIRCLE_M = 1.0  #: the circle's radius, metres
#: (world file, start (Stage's frame: x, y, heading)): the hospital's has no Pioneer.
CASES = {
    "cave 16 x 16 m": ("simple.world", None),
    "hospital 140 x 60 m": ("benchmark/hospital.world", (-40.0, -14.0, 0.0)),
}
#: The suite's smoke sizes (that it runs, not how fast): each map loaded once, no warm-up load.
SMOKE = {"steps": 20, "repeat": 1, "warm": False}


class Circle:
    """Drives a circle of :data:`CIRCLE_M` at 0.5 m/s: a fixed, tiny controller cost."""

    name = "circle"

    def __call__(self, obs: control.Observation) -> control.Command:
        return control.Command(0.5, 0.5 / CIRCLE_M)


def clear_spot(placed, start_xy: tuple[float, float]) -> tuple[float, float]:
    """The centre of the raster cell nearest ``start_xy`` by path from which the whole circle
    (plus the footprint's radius and 0.3 m) is clear of walls."""
    reach = reach_from(placed, start_xy)
    # Padded with blocked cells: the map's edge is a wall.
    blocked = np.pad(blocked_raster(placed, step_m=REACH_STEP_M), 1, constant_values=True)
    need = (CIRCLE_M + pioneer.FOOTPRINT_RADIUS_M + 0.3) / REACH_STEP_M
    room = ~inflate_blocked(blocked, disc_offsets(math.ceil(need)))[1:-1, 1:-1]
    pool = np.isfinite(reach.length_m) & room
    if not pool.any():
        raise RuntimeError("no clear spot for the circle")
    k = int(np.argmin(np.where(pool, reach.length_m, np.inf)))
    return reach.cell_center(*divmod(k, pool.shape[1]))


def world_for(stage_dir: Path, name: str, start):
    """The world and its load time (s), and two copies with a 0.1 m grid and no time limit or
    stall: for the circle (its start on the circle in the clear spot, heading along it) and
    for the controllers (starting at the clear spot, the goal the free point farthest by path
    from it)."""
    path = stage_dir / name
    t0 = time.perf_counter()
    data, _, placed = stage_world(path, start=start)
    world = make_world(data, str(path), path.parent, placed=placed)
    world.capsules()
    load_s = time.perf_counter() - t0
    cx, cy = clear_spot(placed, (data["start"]["x"], data["start"]["y"]))
    common = dict(sonar={"rays": 11}, limits={"max_time": 1e6, "stall_time": 1e6})
    circle = dict(data, start={"x": cx, "y": cy - CIRCLE_M, "heading": 0.0},
                  goal={"x": cx, "y": cy}, grid={"cell_size": 0.1}, **common)
    far, _ = reach_from(placed, (cx, cy)).farthest()
    drive = dict(data, start={"x": cx, "y": cy, "heading": 0.0},
                 goal={"x": far[0], "y": far[1]}, **common)  # the controller's grid
    return (world, load_s, make_world(circle, str(path), path.parent, placed=placed),
            make_world(drive, str(path), path.parent, placed=placed))


def rate(world, steps: int, controller, *, min_steps: int = 200) -> float:
    """Control steps per second over ``steps`` steps after a short warm-up, or over those
    done when the run ends first (at least ``min_steps``)."""
    s = sim.Simulation(world, controller=controller)
    for _ in range(20):
        s.advance()
    t0 = time.perf_counter()
    first = s.step
    while s.step - first < steps and s.outcome is None:
        s.advance()
    dt = time.perf_counter() - t0
    done = s.step - first
    if done < min(steps, min_steps):
        raise RuntimeError(f"{world.name}: the bench run ended after {done} steps: "
                           f"{s.outcome} {s.reason}")
    return done / dt


def measure(*, stage: Path = DEFAULT_STAGE, steps: int = 2000, repeat: int = 3,
            planner_cell: float | None = None, warm: bool = True) -> dict:
    """Each map's load time (s, best of ``repeat``; ``warm``: after a first load that compiles
    or loads the kernels) and each controller's steps per second on both maps (best of
    ``repeat`` runs of ``steps``), with the hospital's rate over the cave's; skipped when
    Stage's worlds are not in ``stage``."""
    stage = Path(stage)
    missing = [f for f, _ in CASES.values() if not (stage / f).is_file()]
    if missing:
        return {"figures": {}, "ratios": {},
                "info": {"skipped": f"Stage's worlds are not in {stage} ({missing[0]})"}}
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    info: dict = {"steps": steps, "repeat": repeat, "clock": "wall", "capsules": {},
                  "loads_s": {}}
    worlds = {}
    for label, (name, start) in CASES.items():
        if warm:
            world_for(stage, name, start)  # compile (or load) the kernels first
        loads = []
        for _ in range(repeat):
            world, load_s, circle, drive = world_for(stage, name, start)
            loads.append(load_s)
        worlds[label] = (circle, drive)
        figures[f"{label}: load s"] = min(loads)
        info["capsules"][label] = len(world.capsules())
        info["loads_s"][label] = [round(v, 3) for v in loads]
    controllers = {"circle (sensing, mapping, physics)": (Circle, 0),
                   "reactive": (lambda: control.make("reactive"), 1),
                   "planner": (lambda: control.make("planner"), 1)}
    kinds = {"reactive": "reactive", "planner": "planner"}
    (small, w_small), (big, w_big) = worlds.items()
    for label, (make, which) in controllers.items():
        ws, wb = w_small[which], w_big[which]
        if label in kinds:  # the world's controller: its default grid applies
            ws, wb = (w.with_overrides(controller=kinds[label]) for w in (ws, wb))
        if label == "planner" and planner_cell is not None:
            ws, wb = (w.with_overrides(cell_size=planner_cell) for w in (ws, wb))
        label += f", {ws.grid_cell_m:g} m grid"
        r_small = max(rate(ws, steps, make()) for _ in range(repeat))
        r_big = max(rate(wb, steps, make()) for _ in range(repeat))
        figures[f"{label}, {small}: steps/s"] = r_small
        figures[f"{label}, {big}: steps/s"] = r_big
        ratios[f"{label}: hospital / cave"] = r_big / r_small
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", type=Path, default=DEFAULT_STAGE, help="Stage's worlds folder")
    ap.add_argument("--steps", type=positive_int, default=2000)
    ap.add_argument("--repeat", type=positive_int, default=3, help="best of R (default 3)")
    ap.add_argument("--planner-cell", type=positive_float, metavar="M",
                    help="the planner's grid cell, metres (default: its own, 0.2)")
    a = ap.parse_args(argv)
    res = measure(stage=a.stage, steps=a.steps, repeat=a.repeat, planner_cell=a.planner_cell)
    f, info = res["figures"], res["info"]
    if "skipped" in info:
        # Nothing ran: the folder given (or the default) lacks the worlds. Bad input.
        ap.exit(2, f"{ap.prog}: error: argument --stage: {info['skipped']}\n")
    small, big = CASES
    for label in CASES:
        print(f"{label:<22} {info['capsules'][label]:>6} capsules   load "
              f"{f[f'{label}: load s']:.2f} s (best of {a.repeat}: "
              f"{', '.join(f'{v:.2f}' for v in info['loads_s'][label])})")
    print(f"\n{'controller':<48} {small + ' steps/s':>24} {big + ' steps/s':>28} {'ratio':>6}")
    for key, ratio in res["ratios"].items():
        label = key.removesuffix(": hospital / cave")
        print(f"{label:<48} {f[f'{label}, {small}: steps/s']:>24.0f} "
              f"{f[f'{label}, {big}: steps/s']:>28.0f} {ratio:>6.2f}")
    print("goal: the hospital loads in < 5 s; ratio >= 0.5")


if __name__ == "__main__":
    main()
