"""The laser's cost: its scan (cast) and its fusion (``update_scan``) per control step, beside the
sonar ring's sense and update in the same run, and the scan cast as one fan against the bucket
index at 50, 256 and 2000 capsules.

Usage: ``python -m perf.bench_laser [--world W] [--steps N] [--seconds S]`` (default: the
paper's scene 7 with the planner, 300 steps; S per fan/index measurement, default 0.5).

The run is the world with Stage's laser beside its sonars (``laser: {}``); along its poses each
part is timed again alone, on grids of its own fed the same readings, so that one part's timer
does not include another's. The ratios are to the ring's sense plus its update at the same
poses: the figures to compare across machines and loads.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from perf.bench_raycast import room
from robosim.argtypes import positive_float, positive_int
from robosim.sensing.laser import Laser, LaserParams
from robosim.sim.simulation import Simulation, make_grid
from robosim.world.overrides import load_world_with_sets

#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"steps": 5, "seconds": 0.01, "scan_poses": 2}


def _best(fn, reps: int = 3) -> float:
    """The least of ``reps`` timings of ``fn()``, seconds."""
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure(*, world: str = "paper/07", steps: int = 300, seconds: float = 0.5,
            scan_poses: int = 50) -> dict:
    """Microseconds per control step of the ring's sense and update, the laser's scan and its
    update, and the whole step, along ``steps`` steps of ``world`` with a laser; the laser's
    over the ring's; and scans/s as one fan and through the index at 50, 256, 2000 capsules
    (``scan_poses`` laser poses each)."""
    w = load_world_with_sets(world, [("laser", {}), ("controller.type", "planner")])
    sim = Simulation(w)
    t0 = time.perf_counter()
    sim.advance()  # compiles (or loads) every kernel of the step
    figures: dict[str, float] = {"numba compile/load: s": time.perf_counter() - t0}
    poses, t_step = [], 0.0
    while sim.outcome is None and len(poses) < steps:
        poses.append(sim.pose)
        t0 = time.perf_counter()
        sim.advance()
        t_step += time.perf_counter() - t0
    n = len(poses)
    rig = sim.laser
    assert rig is not None

    def ring_part():
        g, r = make_grid(w), np.random.default_rng(0)
        for x, y, th in poses:
            p, rr = sim.ring.sense(x, y, th, r)
            g.update_unchecked(p, rr)

    def ring_sense():
        r = np.random.default_rng(0)
        for x, y, th in poses:
            sim.ring.sense(x, y, th, r)

    scans = []

    def laser_sense():
        r = np.random.default_rng(0)
        scans.clear()
        for x, y, th in poses:
            scans.append(rig.laser.sense(x, y, th, r))

    laser_sense()

    def laser_update():
        g = make_grid(w)
        for pose, rr in scans:
            g.update_scan(pose, rig.laser.angles_rad, rr, model=rig.model,
                          max_range_m=rig.range_max_m)

    per = 1e6 / n
    t_ring = _best(ring_part) * per
    t_ring_sense = _best(ring_sense) * per
    t_laser = _best(laser_sense) * per
    t_fuse = _best(laser_update) * per
    figures.update({
        "ring sense + update: us/step": t_ring,
        "ring sense: us/step": t_ring_sense,
        "laser scan: us/step": t_laser,
        "laser update_scan: us/step": t_fuse,
        "whole step (sonar, laser, planner, physics): us/step": t_step * per,
    })
    ratios = {
        "laser scan / ring sense": t_laser / t_ring_sense,
        "laser scan + update / ring sense + update": (t_laser + t_fuse) / t_ring,
        "laser scan + update / whole step": (t_laser + t_fuse) / (t_step * per),
    }
    rng = np.random.default_rng(2024)
    info: dict = {"world": world, "steps": n, "capsules": len(sim.caps),
                  "laser": f"{rig.laser.n_beams} beams, {rig.range_max_m} m, "
                           f"{'fan' if rig.laser.fans else 'index'}",
                  "cell_m": sim.grid.cell_size_m, "clock": "wall"}
    for n_caps in (50, 256, 2000):
        caps = room(n_caps, rng)
        xy = rng.uniform(1.0, 9.0, (scan_poses, 2))
        rates = {}
        for fans in (True, False):
            laser = Laser(caps, LaserParams(), fans=fans)
            r = np.random.default_rng(0)
            laser.sense(5.0, 5.0, 0.0, r)  # compiled before the clock

            def scan_all(laser=laser, r=r, xy=xy):
                for x, y in xy:
                    laser.sense(float(x), float(y), 0.0, r)

            rates[fans] = len(xy) / _best(scan_all, reps=max(1, int(seconds / 0.05)))
            figures[f"{n_caps} capsules, {'fan' if fans else 'index'}: scans/s"] = rates[fans]
        ratios[f"fan / index, {n_caps} capsules"] = rates[True] / rates[False]
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="paper/07", help="a world file or bundled name")
    ap.add_argument("--steps", type=positive_int, default=300, help="control steps timed")
    ap.add_argument("--seconds", type=positive_float, default=0.5,
                    help="time per fan/index measurement, s")
    args = ap.parse_args(argv)
    res = measure(world=args.world, steps=args.steps, seconds=args.seconds)
    for k, v in res["info"].items():
        print(f"{k}: {v}")
    for k, v in res["figures"].items():
        print(f"{k:<58}{v:>12.1f}")
    for k, v in res["ratios"].items():
        print(f"{k:<58}{v:>12.3f}")


if __name__ == "__main__":
    main()
