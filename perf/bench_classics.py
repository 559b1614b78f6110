"""The controller's own call (``controller(obs)``, not sensing, fusion or physics), CPU
microseconds per step, for each classic controller beside the paper's ``reactive``, measured in
the same run on the same world and grid (best of R rounds; the machine may be shared: compare
the ratios, not the times).

    python -m perf.bench_classics [--steps N] [--repeat R] [--cell-size M]

The world is the paper's scene 7 (a right angle and a Z-shaped wall) on cells of ``--cell-size``
(default 0.1 m, VFH+'s and DWA's own); each controller drives its own run, started again when
it ends, until it has made its steps; only the controller's calls are timed.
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


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=1000,
                    help="control steps per controller (1000)")
    ap.add_argument("--repeat", type=positive_int, default=3, help="rounds; the best (3)")
    ap.add_argument("--cell-size", type=positive_float, default=0.1, metavar="M",
                    help="grid cell size, metres (0.1)")
    a = ap.parse_args(argv)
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
