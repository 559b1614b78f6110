"""The controller's own call (``controller(obs)``, not sensing, fusion or physics), CPU
microseconds per step, for each classic controller beside the paper's ``reactive``, measured in
the same run on the same world and grid (best of R rounds; the machine may be shared: compare
the ratios, not the times).

    python -m perf.bench_classics [--steps N] [--repeat R] [--cell-size M] [--bounds]

The world is the paper's scene 7 (a right angle and a Z-shaped wall) on cells of ``--cell-size``
(default 0.1 m, VFH+'s and DWA's own); each controller drives its own run, started again when
it ends, until it has made its steps; only the controller's calls are timed.

``--bounds`` prints instead what bounds VFH+'s and DWA's steps, on their own runs of the same
world (``--steps`` steps after 30 of warm-up): the CPU time of the part each cannot prune (VFH+'s
histogram, DWA's arcs, each timed again after the step on the caches it left) beside its
whole step, and the work in it: the window's cells with
m_O > 0 (each an ``atan2`` and an ``asin``), the (arc, point) pairs with a length under the cap
(each, unpruned, a root, an ``acos`` and an ``atan2``; the pruned arcs set many aside).
"""

from __future__ import annotations

import argparse
import time

from robosim import control, sim
from robosim.argtypes import positive_float, positive_int
from robosim.world import World, load_world
from robosim.world.bundled import bundled_root

#: The controllers measured, the baseline first.
CONTROLLERS = ("reactive", "vfh", "dwa", "bug2")
#: The suite's smoke sizes (that it runs, not how fast).
SMOKE = {"steps": 20, "repeat": 1}


def scene(cell_size_m: float, controller: str) -> World:
    path = bundled_root() / "paper" / "07_right_angle_and_z_wall.yaml"
    return load_world(path).with_overrides(controller=controller, cell_size=cell_size_m)


def controller_us(world: World, steps: int) -> float:
    """CPU microseconds per call of ``world``'s controller over ``steps`` control steps (a run
    that ends is followed by a new one), after a warm-up of 20 steps (kernels loaded)."""
    s = sim.Simulation(world)
    for _ in range(20):
        obs = s.observe()
        if obs is None:
            break
        s.step_with(s.controller(obs))
    done, cpu = 0, 0.0
    while done < steps:
        s = sim.Simulation(world, controller=control.make(world.controller.type))
        first = done
        while done < steps:
            obs = s.observe()
            if obs is None:
                break
            t0 = time.process_time()
            cmd = s.controller(obs)
            cpu += time.process_time() - t0
            s.step_with(cmd)
            done += 1
        if done == first:
            raise RuntimeError(f"{s.name}: the run ended at its start ({s.outcome})")
    return cpu / done * 1e6


def measure(*, steps: int = 1000, repeat: int = 3, cell_size_m: float = 0.1) -> dict:
    """Each controller's CPU us per call (best of ``repeat`` rounds of ``steps``) and its
    ratio to ``reactive``'s."""
    best: dict[str, float] = {}
    for _ in range(repeat):
        for name in CONTROLLERS:
            us = controller_us(scene(cell_size_m, name), steps)
            best[name] = min(best.get(name, float("inf")), us)
    figures = {f"{name}: CPU us/step": us for name, us in best.items()}
    ratios = {f"{name} / reactive": best[name] / best["reactive"] for name in CONTROLLERS[1:]}
    info = {"steps": steps, "repeat": repeat, "clock": "cpu", "cell_size_m": cell_size_m,
            "world": "paper/07", "timed": "the controller's call alone"}
    return {"figures": figures, "ratios": ratios, "info": info}


def bounds(*, steps: int = 300, cell_size_m: float = 0.1) -> dict:
    """Per step, CPU microseconds of VFH+'s histogram and of DWA's arcs beside their whole
    steps, and the counts of the work in them (see the module's text)."""
    import math

    import numpy as np

    from robosim.control import dwa, vfh
    from robosim.evidence.base import O

    out: dict[str, float] = {}
    for name in ("vfh", "dwa"):
        world = scene(cell_size_m, name)
        s = sim.Simulation(world)
        part = whole = work = 0.0
        n = 0
        while n < steps + 30:
            obs = s.observe()
            if obs is None:
                s = sim.Simulation(world, controller=control.make(name))
                continue
            c = s.controller
            t0 = time.process_time()
            cmd = c(obs)
            t1 = time.process_time()
            # The part again, on the caches the step left (its own allocations outside it).
            if name == "vfh":
                turn = abs(obs.v_mps) / max(obs.max_turn_rate_radps, 1e-9)
                hist, limits = np.empty(c.p.sectors), np.empty(2)
                t2 = time.process_time()
                vfh._polar_into(obs, c.p, turn, hist, limits)
                t3 = time.process_time()
            else:
                vs, ws = c._vs, c._ws
                g = obs.grid
                dec = g.decisions()
                r, cap = dwa.robot_radius_m(c.p), c.p.horizon_m
                lx, ly, lr2 = (np.empty(len(obs.ranges_m) + dec.size) for _ in range(3))
                m, ahead = dwa._arc_points(
                    obs.ranges_m, obs.sonar_poses, dec, float(g.x_min_m), float(g.y_min_m),
                    float(g.cell_size_m), float(obs.x_m), float(obs.y_m),
                    float(obs.heading_rad), float(obs.goal_xy[0]), float(obs.goal_xy[1]),
                    float(obs.goal_tolerance_m), r, cap, lx, ly, lr2)
                dist = np.empty((len(vs), len(ws)))
                t2 = time.process_time()
                dwa._arcs_pruned(lx, ly, lr2, m, ahead, vs, ws, r, cap, dist)
                t3 = time.process_time()
            if n >= 30:
                part += t3 - t2
                whole += t1 - t0
                if name == "vfh":
                    g = obs.grid
                    cs = g.cell_size_m
                    ys = g.y_min_m + (np.arange(g.planes[O].shape[0]) + 0.5) * cs
                    xs = g.x_min_m + (np.arange(g.planes[O].shape[1]) + 0.5) * cs
                    d = np.hypot(xs[None, :] - obs.x_m, ys[:, None] - obs.y_m)
                    reach = min(c.p.window_m, math.hypot(obs.goal_xy[0] - obs.x_m,
                                                         obs.goal_xy[1] - obs.y_m))
                    work += float(((d <= reach) & (g.planes[O] > 0.0)).sum())
                else:
                    pts = dwa.obstacle_points_numpy(
                        obs, reach_m=c.p.horizon_m + dwa.robot_radius_m(c.p))
                    if len(pts):
                        dx, dy = pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m
                        co, si = math.cos(obs.heading_rad), math.sin(obs.heading_rad)
                        px, py = co * dx + si * dy, -si * dx + co * dy
                        for v in vs:
                            for w in ws:
                                lengths = dwa._arc_numpy(px, py, float(v), float(w),
                                                         dwa.robot_radius_m(c.p), c.p.horizon_m)
                                work += float((lengths < c.p.horizon_m).sum())
            s.step_with(cmd)
            n += 1
        part_name = "histogram" if name == "vfh" else "arcs"
        unit = "cells with m_O > 0" if name == "vfh" else "pairs under the cap"
        out[f"{name}: {part_name} CPU us/step"] = part / steps * 1e6
        out[f"{name}: step CPU us/step"] = whole / steps * 1e6
        out[f"{name}: {unit} per step"] = work / steps
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=1000,
                    help="control steps per controller (1000)")
    ap.add_argument("--repeat", type=positive_int, default=3, help="rounds; the best (3)")
    ap.add_argument("--cell-size", type=positive_float, default=0.1, metavar="M",
                    help="grid cell size, metres (0.1)")
    ap.add_argument("--bounds", action="store_true",
                    help="what bounds VFH+'s and DWA's steps (see the module's text)")
    a = ap.parse_args(argv)
    if a.bounds:
        for k, v in bounds(steps=a.steps, cell_size_m=a.cell_size).items():
            print(f"  {k:<38} {v:9.1f}")
        return
    res = measure(steps=a.steps, repeat=a.repeat, cell_size_m=a.cell_size)
    print(f"CPU us per controller call, best of {a.repeat} rounds of {a.steps} steps, "
          f"paper/07 at {a.cell_size:g} m cells")
    for name in CONTROLLERS:
        us = res["figures"][f"{name}: CPU us/step"]
        ratio = res["ratios"].get(f"{name} / reactive")
        extra = f"  {ratio:6.2f}x reactive" if ratio is not None else ""
        print(f"  {name:<10} {us:9.1f} us/step{extra}")


if __name__ == "__main__":
    main()
